"""One walking step of the two-link walker, written as flow -> event -> reset, each a named function.

- :func:`enter`: the post-impact state into the output coordinates (and onto the phase boundary when it starts
  just outside it);
- :func:`flow`: one trial DOP853 step of the single-support flow (:mod:`.stages`) and its error norm;
- :func:`accept`: an accepted step without an event: the normal-force watch on its dense output, the work
  integral, the records (:mod:`.nodes`);
- :func:`land_on_event`: an accepted step that crosses heel strike or the phase boundary: the event located on
  its dense output (:mod:`.events`), reached by one exact DOP853 step and projected onto the event surface;
  :func:`strike_at_boundary`: a heel strike right at the phase boundary;
- :func:`reset`: the impact and the leg swap at heel strike.

:func:`phase` runs the flow and its events from a post-impact state to heel strike (or a failure); the walk
(:func:`explorer.walker.walk_kernel`) calls :func:`phase` then :func:`reset`, step after step. What a walk shares
goes in two records: :data:`StepWork` (the work arrays) and :data:`StepSetup` (the problem's arrays and
constants); the mutable scalars of the phase (time, step size, piece, counters) are passed and returned. The
hot path (:func:`flow` and :func:`accept`, at every trial step) takes the arrays themselves, unpacked from the
records once a phase.
"""

from __future__ import annotations

from collections import namedtuple
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import dop853 as dp
from ..generated.two_link_walker import (
    CTL_PHASE_END,
    CTL_PHASE_START,
    IMPACT_FOOT_VELOCITY,
    IMPACT_IMPULSE,
    NXQ,
    X_DQ1,
    X_DQ2,
    X_Q1,
    X_Q2,
)
from ..generated.two_link_walker import NX as NSTATE
from .bezier import bezier_piece, constraint
from .events import abs_work_dense, event_root, guard_xq, power_turns
from .jit import borrow, inline, jit
from .mechanics import fn_xq, impact, rhs
from .nodes import record_inside, record_node
from .stages import NX, SNAP, Z_COUPLING, Z_DPHASE, Z_DY, Z_PHASE, Z_WORK, Z_Y, dp8_any, heun
from .status import FN_NEGATIVE, NO_IMPACT, NONFINITE, OK, UNDERFLOW, failure

__all__ = ["FN_WATCH", "FN_SAMPLES", "StepWork", "StepSetup", "enter", "flow", "accept", "land_on_event",
           "strike_at_boundary", "phase", "reset"]

Array = NDArray[np.float64]

FN_WATCH = 0.1  # fraction of the weight below which Fn is also checked inside accepted steps
FN_SAMPLES = 6  # dense-output points per accepted step for that check
_NS = dp.N_STAGES  # K[_NS] = f(zn), K[_NS + 1] scratch for a dense-output point's field

StepWork = namedtuple("StepWork", ["z", "K", "zs", "zn", "zi", "F", "xq", "xqn", "xqs", "nodes"])
StepWork.__doc__ = """The work arrays of a walk (allocated once, passed as reference-count-free views): the state
``z`` in output coordinates (``Z_*``, ``NX`` components), the Runge-Kutta stages ``K`` (``K[0] = f(z)``), scratch
``zs``, the trial step's end ``zn``, a dense-output point ``zi``, the dense-output coefficients ``F``, the state
records (``XQ_*``) at ``z`` (``xq``), at ``zn`` (``xqn``) and scratch (``xqs``), and the dense-output nodes."""

StepSetup = namedtuple("StepSetup", ["p", "pc", "ctl", "coef", "exact", "exact_entry", "kind", "rtol", "atol",
                                     "t_max", "margin", "tg", "weight", "record"])
StepSetup.__doc__ = """What every step of a walk shares: the plant's and the controller's parameters, the
controller settings (``CTL_*``), the constraint's coefficients, whether the output dynamics are exact (in the
stage loop, ``exact``; at a step's first state, ``exact_entry``, which holds for a constraint of any degree), the DOP853
variant (:func:`~explorer.kernel.stages.dp8_any`'s ``kind``), the tolerances, the time allowed a step, the swing
foot's margin at heel strike, the tangent of the slope, the weight and whether nodes are recorded."""


