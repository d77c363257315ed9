"""One closed-loop walking step: the compiled walker (explorer.walker) against solve_ivp, same gait.

Gaits: the built-in optimised gait ``scot-0.40`` and the HZD gait fitted to the passive cycle on a
0.05 rad slope (``passive_gait(0.05)``), each walked closed-loop under the HZD controller (Kp 500,
Kd 10) from its closed-loop fixed point ``x*`` (``limit_cycle`` at the default tolerances).

Baseline: ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-8, atol 1e-10) on the generated NumPy
right-hand side (``forward_dynamics`` + :class:`explorer.hzd.HZDController`) with one terminal guard
event, then the impact map. Compiled: :func:`explorer.walker.walk_kernel` (DOP853) at rtol 1e-8, atol
1e-10 on the :class:`explorer.simulate.WalkerProblem` a walk builds, timed over many steps in one call (per-step
cost, with the SCOT/J_coup integrals and every failure check). Both are timed in process CPU time (the figure to
compare; wall time is printed too) over many repeats, minimum and median: the machine is shared, and on it wall
time and short samples mislead (below). Printed separately, what a walk costs besides its steps: the compiled call
itself (``walk_kernel`` for 0 steps: unboxing the problem, the work arrays), a walk's first step (no step sizes to
replay yet), and :func:`explorer.simulate.walk`'s Python side (its checks and arrays, and building one
:class:`~explorer.simulate.StepRecord` a step). Compile cost: ``walk(gait, 1)`` in a fresh process with an empty
numba cache directory (compile), then again with that directory filled (cached load). Fixed point: ``|P(x*) - x*|``
with the compiled step at rtol 1e-8 and with ``explorer.hybrid.reference_step`` (solve_ivp DOP853, rtol 1e-11).
Target (issue 3): at most 20 us per step, at least 1000x the baseline, the same fixed point to 1e-7.

Why this benchmark once gave 32.7 us a step on ``scot-0.40`` where ``benchmarks/walker_ab.py`` gave 21.8 us for the
same revision: it timed wall time (``perf_counter``), minimum of 5 walks of 200 steps (30 ms of walking in all).
Both time the same kernel call on the same problem (the arrays equal, 353.4 evaluations a step over 200 steps, 353.1
over 1000) and the per-walk set-up is a few microseconds a walk, under 0.1 % of a 200-step walk; in one process at
load 11 the same walks measured 24.3 us a step in CPU time and 45-126 us in wall time, and one batch of ten 200-step
walks right after start-up 32.7 us even in CPU time against 24.5 us for the next batch. A few short samples in a
busy window are all slow together; CPU time over many samples is not.

Usage: ``python benchmarks/simulate.py [--quick]``
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from explorer.gait import load_gait  # noqa: E402
from explorer.generated.two_link_walker import NNODE, NREC, NX, REC_X_PLUS  # noqa: E402
from explorer.hybrid import AHEAD_MARGIN, reference_step  # noqa: E402
from explorer.hzd import HZDController  # noqa: E402
from explorer.passive import passive_gait  # noqa: E402
from explorer.simulate import WalkerProblem, WalkOptions, limit_cycle, walk  # noqa: E402
from explorer.walker import walk_kernel  # noqa: E402

_FIRST_CALL = ("import sys, time; sys.path.insert(0, {root!r}); t = time.perf_counter(); "
               "from explorer.gait import load_gait; from explorer.simulate import walk; "
               "g = load_gait('scot-0.40'); t1 = time.perf_counter(); walk(g, 1); "
               "print(time.perf_counter() - t1)")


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


def compile_costs() -> tuple[float, float]:
    """``walk(gait, 1)`` in fresh processes: with an empty numba cache (compile), then with it filled."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        code = _FIRST_CALL.format(root=str(ROOT))
        out = [float(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                                    check=True).stdout.split()[-1]) for _ in range(2)]
    return out[0], out[1]


def _timed(fn, repeats: int) -> tuple[list[float], list[float]]:  # type: ignore[no-untyped-def]
    """CPU and wall seconds of ``repeats`` calls of ``fn``."""
    cpu, wall = [], []
    for _ in range(repeats):
        c, t = time.process_time(), time.perf_counter()
        fn()
        cpu.append(time.process_time() - c)
        wall.append(time.perf_counter() - t)
    return cpu, wall


