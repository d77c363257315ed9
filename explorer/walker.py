"""Compiled (numba) walking kernels of the two-link biped: many steps, failures, terrain, figures.

Closed loop (docs/methods.md#feedback-control): ``ddq = f + g u`` with the plant's parameters ``p``; the HZD law
``u = (-Kp y - Kd dy - Lf2h) / LgLfh`` uses the controller's parameters ``pc``.

Integrated state (augmented, six components): the output coordinates ``z = [y, q2, dy, dq2, E, J]`` with ``y = q1 -
b(tau(q2))`` (the virtual constraint's error; with the controller off ``b = 0`` and ``y = q1``), ``dE/dt = u dq1``
(signed hip power) and ``dJ/dt = s w B3`` (the coupling). On and near the zero-dynamics manifold ``y`` is small and
smooth while ``q1(t)`` carries the constraint's high-order terms, so DOP853 takes longer steps in ``z`` than in ``q``
(24 accepted steps a walking step on ``scot-0.50`` at rtol 1e-8; scipy's DOP853: 24 against 38). When the controller's
model is the plant's and no torque limit applies, feedback linearisation makes ``ddy = -Kp y - Kd dy`` exact, and the
field needs one division (:func:`explorer.twolink_kernels._field`). ``E`` and ``J`` ride along in every Runge-Kutta
stage (same order of accuracy as the state) but take no part in the step-size control. The SCOT numerator ``int |u
dq1| dt`` is accumulated at accepted steps from the smooth ``E``: ``|E(t + h) - E(t)|`` where the power keeps its sign
over the step (at every stage), else split at each of the power's zeros, bracketed on the step's order-7 dense output
of ``E`` (integrating ``|u dq1|`` directly would put kinks inside Runge-Kutta steps, which the error control does not
see). Without error control of their own, ``E`` and ``J`` are less accurate than the state: the per-step work's
relative error was at most 4e-7 at rtol 1e-8 and 5e-9 at the default 1e-10 on the built-in gaits
(``tests/test_walker_reference.py``); controlling ``E`` too took 539 instead of 407 evaluations a step. For the
two-link model ``w = dq1 sqrt(det M / M22)`` and ``s = (M21 dq1 + M22 dq2) / sqrt(M22)`` (``Y = M^-1 F / ||M^-1
F||_M``, ``Yp = [0, 1] / sqrt(M22)``).

Integrator: DOP853 (:mod:`explorer.dop853`, Dormand-Prince 8(5,3)), RMS error norm over ``z[:4]``, step factor
``0.9 err^-1/8`` in ``[0.2, 2]``. The Bezier piece (polynomial inside ``tau in [0, 1]``, C1 linear extension outside)
is held fixed over a step and its boundary is an event, so no step straddles the jump in the constraint's second
derivative (``y`` and ``dy`` are continuous there). Heel strike (guard ``h(x) = height - step_height`` crossing
zero, foot ahead by the margin) and the phase boundary are located on the order-7 dense output of the bracketing
step, reached by one exact DOP853 step, and projected onto the event surface with ``z + delta f``. No step goes past
``t_max``. With ``record_nodes`` each accepted step also records three interior nodes from its dense output, with
``y, dy, ddy`` (:func:`explorer.simulate.walk` resamples in ``z``, so a trajectory on the manifold stays on it).

The field (:mod:`explorer.twolink_kernels`) is written for latency, since each Runge-Kutta stage waits on the previous
one: scalars, inlined into the stage loops (:func:`_dp8_x16`, :func:`_dp8_g16` and :func:`_dp8_g`: exact or general
output dynamics, degree < 16 or any, so that no branch on them sits in the loop), FMA contraction, NumPy's error
model. An event closer than :data:`SNAP` (1e-6 s) is reached by one Heun step instead: a post-impact state just below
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
    NODE_DDY,
    NODE_DY,
    NODE_F,
    NODE_STEP,
    NODE_T,
    NODE_X,
    NODE_Y,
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
    XQ_DDQ,
    XQ_DQ,
    XQ_Q,
)
from .generated.two_link_walker import NX as NSTATE
from .kernel.bezier import ESTRIN, bezier_coefficients, bezier_piece, constraint
from .kernel.jit import borrow, inline, jit
from .kernel.mechanics import (
    constraint_kernel,
    field,
    fn_xq,
    foot_xq,
    guard_at,
    impact,
    outputs_kernel,
    rhs,
    set_xq,
    swing_foot,
    tan_slope,
    total_weight,
)

__all__ = ["STATUS", "REC_COLUMNS", "NODE_COLUMNS", "KernelProblem", "WalkResult", "walk_kernel", "many_kernel",
           "outputs_kernel", "constraint_kernel", "OK", "NODES_FULL"]

Array = NDArray[np.float64]


OK, FELL_BACK, NO_IMPACT, UNDERFLOW, HIP_LOW, Q2_RANGE, FN_NEGATIVE, INVALID_IMPACT, NONFINITE, NODES_FULL = range(10)
STATUS = {
    OK: "",
    FELL_BACK: "fell backwards: the stance leg's rate dq2 reached 0 before heel strike",
    NO_IMPACT: "no heel strike within 3 nominal step durations",
    UNDERFLOW: "integration failed (step size underflow)",
    HIP_LOW: "fell: the hip dropped below half the leg length",
    Q2_RANGE: "fell: the stance leg passed the horizontal (|q2| > pi/2)",
    FN_NEGATIVE: "the normal force on the stance foot went negative (the foot would leave the ground)",
    INVALID_IMPACT: "invalid impact (the vertical impulse or the trailing foot's post-impact velocity has the "
                    "wrong sign)",
    NONFINITE: "the state became non-finite (NaN or infinity)",
    NODES_FULL: "internal: the dense-output buffer is full",
}
# REC_COLUMNS (one row per completed step) and NODE_COLUMNS (one row per accepted integration step: step index,
# local time, state, its derivative, and the output y = q1 - b(q2) with its first two derivatives, the integrated
# coordinates: resample these, then q1 = y + b) are the generated layouts
NX = NSTATE + 2  # the integrated state: the output coordinates z (or x), then the integrals E and J
Z_WORK = NSTATE  # E = int u dq1 dt (signed)
Z_COUPLING = NSTATE + 1  # J = int coupling dt
FN_WATCH = 0.1  # fraction of the weight below which Fn is also checked inside accepted steps
FN_SAMPLES = 6  # dense-output points per accepted step for that check


_NZ_START, _NZ_COL, _NZ_VAL = dp.NZ_START, dp.NZ_COL, dp.NZ_VAL  # module-level constants: frozen into the code


@inline
def _dp8(z: Array, h: float, K: Array, zn: Array, xqn: Array, mode: int, exact: bool, estrin: bool, p: Array,
         pc: Array, ctl: Array, coef: Array) -> None:
    """DOP853 step ``h`` from ``z`` (``K[0] = f(z)``): ``zn``, ``K[1..12]`` (``K[12] = f(zn)``) and ``xqn`` (the
    end state in the original coordinates, from the last stage's field).

    The stage inputs are formed in scalars and the right-hand side (:func:`_field`) is inlined: one call per
    step instead of one per stage (a compiled call with array arguments costs more than the stage's
    arithmetic)."""
    for s in range(1, dp.N_STAGES + 1):
        y0 = z[0]
        y1 = z[1]
        y2 = z[2]
        y3 = z[3]
        y4 = z[4]
        y5 = z[5]
        for e in range(_NZ_START[s], _NZ_START[s + 1]):  # the nonzero A[s, j] (no test on zeros)
            j = _NZ_COL[e]
            ha = h * _NZ_VAL[e]
            y0 += ha * K[j, 0]
            y1 += ha * K[j, 1]
            y2 += ha * K[j, 2]
            y3 += ha * K[j, 3]
            y4 += ha * K[j, 4]
            y5 += ha * K[j, 5]
        ddy, ddq2, pw, cp, q1, dq1, ddq1, s1, c1, s2, c2 = field(y0, y1, y2, y3, mode, exact, estrin, p, pc,
                                                                   ctl, coef)
        K[s, 0] = y2
        K[s, 1] = y3
        K[s, 2] = ddy
        K[s, 3] = ddq2
        K[s, 4] = pw
        K[s, 5] = cp
        if s == dp.N_STAGES:
            zn[0] = y0
            zn[1] = y1
            zn[2] = y2
            zn[3] = y3
            zn[4] = y4
            zn[5] = y5
            set_xq(xqn, q1, y1, dq1, y3, ddq1, ddq2, s1, c1, s2, c2)


@jit
def _dp8_x16(z: Array, h: float, K: Array, zn: Array, xqn: Array, mode: int, p: Array, pc: Array, ctl: Array,
             coef: Array) -> None:
    """:func:`_dp8` with the exact output dynamics and a constraint of degree < 16."""
    _dp8(z, h, K, zn, xqn, mode, True, True, p, pc, ctl, coef)


@jit
def _dp8_g16(z: Array, h: float, K: Array, zn: Array, xqn: Array, mode: int, p: Array, pc: Array, ctl: Array,
             coef: Array) -> None:
    """:func:`_dp8` with the general closed loop and a constraint of degree < 16."""
    _dp8(z, h, K, zn, xqn, mode, False, True, p, pc, ctl, coef)


@jit
def _dp8_g(z: Array, h: float, K: Array, zn: Array, xqn: Array, mode: int, p: Array, pc: Array, ctl: Array,
           coef: Array) -> None:
    """:func:`_dp8` with the general closed loop and a constraint of any degree."""
    _dp8(z, h, K, zn, xqn, mode, False, False, p, pc, ctl, coef)


@inline
def _dp8_any(kind: int, z: Array, h: float, K: Array, zn: Array, xqn: Array, mode: int, p: Array, pc: Array,
             ctl: Array, coef: Array) -> None:
    """The DOP853 step of the walk's ``kind`` (2 :func:`_dp8_x16`, 1 :func:`_dp8_g16`, 0 :func:`_dp8_g`): one branch
    per step, none in the stage loop."""
    if kind == 2:
        _dp8_x16(z, h, K, zn, xqn, mode, p, pc, ctl, coef)
    elif kind == 1:
        _dp8_g16(z, h, K, zn, xqn, mode, p, pc, ctl, coef)
    else:
        _dp8_g(z, h, K, zn, xqn, mode, p, pc, ctl, coef)


@inline
def _illinois(a: float, fa: float, b: float, fb: float, c: float, fc: float,
              side: int) -> tuple[float, float, float, float, int]:
    """One Illinois (modified regula falsi) update of the bracket ``[a, b]`` (values ``fa``, ``fb`` of opposite
    signs) by the point ``c`` with value ``fc``: the end that stays twice running has its value halved."""
    if (fc > 0.0) == (fa > 0.0):
        a, fa = c, fc
        if side == -1:
            fb *= 0.5
        side = -1
    else:
        b, fb = c, fc
        if side == 1:
            fa *= 0.5
        side = 1
    return a, fa, b, fb, side


POWER_GRID = 8  # dense-output intervals searched for the power's sign changes inside a step


@inline
def _power_turns(K: Array) -> bool:
    """Whether the hip power ``P = dE/dt`` (column 4) changes sign within a DOP853 step: any stage value of another
    sign than the first (twelve points inside the step, already computed; the two ends alone miss a lobe that
    starts and ends inside a step)."""
    p0 = K[0, 4] > 0.0
    for s in range(1, dp.N_STAGES + 1):
        if (K[s, 4] > 0.0) != p0:
            return True
    return False


@jit
def _abs_work_dense(x: Array, F: Array, th_end: float, w1: float) -> float:
    """``int |P| dt`` over ``[t, t + th_end h]`` (``w1`` is ``E`` at its end) where the power ``P = dE/dt`` changes
    sign: split at each of its zeros, bracketed on :data:`POWER_GRID` intervals of the order-7 dense output ``F`` of
    ``E`` (component 4) and found by the Illinois method on ``dE/dth``."""
    total = 0.0
    e_prev = x[4]
    a = 0.0
    _e, fa = dp.dense_component(x, F, a, 4)
    for g in range(1, POWER_GRID + 1):
        b = th_end * g / POWER_GRID
        _e, fb = dp.dense_component(x, F, b, 4)
        if fa != 0.0 and fb != 0.0 and (fa > 0.0) != (fb > 0.0):
            lo, flo, hi, fhi = a, fa, b, fb
            c = hi
            side = 0
            for _ in range(60):
                c_old = c
                c = (lo * fhi - hi * flo) / (fhi - flo)
                _e, fc = dp.dense_component(x, F, c, 4)
                if fc == 0.0 or abs(c - c_old) < 1e-15:
                    break
                lo, flo, hi, fhi, side = _illinois(lo, flo, hi, fhi, c, fc, side)
            ec, _de = dp.dense_component(x, F, c, 4)
            total += abs(ec - e_prev)
            e_prev = ec
        a, fa = b, fb
    return total + abs(w1 - e_prev)


@inline
def _fails_fn(x: Array, f: Array, fn: float) -> int:
    """Failure status of a state ``x`` (original or output coordinates: ``x[1] = q2``, ``x[3] = dq2`` in both) with
    derivative ``f`` and normal force ``fn`` (0 when walking on)."""
    for i in range(4):
        if not np.isfinite(x[i]) or not np.isfinite(f[i]):
            return NONFINITE
    if x[3] <= 0.0:
        return FELL_BACK
    if abs(x[1]) > 0.5 * np.pi:
        return Q2_RANGE
    if abs(x[1]) > np.pi / 3.0:  # hip height L cos q2 < L / 2, with |q2| <= pi / 2
        return HIP_LOW
    if fn < 0.0:
        return FN_NEGATIVE
    return OK


@jit
def _record_node(nodes: Array, n: int, k: int, t: float, xq: Array, z: Array, f: Array) -> int:
    """A row of :data:`NODE_COLUMNS` from :data:`XQ_COLUMNS` and the output coordinates ``z`` with their rates
    ``f``."""
    if n >= nodes.shape[0]:
        return n + 1
    nodes[n, NODE_Y] = z[0]
    nodes[n, NODE_DY] = z[2]
    nodes[n, NODE_DDY] = f[2]
    nodes[n, NODE_STEP] = k
    nodes[n, NODE_T] = t
    for i in range(NSTATE):
        nodes[n, NODE_X + i] = xq[XQ_Q + i]
    for i in range(NSTATE // 2):
        nodes[n, NODE_F + i] = xq[XQ_DQ + i]
        nodes[n, NODE_F + NSTATE // 2 + i] = xq[XQ_DDQ + i]
    return n + 1


@jit
def _event_root(z: Array, F: Array, zi: Array, which: int, q2b: float, mode: int, ctl: Array, coef: Array,
                p: Array, tg: float, step_height: float, e0: float, e1: float) -> float:
    """Root ``th`` in ``(0, 1]`` of an event function on the dense output ``F`` of the bracketing step
    (Illinois regula falsi, ``e0``, ``e1`` its values at the ends, of opposite signs): ``which`` 0 is the guard
    ``height - step_height``, 1 the phase boundary ``q2 - q2b``."""
    a, fa, b, fb = 0.0, e0, 1.0, e1
    side = 0
    c = 1.0
    for _ in range(60):
        c_old = c
        c = (a * fb - b * fa) / (fb - fa)
        dp.dense_eval(z, F, c, zi)
        if which == 0:
            fc = guard_at(zi, mode, ctl, coef, p, tg, step_height)
        else:
            fc = zi[1] - q2b
        if fc == 0.0 or abs(c - c_old) < 1e-14:
            break
        a, fa, b, fb, side = _illinois(a, fa, b, fb, c, fc, side)
    return c


@jit
def _record_inside(nodes: Array, nn: int, k: int, t: float, h: float, frac: float, z: Array, F: Array, zi: Array,
                   fi: Array, xq: Array, mode: int, exact: bool, p: Array, pc: Array, ctl: Array,
                   coef: Array) -> int:
    """Nodes inside a step (dense output ``F`` of ``[t, t + h]``) at ``t + j frac h / 4``, ``j = 1, 2, 3``, so
    that the cubic Hermite resampling of :func:`explorer.simulate.walk` stays accurate over long steps."""
    for j in range(1, 4):
        th = 0.25 * j * frac
        dp.dense_eval(z, F, th, zi)
        rhs(zi, mode, exact, p, pc, ctl, coef, fi, xq)
        nn = _record_node(nodes, nn, k, t + th * h, xq, zi, fi)
    return nn


SNAP = 1e-6  # s: an event this close is reached by one Heun step instead of a DOP853 step + dense output


@jit
def _heun(z: Array, dt: float, K: Array, zs: Array, xq: Array, mode: int, exact: bool, p: Array, pc: Array,
          ctl: Array, coef: Array) -> float:
    """Advance ``z`` in place by ``dt`` (``<= SNAP``) with Heun's method (``K[0] = f(z)``, ``K[1]`` and ``xq`` are
    overwritten; local error ``O(dt^3)``, far below the tolerances for ``dt <= 1e-6`` s); returns ``|E(t + dt) -
    E(t)|``."""
    for i in range(NX):
        zs[i] = z[i] + dt * K[0, i]
    rhs(zs, mode, exact, p, pc, ctl, coef, K[1], xq)
    e0 = z[4]
    for i in range(NX):
        z[i] += 0.5 * dt * (K[0, i] + K[1, i])
    return abs(z[4] - e0)


@inline
def _back(x: Array, z: Array, xq: Array) -> None:
    """The original coordinates into ``x`` (state from ``xq``, integrals from ``z``)."""
    for i in range(4):
        x[i] = xq[i]
    x[Z_WORK] = z[Z_WORK]
    x[Z_COUPLING] = z[Z_COUPLING]


@jit
def _step(x: Array, z: Array, K: Array, zs: Array, zn: Array, zi: Array, F: Array, xq: Array, xqn: Array,
          xqs: Array, p: Array, pc: Array, ctl: Array, coef: Array, exact: bool, rtol: float, atol: float,
          t_max: float, step_height: float, margin: float, h: float, k: int, nodes: Array, nn: int,
          record: bool) -> tuple[int, float, int, float, int, float]:
    """Integrate one single-support phase from ``x`` (6 components, integrals zeroed) to heel strike.

    DOP853 steps (:mod:`explorer.dop853`) in the output coordinates ``z = [y, q2, dy, dq2, E, J]`` (:func:`_field`),
    error norm over ``z[:4]``: on and near the zero-dynamics manifold ``y`` is small and smooth, and the rough part
    of the motion (the Bezier's high-order terms in ``q1(t)``) is exact, so the steps are longer than in ``q``.
    ``xq`` holds the current state in the original coordinates (with the sines and cosines its field evaluation
    computed: the guard and ``Fn`` at accepted steps need no trigonometric call), ``xqn`` the trial step's end,
    ``xqs`` is scratch.

    Two kinds of event end a step early: heel strike, and the phase ``tau`` leaving or entering ``[0, 1]``, where
    the constraint's second derivative jumps (its C1 linear extension; ``y`` and ``dy`` are continuous there): the
    right-hand side keeps the Bezier piece fixed over a step (:func:`_mode`), so every step integrates a smooth
    field. An accepted step whose end is past an event gets the order-7 dense output (3 more evaluations); the
    event's ``th`` is found on it, one exact DOP853 step of ``th h`` is taken from the step's start, and the end
    state is moved onto the event surface to second order (``z + delta f``, ``delta = -e / (de/dt)``, with ``delta``
    of the order of the tolerance).

    On return ``x`` holds the pre-impact state (or the failing state). Returns ``(status, t, rhs
    evaluations, first accepted step size, node count, int |u dq1| dt)``.
    """
    x, z, K, zs, zn, zi, F = borrow(x), borrow(z), borrow(K), borrow(zs), borrow(zn), borrow(zi), borrow(F)
    xq, xqn, xqs = borrow(xq), borrow(xqn), borrow(xqs)
    p, pc, ctl, coef, nodes = borrow(p), borrow(pc), borrow(ctl), borrow(coef), borrow(nodes)
    t = 0.0
    mode = bezier_piece(x[1], ctl)
    b, sl, _s2d = constraint(coef, x[1], mode, ctl, False)
    z[0] = x[0] - b
    z[1] = x[1]
    z[2] = x[2] - sl * x[3]
    z[3] = x[3]
    z[4] = 0.0
    z[5] = 0.0
    rhs(z, mode, exact, p, pc, ctl, coef, K[0], xq)
    nfev = 1
    st = _fails_fn(z, K[0], fn_xq(xq, p))
    if record:
        nn = _record_node(nodes, nn, k, t, xq, z, K[0])
    if st != OK:
        _back(x, z, xq)
        return st, t, nfev, h, nn, 0.0
    h_first = -1.0
    wabs = 0.0
    rejected = False
    NS = dp.N_STAGES
    tg = tan_slope(p)
    weight = total_weight(p)
    estrin = coef.shape[0] == 3 * ESTRIN + 4
    exact = exact and estrin  # the stage loop of any degree is the general one: _rhs (dense stages, nodes) too
    kind = (2 if exact else 1) if estrin else 0
    if mode != 0:  # a start just outside [0, 1] (a fixed point starts at tau ~ -1e-12): snap to the boundary
        dt = ((ctl[CTL_PHASE_START] if mode < 0 else ctl[CTL_PHASE_END]) - z[1]) / z[3]
        if 0.0 < dt <= SNAP:
            wabs += _heun(z, dt, K, zs, xqs, mode, exact, p, pc, ctl, coef)
            t += dt
            mode = 0
            rhs(z, mode, exact, p, pc, ctl, coef, K[0], xq)
            nfev += 2
            if record:
                nn = _record_node(nodes, nn, k, t, xq, z, K[0])
            st = _fails_fn(z, K[0], fn_xq(xq, p))
            if st != OK:
                _back(x, z, xq)
                return st, t, nfev, h, nn, wabs
    _px, _py, _vx, _vy, g_prev = foot_xq(xq, p, tg)
    g_prev -= step_height
    fn_x = fn_xq(xq, p)  # Fn at the current state, carried from step to step
    while t < t_max:
        if t + h > t_max:  # no step past t_max: a heel strike after it is not one within the time allowed
            h = t_max - t
            if h < 1e-12:
                break
        elif h < 1e-12:
            _back(x, z, xq)
            return UNDERFLOW, t, nfev, h_first, nn, wabs
        _dp8_any(kind, z, h, K, zn, xqn, mode, p, pc, ctl, coef)
        nfev += NS
        err = dp.error_norm(z, zn, h, K, rtol, atol, 4)
        if not np.isfinite(err):
            if h_first < 0.0:  # a non-finite trial step: retry smaller, then give up
                h *= 0.2
                rejected = True
                continue
            for i in range(NX):
                z[i] = zn[i]
            _back(x, z, xqn)
            return NONFINITE, t + h, nfev, h_first, nn, wabs
        if err > 1.0:
            h *= dp.step_factor(err, True)
            rejected = True
            continue
        if h_first < 0.0:
            h_first = h
        h_next = h * dp.step_factor(err, rejected)
        rejected = False
        xsw_new, _py, _vx, _vy, g_new = foot_xq(xqn, p, tg)
        g_new -= step_height
        hit = g_prev > 0.0 and g_new <= 0.0 and xsw_new > margin
        new_mode = bezier_piece(zn[1], ctl)
        if hit or new_mode != mode:
            for s in range(NS + 1, dp.N_STAGES_DENSE):
                dp.stage_input(z, h, K, s, zs)
                rhs(zs, mode, exact, p, pc, ctl, coef, K[s], xqs)
            nfev += dp.N_STAGES_DENSE - NS - 1
            dp.dense_coefficients(z, zn, h, K, F)
            th_g = 2.0
            th_m = 2.0
            q2b = 0.0
            next_mode = mode
            if new_mode != mode:
                if mode == 0:
                    next_mode = new_mode
                else:
                    next_mode = 0
                q2b = ctl[CTL_PHASE_END] if (mode + next_mode) > 0 else ctl[CTL_PHASE_START]
                th_m = _event_root(z, F, zi, 1, q2b, mode, ctl, coef, p, tg, step_height, z[1] - q2b, zn[1] - q2b)
            if hit:
                th_g = _event_root(z, F, zi, 0, q2b, mode, ctl, coef, p, tg, step_height, g_prev, g_new)
            guard_first = th_g <= th_m
            c = (th_g if guard_first else th_m) * h
            if record:
                nn = _record_inside(nodes, nn, k, t, h, c / h, z, F, zi, K[NS + 1], xqs, mode, exact, p, pc, ctl,
                                    coef)
                nfev += 3
            _dp8_any(kind, z, c, K, zn, xqn, mode, p, pc, ctl, coef)
            nfev += NS
            f = K[NS]
            if guard_first:  # e = height - step_height, de/dt = vy + vx tan(gamma)
                _px, _py, vx, vy, hh = foot_xq(xqn, p, tg)
                e, de = hh - step_height, vy + vx * tg
            else:
                e, de = zn[1] - q2b, f[1]
            delta = -e / de if de != 0.0 else 0.0
            for i in range(NX):
                zn[i] += delta * f[i]
            c += delta
            if _power_turns(K):
                wabs += _abs_work_dense(z, F, c / h, zn[4])
            else:
                wabs += abs(zn[4] - z[4])
            for i in range(NX):
                z[i] = zn[i]
            t += c
            if not guard_first:
                mode = next_mode
            rhs(z, mode, exact, p, pc, ctl, coef, K[0], xq)
            nfev += 1
            if record:
                nn = _record_node(nodes, nn, k, t, xq, z, K[0])
            st = _fails_fn(z, K[0], fn_xq(xq, p))
            if guard_first or st != OK:
                _back(x, z, xq)
                return st, t, nfev, h_first, nn, wabs
            # Heel strike right at the phase boundary (a nominal step strikes at tau = 1, so the two events are
            # ~1e-12 s apart and their order is decided by rounding): a guard already crossed at the boundary, or
            # within SNAP ahead, ends the step here (Heun to the guard's linear estimate, then the projection).
            px_b, _py, vx, vy, g_b = foot_xq(xq, p, tg)
            g_b -= step_height
            if g_prev > 0.0 and px_b > margin:
                de = vy + vx * tg
                if g_b <= 0.0 or (de < 0.0 and -g_b / de <= SNAP):
                    dt = -g_b / de if de < 0.0 else 0.0
                    if dt > 0.0:
                        wabs += _heun(z, dt, K, zs, xqs, mode, exact, p, pc, ctl, coef)
                        t += dt
                        rhs(z, mode, exact, p, pc, ctl, coef, K[0], xq)
                        nfev += 2
                    _px, _py, vx, vy, hh = foot_xq(xq, p, tg)
                    de = vy + vx * tg
                    delta = -(hh - step_height) / de if de != 0.0 else 0.0
                    for i in range(NX):
                        z[i] += delta * K[0, i]
                    t += delta
                    rhs(z, mode, exact, p, pc, ctl, coef, K[0], xq)
                    nfev += 1
                    if record:
                        nn = _record_node(nodes, nn, k, t, xq, z, K[0])
                    _back(x, z, xq)
                    return _fails_fn(z, K[0], fn_xq(xq, p)), t, nfev, h_first, nn, wabs
            g_prev = g_b
            fn_x = fn_xq(xq, p)
            h = max(h_next, 1e-3 * h)
            continue
        sign_change = _power_turns(K)
        # a brief negative normal force between two accepted steps (near mid-stance) is looked for on
        # the dense output whenever Fn at either end is below FN_WATCH of the weight
        fn_new = fn_xq(xqn, p)
        fn_low = min(fn_x, fn_new) < FN_WATCH * weight
        if record or sign_change or fn_low:
            for s in range(NS + 1, dp.N_STAGES_DENSE):
                dp.stage_input(z, h, K, s, zs)
                rhs(zs, mode, exact, p, pc, ctl, coef, K[s], xqs)
            dp.dense_coefficients(z, zn, h, K, F)
            nfev += 3
        if fn_low:
            for j in range(1, FN_SAMPLES + 1):
                th = j / (FN_SAMPLES + 1.0)
                dp.dense_eval(z, F, th, zi)
                rhs(zi, mode, exact, p, pc, ctl, coef, K[NS + 1], xqs)
                nfev += 1
                if fn_xq(xqs, p) < 0.0:
                    _back(x, zi, xqs)
                    return FN_NEGATIVE, t + th * h, nfev, h_first, nn, wabs
        if record:
            nn = _record_inside(nodes, nn, k, t, h, 1.0, z, F, zi, K[NS + 1], xqs, mode, exact, p, pc, ctl, coef)
            nfev += 3
        if sign_change:
            wabs += _abs_work_dense(z, F, 1.0, zn[4])
        else:
            wabs += abs(zn[4] - z[4])
        t += h
        for i in range(NX):
            z[i] = zn[i]
            K[0, i] = K[NS, i]
        for i in range(NXQ):
            xq[i] = xqn[i]
        if record:
            nn = _record_node(nodes, nn, k, t, xq, z, K[0])
        st = _fails_fn(z, K[0], fn_new)
        if st != OK:
            _back(x, z, xq)
            return st, t, nfev, h_first, nn, wabs
        fn_x = fn_new
        g_prev = g_new
        h = h_next
    _back(x, z, xq)
    return NO_IMPACT, t, nfev, h_first, nn, wabs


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
    nn = 0
    nfev = 0
    sum_v = 0.0
    sum_scot = 0.0
    sum_t = 0.0
    xstart = np.empty(NSTATE)
    for k in range(nsteps):
        for i in range(NSTATE):
            xstart[i] = x[i]
        st, t, ne, h_first, nn, work_abs = _step(x, z, K, zs, zn, zi, F, xq, xqn, xqs, p, pc, cz, coef, exact,
                                                 rtol, atol, t_max, heights[k], margin, h, k, nodes, nn,
                                                 record_nodes)
        nfev += ne
        if record_nodes and nn > nodes.shape[0]:
            return WalkResult(NODES_FULL, k, t, nn, nfev, sum_v, sum_scot, sum_t)
        if st != OK:
            return WalkResult(st, k, t, nn, nfev, sum_v, sum_scot, sum_t)
        if h_first > 0.0:
            h = h_first
        impact(x, p, Wi, xp)
        # the vertical impulse, the trailing foot's vertical velocity
        if not (xp[IMPACT_IMPULSE + 1] > 0.0 and xp[IMPACT_FOOT_VELOCITY + 1] >= 0.0):
            return WalkResult(INVALID_IMPACT, k, t, nn, nfev, sum_v, sum_scot, sum_t)
        px, py, _vx, _vy, _hh = swing_foot(np.sin(x[0]), np.cos(x[0]), np.sin(x[1]), np.cos(x[1]), x[2], x[3], p,
                                           tg)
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
    for i in numba.prange(n):
        r = walk_kernel(x0s[i], nsteps, heights[i], problem, rec, False, nodes, False)
        k = r.steps
        status[i] = r.status
        done[i] = k
        mean_v[i] = r.sum_velocity / k if k > 0 else np.nan
        mean_scot[i] = r.sum_scot / k if k > 0 else np.nan
    return status, done, mean_v, mean_scot
