"""Derivation timings against the naive baseline (simplify every derived expression).

Targets (issue 2): the whole two-link pipeline including code generation in under 10 s cold;
the five-link models, coefficients included, in under 3 minutes cold; any repeat from the on-disk
cache in under 1 s. The baseline applies ``sympy.simplify`` to every entry of the two-link
derivation (what a first attempt does); it runs in a child process with a time limit, so a
baseline that does not finish is reported as a lower bound.

Usage: ``python benchmarks/derive.py [--baseline-limit SECONDS] [--skip-baseline]``
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def _pipeline(name: str, langs: tuple[str, ...]) -> float:
    from derivations.codegen import export_files
    from derivations.derive import derive
    from derivations.models import get_model

    t = time.perf_counter()
    d = derive(get_model(name))
    for lang in langs:
        export_files(d, lang)
    return time.perf_counter() - t


def _naive_two_link(queue: mp.Queue) -> None:  # type: ignore[type-arg]
    import sympy as sp

    from derivations import coupling, frame, lagrange
    from derivations.derive import christoffel_second_kind
    from derivations.models import get_model

    t = time.perf_counter()
    model = get_model("two-link")
    mech = lagrange.mechanics(model)
    M = mech.M.applyfunc(sp.simplify)
    fr = frame.frame(model, M)
    Y = fr.Y.applyfunc(sp.simplify)
    Yp = fr.Yp.applyfunc(sp.simplify)
    cp = coupling.coupling(model, mech, fr)
    for tensor in (cp.B1, cp.B2, cp.B3, cp.B4, cp.A1, cp.A3):
        for a in tensor:
            for b in a:
                for e in b:
                    sp.simplify(e)
    for e in list(cp.B5) + list(cp.A5) + list(Y) + list(Yp):
        sp.simplify(e)
    christoffel_second_kind(fr.Minv, mech.gamma1, False)
    queue.put(time.perf_counter() - t)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline-limit", type=float, default=300.0)
    ap.add_argument("--skip-baseline", action="store_true")
    args = ap.parse_args()
    langs = ("numpy", "c", "casadi", "octave")
    with tempfile.TemporaryDirectory() as cache:
        os.environ["COUPLING_EXPLORER_CACHE"] = cache
        rows = []
        for name, target, what in (("two-link", 10.0, "derivation + code in 4 languages"),
                                   ("five-link", 180.0, "derivation incl. coefficients"),
                                   ("five-link-passive-knees", 180.0, "derivation incl. coefficients")):
            cold = _pipeline(name, langs if name == "two-link" else ())
            warm = _pipeline(name, langs if name == "two-link" else ())
            rows.append((name, what, cold, target, warm))
        print(f"{'model':<26}{'what':<36}{'cold s':>9}{'target':>8}{'repeat s':>10}{'target':>8}")
        for name, what, cold, target, warm in rows:
            print(f"{name:<26}{what:<36}{cold:>9.2f}{target:>8.0f}{warm:>10.3f}{1.0:>8.0f}")
        five_export = _pipeline("five-link-passive-knees", langs) - _pipeline("five-link-passive-knees", ())
        print(f"five-link-passive-knees code in 4 languages (cold, derivation cached): {five_export:.2f} s")
    if args.skip_baseline:
        return 0
    queue: mp.Queue = mp.Queue()  # type: ignore[type-arg]
    proc = mp.Process(target=_naive_two_link, args=(queue,))
    t = time.perf_counter()
    proc.start()
    proc.join(args.baseline_limit)
    if proc.is_alive():
        proc.terminate()
        base = time.perf_counter() - t
        print(f"baseline (simplify everything), two-link derivation: > {base:.0f} s (stopped at the limit)")
        print(f"speed-up of the project's two-link pipeline: > {base / rows[0][2]:.0f}x")
    elif proc.exitcode != 0:
        print(f"baseline failed (exit code {proc.exitcode}); no ratio to report")
        return 1
    else:
        base = queue.get(timeout=10)
        print(f"baseline (simplify everything), two-link derivation: {base:.1f} s")
        print(f"speed-up of the project's two-link pipeline: {base / rows[0][2]:.0f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