def _us(values: list[float], per: float = 1.0) -> str:
    return f"min {min(values) / per * 1e6:7.1f} us, median {float(np.median(values)) / per * 1e6:7.1f} us"


def bench(name: str, gait, quick: bool) -> None:  # type: ignore[no-untyped-def]
    x_star = limit_cycle(gait).fixed_point
    problem = WalkerProblem.build(gait, WalkOptions(rtol=1e-8, atol=1e-10))
    kernel = problem.kernel
    n = 200 if quick else 1000
    repeats = 30
    rec = np.zeros((n, NREC))
    nodes = np.zeros((1, NNODE))
    args = (np.zeros(n), kernel, rec, True, nodes, False)
    walk_kernel(x_star, 2, *args)
    walk(gait, 2, x0=x_star, problem=problem)
    res = walk_kernel(x_star, n, *args)
    assert res.status == 0 and res.steps == n
    nfev = res.evaluations
    cpu, wall = _timed(lambda: walk_kernel(x_star, n, *args), repeats)
    fast = min(cpu) / n
    x_fast = rec[0, REC_X_PLUS:REC_X_PLUS + NX].copy()
    call, _ = _timed(lambda: walk_kernel(x_star, 0, *args), 200)
    first, _ = _timed(lambda: walk_kernel(x_star, 1, *args), 200)
    walk1, _ = _timed(lambda: walk(gait, 1, x0=x_star, problem=problem), 200)
    walkn, _ = _timed(lambda: walk(gait, n, x0=x_star, problem=problem), max(repeats // 3, 5))
    base_cpu, base_wall = _timed(lambda: baseline_step(gait, x_star), 5 if quick else 10)
    xb = baseline_step(gait, x_star)
    base = min(base_cpu)
    model = gait.numeric_model
    ref = reference_step(model, problem.p, x_star, controller=HZDController(model, problem.p, gait.constraint),
                         rtol=1e-11, atol=1e-13)
    assert ref.ok and ref.impact is not None
    x_ref = ref.impact.x_plus
    print(f"--- {name}")
    print(f"compiled step (rtol 1e-8), {repeats} walks of {n} steps: CPU {_us(cpu, n)}; wall {_us(wall, n)}  "
          f"({nfev / n:.0f} right-hand-side evaluations per step, {fast / (nfev / n) * 1e9:.0f} ns each)")
    print(f"  besides the steps: the compiled call {min(call) * 1e6:.1f} us a walk, a walk's first step "
          f"{(min(first) - min(call)) * 1e6:.1f} us; walk() {(min(walk1) - min(first)) * 1e6:.1f} us a walk more "
          f"and {(min(walkn) / n - fast) * 1e6:.1f} us a step more (its step records), {min(walkn) / n * 1e6:.1f} us a "
          f"step in all (CPU, minima)")
    print(f"solve_ivp baseline (RK45, rtol 1e-8): CPU {_us(base_cpu)}; wall {_us(base_wall)}")
    print(f"ratio (CPU min / min): {base / fast:.0f}x   target: >= 1000x and <= 20 us per step: "
          f"{'met' if base / fast >= 1000 and fast <= 20e-6 else 'NOT met'}   (load average "
          f"{os.getloadavg()[0]:.1f})")
    print(f"fixed point x* (compiled, default rtol 1e-10): |P(x*) - x*| compiled at 1e-8 "
          f"{np.max(np.abs(x_fast - x_star)):.1e}, solve_ivp RK45 at 1e-8 {np.max(np.abs(xb - x_star)):.1e}, "
          f"solve_ivp DOP853 at 1e-11 {np.max(np.abs(x_ref - x_star)):.1e} (target 1e-7)")


def main() -> int:
    quick = "--quick" in sys.argv
    compiled, cached = compile_costs()
    print(f"first call of walk in a fresh process: {compiled:.1f} s with an empty numba cache (compile), "
          f"{cached:.2f} s with the cache filled (load)")
    bench("scot-0.40 (built-in optimised gait)", load_gait("scot-0.40"), quick)
    bench("passive_gait(0.05)", passive_gait(0.05), quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