@inline
def _back(x: Array, z: Array, xq: Array) -> None:
    """The original coordinates into ``x`` (state from ``xq``, integrals from ``z``)."""
    for i in range(NSTATE):
        x[i] = xq[i]
    x[Z_WORK] = z[Z_WORK]
    x[Z_COUPLING] = z[Z_COUPLING]


@inline
def _dense(w: Any, su: Any, mode: int, h: float) -> None:
    """The three extra stages of the accepted step ``[t, t + h]`` and its order-7 dense output ``F``."""
    for s in range(_NS + 1, dp.N_STAGES_DENSE):
        dp.stage_input(w.z, h, w.K, s, w.zs)
        rhs(w.zs, mode, su.exact, su.p, su.pc, su.ctl, su.coef, w.K[s], w.xqs)
    dp.dense_coefficients(w.z, w.zn, h, w.K, w.F)


@inline
def _refresh(w: Any, su: Any, mode: int, k: int, t: float, nn: int, exact: bool) -> tuple[int, int]:
    """The field at ``z`` into ``K[0]`` and ``xq``, the node recorded; returns ``(failure status, nn)``."""
    rhs(w.z, mode, exact, su.p, su.pc, su.ctl, su.coef, w.K[0], w.xq)
    if su.record:
        nn = record_node(w.nodes, nn, k, t, w.xq, w.z, w.K[0])
    return failure(w.z, w.K[0], fn_xq(w.xq, su.p)), nn


@jit
def enter(x: Array, w: Any, su: Any, k: int, nn: int) -> tuple[int, int, float, int, int, float]:
    """The post-impact state ``x`` into the output coordinates ``z = [y, q2, dy, dq2, E, J]`` (integrals zeroed)
    and its field; a start just outside ``[0, 1]`` (a fixed point starts at ``tau ~ -1e-12``) is moved onto the
    boundary by one Heun step when it is within :data:`SNAP`. Returns ``(status, piece, t, evaluations, nn, int |u
    dq1| dt)``."""
    z = w.z
    mode = bezier_piece(x[X_Q2], su.ctl)
    b, sl, _s2d = constraint(su.coef, x[X_Q2], mode, su.ctl, False)
    z[Z_Y] = x[X_Q1] - b
    z[Z_PHASE] = x[X_Q2]
    z[Z_DY] = x[X_DQ1] - sl * x[X_DQ2]
    z[Z_DPHASE] = x[X_DQ2]
    z[Z_WORK] = 0.0
    z[Z_COUPLING] = 0.0
    # the first field with the exact output dynamics wherever they hold (any degree): a start on the guard (the
    # pre-impact state) is decided by its rounding
    st, nn = _refresh(w, su, mode, k, 0.0, nn, su.exact_entry)
    if st != OK or mode == 0:
        return st, mode, 0.0, 1, nn, 0.0
    ctl = su.ctl
    dt = ((ctl[CTL_PHASE_START] if mode < 0 else ctl[CTL_PHASE_END]) - z[Z_PHASE]) / z[Z_DPHASE]
    if not 0.0 < dt <= SNAP:
        return st, mode, 0.0, 1, nn, 0.0
    wabs = heun(z, dt, w.K, w.zs, w.xqs, mode, su.exact, su.p, su.pc, ctl, su.coef)
    st, nn = _refresh(w, su, 0, k, dt, nn, su.exact)
    return st, 0, dt, 3, nn, wabs


@inline
def flow(kind: int, z: Array, h: float, K: Array, zn: Array, xqn: Array, mode: int, p: Array, pc: Array,
         ctl: Array, coef: Array, rtol: float, atol: float) -> float:
    """One trial DOP853 step ``h`` of the single-support flow on the piece ``mode`` from ``z`` (``K[0] = f(z)``)
    into ``zn``, ``K[1..12]`` and ``xqn``; returns its error norm (over ``z[:4]``; accepted when <= 1).

    The hot path (:func:`flow`, :func:`accept`) takes the arrays themselves, unpacked from the records once a
    phase: numba makes a (non-inlined) reference-count call for every array read out of a record, which cost
    ~10 % of the step when the loop read them (36 against 33 us CPU per step, alternated runs)."""
    dp8_any(kind, z, h, K, zn, xqn, mode, p, pc, ctl, coef)
    return dp.error_norm(z, zn, h, K, rtol, atol, 4)


