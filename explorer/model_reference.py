"""The NumPy/SciPy reference of the n-DOF walker: the same virtual constraints and feedback linearisation in NumPy on
the generated NumPy model (``mass_matrix``, ``coriolis_matrix``, ``gravity_vector``, ``input_matrix``,
``swing_foot``, ``impact_map``), integrated by :func:`scipy.integrate.solve_ivp` with the heel strike as a terminal
event, then the same impact map. Slow and independent of the compiled kernels: what the tests and the benchmark
compare the compiled walker (:mod:`explorer.model_walk`) against.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from .hzd import Bezier
from .kernel.decoupling import CTL_KD, CTL_KP, CTL_ON, CTL_PHASE_END, CTL_PHASE_START, CTL_TORQUE_LIMIT
from .model import load_model
from .model_walk import AHEAD_MARGIN, ModelWalkError, ModelWalkOptions, ModelWalkProblem

__all__ = ["ReferenceController", "ReferenceStep", "reference_step", "reference_walk"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ReferenceController:
    """The closed loop of a :class:`~explorer.model_walk.ModelWalkProblem` in NumPy."""

    problem: ModelWalkProblem

    @property
    def module(self) -> Any:
        return load_model(self.problem.model).module

    def outputs(self, q: Array, dq: Array) -> tuple[Array, Array, Array, Array, float]:
        """``(y, dy, J, s^2 h'' , dtheta)``: the outputs, their rates, ``dy/dq`` (m x n) and the curvature terms."""
        pr = self.problem
        ts, te = pr.ctl[CTL_PHASE_START], pr.ctl[CTL_PHASE_END]
        span = te - ts
        th = float(pr.cvec @ q)
        dth = float(pr.cvec @ dq)
        tau = (th - ts) / span
        m, n = pr.m, pr.n
        y, dy, curv = np.zeros(m), np.zeros(m), np.zeros(m)
        J = np.zeros((m, n))
        for i, a in enumerate(pr.act):
            b, d1, d2 = Bezier(tuple(pr.alpha[i]))(tau) if pr.ctl[CTL_ON] > 0.5 else (0.0, 0.0, 0.0)
            J[i, a] = 1.0
            J[i] -= d1 / span * pr.cvec
            y[i] = q[a] - b
            dy[i] = J[i] @ dq
            curv[i] = d2 / span**2
        return y, dy, J, curv, dth

    def terms(self, q: Array, dq: Array, p: Array) -> tuple[Array, Array, Array]:
        mod = self.module
        M = np.asarray(mod.mass_matrix(q, p))
        r = -np.asarray(mod.coriolis_matrix(q, dq, p)) @ dq - np.asarray(mod.gravity_vector(q, p)).ravel()
        B = np.asarray(mod.input_matrix(q, p))
        return M, r, B

    def decoupling(self, q: Array, dq: Array, p: Array) -> tuple[Array, Array]:
        """``(LgLfh, Lf2h)`` at ``(q, dq)`` with the parameters ``p``."""
        M, r, B = self.terms(q, dq, p)
        _y, _dy, J, curv, dth = self.outputs(q, dq)
        Minv_r = np.linalg.solve(M, r)
        Minv_B = np.linalg.solve(M, B)
        return J @ Minv_B, J @ Minv_r - curv * dth**2

    def input(self, q: Array, dq: Array) -> Array:
        pr = self.problem
        if pr.ctl[CTL_ON] <= 0.5:
            return np.zeros(pr.m)
        y, dy, *_ = self.outputs(q, dq)
        LgLfh, Lf2h = self.decoupling(q, dq, pr.pc)
        v = -pr.ctl[CTL_KP] * y - pr.ctl[CTL_KD] * dy
        u = np.linalg.solve(LgLfh, v - Lf2h)
        lim = pr.ctl[CTL_TORQUE_LIMIT]
        return np.clip(u, -lim, lim) if lim > 0 else u

    def field(self, t: float, x: Array) -> Array:
        n = self.problem.n
        q, dq = x[:n], x[n:2 * n]
        u = self.input(q, dq)
        M, r, B = self.terms(q, dq, self.problem.p)
        return np.concatenate([dq, np.linalg.solve(M, r + B @ u)])


@dataclass(frozen=True)
class ReferenceStep:
    """One reference step: the pre-impact state, the post-impact (relabelled) state and the duration."""

    x_minus: Array
    x_plus: Array
    duration: float
    nfev: int


def reference_step(problem: ModelWalkProblem, x0: Array, *, rtol: float = 1e-11, atol: float = 1e-12,
                   method: str = "DOP853") -> ReferenceStep:
    """One step from the post-impact state ``x0`` by ``solve_ivp`` (heel strike: the swing foot's height crossing
    zero downwards with the foot ahead of the stance foot), then the impact map."""
    ctl = ReferenceController(problem)
    mod = ctl.module
    n = problem.n
    p = problem.p

    def guard(t: float, x: Array) -> float:
        pos, _v, h = mod.swing_foot(x[:n], x[n:], p)
        return float(h[0]) if pos[0] > AHEAD_MARGIN else -abs(float(h[0])) - 1e-3  # no strike behind

    guard.terminal = True  # type: ignore[attr-defined]
    guard.direction = -1.0  # type: ignore[attr-defined]
    sol = solve_ivp(ctl.field, (0.0, problem.t_max), np.asarray(x0, dtype=np.float64), method=method, rtol=rtol,
                    atol=atol, events=guard)
    if sol.status != 1 or not sol.t_events[0].size:
        raise ModelWalkError(f"reference step: no heel strike ({sol.message})")
    xm = sol.y_events[0][0]
    qp, dqp, impulse, foot_v = mod.impact_map(xm[:n], xm[n:], p)
    if impulse[1] <= 0 or foot_v[1] < 0:
        raise ModelWalkError("reference step: invalid impact")
    return ReferenceStep(xm, np.concatenate([qp, dqp]), float(sol.t_events[0][0]), int(sol.nfev))


def reference_walk(gait: Any, steps: int, options: ModelWalkOptions | None = None, x0: Any = None,
                   **kwargs: Any) -> list[ReferenceStep]:
    """``steps`` reference steps of ``gait`` (see :func:`reference_step`)."""
    pr = ModelWalkProblem.build(gait, options)
    x = np.asarray(gait.x_plus if x0 is None else x0, dtype=np.float64)
    out = []
    for _ in range(steps):
        s = reference_step(pr, x, **kwargs)
        out.append(s)
        x = s.x_plus
    return out
