"""Compiled (numba) walking kernels of the two-link biped: many steps, failures, terrain, figures.

Closed loop (docs/methods.md#feedback-control): ``ddq = f + g u`` with the plant's parameters ``p``; the HZD law
``u = (-Kp y - Kd dy - Lf2h) / LgLfh`` uses the controller's parameters ``pc``.

Integrated state (augmented, six components): the output coordinates ``z = [y, q2, dy, dq2, E, J]`` with ``y = q1 -
b(tau(q2))`` (the virtual constraint's error; with the controller off ``b = 0`` and ``y = q1``), ``dE/dt = u dq1``
(signed hip power) and ``dJ/dt = s w B3`` (the coupling). On and near the zero-dynamics manifold ``y`` is small and
smooth while ``q1(t)`` carries the constraint's high-order terms, so DOP853 takes longer steps in ``z`` than in ``q``
(24 accepted steps a walking step on ``scot-0.50`` at rtol 1e-8; scipy's DOP853: 24 against 38). When the controller's
model is the plant's and no torque limit applies, feedback linearisation makes ``ddy = -Kp y - Kd dy`` exact, and the
field needs one division (:func:`explorer.kernel.mechanics.field`). ``E`` and ``J`` ride along in every Runge-Kutta
stage (same order of accuracy as the state) but take no part in the step-size control. The SCOT numerator ``int |u
dq1| dt`` is accumulated at accepted steps from the smooth ``E``: ``|E(t + h) - E(t)|`` where the power keeps its sign
over the step (at every stage), else split at each of the power's zeros, bracketed on the step's order-7 dense output
of ``E`` (integrating ``|u dq1|`` directly would put kinks inside Runge-Kutta steps, which the error control does not
see). Without error control of their own, ``E`` and ``J`` are less accurate than the state: the per-step work's
relative error was at most 4e-7 at rtol 1e-8 and 5e-9 at the default 1e-10 on the built-in gaits
(``tests/test_walker_reference.py``); controlling ``E`` too took 539 instead of 407 evaluations a step. For the
two-link model ``w = dq1 sqrt(det M / M22)`` and ``s = (M21 dq1 + M22 dq2) / sqrt(M22)`` (``Y = M^-1 F / ||M^-1
F||_M``, ``Yp = [0, 1] / sqrt(M22)``).

Integrator: DOP853 (:mod:`explorer.dop853`, Dormand-Prince 8(5,3)), RMS error norm over ``z[:4]``, step factor ``0.9
err^-1/8`` in ``[0.2, 2]``, held to what the previous accepted step's error constant allows
(:mod:`explorer.kernel.control`: a one-step dip of the error constant no longer doubles the step into a rejection);
each walking step after the first proposes the previous one's accepted step sizes until a rejection (on a limit
cycle: no rejections, 353 instead of 425 evaluations a step on ``scot-0.40`` at rtol 1e-8).
The Bezier piece (polynomial inside ``tau in [0, 1]``, C1 linear extension outside) is held fixed over a step and
its boundary is an event, so no step straddles the jump in the constraint's second derivative (``y`` and ``dy`` are
continuous there). Heel strike (guard ``h(x) = height - step_height`` crossing zero, foot ahead by the margin) and
the phase boundary are located on the order-7 dense output of the bracketing step, reached by one exact DOP853 step,
and projected onto the event surface with ``z + delta f``. No step goes past ``t_max``. With ``record_nodes`` each
accepted step also records three interior nodes from its dense output, with ``y, dy, ddy``
(:func:`explorer.simulate.walk` resamples in ``z``, so a trajectory on the manifold stays on it).

The field (:mod:`explorer.kernel.mechanics`, on the kernels generated from the model) is written for latency, since
each Runge-Kutta stage waits on the previous one: scalars, inlined into the stage loops of :mod:`explorer.kernel.stages`
(exact or general output dynamics, degree < 16 or any, so that no branch on them sits in the loop), FMA contraction,
NumPy's error
model. An event closer than ``SNAP`` (1e-6 s) is reached by one Heun step instead: a post-impact state just below
``tau = 0`` (a fixed point starts at ``tau ~ -1e-12``), and heel strike right after the ``tau = 1`` boundary (a
nominal step strikes at ``tau = 1``; a guard already crossed at the boundary ends the step there, where the walker
used to miss the strike and walk on into a spurious fall).

Failure checks at every accepted step, inside the compiled loop (docs/methods.md#simulation-and-failure):
``dq2 <= 0``; ``|q2| > pi/2``; hip height ``L cos q2 < L/2``; normal force ``Fn < 0`` (from the FSAL derivative,
so no extra evaluation, carried from one accepted step to the next); ``t > t_max``; non-finite state; invalid impact.
Status codes are :data:`STATUS`.
"""

from __future__ import annotations