@inline
def accept(x: Array, z: Array, zn: Array, K: Array, zs: Array, F: Array, zi: Array, xq: Array, xqn: Array,
           xqs: Array, nodes: Array, p: Array, pc: Array, ctl: Array, coef: Array, exact: bool, weight: float,
           record: bool, mode: int, k: int, t: float, h: float, fn_x: float,
           nn: int) -> tuple[int, float, int, int, float, float]:
    """An accepted step ``[t, t + h]`` with no event in it: a brief negative normal force between its ends is
    looked for on its dense output whenever ``Fn`` at either end is below :data:`FN_WATCH` of the weight (``fn_x``
    is ``Fn`` at its start); the work ``int |u dq1| dt`` is split at the power's sign changes; ``z`` moves to its
    end. Returns ``(status, t, evaluations, nn, the step's int |u dq1| dt, Fn at the end)``; on a failure ``x``
    holds the failing state."""
    sign_change = power_turns(K)
    fn_new = fn_xq(xqn, p)
    fn_low = min(fn_x, fn_new) < FN_WATCH * weight
    nfev = 0
    if record or sign_change or fn_low:
        for s in range(_NS + 1, dp.N_STAGES_DENSE):
            dp.stage_input(z, h, K, s, zs)
            rhs(zs, mode, exact, p, pc, ctl, coef, K[s], xqs)
        dp.dense_coefficients(z, zn, h, K, F)
        nfev += 3
    if fn_low:
        for j in range(1, FN_SAMPLES + 1):
            th = j / (FN_SAMPLES + 1.0)
            dp.dense_eval(z, F, th, zi)
            rhs(zi, mode, exact, p, pc, ctl, coef, K[_NS + 1], xqs)
            nfev += 1
            if fn_xq(xqs, p) < 0.0:
                _back(x, zi, xqs)
                return FN_NEGATIVE, t + th * h, nfev, nn, 0.0, fn_new
    if record:
        nn = record_inside(nodes, nn, k, t, h, 1.0, z, F, zi, K[_NS + 1], xqs, mode, exact, p, pc, ctl, coef)
        nfev += 3
    dw = abs_work_dense(z, F, 1.0, zn[Z_WORK]) if sign_change else abs(zn[Z_WORK] - z[Z_WORK])
    t += h
    for i in range(NX):
        z[i] = zn[i]
        K[0, i] = K[_NS, i]
    for i in range(NXQ):
        xq[i] = xqn[i]
    if record:
        nn = record_node(nodes, nn, k, t, xq, z, K[0])
    st = failure(z, K[0], fn_new)
    if st != OK:
        _back(x, z, xq)
    return st, t, nfev, nn, dw, fn_new


