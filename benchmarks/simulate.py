"""One walking step: the compiled path (explorer.fastsim) against solve_ivp on the same gait.

Baseline: ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-8, atol 1e-10) on the generated NumPy
right-hand side with one terminal guard event, the passive compass gait at 3 degrees (Goswami's
parameters), started on its limit cycle. Target (issue 3): at most 20 us per step at rtol 1e-8 and
1000x faster than the baseline, with the same fixed point to 1e-7.

Usage: ``python benchmarks/simulate.py``
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from explorer.fastsim import compile_fastsim, fast_step  # noqa: E402
from explorer.model import load_model  # noqa: E402
from explorer.passive import passive_limit_cycle  # noqa: E402


def baseline_step(mod, p, x0):  # type: ignore[no-untyped-def]
    def rhs(t, x):  # type: ignore[no-untyped-def]
        return np.concatenate([x[2:], mod.forward_dynamics(x[:2], x[2:], np.zeros(1), p)])

    def hit(t, x):  # type: ignore[no-untyped-def]
        pos, _, h = mod.swing_foot(x[:2], x[2:], p)
        return h[0] if pos[0] > 1e-3 else 1.0

    hit.terminal = True  # type: ignore[attr-defined]
    hit.direction = -1  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (0, 3), x0, method="RK45", rtol=1e-8, atol=1e-10, events=hit)
    xm = sol.y_events[0][0]
    q_plus, dq_plus, _, _ = mod.impact_map(xm[:2], xm[2:], p)
    return np.concatenate([q_plus, dq_plus])


def main() -> int:
    slope = np.deg2rad(3.0)
    params = {"m": 5.0, "I": 0.0}
    model = load_model("two-link")
    p = model.parameters({**params, "gamma": slope})
    x_star = passive_limit_cycle(slope, params=params).fixed_point
    first = compile_fastsim()
    t = time.perf_counter()
    fast_step(p, x_star, rtol=1e-8, atol=1e-10)
    first += time.perf_counter() - t
    print(f"first calls (numba compile, or load from its on-disk cache): {first:.2f} s")
    reps = 300
    t = time.perf_counter()
    for _ in range(reps):
        r = fast_step(p, x_star, rtol=1e-8, atol=1e-10)
    fast = (time.perf_counter() - t) / reps
    reps_b = 20
    t = time.perf_counter()
    for _ in range(reps_b):
        xb = baseline_step(model.module, p, x_star)
    base = (time.perf_counter() - t) / reps_b
    print(f"compiled step (rtol 1e-8): {fast * 1e6:9.1f} us  ({r.rhs_evals} right-hand-side evaluations)")
    print(f"solve_ivp baseline:        {base * 1e6:9.1f} us")
    print(f"ratio: {base / fast:.0f}x   (target: >= 1000x and <= 20 us per step)")
    print(f"fixed-point agreement: compiled {np.max(np.abs(r.x_plus - x_star)):.1e}, "
          f"baseline {np.max(np.abs(xb - x_star)):.1e} (target 1e-7)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
