"""The closed-loop figures of an n-DOF walk (``three-link``, ``five-link``), comparable with a gait file's figures.

Per completed step of a walk recorded with ``record=True`` (:func:`explorer.model_walk.walk`):

- ``step_period`` (the step's duration), ``step_length`` (the swing foot's position at heel strike), ``speed``;
- ``scot = int sum_i |u_i dq_(a_i)| dt / (M_tot g D)`` from the walker's integrated absolute actuator work (the
  actuated coordinates are the joint angles the motors drive, so ``u_i dq_(a_i)`` is each motor's power);
- ``j_coup = int s sum_p w_p B3[0, p, 0] dt`` and ``j_coup_abs`` (the integral of its absolute value), the coupling
  of the unactuated direction (``s``: its uncontrolled velocity, ``w``: the controlled velocities, ``B3`` the
  generated coupling coefficients), integrated on the walk's nodes: the cubic Hermite interpolant of the state
  between accepted steps (their states and derivatives are recorded), three-point Gauss-Legendre on each.

:func:`closed_loop_cycle` walks a gait to its limit cycle and returns these figures of the cycle's step with the
Floquet multipliers. The definitions are the optimiser's
(docs/methods.md#walking-the-three-link-and-five-link-bipeds).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline

from .kernel.model_kernels import GENERATED
from .kernel.multi_step import NODE_STEP, NODE_T, REC_ABS_WORK, REC_DURATION, REC_LENGTH
from .model import load_model
from .model_walk import (
    GaitLike,
    ModelLimitCycle,
    ModelWalk,
    ModelWalkError,
    ModelWalkOptions,
    ModelWalkProblem,
    limit_cycle,
    walk,
)

__all__ = ["coupling_rate", "step_figures", "ClosedLoopCycle", "closed_loop_cycle"]

Array = NDArray[np.float64]

_GL_X, _GL_W = np.polynomial.legendre.leggauss(3)


def coupling_rate(model: str, q: Array, dq: Array, p: Array) -> float:
    """The coupling ``s sum_p w_p B3[0, p, 0]`` of ``model`` at the state ``(q, dq)``."""
    mod: Any = load_model(model).module
    w, s = mod.velocities(q, dq, p)
    B3 = np.asarray(mod.coupling_coefficients(q, p)[2])
    return float(np.asarray(s).ravel()[0] * sum(float(w[j]) * float(B3[0, j, 0]) for j in range(B3.shape[1])))


def step_figures(problem: ModelWalkProblem, w: ModelWalk, k: int) -> dict[str, float]:
    """The figures of step ``k`` of the walk ``w`` (walked with ``record=True`` on ``problem``)."""
    if w.nodes is None:
        raise ModelWalkError("the closed-loop figures need the walk's nodes: walk with record=True")
    if not 0 <= k < w.steps_completed:
        raise ModelWalkError(f"step {k} was not completed (the walk completed {w.steps_completed})")
    n = problem.n
    rec = w.records[k]
    T, D = float(rec[REC_DURATION]), float(rec[REC_LENGTH])
    weight = float(GENERATED[problem.model].total_weight(problem.p))
    rows = w.nodes[w.nodes[:, NODE_STEP] == k]
    t = rows[:, NODE_T]
    keep = np.concatenate([[True], np.diff(t) > 0.0])  # an event's node may repeat its time
    rows, t = rows[keep], t[keep]
    X, dX = w.node_states()[w.nodes[:, NODE_STEP] == k][keep], rows[:, 2 + 2 * n:2 + 4 * n]
    spline = CubicHermiteSpline(t, X, dX, axis=0)
    mid, half = 0.5 * (t[1:] + t[:-1]), 0.5 * (t[1:] - t[:-1])
    tq = (mid[:, None] + half[:, None] * _GL_X[None, :]).ravel()
    wq = (half[:, None] * _GL_W[None, :]).ravel()
    c = np.array([coupling_rate(problem.model, x[:n], x[n:], problem.p) for x in spline(tq)])
    return {"speed": D / T, "step_length": D, "step_period": T, "scot": float(rec[REC_ABS_WORK]) / (weight * D),
            "j_coup": float(wq @ c), "j_coup_abs": float(wq @ np.abs(c))}


@dataclass(frozen=True)
class ClosedLoopCycle:
    """A gait's closed-loop limit cycle (:class:`~explorer.model_walk.ModelLimitCycle`), the largest state
    difference from the gait's own post-impact state, and the cycle step's figures (:func:`step_figures`)."""

    cycle: ModelLimitCycle
    offset: float
    figures: dict[str, float]

    def relative_error(self, gait_figures: dict[str, float], name: str) -> float:
        """``|closed loop - gait| / |gait|`` of the figure ``name``."""
        ref = float(gait_figures[name])
        return abs(self.figures[name] - ref) / abs(ref)


def closed_loop_cycle(gait: GaitLike, *, options: ModelWalkOptions | None = None) -> ClosedLoopCycle:
    """Walk ``gait`` to its limit cycle (Newton from its ``x_plus``) and measure one step of the cycle."""
    pr = ModelWalkProblem.build(gait, options)
    lc = limit_cycle(gait, options=options)
    w = walk(gait, 1, problem=pr, x0=lc.x_star, record=True)
    if not w.ok:
        raise ModelWalkError(f"the cycle's step fails: {w.reason}")
    offset = float(np.max(np.abs(lc.x_star - np.asarray(gait.x_plus, dtype=np.float64))))
    return ClosedLoopCycle(lc, offset, step_figures(pr, w, 0))
