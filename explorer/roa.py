"""Reduced region of attraction at one phase of a gait (SPEC section 6.2), coarse and compiled.

The nominal fixed point ``x*`` is the closed-loop limit cycle (the map iterated from the gait's
on-manifold start, then polished by Newton on the restricted map); the slowest Floquet multiplier
``lambda`` is the derivative of the post-impact ``dq2`` along the zero-dynamics manifold.

At phase ``p`` (fraction of the limit cycle's ``q2`` range: 0 just after impact, 1 just before
the next; 1 is taken as :data:`LAST_PHASE` so that the start is still above the ground), the
start is ``x0 = (q1d(q2), q2, q1d'(q2) dq2, dq2)`` with ``q2 = q2*(p) + dq2_off`` and
``dq2 = dq2*(p) + ddq2_off``. A start is in the RoA when no step fails and the post-impact
``(q2, dq2)`` comes within :data:`CONVERGED` of the fixed point within
``log(1e-4 / d1) / log|lambda| + 20`` steps (``d1`` the first step's distance; capped by
``max_steps``). For each ``dq2_off`` an adjustable search (grow, then bisect to ``tol``) finds the
lower and upper ``ddq2_off`` boundaries.

Steps are :func:`explorer.fastsim.fast_step` (compiled): this is the fast path, not checked here
against brute-force simulation (issue 5 owns the full study and that test).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from .fastsim import fast_step
from .gait import Gait
from .hybrid import flow
from .hzd import HZDController
from .model import load_model

__all__ = ["RoAResult", "estimate_roa", "limit_cycle", "CONVERGED", "LAST_PHASE"]

Array = NDArray[np.float64]
CONVERGED = 1e-4
LAST_PHASE = 0.98


class Cancelled(Exception):
    """The caller asked to stop."""


@dataclass(frozen=True)
class RoAResult:
    """Boundary curves over ``dq2_off`` (NaN where the start at zero velocity offset already fails)."""

    gait: str
    phase: float
    dq2_off: Array
    lower: Array
    upper: Array
    tightest_lower: float
    tightest_upper: float
    area: float
    fixed_point: Array
    floquet: float
    message: str

    def to_json(self) -> dict[str, object]:
        def clean(a: Array) -> list[float | None]:
            return [None if not math.isfinite(v) else float(v) for v in a]

        return {"gait": self.gait, "phase": self.phase, "dq2_off": clean(self.dq2_off), "lower": clean(self.lower),
                "upper": clean(self.upper), "tightest_lower": self.tightest_lower,
                "tightest_upper": self.tightest_upper, "area": self.area,
                "fixed_point": [float(v) for v in self.fixed_point], "floquet": self.floquet,
                "message": self.message}


def _on_manifold(gait: Gait, q2: float, dq2: float) -> Array:
    q1d, s, _ = gait.constraint.evaluate(q2)
    return np.array([q1d, q2, s * dq2, dq2])


def limit_cycle(gait: Gait, p: Array, pc: Array, *, Kp: float, Kd: float, iterations: int = 60) -> tuple[Array, float]:
    """``(x*, lambda)``: the closed-loop post-impact fixed point and the restricted map's multiplier."""
    vc = gait.constraint

    def P(dq2: float) -> float:
        r = fast_step(p, _on_manifold(gait, x_start[1], dq2), constraint=vc, p_controller=pc, Kp=Kp, Kd=Kd)
        if not r.ok:
            raise ValueError(f"the nominal walk fails: {r.reason}")
        return float(r.x_plus[3])

    x = gait.on_manifold_start
    for _ in range(iterations):
        r = fast_step(p, x, constraint=vc, p_controller=pc, Kp=Kp, Kd=Kd)
        if not r.ok:
            raise ValueError(f"the nominal walk fails: {r.reason}")
        done = np.max(np.abs(r.x_plus - x)) < 1e-12
        x = r.x_plus
        if done:
            break
    x_start = x
    h = 1e-6
    lam = (P(x[3] + h) - P(x[3] - h)) / (2 * h)
    return x, float(lam)


def _phase_state(gait: Gait, p: Array, pc: Array, x_star: Array, phase: float, Kp: float, Kd: float) -> Array:
    """``(q2*, dq2*)`` of the limit cycle at the phase (an event on ``q2`` of the closed-loop flow)."""
    r = fast_step(p, x_star, constraint=gait.constraint, p_controller=pc, Kp=Kp, Kd=Kd)
    q2_target = x_star[1] + min(phase, LAST_PHASE) * (r.x_minus[1] - x_star[1])
    if phase <= 0.0:
        return x_star[1:4:2].copy()
    model = load_model(gait.model)
    ctl = HZDController(model, pc, gait.constraint, Kp, Kd)

    def event(_t: float, x: Array) -> float:
        return float(x[1] - q2_target)

    event.terminal = True  # type: ignore[attr-defined]
    sol = solve_ivp(lambda t, x: flow(model, p, x, ctl(t, x)), (0.0, 3.0 * r.duration + 1.0), x_star,
                    events=event, rtol=1e-10, atol=1e-12)
    if not sol.t_events[0].size:
        raise ValueError(f"the limit cycle does not reach phase {phase}")
    xe = sol.y_events[0][0]
    return np.array([xe[1], xe[3]])


