"""Where numba keeps the compiled kernels: a directory keyed by a hash of the explorer sources the kernels can reach.

numba's ``cache=True`` checks only the source file of each cached function, so a kernel that inlines
code from another module (the walker inlines the generated model code and the DOP853 tableau; the RoA
kernel inlines the walker) would otherwise keep stale machine code after that other module changes.
Keying the whole cache on all the sources makes any change recompile everything once. The sources
that no compiled kernel can reach are left out of the key (the browser app and the
command lines: none of them is imported by a module that holds a kernel), so that editing them does
not recompile the kernels.
``NUMBA_CACHE_DIR`` set by the user wins.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

__all__ = ["configure_numba_cache", "source_hash"]


#: Sources outside the kernels' reach: folders (relative to ``explorer/``) and file names.
UNKEYED_FOLDERS = ("app",)
UNKEYED_NAMES = ("cli.py", "__main__.py")


def keyed_sources(root: Path) -> list[Path]:
    """The ``explorer`` sources whose change can change compiled code, sorted."""
    return [path for path in sorted(root.rglob("*.py"))
            if path.relative_to(root).parts[0] not in UNKEYED_FOLDERS and path.name not in UNKEYED_NAMES]


def source_hash() -> str:
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in keyed_sources(root):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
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
