"""Where numba keeps the compiled kernels: a directory keyed by a hash of every explorer source file.

numba's ``cache=True`` checks only the source file of each cached function, so a kernel that inlines
code from another module (the walker inlines the generated model code and the DOP853 tableau; the RoA
kernel inlines the walker) would otherwise keep stale machine code after that other module changes.
Keying the whole cache on all the sources makes any change recompile everything once.
``NUMBA_CACHE_DIR`` set by the user wins.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

__all__ = ["configure_numba_cache", "source_hash"]


def source_hash() -> str:
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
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