def estimate_roa(gait: Gait, phase: float, *, offsets: int = 5, dq2_range: float = 0.01, tol: float = 1e-3,
                 first_step: float = 0.02, max_offset: float = 3.0, max_steps: int = 80,
                 params: Mapping[str, float] | None = None, Kp: float = 500.0, Kd: float = 10.0,
                 progress: Callable[[float, str], None] | None = None,
                 cancelled: Callable[[], bool] | None = None) -> RoAResult:
    """The reduced RoA of ``gait`` at ``phase`` in [0, 1] (module docstring). Coarse defaults:
    ``offsets`` evenly spaced ``dq2_off`` in ``[-dq2_range, dq2_range]``, boundaries to ``tol`` rad/s."""
    if not 0.0 <= phase <= 1.0:
        raise ValueError(f"phase {phase} is outside [0, 1]")
    if offsets < 1 or tol <= 0 or dq2_range < 0:
        raise ValueError("offsets must be >= 1, tol > 0 and dq2_range >= 0")
    model = load_model(gait.model)
    pc = model.parameters({**gait.parameters, **(params or {})})
    p = pc
    x_star, lam = limit_cycle(gait, p, pc, Kp=Kp, Kd=Kd)
    q2p, dq2p = _phase_state(gait, p, pc, x_star, phase, Kp, Kd)
    target = x_star[[1, 3]]
    vc = gait.constraint
    rate = math.log(abs(lam)) if 0.0 < abs(lam) < 1.0 else -0.05

    def inside(q2: float, dq2: float) -> bool:
        if dq2 <= 0:
            return False
        x = _on_manifold(gait, q2, dq2)
        budget = max_steps
        for k in range(max_steps):
            r = fast_step(p, x, constraint=vc, p_controller=pc, Kp=Kp, Kd=Kd)
            if not r.ok or r.x_minus[1] > math.pi / 2:
                return False
            x = r.x_plus
            d = float(np.max(np.abs(x[[1, 3]] - target)))
            if k == 0 and d > CONVERGED:
                budget = min(max_steps, int(math.log(CONVERGED / d) / rate) + 20)
            if d < CONVERGED:
                return True
            if k + 1 >= budget:
                return False
        return False

    def boundary(q2: float, sign: float) -> float:
        lo, step = 0.0, first_step
        hi = math.nan
        while step <= max_offset:
            if cancelled is not None and cancelled():
                raise Cancelled
            if inside(q2, dq2p + sign * step):
                lo, step = step, step * 2
            else:
                hi = step
                break
        if math.isnan(hi):
            capped.append(sign)
            return sign * lo
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            if inside(q2, dq2p + sign * mid):
                lo = mid
            else:
                hi = mid
        return sign * lo

    capped: list[float] = []
    grid = np.linspace(-dq2_range, dq2_range, offsets) if offsets > 1 else np.zeros(1)
    lower = np.full(len(grid), np.nan)
    upper = np.full(len(grid), np.nan)
    for i, off in enumerate(grid):
        if progress is not None:
            progress(i / len(grid), f"dq2_off = {off:+.4f} rad ({i + 1}/{len(grid)})")
        q2 = q2p + off
        if inside(q2, dq2p):
            lower[i] = boundary(q2, -1.0)
            upper[i] = boundary(q2, +1.0)
    ok = np.isfinite(lower)
    if not ok.any():
        raise ValueError("no start of the grid converges to the limit cycle (is the gait stable?)")
    t_lo = float(lower[ok][np.argmin(np.abs(lower[ok]))])
    t_hi = float(upper[ok][np.argmin(np.abs(upper[ok]))])
    area = float(np.trapezoid((upper - lower)[ok], grid[ok])) if ok.sum() > 1 else 0.0
    if progress is not None:
        progress(1.0, "done")
    msg = (f"phase {phase:.0%}: tightest bound {t_lo:+.4f} rad/s below, {t_hi:+.4f} rad/s above "
           f"(|lambda| = {abs(lam):.3f}, {offsets} offsets, tolerance {tol:g} rad/s)")
    if capped:
        msg += f"; the search stopped at |ddq2_off| = {max_offset:g} rad/s on some offsets (the bound is at least that)"
    return RoAResult(gait.name, phase, grid, lower, upper, t_lo, t_hi, area, x_star, lam, msg)
