"""Code export: the same generated expressions printed as NumPy, C, CasADi and Octave code, and the compiled
walker's scalar numba kernels (:func:`walker_module`)."""

from __future__ import annotations

import json

from ..cache import cached_text
from ..derive import Derivation
from .c_octave import c_sources, octave_files
from .common import identifier
from .numba_walker import walker_module
from .python_like import casadi_module, numpy_module
from .routines import Output, Routine, routines

__all__ = ["LANGUAGES", "export_files", "Output", "Routine", "routines", "numpy_module",
           "casadi_module", "c_sources", "octave_files", "walker_module"]

LANGUAGES = ("numpy", "c", "casadi", "octave")


def export_files(d: Derivation, lang: str, *, use_cache: bool = True) -> dict[str, str]:
    """File name -> text of the export of ``d`` in ``lang`` (one of :data:`LANGUAGES`).

    The files are cached with the derivation; an unreadable cache entry is regenerated."""
    if lang not in LANGUAGES:
        raise ValueError(f"unknown language {lang!r}; choose one of {', '.join(LANGUAGES)}")
    stem = identifier(d.model.name)

    def make() -> str:
        if lang == "numpy":
            files = {f"{stem}.py": numpy_module(d)}
        elif lang == "casadi":
            files = {f"{stem}_casadi.py": casadi_module(d)}
        elif lang == "c":
            files = c_sources(d)
        else:
            files = octave_files(d)
        return json.dumps(files)

    text = cached_text(d.model, f"export-{lang}.json", make) if use_cache else make()
    try:
        files = json.loads(text)
    except ValueError:
        files = None
    if not (isinstance(files, dict) and all(isinstance(v, str) for v in files.values())):
        files = json.loads(make())
    return files
