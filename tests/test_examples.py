"""Every script of the examples/ curriculum runs to completion (each in its own process, with a timeout)."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "examples").glob("[0-9][0-9]_*.py"))
TIMEOUT_S = 180  # per script, on a loaded two-core machine (the first run also compiles the numba kernels)


def test_curriculum_is_numbered_without_gaps() -> None:
    numbers = [int(p.name[:2]) for p in EXAMPLES]
    assert numbers == list(range(len(numbers))), numbers
    assert len(numbers) >= 8


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_has_a_page_docstring_and_cells(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    doc = ast.get_docstring(ast.parse(text))
    assert doc and len(doc.splitlines()) >= 3, "the module docstring is the example's page"
    assert "# %%" in text


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs(path: Path, tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
           "COUPLING_EXAMPLES_OUT": str(tmp_path), "MPLBACKEND": "Agg"}
    env.setdefault("COUPLING_EXPLORER_CACHE", str(ROOT / ".ci-cache"))
    proc = subprocess.run([sys.executable, str(path)], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=TIMEOUT_S)
    assert proc.returncode == 0, f"{path.name} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    assert proc.stdout.strip(), "an example prints what it found"
