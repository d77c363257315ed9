"""Regenerate the model code shipped in ``explorer/generated`` (``python -m derivations.regenerate``):
NumPy for every model, CasADi for the optimised ones, the compiled walker's scalar kernels for the walkers."""

from __future__ import annotations

import sys
from pathlib import Path

from .cache import atomic_write
from .codegen import export_files
from .codegen.numba_walker import walker_file_name, walker_module
from .derive import derive
from .models import MODELS, get_model

__all__ = ["generated_dir", "shipped_sources", "main", "CASADI_SHIPPED", "WALKER_SHIPPED"]

CASADI_SHIPPED = ("two-link", "three-link", "five-link")  # the optimised models
WALKER_SHIPPED = ("two-link", "three-link", "five-link")  # the models the compiled walker walks


def generated_dir() -> Path:
    return Path(__file__).resolve().parent.parent / "explorer" / "generated"


def shipped_sources() -> dict[str, str]:
    """File name -> text of every shipped generated module, generated afresh (derivation cache allowed)."""
    files: dict[str, str] = {}
    for name in MODELS:
        files.update(export_files(derive(get_model(name)), "numpy"))
    for name in CASADI_SHIPPED:  # the gait optimiser's symbolic dynamics
        files.update(export_files(derive(get_model(name)), "casadi"))
    for name in WALKER_SHIPPED:  # the compiled walker's scalar kernels
        d = derive(get_model(name))
        files[walker_file_name(d)] = walker_module(d)
    return files


def main() -> int:
    out = generated_dir()
    for fname, text in shipped_sources().items():
        atomic_write(out / fname, text)
        print(f"wrote {out.name}/{fname}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
