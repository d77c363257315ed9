"""One closed-loop walking step: the compiled walker (explorer.simulate) against solve_ivp, same gait.

Gait: the HZD gait fitted to the passive cycle on a 0.05 rad slope (``passive_gait(0.05)``), walked
closed-loop under the HZD controller (Kp 500, Kd 10) from its closed-loop fixed point.

Baseline: ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-8, atol 1e-10) on the generated NumPy
right-hand side (``forward_dynamics`` + :class:`explorer.hzd.HZDController`) with one terminal guard
event, then the impact map. Compiled: :func:`explorer.walker.walk_kernel` at rtol 1e-8, atol 1e-10,
timed over many steps in one call (per-step cost, with the SCOT/J_coup integrals and every failure
check), and ``walk(gait, 1)`` per call (with the Python-side set-up). Target (issue 3): at most 20
us per step, at least 1000x the baseline, the same fixed point to 1e-7.

Usage: ``python benchmarks/simulate.py``
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from explorer.fastsim import _binomials  # noqa: E402
from explorer.hybrid import AHEAD_MARGIN  # noqa: E402
from explorer.hzd import HZDController  # noqa: E402
from explorer.passive import passive_gait  # noqa: E402
from explorer.simulate import limit_cycle, walk  # noqa: E402
from explorer.walker import NODE_COLUMNS, REC_COLUMNS, walk_kernel  # noqa: E402


def baseline_step(gait, x0):  # type: ignore[no-untyped-def]
    model = gait.numeric_model
    mod, p = model.module, gait.p
    ctl = HZDController(model, p, gait.constraint)

    def rhs(t, x):  # type: ignore[no-untyped-def]
        return np.concatenate([x[2:], mod.forward_dynamics(x[:2], x[2:], ctl(t, x), p)])

    def hit(t, x):  # type: ignore[no-untyped-def]
        pos, _, h = mod.swing_foot(x[:2], x[2:], p)
        return h[0] if pos[0] > AHEAD_MARGIN else 1.0

    hit.terminal = True  # type: ignore[attr-defined]
    hit.direction = -1  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (0, 3), x0, method="RK45", rtol=1e-8, atol=1e-10, events=hit)
    xm = sol.y_events[0][0]
    q_plus, dq_plus, _, _ = mod.impact_map(xm[:2], xm[2:], p)
    return np.concatenate([q_plus, dq_plus])


def main() -> int:
    gait = passive_gait(0.05)
    t = time.perf_counter()
    walk(gait, 1)  # first call: numba compile, or load from its cache
    first = time.perf_counter() - t
    print(f"first call of walk (numba compile, or load from its on-disk cache): {first:.2f} s")
    x_star = limit_cycle(gait).fixed_point
    p = gait.p
    ctl = np.array([1.0, gait.q2_start, gait.q2_end, 500.0, 10.0, 0.0, 1.0])
    alpha = np.asarray(gait.alpha)
    binom = _binomials(len(alpha))
    n = 2000
    rec = np.zeros((n, len(REC_COLUMNS)))
    nodes = np.zeros((1, len(NODE_COLUMNS)))
    args = (np.zeros(n), p, p, ctl, alpha, binom, 1e-8, 1e-10, 3 * gait.figures["step_period"], AHEAD_MARGIN, rec,
            True, nodes, False)
    walk_kernel(x_star, 2, *args)
    best = np.inf
    for _ in range(5):
        t = time.perf_counter()
        status, done, _t, _nn, nfev, *_ = walk_kernel(x_star, n, *args)
        best = min(best, (time.perf_counter() - t) / n)
    assert status == 0 and done == n
    fast = best
    x_fast = rec[0, 14:18]
    reps = 200
    t = time.perf_counter()
    for _ in range(reps):
        w = walk(gait, 1, x0=x_star, rtol=1e-8, atol=1e-10)
    per_call = (time.perf_counter() - t) / reps
    reps_b = 10
    t = time.perf_counter()
    for _ in range(reps_b):
        xb = baseline_step(gait, x_star)
    base = (time.perf_counter() - t) / reps_b
    print(f"compiled step (rtol 1e-8), in a {n}-step walk: {fast * 1e6:8.1f} us  "
          f"({nfev / n:.0f} right-hand-side evaluations per step)")
    print(f"walk(gait, 1) per call (set-up included):   {per_call * 1e6:8.1f} us")
    print(f"solve_ivp baseline (RK45, rtol 1e-8):        {base * 1e6:8.1f} us")
    print(f"ratio: {base / fast:.0f}x per step, {base / per_call:.0f}x per walk() call   "
          "(target: >= 1000x and <= 20 us per step)")
    print(f"fixed-point agreement (|P(x*) - x*|, x* at rtol 1e-10): compiled {np.max(np.abs(x_fast - x_star)):.1e}, "
          f"solve_ivp {np.max(np.abs(xb - x_star)):.1e}, between them {np.max(np.abs(x_fast - xb)):.1e} "
          f"(target 1e-7); walk {np.max(np.abs(w.steps[0].x_plus - x_star)):.1e}")
    return 0

if __name__ == "__main__":
    sys.exit(main())