from collections import namedtuple
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from . import dop853 as dp
from .generated.two_link_walker import (
    CTL_ON,
    CTL_PHASE_END,
    CTL_PHASE_START,
    CTL_TORQUE_LIMIT,
    IMPACT_FOOT_VELOCITY,
    IMPACT_IMPULSE,
    IMPACT_WORKSPACE,
    IMPACT_X_PLUS,
    NIMPACT,
    NNODE,
    NODE_COLUMNS,
    NREC,
    NXQ,
    P_GAMMA,
    REC_COLUMNS,
    REC_DURATION,
    REC_FOOT_X,
    REC_FOOT_Y,
    REC_J_COUP,
    REC_LENGTH,
    REC_WORK,
    REC_X_MINUS,
    REC_X_PLUS,
    REC_X_START,
)
from .generated.two_link_walker import NX as NSTATE
from .kernel.bezier import bezier_coefficients
from .kernel.jit import inline, jit
from .kernel.mechanics import constraint_kernel, impact, outputs_kernel, swing_foot, tan_slope, total_weight
from .kernel.stages import NX, Z_COUPLING
from .kernel.status import (
    FELL_BACK,
    FN_NEGATIVE,
    HIP_LOW,
    INVALID_IMPACT,
    NO_IMPACT,
    NODES_FULL,
    NONFINITE,
    OK,
    Q2_RANGE,
    STATUS,
    UNDERFLOW,
)
from .kernel.step import PLAN_STEPS, step

__all__ = ["STATUS", "REC_COLUMNS", "NODE_COLUMNS", "KernelProblem", "WalkResult", "walk_kernel", "many_kernel",
           "outputs_kernel", "constraint_kernel", "OK", "FELL_BACK", "NO_IMPACT", "UNDERFLOW", "HIP_LOW", "Q2_RANGE",
           "FN_NEGATIVE", "INVALID_IMPACT", "NONFINITE", "NODES_FULL"]

Array = NDArray[np.float64]


KernelProblem = namedtuple("KernelProblem", ["p", "pc", "ctl", "alpha", "rtol", "atol", "t_max", "margin"])
KernelProblem.__doc__ = """What every walk of one problem shares, as the compiled walker takes it: the plant's and
the controller's parameters (layout ``P_*``), the controller settings (``CTL_*``), the constraint's Bezier
coefficients, the tolerances, the time allowed a step (s) and the swing foot's margin ahead at heel strike (m).
Built by :class:`explorer.simulate.WalkerProblem`."""

WalkResult = namedtuple("WalkResult", ["status", "steps", "t_fail", "nodes", "evaluations", "sum_velocity",
                                       "sum_scot", "sum_duration"])
WalkResult.__doc__ = """The outcome of :func:`walk_kernel`: the status (:data:`STATUS`), the steps completed, the time
into the failing step, the dense-output node count, the right-hand-side evaluations, and the sums over the completed
steps of their velocities, SCOTs and durations."""


@inline
def reset(x: Array, p: Array, tg: float, W: Array, xp: Array) -> tuple[bool, float, float]:
    """The reset at heel strike from the pre-impact state ``x``: the impact and leg swap into ``xp`` (layout
    ``IMPACT_*``, ``W`` its workspace). Returns ``(valid, swing foot x, y)``: valid when the vertical impulse is
    positive and the trailing foot leaves the ground (its vertical velocity ``>= 0``)."""
    impact(x, p, W, xp)
    valid = xp[IMPACT_IMPULSE + 1] > 0.0 and xp[IMPACT_FOOT_VELOCITY + 1] >= 0.0
    px, py, _vx, _vy, _hh = swing_foot(np.sin(x[0]), np.cos(x[0]), np.sin(x[1]), np.cos(x[1]), x[2], x[3], p, tg)
    return valid, px, py


