"""The compiled closed-loop step against a baseline version of the walker, in alternating processes.

Each side walks ``scot-0.40`` closed-loop (Kp 500, Kd 10) from its own closed-loop fixed point ``x*``
(``limit_cycle`` at the default tolerances) for 1000 steps at rtol 1e-8, atol 1e-10 in one
:func:`explorer.walker.walk_kernel` call, ``--repeats`` times; it reports the process CPU time per step
(the machine is shared: CPU time is less disturbed by other processes than wall time, and the runs of the
two sides alternate, ``--rounds`` rounds), the right-hand-side evaluations per step, ``|P(x*) - x*|`` and
``x*`` itself. Printed: both sides' minimum and median, the ratio new / baseline, and how far apart the
two versions' fixed points and first steps are.

The baseline is a git revision (``--baseline REV``, extracted into a temporary folder, compiled there on
each call) or a folder holding another checkout (``--baseline-root DIR``, whose numba cache is kept
between calls). The numba caches are those of ``COUPLING_EXPLORER_CACHE`` (or the default). A baseline from before
the generated kernels (``KernelProblem``, e.g. ``--baseline 00a8847^``, the hand-written ones) is driven through
its ``walk_kernel``'s flat arguments.

With ``--model three-link`` or ``five-link`` each side walks that biped's gait (``--gait``, default the
benchmarks/simulate_models.py one: ``scot-0.70``, ``scot-0.50``) from its own fixed point
(:func:`explorer.model_walk.limit_cycle`, Kp 500, Kd 10, rtol 1e-8) for ``--steps`` steps in one
:func:`explorer.model_walk.walk` call, the rest as above.

Usage: ``python benchmarks/walker_ab.py --baseline main [--rounds 3] [--repeats 30] [--model three-link]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

_WORKER = """
import json, sys, time
import numpy as np
from explorer.gait import load_gait
from explorer.simulate import limit_cycle
repeats = int(sys.argv[1])
c0 = time.process_time()
g = load_gait("scot-0.40")
x_star = limit_cycle(g).fixed_point
first = time.process_time() - c0
n = 1000
try:  # the generated kernels with KernelProblem / WalkResult
    from explorer.generated.two_link_walker import NNODE, NREC, NX, REC_X_PLUS
    from explorer.simulate import WalkerProblem, WalkOptions
    from explorer.walker import walk_kernel
except ImportError:  # an older version: walk_kernel's flat arguments and tuple result
    from explorer.hybrid import AHEAD_MARGIN
    from explorer.simulate import _setup
    from explorer.walker import NODE_COLUMNS, REC_COLUMNS, walk_kernel as _walk
    su = _setup(g, None, None, 500.0, 10.0, None, 1e-8, 1e-10)
    NX, REC_X_PLUS = 4, list(REC_COLUMNS).index("xp0")
    rec = np.zeros((n, len(REC_COLUMNS)))
    nodes = np.zeros((1, len(NODE_COLUMNS)))

    def run(x0, steps):
        st, done, _t, _nn, nfev = _walk(x0, steps, np.zeros(n), su.p, su.pc, su.ctl, su.alpha, su.rtol, su.atol,
                                        su.t_max, AHEAD_MARGIN, rec, True, nodes, False)[:5]
        return st, done, nfev
else:
    kernel = WalkerProblem.build(g, WalkOptions(rtol=1e-8, atol=1e-10)).kernel
    rec = np.zeros((n, NREC))
    args = (np.zeros(n), kernel, rec, True, np.zeros((1, NNODE)), False)

    def run(x0, steps):
        res = walk_kernel(x0, steps, *args)
        return res.status, res.steps, res.evaluations
run(x_star, 2)
cpu = []
for _ in range(repeats):
    c = time.process_time()
    status, done, nfev = run(x_star, n)
    cpu.append((time.process_time() - c) / n)
assert status == 0 and done == n, (status, done)
x1 = rec[0, REC_X_PLUS:REC_X_PLUS + NX]
print(json.dumps({"cpu": cpu, "nfev": nfev / n, "first": first, "x_star": np.asarray(x_star).tolist(),
                  "x1": x1.tolist()}))
"""

_WORKER_NDOF = """
import json, sys, time
from explorer.model_gait import load_model_gait
from explorer.model_walk import ModelWalkOptions, ModelWalkProblem, limit_cycle, walk
repeats, model, name, n = int(sys.argv[1]), sys.argv[2], sys.argv[3], int(sys.argv[4])
c0 = time.process_time()
g = load_model_gait(name, model)
o = ModelWalkOptions(rtol=1e-8, atol=1e-10)
x_star = limit_cycle(g, options=o).x_star
first = time.process_time() - c0
pr = ModelWalkProblem.build(g, o)
if sys.argv[5:] == ["general"]:  # the general closed loop (decoupling solve) on the same walk
    import dataclasses
    pr = dataclasses.replace(pr, exact=False)