@jit
def land_on_event(w: Any, su: Any, mode: int, new_mode: int, hit: bool, k: int, t: float, h: float,
                  g_prev: float, g_new: float, step_height: float, nn: int) -> tuple[bool, int, float, int, int, float]:
    """An accepted step ``[t, t + h]`` (``zn`` its end, on the piece ``new_mode``) past an event: heel strike
    (``hit``; the guard ``g_prev`` at its start, ``g_new`` at its end) or the phase boundary (``new_mode !=
    mode``), where the constraint's second derivative jumps. The order-7 dense output (3 more evaluations) gives
    the first event's ``th`` (:func:`~explorer.kernel.events.event_root`); one exact DOP853 step of ``th h`` is taken
    from the step's start and its end moved onto the event surface to second order (``z + delta f``, ``delta = -e /
    (de/dt)``, of the order of the tolerance), the field evaluated there. Returns ``(heel strike first, the piece
    after it, t, evaluations, nn, the work int |u dq1| dt to the event)``."""
    z, zn, K, F, ctl = w.z, w.zn, w.K, w.F, su.ctl
    _dense(w, su, mode, h)
    nfev = dp.N_STAGES_DENSE - _NS - 1
    th_g = 2.0
    th_m = 2.0
    q2b = 0.0
    next_mode = mode
    if new_mode != mode:
        next_mode = new_mode if mode == 0 else 0
        q2b = ctl[CTL_PHASE_END] if (mode + next_mode) > 0 else ctl[CTL_PHASE_START]
        th_m = event_root(z, F, w.zi, 1, q2b, mode, ctl, su.coef, su.p, su.tg, step_height, z[Z_PHASE] - q2b,
                          zn[Z_PHASE] - q2b)
    if hit:
        th_g = event_root(z, F, w.zi, 0, q2b, mode, ctl, su.coef, su.p, su.tg, step_height, g_prev, g_new)
    guard_first = th_g <= th_m
    c = (th_g if guard_first else th_m) * h
    if su.record:
        nn = record_inside(w.nodes, nn, k, t, h, c / h, z, F, w.zi, K[_NS + 1], w.xqs, mode, su.exact, su.p, su.pc,
                           ctl, su.coef)
        nfev += 3
    dp8_any(su.kind, z, c, K, zn, w.xqn, mode, su.p, su.pc, ctl, su.coef)
    nfev += _NS
    f = K[_NS]
    if guard_first:  # e = height - step_height, de/dt = vy + vx tan(gamma)
        _px, e, de = guard_xq(w.xqn, su.p, su.tg, step_height)
    else:
        e, de = zn[Z_PHASE] - q2b, f[Z_PHASE]
    delta = -e / de if de != 0.0 else 0.0
    for i in range(NX):
        zn[i] += delta * f[i]
    c += delta
    dw = abs_work_dense(z, F, c / h, zn[Z_WORK]) if power_turns(K) else abs(zn[Z_WORK] - z[Z_WORK])
    for i in range(NX):
        z[i] = zn[i]
    t += c
    if not guard_first:
        mode = next_mode
    rhs(z, mode, su.exact, su.p, su.pc, ctl, su.coef, K[0], w.xq)
    nfev += 1
    if su.record:
        nn = record_node(w.nodes, nn, k, t, w.xq, z, K[0])
    return guard_first, mode, t, nfev, nn, dw


@jit
def strike_at_boundary(w: Any, su: Any, mode: int, k: int, t: float, g_prev: float, step_height: float,
                       nn: int) -> tuple[bool, float, float, int, int, float]:
    """After landing on the phase boundary: heel strike right there (a nominal step strikes at ``tau = 1``, so the
    two events are ~1e-12 s apart and their order is decided by rounding). A guard already crossed at the
    boundary, or within :data:`SNAP` ahead, ends the step here (Heun to the guard's linear estimate, then the
    projection). Returns ``(struck, guard at z, t, evaluations, nn, the work int |u dq1| dt to the strike)``."""
    z, K, p, tg = w.z, w.K, su.p, su.tg
    px_b, g_b, de = guard_xq(w.xq, p, tg, step_height)
    if not (g_prev > 0.0 and px_b > su.margin and (g_b <= 0.0 or (de < 0.0 and -g_b / de <= SNAP))):
        return False, g_b, t, 0, nn, 0.0
    dt = -g_b / de if de < 0.0 else 0.0
    nfev = 0
    dw = 0.0
    if dt > 0.0:
        dw = heun(z, dt, K, w.zs, w.xqs, mode, su.exact, p, su.pc, su.ctl, su.coef)
        t += dt
        rhs(z, mode, su.exact, p, su.pc, su.ctl, su.coef, K[0], w.xq)
        nfev += 2
    _px, e_b, de = guard_xq(w.xq, p, tg, step_height)
    delta = -e_b / de if de != 0.0 else 0.0
    for i in range(NX):
        z[i] += delta * K[0, i]
    t += delta
    rhs(z, mode, su.exact, p, su.pc, su.ctl, su.coef, K[0], w.xq)
    nfev += 1
    if su.record:
        nn = record_node(w.nodes, nn, k, t, w.xq, z, K[0])
    return True, g_b, t, nfev, nn, dw