@jit
def walk_kernel(x0: Array, nsteps: int, heights: Array, problem: Any, rec: Array, record_steps: bool, nodes: Array,
                record_nodes: bool) -> Any:
    """Walk up to ``nsteps`` steps from the post-impact state ``x0`` under ``problem`` (a :data:`KernelProblem`);
    ``heights[k]`` is the next foothold's height for step ``k`` (relative to the current stance foot).

    Returns a :data:`WalkResult`. With ``record_steps`` each completed step writes a row of :data:`REC_COLUMNS`
    into ``rec``; with ``record_nodes`` every accepted step writes a row of :data:`NODE_COLUMNS` into ``nodes``
    (status :data:`NODES_FULL` when it is full).
    """
    p, pc, ctl, alpha = problem.p, problem.pc, problem.ctl, problem.alpha
    rtol, atol, t_max, margin = problem.rtol, problem.atol, problem.t_max, problem.margin
    cz = ctl.copy()
    if ctl[CTL_ON] > 0.5:
        coef = bezier_coefficients(alpha)  # Taylor form about tau = 1/2
    else:  # no controller: b = 0, so the output coordinates are the original ones (y = q1)
        coef = np.zeros_like(bezier_coefficients(alpha))
        cz[CTL_PHASE_START] = 0.0
        cz[CTL_PHASE_END] = 1.0
    same = p.shape[0] == pc.shape[0]
    if same:
        for i in range(p.shape[0]):
            same = same and p[i] == pc[i]
    exact = ctl[CTL_ON] > 0.5 and same and not ctl[CTL_TORQUE_LIMIT] > 0.0  # see field
    x = np.empty(NX)
    z = np.empty(NX)
    K = np.empty((dp.N_STAGES_DENSE, NX))
    F = np.empty((7, NX))
    zs = np.empty(NX)
    zn = np.empty(NX)
    zi = np.empty(NX)
    xq = np.empty(NXQ)
    xqn = np.empty(NXQ)
    xqs = np.empty(NXQ)
    Wi = np.empty(IMPACT_WORKSPACE)
    xp = np.empty(NIMPACT)
    for i in range(NSTATE):
        x[i] = x0[i]
    cg = np.cos(p[P_GAMMA])
    tg = tan_slope(p)
    weight = total_weight(p)
    h = 0.01
    # int64, not the literal 0: a jit-to-jit call is compiled for its arguments' types as first seen, and a literal
    # 0 here compiled the step twice (for Literal[int](0) and for int64; benchmarks/compile_times.py)
    nn: int = np.int64(0)  # type: ignore[assignment]
    nfev = 0
    sum_v = 0.0
    sum_scot = 0.0
    sum_t = 0.0
    xstart = np.empty(NSTATE)
    plan = np.zeros(PLAN_STEPS + 1)  # the step sizes one walking step leaves the next (kernel.step)
    for k in range(nsteps):
        for i in range(NSTATE):
            xstart[i] = x[i]
        # the flow to heel strike, with its events (kernel.step), then the reset
        st, t, ne, h_first, nn, work_abs = step(x, z, K, zs, zn, zi, F, xq, xqn, xqs, p, pc, cz, coef, exact,
                                                 rtol, atol, t_max, heights[k], margin, h, k, nodes, nn,
                                                 record_nodes, plan)
        nfev += ne
        if record_nodes and nn > nodes.shape[0]:
            return WalkResult(NODES_FULL, k, t, nn, nfev, sum_v, sum_scot, sum_t)
        if st != OK:
            return WalkResult(st, k, t, nn, nfev, sum_v, sum_scot, sum_t)
        if h_first > 0.0:
            h = h_first
        valid, px, py = reset(x, p, tg, Wi, xp)
        if not valid:
            return WalkResult(INVALID_IMPACT, k, t, nn, nfev, sum_v, sum_scot, sum_t)
        length = px / cg
        scot = work_abs / (weight * length)
        sum_v += length / t
        sum_scot += scot
        sum_t += t
        if record_steps:
            r = rec[k]
            r[REC_DURATION] = t
            r[REC_LENGTH] = length
            r[REC_WORK] = work_abs
            r[REC_J_COUP] = x[Z_COUPLING]
            r[REC_FOOT_X] = px
            r[REC_FOOT_Y] = py
            for i in range(NSTATE):
                r[REC_X_START + i] = xstart[i]
                r[REC_X_MINUS + i] = x[i]
                r[REC_X_PLUS + i] = xp[IMPACT_X_PLUS + i]
        for i in range(NSTATE):
            x[i] = xp[IMPACT_X_PLUS + i]
        for i in range(NSTATE):
            if not np.isfinite(x[i]):
                return WalkResult(NONFINITE, k + 1, 0.0, nn, nfev, sum_v, sum_scot, sum_t)
    return WalkResult(OK, nsteps, 0.0, nn, nfev, sum_v, sum_scot, sum_t)


@numba.njit(cache=True, parallel=True, error_model="numpy")
def many_kernel(x0s: Array, heights: Array, problem: Any) -> tuple[Any, Any, Any, Any]:
    """Trials in parallel under ``problem`` (a :data:`KernelProblem`): row ``i`` starts at ``x0s[i]`` on the terrain
    ``heights[i]`` (its length is the step budget). Returns per-trial ``(status, steps completed, mean step
    velocity, mean SCOT)``."""
    n = x0s.shape[0]
    nsteps = heights.shape[1]
    status = np.empty(n, dtype=np.int64)
    done = np.empty(n, dtype=np.int64)
    mean_v = np.empty(n)
    mean_scot = np.empty(n)
    rec = np.empty((1, NREC))
    nodes = np.empty((1, NNODE))
    off: bool = np.bool_(False)  # type: ignore[assignment]  # plain bool: a literal False compiles walk_kernel again
    for i in numba.prange(n):
        r = walk_kernel(x0s[i], nsteps, heights[i], problem, rec, off, nodes, off)
        k = r.steps
        status[i] = r.status
        done[i] = k
        mean_v[i] = r.sum_velocity / k if k > 0 else np.nan
        mean_scot[i] = r.sum_scot / k if k > 0 else np.nan
    return status, done, mean_v, mean_scot