walk(g, 2, problem=pr, x0=x_star)
cpu = []
for _ in range(repeats):
    c = time.process_time()
    res = walk(g, n, problem=pr, x0=x_star)
    cpu.append((time.process_time() - c) / n)
assert res.ok and res.steps_completed == n, res.reason
x1 = res.block("plus")[0]
print(json.dumps({"cpu": cpu, "nfev": res.nfev / n, "first": first, "x_star": x_star.tolist(),
                  "x1": x1.tolist()}))
"""

#: the n-DOF walks' default gaits (the benchmarks/simulate_models.py rows)
NDOF_GAITS = {"three-link": "scot-0.70", "five-link": "scot-0.50"}


def _run(root: Path, repeats: int, model: str | None = None, gait: str | None = None,
         steps: int = 1000, general: bool = False) -> dict[str, object]:
    env = {**os.environ, "PYTHONPATH": str(root)}
    args = [_WORKER, str(repeats)] if model is None else [_WORKER_NDOF, str(repeats), model, str(gait), str(steps)]
    if model is not None and general:
        args.append("general")
    out = subprocess.run([sys.executable, "-c", *args], cwd=root, env=env, capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"the walk under {root} failed:\n{out.stderr[-2000:]}")
    result: dict[str, object] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def _extract(rev: str, into: Path) -> Path:
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "explorer"], capture_output=True, check=False)
    if archive.returncode != 0:
        raise SystemExit(f"git archive {rev} failed: {archive.stderr.decode()[-500:]} (give a revision of this "
                         f"repository, or --baseline-root with a checkout)")
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive.stdout, check=True)
    return into


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    side = ap.add_mutually_exclusive_group(required=True)
    side.add_argument("--baseline", help="git revision of the baseline (e.g. main)")
    side.add_argument("--baseline-root", type=Path, help="a folder with the baseline checkout")
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds (default 3)")
    ap.add_argument("--repeats", type=int, default=30, help="1000-step walks per run (default 30)")
    ap.add_argument("--model", choices=sorted(NDOF_GAITS), help="walk an n-DOF biped instead of the two-link")
    ap.add_argument("--gait", help="the n-DOF gait (default: scot-0.70 three-link, scot-0.50 five-link)")
    ap.add_argument("--steps", type=int, default=1000, help="steps per n-DOF walk (default 1000)")
    ap.add_argument("--general", action="store_true",
                    help="the n-DOF walk on the general closed loop (the decoupling solve), not the exact one")
    a = ap.parse_args()
    gait = a.gait or (NDOF_GAITS[a.model] if a.model else None)
    with tempfile.TemporaryDirectory() as tmp:
        base = a.baseline_root.resolve() if a.baseline_root else _extract(a.baseline, Path(tmp))
        runs: dict[str, list[dict[str, object]]] = {"baseline": [], "new": []}
        for r in range(a.rounds + 1):  # round 0 compiles (or loads) both sides and is not counted
            for name, root in (("baseline", base), ("new", ROOT)):
                t = time.perf_counter()
                res = _run(root, a.repeats, a.model, gait, a.steps, a.general)
                if r == 0:
                    print(f"{name}: first limit cycle {res['first']:.1f} s CPU ({time.perf_counter() - t:.0f} s wall "
                          f"for the process)", flush=True)
                else:
                    runs[name].append(res)
        import numpy as np

        stats = {}
        for name, rs in runs.items():
            cpu = np.concatenate([np.asarray(r["cpu"]) for r in rs])
            stats[name] = (float(cpu.min()), float(np.median(cpu)))
            print(f"{name:8s}: CPU per step min {stats[name][0] * 1e6:6.2f} us, median {stats[name][1] * 1e6:6.2f} us "
                  f"({rs[-1]['nfev']:.0f} evaluations per step)")
        print(f"ratio new / baseline: min {stats['new'][0] / stats['baseline'][0]:.3f}, median "
              f"{stats['new'][1] / stats['baseline'][1]:.3f}")
        b, n = runs["baseline"][-1], runs["new"][-1]
        dx = np.max(np.abs(np.asarray(b["x_star"]) - np.asarray(n["x_star"])))
        d1 = np.max(np.abs(np.asarray(b["x1"]) - np.asarray(n["x1"])))
        print(f"fixed points apart by {dx:.1e}, first steps P(x*) apart by {d1:.1e}; |P(x*) - x*| new "
              f"{np.max(np.abs(np.asarray(n['x1']) - np.asarray(n['x_star']))):.1e}")
        print(f"load average: {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
