"""The CPU seconds of each numba compile on a first walk with an empty numba cache, from numba's event API.

Each ``numba:compile`` event (one function, one signature) is timed with ``time.process_time``; a compile's own
time excludes the compiles it triggers (its callees that are compiled separately), so the rows add up to the
total. The compiler passes are summed likewise (their own time, without nested compiles): type inference,
lowering (which includes LLVM's optimisation of the module) and the rest. The walks: ``--model three-link`` and/or
``five-link`` (their built-in gaits ``scot-0.70`` and ``scot-0.50``, closed loop, two steps, then the general closed
loop of the same gait), ``two-link`` (``scot-0.40``) or ``two-link-roa`` (its region of attraction's set-up). The
numba cache is a new empty folder (``NUMBA_CACHE_DIR``) unless ``--cache DIR`` names one; ``--root DIR`` compiles
another checkout's explorer; with ``--twice`` the walks run again in a second process on that cache (what a later
process pays: loading, or a recompile when a signature is missing).

Usage: ``python benchmarks/compile_times.py [--model three-link --model five-link] [--top 25] [--twice]``
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent

GAITS = {"three-link": "scot-0.70", "five-link": "scot-0.50", "two-link": "scot-0.40", "two-link-roa": "scot-0.40"}


def _listen() -> tuple[list[dict[str, Any]], dict[str, float]]:
    from numba.core import event

    rows: list[dict[str, Any]] = []
    passes: dict[str, float] = defaultdict(float)
    stack: list[list[Any]] = []  # [kind, data, cpu at start, nested compile time]

    class Listener(event.Listener):  # type: ignore[misc]
        def on_start(self, ev: Any) -> None:
            if ev.kind in ("numba:compile", "numba:run_pass"):
                stack.append([ev.kind, ev.data, time.process_time(), 0.0])

        def on_end(self, ev: Any) -> None:
            if ev.kind not in ("numba:compile", "numba:run_pass"):
                return
            kind, data, t0, nested = stack.pop()
            dt = time.process_time() - t0
            if kind == "numba:compile":
                if stack:
                    stack[-1][3] += dt
                d = data["dispatcher"]
                rows.append({"function": f"{d.py_func.__module__}.{d.py_func.__qualname__}",
                             "signature": str(data.get("args")), "args": [str(t) for t in data.get("args", ())],
                             "cpu": dt, "own": dt - nested})
            else:
                if stack:
                    stack[-1][3] += nested
                passes[data["name"]] += dt - nested

    event.register("numba:compile", Listener())
    event.register("numba:run_pass", Listener())
    return rows, passes


def _walks(models: list[str]) -> dict[str, float]:
    """The walks, each model's CPU seconds (its first walk pays the compiles)."""
    cpu: dict[str, float] = {}
    for name in models:
        t = time.process_time()
        if name == "two-link":
            from explorer.gait import load_gait
            from explorer.simulate import walk as walk2

            w2 = walk2(load_gait(GAITS[name]), 2)
            assert w2.steps_completed == 2, w2
        elif name == "two-link-roa":  # the region of attraction's set-up (its limit cycle and compiled search)
            from explorer.analysis.roa import roa_context
            from explorer.gait import load_gait

            roa_context(load_gait(GAITS[name]))
        else:
            from explorer.model_gait import load_model_gait
            from explorer.model_walk import ModelWalkProblem, walk

            gait = load_model_gait(GAITS[name], name)
            exact = ModelWalkProblem.build(gait)
            for pr in (exact, dataclasses.replace(exact, exact=False)):
                w = walk(gait, 2, problem=pr)
                assert w.ok, w.reason
        cpu[name] = time.process_time() - t
    return cpu


def _child(models: list[str], top: int) -> None:
    rows, passes = _listen()
    cpu = _walks(models)
    print(json.dumps({"walks": cpu, "rows": sorted(rows, key=lambda r: -r["own"]),
                      "passes": dict(passes), "top": top}))


def _report(out: dict[str, Any], label: str) -> None:
    rows = out["rows"]
    total = sum(r["own"] for r in rows)
    print(f"== {label}: walks {', '.join(f'{k} {v:.1f} s' for k, v in out['walks'].items())} CPU; "
          f"{len(rows)} compiles, {total:.1f} s CPU in them")
    for r in rows[: out["top"]]:
        print(f"  {r['own']:8.2f} s own {r['cpu']:8.2f} s with callees  {r['function']}  {r['signature'][:80]}")
    seen: dict[str, int] = defaultdict(int)
    for r in rows:
        seen[r["function"]] += 1
    twice = {f: c for f, c in seen.items() if c > 1}
    print(f"  functions compiled for more than one signature: {twice or 'none'}")
    for f in twice:
        sigs = [r["args"] for r in rows if r["function"] == f]
        diff = [f"arg {i}: {' | '.join(col)}" for i, col in enumerate(zip(*sigs)) if len(set(col)) > 1]
        cpu = " + ".join(f"{r['own']:.1f}" for r in rows if r["function"] == f)
        print(f"    {f} ({cpu} s own): {'; '.join(diff) or 'same argument types'}")
    ps = sorted(out["passes"].items(), key=lambda kv: -kv[1])[:8]
    print("  passes: " + ", ".join(f"{k} {v:.1f} s" for k, v in ps))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", action="append", choices=sorted(GAITS), help="repeatable; default three-link")
    ap.add_argument("--cache", help="the numba cache folder (default: a new empty one)")
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--twice", action="store_true", help="a second process on the same cache")
    ap.add_argument("--root", default=str(ROOT), help="the checkout whose explorer is compiled (default this one)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    models = a.model or ["three-link"]
    if a.child:
        _child(models, a.top)
        return
    with tempfile.TemporaryDirectory() as tmp:
        cache = a.cache or tmp
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": a.root}
        cmd = [sys.executable, __file__, "--child", "--top", str(a.top)] + [f"--model={m}" for m in models]
        for label in ("first process", "second process")[: 2 if a.twice else 1]:
            res = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
            _report(json.loads(res.stdout.strip().splitlines()[-1]), label)
        print(f"load average {' '.join(f'{v:.1f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
