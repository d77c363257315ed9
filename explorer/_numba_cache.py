"""Where numba keeps the compiled kernels: a directory keyed by a hash of the explorer sources the kernels can reach.

numba's ``cache=True`` checks only the source file of each cached function, so a kernel that inlines
code from another module (the walker inlines the generated model code and the DOP853 tableau, which
:mod:`explorer.dop853` reads from a data file; the RoA kernel inlines the walker) would otherwise keep stale
machine code after that other module changes. Keying the whole cache on those sources makes any change to them
recompile everything once. The key holds exactly the sources a kernel can reach: every module that imports numba or
the project's ``jit`` decorators at its top level (outside the browser app) and, transitively, every ``explorer``
module it imports, and the data files in :data:`KEYED_DATA`. Editing anything else (the app, the command lines, the
studies, the reports and their plots) does not recompile the kernels.
``NUMBA_CACHE_DIR`` set by the user wins.
"""

from __future__ import annotations

import hashlib
import os
import re
import sys
from pathlib import Path

__all__ = ["KEYED_DATA", "configure_numba_cache", "source_hash"]


#: Folders (relative to ``explorer/``) whose modules are never kernel roots (the app only calls kernels).
UNKEYED_FOLDERS = ("app",)

#: Data files (relative to ``explorer/``) that keyed modules read at import and freeze into compiled code.
KEYED_DATA = ("dop853_tableau.json",)

#: A module that holds kernels imports numba or a ``jit`` module at its top level (an import inside a
#: function, e.g. for numba's version or thread count, does not make one).
_KERNEL_ROOT = re.compile(r"^(?:import[ \t]+numba|from[ \t]+numba[\w.]*[ \t]+import|from[ \t]+[\w.]*\bjit[ \t]+import)",
                          re.MULTILINE)
_IMPORT = re.compile(r"^[ \t]*(?:from[ \t]+(\.*[\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n#]*)|import[ \t]+([^\n#]+))",
                     re.MULTILINE)


def _module_file(root: Path, parts: list[str]) -> Path | None:
    rel = Path(*parts) if parts else Path()
    for cand in (root / rel.with_suffix(".py") if parts else None, root / rel / "__init__.py"):
        if cand is not None and cand.is_file():
            return cand
    return None


def _imports(root: Path, path: Path, text: str) -> list[Path]:
    """The ``explorer`` source files that ``path`` imports (absolute or relative imports, and the modules
    named in ``from package import module``)."""
    package = list(path.relative_to(root).parent.parts)
    found: list[Path] = []
    for m in _IMPORT.finditer(text):
        source, names, plain = m.groups()
        if plain is not None:
            modules = [n.split(" as ")[0].strip() for n in plain.split(",")]
            bases = [n.split(".")[1:] for n in modules if n == "explorer" or n.startswith("explorer.")]
            found += [f for b in bases if (f := _module_file(root, b)) is not None]
            continue
        dots = len(source) - len(source.lstrip("."))
        tail = [t for t in source[dots:].split(".") if t]
        if dots:
            if dots - 1 > len(package):
                continue
            base = package[: len(package) - (dots - 1)] + tail
        elif tail and tail[0] == "explorer":
            base = tail[1:]
        else:
            continue
        if (f := _module_file(root, base)) is not None:
            found.append(f)
        for name in names.strip("()").replace("\n", " ").split(","):
            name = name.split(" as ")[0].strip()
            if name and name != "*" and (f := _module_file(root, [*base, name])) is not None:
                found.append(f)
    return found


def keyed_sources(root: Path) -> list[Path]:
    """The ``explorer`` sources whose change can change compiled code, sorted: the modules that import
    numba or a ``jit`` module (outside :data:`UNKEYED_FOLDERS`) and everything they import from
    ``explorer``, transitively."""
    texts = {path: path.read_text(encoding="utf-8") for path in root.rglob("*.py")}
    todo = [p for p, t in texts.items()
            if _KERNEL_ROOT.search(t) and p.relative_to(root).parts[0] not in UNKEYED_FOLDERS]
    seen: set[Path] = set()
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        todo += [f for f in _imports(root, path, texts[path]) if f not in seen]
    return sorted(seen)


def source_hash() -> str:
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in keyed_sources(root):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    for name in KEYED_DATA:
        digest.update(name.encode())
        digest.update((root / name).read_bytes())
    return digest.hexdigest()[:16]


def configure_numba_cache() -> None:
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    base = Path(os.environ.get("COUPLING_EXPLORER_CACHE", Path.home() / ".cache" / "coupling-explorer"))
    target = str(base / "numba" / source_hash())
    os.environ["NUMBA_CACHE_DIR"] = target  # read by numba when it is first imported
    if "numba" in sys.modules:  # already imported: set its configuration too
        import numba

        numba.config.CACHE_DIR = target  # type: ignore[attr-defined]
