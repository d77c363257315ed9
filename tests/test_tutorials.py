"""Every tutorial of the docs runs end to end: its code blocks, in page order, in a fresh directory.

A fenced block with a ``title="FILE"`` is written to ``FILE``; a ``sh`` block runs in bash (with
``coupling-explorer`` on ``PATH``, running this checkout) and stops at the first failing command; a
``python`` block without a title runs as a script. A block preceded by an ``<!-- no-ci: why -->``
comment is shown to readers but not run (it serves forever or needs machines).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
TUTORIALS = sorted((ROOT / "docs" / "tutorials").glob("*.md"))
FENCE = re.compile(r'(<!-- no-ci:[^>]*-->\s*\n)?^```(\w+)([^\n]*)\n(.*?)^```\s*$', re.M | re.S)
TIMEOUT_S = 300


def blocks(path: Path) -> list[tuple[str, str | None, str, bool]]:
    """``(language, title, code, run_in_ci)`` of every fenced block of a page, in order."""
    out = []
    for m in FENCE.finditer(path.read_text(encoding="utf-8")):
        title = re.search(r'title="([^"]+)"', m.group(3))
        out.append((m.group(2), title.group(1) if title else None, m.group(4), m.group(1) is None))
    return out


def _env(tmp: Path) -> dict[str, str]:
    bin_dir = tmp / ".bin"
    bin_dir.mkdir()
    shim = bin_dir / "coupling-explorer"
    shim.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m explorer.cli "$@"\n')
    shim.chmod(0o755)
    env = {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]), "MPLBACKEND": "Agg"}
    env.setdefault("COUPLING_EXPLORER_CACHE", str(ROOT / ".ci-cache"))
    return env


def test_every_tutorial_has_runnable_code() -> None:
    assert len(TUTORIALS) >= 6
    for path in TUTORIALS:
        assert any(run and lang in ("sh", "python") and title is None for lang, title, _, run in blocks(path)), path


@pytest.mark.parametrize("path", TUTORIALS, ids=[p.stem for p in TUTORIALS])
def test_tutorial_runs(path: Path, tmp_path: Path) -> None:
    if any(lang == "c" for lang, *_ in blocks(path)) and shutil.which("gcc") is None:
        pytest.skip("gcc is not installed (.ci/run installs it)")
    env = _env(tmp_path)
    for i, (lang, title, code, run) in enumerate(blocks(path)):
        if not run:
            continue
        if title is not None:
            (tmp_path / title).write_text(code, encoding="utf-8")
            continue
        if lang == "sh":
            cmd = ["bash", "-euo", "pipefail", "-c", code]
        elif lang == "python":
            script = tmp_path / f".block_{i:02d}.py"
            script.write_text(code, encoding="utf-8")
            cmd = [sys.executable, str(script)]
        else:
            continue
        proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=TIMEOUT_S)
        assert proc.returncode == 0, (f"{path.name}, block {i} ({lang}) failed:\n{code}\n--- stdout\n"
                                      f"{proc.stdout[-3000:]}\n--- stderr\n{proc.stderr[-3000:]}")
