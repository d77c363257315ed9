"""Regenerate the model code shipped in ``explorer/generated`` (``python -m derivations.regenerate``):
NumPy for every model, CasADi for the optimised ones, the compiled walker's scalar kernels for the walkers."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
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


def shipped_sources(progress: Callable[[str], None] | None = None) -> dict[str, str]:
    """File name -> text of every shipped generated module, generated afresh (derivation cache allowed).

    ``progress`` is told what is being done before each model (a derivation without its cache entry takes
    seconds for the two-link biped, minutes for the five-link models)."""
    say = progress or (lambda _msg: None)
    files: dict[str, str] = {}
    for name in MODELS:
        say(f"{name}: deriving (cached after the first time) and writing NumPy")
        d = derive(get_model(name))
        files.update(export_files(d, "numpy"))
        if name in CASADI_SHIPPED:  # the gait optimiser's symbolic dynamics
            say(f"{name}: writing CasADi")
            files.update(export_files(d, "casadi"))
        if name in WALKER_SHIPPED:  # the compiled walker's scalar kernels
            say(f"{name}: writing the walker's scalar kernels")
            files[walker_file_name(d)] = walker_module(d)
    return files


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m derivations.regenerate",
        description="Regenerate the model code shipped in explorer/generated from the models' derivations "
                    "(NumPy for every model, CasADi for the optimised ones, the compiled walker's kernels).")
    ap.add_argument("--check", action="store_true",
                    help="write nothing; list the shipped files that differ from a fresh generation and exit 1 "
                         "if any does")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    out = generated_dir()
    t0 = time.monotonic()

    def progress(msg: str) -> None:
        if not args.quiet:
            print(f"[{time.monotonic() - t0:6.1f} s] {msg}", file=sys.stderr, flush=True)

    files = shipped_sources(progress)
    if args.check:
        stale = sorted(f for f, text in files.items()
                       if not (out / f).is_file() or (out / f).read_text(encoding="utf-8") != text)
        for f in stale:
            print(f"out of date: {out.name}/{f}")
        if stale:
            print("run `python -m derivations.regenerate` to rewrite them", file=sys.stderr)
            return 1
        print(f"all {len(files)} generated files in {out.name}/ are current")
        return 0
    for fname, text in files.items():
        atomic_write(out / fname, text)
        print(f"wrote {out.name}/{fname}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
