"""The reduced region of attraction of an n-DOF gait (``three-link``, ``five-link``), by brute force on the compiled
walker, with the two-link's definition (docs/methods.md#region-of-attraction) in the phase variable.

At a phase ``p`` of the closed-loop limit-cycle step (the time fraction ``p`` of its duration; 0 just after impact,
1 just before), starts on the zero-dynamics manifold: ``theta = theta*(p) + d_theta``, ``dtheta = dtheta*(p) +
d_dtheta``, the actuated coordinates on their constraints ``q_a = h(tau(theta))``, ``dq_a = h'(tau) sigma dtheta``
(so ``y = dy = 0``) and the unactuated coordinate from ``theta = c . q``. A start is in the region when the walk
never falls and ends within ``tol`` of the fixed point (post-impact states, max norm) after
``ceil(log(tol / d_1) / log |lambda|) + 20`` steps beyond the first (``d_1`` its first post-impact distance,
``lambda`` the largest Floquet multiplier). The walker checks the normal force at its accepted integration steps;
here it is also checked at :data:`DENSE_FN` interior points of each (the recorded nodes' cubic Hermite interpolant
of the state and its derivative), as the two-link's brute force does: a brief dip below zero between two accepted
steps would otherwise pass. :func:`dtheta_bounds` finds, for one ``d_theta``, the lower and upper
``d_dtheta`` boundaries by an expanding search (0.01, 0.02, 0.04 ... rad/s) and bisection to ``resolution``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline

from .hzd import Bezier
from .kernel.decoupling import CTL_PHASE_END, CTL_PHASE_START
from .kernel.model_kernels import GENERATED
from .kernel.multi_step import NODE_STEP, NODE_T, NODE_X
from .model_cycle import ClosedLoopCycle, closed_loop_cycle
from .model_walk import GaitLike, ModelWalk, ModelWalkError, ModelWalkOptions, ModelWalkProblem, walk

__all__ = ["RoaSetup", "roa_setup", "manifold_state", "in_region", "dtheta_bounds", "convergence_steps",
           "dense_normal_force", "MAX_EXTRA_STEPS", "DENSE_FN"]

Array = NDArray[np.float64]

MAX_EXTRA_STEPS = 400
MIN_DENSE_INTERVAL = 1e-9  # s: shorter intervals between nodes are not interpolated (dense_normal_force)
DENSE_FN = 32  # normal-force checks inside every accepted integration step


@dataclass(frozen=True)
class RoaSetup:
    """A gait's closed-loop cycle, the walk problem, and the cycle's phase and rate at the phase ``p``."""

    problem: ModelWalkProblem
    cycle: ClosedLoopCycle
    phase: float
    theta: float
    dtheta: float


def roa_setup(gait: GaitLike, phase: float, *, options: ModelWalkOptions | None = None) -> RoaSetup:
    """The limit cycle of ``gait`` and its ``(theta, dtheta)`` at the time fraction ``phase`` (0 to 1) of its step."""
    if not (isinstance(phase, int | float) and 0.0 <= phase <= 1.0):
        raise ModelWalkError(f"the phase must be a fraction of the step in [0, 1], got {phase!r}")
    pr = ModelWalkProblem.build(gait, options)
    cyc = closed_loop_cycle(gait, options=options)
    w = walk(gait, 1, problem=pr, x0=cyc.cycle.x_star, record=True)
    assert w.nodes is not None
    n = pr.n
    t = w.nodes[:, 1]
    keep = np.concatenate([[True], np.diff(t) > 0.0])
    X, dX = w.node_states()[keep], w.nodes[keep, 2 + 2 * n:2 + 4 * n]
    x = CubicHermiteSpline(t[keep], X, dX, axis=0)(phase * float(w.records[0, 0]))
    return RoaSetup(pr, cyc, float(phase), float(pr.cvec @ x[:n]), float(pr.cvec @ x[n:]))


def manifold_state(pr: ModelWalkProblem, theta: float, dtheta: float) -> Array:
    """The state ``[q, dq]`` on the zero-dynamics manifold (``y = dy = 0``) with the phase ``theta`` and its rate."""
    n = pr.n
    ts, te = float(pr.ctl[CTL_PHASE_START]), float(pr.ctl[CTL_PHASE_END])
    sigma = 1.0 / (te - ts)
    tau = (theta - ts) * sigma
    q, dq = np.zeros(n), np.zeros(n)
    for i, a in enumerate(pr.act):
        b, d1, _ = Bezier(tuple(pr.alpha[i]))(tau)
        q[a], dq[a] = b, d1 * sigma * dtheta
    (u,) = [k for k in range(n) if k not in set(int(a) for a in pr.act)]
    c = pr.cvec
    q[u] = (theta - float(c @ q)) / c[u]
    dq[u] = (dtheta - float(c @ dq)) / c[u]
    return np.concatenate([q, dq])


def convergence_steps(d1: float, lam: float, tol: float = 1e-4) -> int:
    """The steps walked after the first from a first post-impact distance ``d1`` to the fixed point (max norm) with
    the largest Floquet multiplier ``lam``: ``ceil(log(tol / d1) / log lam) + 20`` (20 when ``d1 < tol``), at most
    :data:`MAX_EXTRA_STEPS`."""
    if d1 < tol:
        return 20
    lam = min(max(lam, 1e-6), 1.0 - 1e-6)
    return min(MAX_EXTRA_STEPS, math.ceil(math.log(tol / d1) / math.log(lam)) + 20)


def dense_normal_force(pr: ModelWalkProblem, w: ModelWalk, dense: int = DENSE_FN) -> float:
    """The smallest normal force (N) at ``dense`` interior points of every accepted integration step of the
    recorded walk ``w`` (``inf`` when it has no nodes)."""
    if w.nodes is None or w.nodes.shape[0] < 2:
        return float("inf")
    n = pr.n
    nodes = w.nodes
    # intervals of one step, longer than MIN_DENSE_INTERVAL: the heel strike's event node and the node of its
    # projection onto the guard can be 1e-17 s apart with different states, and the Hermite interpolant's
    # derivative over such an interval is (x1 - x0) / h, not a velocity (its normal force was -76 N on a
    # five-link start that walks); the walker itself checks the normal force at every node
    same = (nodes[1:, NODE_STEP] == nodes[:-1, NODE_STEP]) & (np.diff(nodes[:, NODE_T]) > MIN_DENSE_INTERVAL)
    i = np.nonzero(same)[0]
    if i.shape[0] == 0:
        return float("inf")
    h = (nodes[i + 1, NODE_T] - nodes[i, NODE_T])[:, None]
    s = (np.arange(1, dense + 1) / (dense + 1.0))[None, :]
    x0, x1 = nodes[i, NODE_X:NODE_X + 2 * n], nodes[i + 1, NODE_X:NODE_X + 2 * n]
    f0, f1 = nodes[i, NODE_X + 2 * n:NODE_X + 4 * n], nodes[i + 1, NODE_X + 2 * n:NODE_X + 4 * n]
    # the cubic Hermite interpolant on each interval and its time derivative, at the fractions s
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    d00, d10, d01, d11 = (6 * s**2 - 6 * s) / h, 3 * s**2 - 4 * s + 1, (-6 * s**2 + 6 * s) / h, 3 * s**2 - 2 * s
    X = (h00[..., None] * x0[:, None] + (h10 * h)[..., None] * f0[:, None] + h01[..., None] * x1[:, None]
         + (h11 * h)[..., None] * f1[:, None]).reshape(-1, 2 * n).T
    dX = (d00[..., None] * x0[:, None] + d10[..., None] * f0[:, None] + d01[..., None] * x1[:, None]
          + d11[..., None] * f1[:, None]).reshape(-1, 2 * n).T
    T = np.empty((2 * n, X.shape[1]))
    T[0::2], T[1::2] = np.sin(X[:n]), np.cos(X[:n])
    out = np.zeros((2, X.shape[1]))
    GENERATED[pr.model].ground_reaction_into(T, X[n:], dX[n:], pr.p, out)
    return float(np.min(out[1]))


def in_region(setup: RoaSetup, d_theta: float, d_dtheta: float, *, tol: float = 1e-4,
              counter: list[int] | None = None) -> bool:
    """Whether the start at the offsets ``(d_theta, d_dtheta)`` (rad, rad/s) walks to the fixed point (``counter[0]``
    counts the starts evaluated)."""
    if counter is not None:
        counter[0] += 1
    pr, cyc = setup.problem, setup.cycle
    x0 = manifold_state(pr, setup.theta + d_theta, setup.dtheta + d_dtheta)
    g = pr.gait
    w1 = walk(g, 1, problem=pr, x0=x0, record=True)
    if not w1.ok or dense_normal_force(pr, w1) < 0.0:
        return False
    x1 = w1.block("plus")[0]
    d1 = float(np.max(np.abs(x1 - cyc.cycle.x_star)))
    w = walk(g, convergence_steps(d1, cyc.cycle.spectral_radius, tol), problem=pr, x0=x1, record=True)
    return bool(w.ok and dense_normal_force(pr, w) >= 0.0
                and float(np.max(np.abs(w.block("plus")[-1] - cyc.cycle.x_star))) < tol)


def dtheta_bounds(setup: RoaSetup, d_theta: float = 0.0, *, resolution: float = 1e-4,
                  limit: float = 10.0, counter: list[int] | None = None) -> tuple[float, float]:
    """The lower (<= 0) and upper (>= 0) ``d_dtheta`` boundaries of the region at ``d_theta`` (rad/s; NaN for
    both when the start at ``d_dtheta = 0`` is outside; ``+-limit`` when no boundary is found within it;
    ``counter[0]`` counts the starts walked)."""
    if not in_region(setup, d_theta, 0.0, counter=counter):
        return float("nan"), float("nan")
    out = []
    for sign in (-1.0, 1.0):
        inside, step = 0.0, 0.01
        outside = float("nan")
        while step <= limit:
            if in_region(setup, d_theta, sign * step, counter=counter):
                inside, step = step, 2.0 * step
            else:
                outside = step
                break
        if math.isnan(outside):
            out.append(sign * limit)
            continue
        while outside - inside > resolution:
            mid = 0.5 * (inside + outside)
            if in_region(setup, d_theta, sign * mid, counter=counter):
                inside = mid
            else:
                outside = mid
        out.append(sign * inside)
    return out[0], out[1]