@jit
def phase(x: Array, w: Any, su: Any, step_height: float, h: float, k: int,
          nn: int) -> tuple[int, float, int, float, int, float]:
    """The single-support phase from the post-impact state ``x`` (``NX`` components, integrals zeroed) to heel
    strike (the guard ``height - step_height`` crossing zero, the swing foot ahead by the margin) or a failure:
    :func:`enter`, then :func:`flow` steps (first trial step ``h``) with step-size control, each accepted one
    passed to :func:`accept` or, past an event, to :func:`land_on_event` (and :func:`strike_at_boundary`). No step
    goes past ``t_max``.

    DOP853 in the output coordinates (:func:`~explorer.kernel.mechanics.field`): on and near the zero-dynamics
    manifold ``y`` is small and smooth and the rough part of the motion (the Bezier's high-order terms in
    ``q1(t)``) is exact, so the steps are longer than in ``q``. The Bezier piece is held fixed over a step and its
    boundary is an event, so every step integrates a smooth field.

    On return ``x`` holds the pre-impact state (or the failing state). Returns ``(status, t, rhs evaluations, first
    accepted step size, node count, int |u dq1| dt)``."""
    x = borrow(x)  # passed on to the inlined accept at every step: no reference counting (see borrow)
    z, K, zs, zn, zi, F, xq, xqn, xqs, nodes = w  # unpacked once: see flow
    p, pc, ctl, coef, exact, kind, rtol, atol, t_max, margin, tg, weight, record = su
    st, mode, t, nfev, nn, wabs = enter(x, w, su, k, nn)
    if st != OK:
        _back(x, z, xq)
        return st, t, nfev, h, nn, wabs
    h_first = -1.0
    rejected = False
    _px, g_prev, _de = guard_xq(xq, p, tg, step_height)
    fn_x = fn_xq(xq, p)  # Fn at the current state, carried from step to step
    while t < t_max:
        if t + h > t_max:  # no step past t_max: a heel strike after it is not one within the time allowed
            h = t_max - t
            if h < 1e-12:
                break
        elif h < 1e-12:
            _back(x, z, xq)
            return UNDERFLOW, t, nfev, h_first, nn, wabs
        err = flow(kind, z, h, K, zn, xqn, mode, p, pc, ctl, coef, rtol, atol)
        nfev += _NS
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
        xsw_new, g_new, _de = guard_xq(xqn, p, tg, step_height)
        hit = g_prev > 0.0 and g_new <= 0.0 and xsw_new > margin
        new_mode = bezier_piece(zn[Z_PHASE], ctl)
        if hit or new_mode != mode:
            guard_first, mode, t, ne, nn, dw = land_on_event(w, su, mode, new_mode, hit, k, t, h, g_prev, g_new,
                                                             step_height, nn)
            nfev += ne
            wabs += dw
            st = failure(z, K[0], fn_xq(xq, p))
            if guard_first or st != OK:
                _back(x, z, xq)
                return st, t, nfev, h_first, nn, wabs
            struck, g_prev, t, ne, nn, dw = strike_at_boundary(w, su, mode, k, t, g_prev, step_height, nn)
            if struck:
                nfev += ne
                wabs += dw
                _back(x, z, xq)
                return failure(z, K[0], fn_xq(xq, p)), t, nfev, h_first, nn, wabs
            fn_x = fn_xq(xq, p)
            h = max(h_next, 1e-3 * h)
            continue
        st, t, ne, nn, dw, fn_x = accept(x, z, zn, K, zs, F, zi, xq, xqn, xqs, nodes, p, pc, ctl, coef, exact,
                                         weight, record, mode, k, t, h, fn_x, nn)
        nfev += ne
        wabs += dw
        if st != OK:
            return st, t, nfev, h_first, nn, wabs
        g_prev = g_new
        h = h_next
    _back(x, z, xq)
    return NO_IMPACT, t, nfev, h_first, nn, wabs


@jit
def reset(x: Array, p: Array, W: Array, out: Array) -> bool:
    """The reset at heel strike: the impact and the leg swap at the pre-impact state ``x`` into ``out`` (layout
    ``IMPACT_*``, ``W`` a workspace of shape ``IMPACT_WORKSPACE``); whether the impact is valid (an upward
    vertical impulse on the new stance foot, the trailing foot leaving the ground)."""
    impact(x, p, W, out)
    return out[IMPACT_IMPULSE + 1] > 0.0 and out[IMPACT_FOOT_VELOCITY + 1] >= 0.0
