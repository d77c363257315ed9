"""The compiled kernels' cache key: every source a kernel can reach, and none it cannot."""

from __future__ import annotations

import ast
import shutil
from pathlib import Path

import explorer
from explorer import _numba_cache as nc

ROOT = Path(explorer.__file__).resolve().parent


def _imported_explorer_modules(path: Path) -> set[str]:
    """Dotted names of the explorer modules a source file imports (absolute or relative)."""
    package = ["explorer", *path.relative_to(ROOT).parent.parts]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            mod = ".".join([*base, *(node.module.split(".") if node.module else [])])
            found.add(mod)
            found.update(f"{mod}.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
    return {m for m in found if m.startswith("explorer")}


def _compiles(path: Path) -> bool:
    """Whether a source imports numba or a ``jit`` module at its top level (the modules that hold kernels),
    by its syntax tree."""
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Import) and any(a.name.split(".")[0] == "numba" for a in node.names):
            return True
        if isinstance(node, ast.ImportFrom) and node.module and (
                node.module.split(".")[0] == "numba" or node.module.split(".")[-1] == "jit"):
            return True
    return False


def _unkeyed_modules() -> set[str]:
    keyed = set(nc.keyed_sources(ROOT))
    mods = set()
    for path in ROOT.rglob("*.py"):
        if path not in keyed:
            rel = path.relative_to(ROOT).with_suffix("")
            mods.add(".".join(["explorer", *rel.parts]).removesuffix(".__init__"))
    return mods


def _module_path(name: str) -> Path | None:
    parts = name.split(".")[1:]
    if not parts:
        return ROOT / "__init__.py"
    rel = Path(*parts)
    for cand in (ROOT / rel.with_suffix(".py"), ROOT / rel / "__init__.py"):
        if cand.is_file():
            return cand
    return None


def test_every_module_a_kernel_can_reach_is_in_the_key():
    """A kernel inlines (and freezes the globals of) what its module imports, transitively: all of it
    must be in the key. Kernel modules are those that use numba; the app is left out of the key."""
    unkeyed = _unkeyed_modules()
    assert any(m.startswith("explorer.app") for m in unkeyed)
    kernels = [p for p in ROOT.rglob("*.py") if _compiles(p) and p.relative_to(ROOT).parts[0] != "app"]
    assert (ROOT / "walker.py") in kernels
    seen: set[Path] = set()
    todo = list(kernels)
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        for name in _imported_explorer_modules(path):
            target = _module_path(name)
            if target is not None and target not in seen:
                todo.append(target)
    keyed = set(nc.keyed_sources(ROOT))
    assert sorted(str(p.relative_to(ROOT)) for p in seen - keyed) == []


def test_the_key_changes_with_a_kernel_source_and_not_with_the_app(tmp_path, monkeypatch):
    copy = tmp_path / "explorer"
    shutil.copytree(ROOT, copy, ignore=shutil.ignore_patterns("__pycache__", "gaits"))
    monkeypatch.setattr(nc, "__file__", str(copy / "_numba_cache.py"))
    before = nc.source_hash()
    (copy / "app" / "ui.py").write_text((copy / "app" / "ui.py").read_text() + "\n# edited\n")
    assert nc.source_hash() == before
    (copy / "analysis" / "report.py").write_text((copy / "analysis" / "report.py").read_text() + "\n# edited\n")
    assert nc.source_hash() == before  # the reports only call kernels
    (copy / "walker.py").write_text((copy / "walker.py").read_text() + "\n# edited\n")
    assert nc.source_hash() != before
    after = nc.source_hash()
    (copy / "kernel" / "trig.py").write_text((copy / "kernel" / "trig.py").read_text() + "\n# edited\n")
    assert nc.source_hash() != after  # reached only through the walker's imports
    after = nc.source_hash()
    tableau = copy / "dop853_tableau.json"  # data that explorer.dop853 freezes into every integrator
    tableau.write_text(tableau.read_text().replace("5.26001519587677318785587544488e-2", "5.26e-2", 1))
    assert nc.source_hash() != after
