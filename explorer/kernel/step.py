"""One single-support phase of the walker, from a post-impact state to heel strike (or a failure): the flow by
DOP853 steps (:func:`step`'s loop, :mod:`.stages`), the event an accepted step brackets (:func:`to_event`, located on
the dense output, :mod:`.events`; a heel strike right at the phase boundary, :func:`strike_at_boundary`), the records
(:mod:`.nodes`). The reset (impact and leg swap) is the walk's (:func:`explorer.walker.reset`). The two event
functions are inlined into the loop (as separate compiled calls the step measured 2 % slower, within the noise).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import dop853 as dp
from ..generated.two_link_walker import CTL_PHASE_END, CTL_PHASE_START, NXQ, P_L
from .bezier import ESTRIN, bezier_piece, constraint
from .control import PLAN_STEPS, allowance, next_step, plan_accepted, trial_step
from .events import GUARD_EVENT, PHASE_EVENT, abs_work_dense, event_root, guard_xq, power_turns
from .jit import borrow, inline, jit
from .mechanics import fn_xq, rhs, single_support_coefficients, tan_slope, total_weight
from .nodes import record_inside, record_node
from .stages import NX, SNAP, Z_COUPLING, Z_WORK, dense_output, dp8_any, heun
from .status import FN_NEGATIVE, NO_IMPACT, NONFINITE, OK, failure

__all__ = ["FN_WATCH", "FN_SAMPLES", "GUARD_ROUNDING", "PLAN_STEPS", "step", "to_event", "strike_at_boundary"]

Array = NDArray[np.float64]

FN_WATCH = 0.1  # fraction of the weight below which Fn is also checked inside accepted steps
FN_SAMPLES = 6  # dense-output points per accepted step for that check
# a start whose guard is within this many leg lengths of zero (a few ulp of the height's terms, far below any
# offset an analysis applies: 1e-12 rad of q2 moves the foot by 3e-13 m at a 0.3 m step) is on the guard
GUARD_ROUNDING = 64.0 * 2.220446049250313e-16



@inline
def to_event(z: Array, zn: Array, zs: Array, zi: Array, K: Array, F: Array, xq: Array, xqn: Array, xqs: Array,
             t: float, h: float, k: int, mode: int, new_mode: int, hit: bool, g_prev: float, g_new: float, kind: int,
             exact: bool, p: Array, kp: Any, pc: Array, ctl: Array, coef: Array, tg: float, step_height: float,
             nodes: Array, nn: int, record: bool) -> tuple[bool, float, int, int, int, float]:
    """The event inside the accepted step ``[t, t + h]`` from ``z`` (``zn`` its end, ``K`` its stages): heel strike
    (``hit``: the guard went from ``g_prev > 0`` to ``g_new <= 0``) and/or the phase boundary (``new_mode`` is the
    end's Bezier piece), whichever comes first. Its ``th`` is found on the order-7 dense output, one exact DOP853 step
    of ``th h`` is taken, and its end is moved onto the event surface to second order (``z + delta f``, ``delta = -e
    / (de/dt)``); ``z``, ``K[0]`` and ``xq`` then hold the state at the event.

    Returns ``(heel strike first, the time to the event, the piece from there on, rhs evaluations, node count,
    int |u dq1| dt over it)``."""
    z, zn, zs, zi, K, F = borrow(z), borrow(zn), borrow(zs), borrow(zi), borrow(K), borrow(F)
    xq, xqn, xqs, p, pc, ctl, coef, nodes = borrow(xq), borrow(xqn), borrow(xqs), borrow(p), borrow(pc), borrow(ctl), \
        borrow(coef), borrow(nodes)
    NS = dp.N_STAGES
    work_only: bool = np.bool_(False)  # type: ignore[assignment]  # not the literal: dense_output compiled again
    dense_output(z, zn, h, K, F, mode, exact, p, kp, pc, ctl, coef, work_only)
    nfev = dp.N_STAGES_DENSE - NS - 1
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
        th_m = event_root(z, F, zi, PHASE_EVENT, q2b, mode, ctl, coef, p, tg, step_height, z[1] - q2b,
                          zn[1] - q2b)
    if hit:
        th_g = event_root(z, F, zi, GUARD_EVENT, q2b, mode, ctl, coef, p, tg, step_height, g_prev, g_new)
    guard_first = th_g <= th_m
    c = (th_g if guard_first else th_m) * h
    if record:
        nn = record_inside(nodes, nn, k, t, h, c / h, z, F, zi, K[NS + 1], xqs, mode, exact, p, pc, ctl, coef)
        nfev += 3
    dp8_any(kind, z, c, K, zn, xqn, mode, p, kp, pc, ctl, coef)
    nfev += NS
    f = K[NS]
    if guard_first:  # e = height - step_height, de/dt = vy + vx tan(gamma)
        _px, e, de = guard_xq(xqn, p, tg, step_height)
    else:
        e, de = zn[1] - q2b, f[1]
    delta = -e / de if de != 0.0 else 0.0
    for i in range(NX):
        zn[i] += delta * f[i]
    c += delta
    if power_turns(K):
        wabs = abs_work_dense(z, F, c / h, zn[4])
    else:
        wabs = abs(zn[4] - z[4])
    for i in range(NX):
        z[i] = zn[i]
    if not guard_first:
        mode = next_mode
    rhs(z, mode, exact, p, pc, ctl, coef, K[0], xq)
    nfev += 1
    if record:
        nn = record_node(nodes, nn, k, t + c, xq, z, K[0])
    return guard_first, c, mode, nfev, nn, wabs


@inline
def strike_at_boundary(z: Array, K: Array, zs: Array, xq: Array, xqs: Array, t: float, k: int, mode: int,
                       exact: bool, g_prev: float, p: Array, pc: Array, ctl: Array, coef: Array, tg: float,
                       step_height: float, margin: float, nodes: Array, nn: int,
                       record: bool) -> tuple[bool, float, int, int, float, float]:
    """Heel strike right at the phase boundary just reached (``z``, ``K[0]``, ``xq`` at it; a nominal step strikes
    at tau = 1, so the two events are ~1e-12 s apart and their order is decided by rounding): a guard already crossed
    there, or within SNAP ahead, ends the walking step (Heun to the guard's linear estimate, then the projection).

    Returns ``(the step ends here, the time then, rhs evaluations, node count, int |u dq1| dt, the guard at the
    boundary)``."""
    z, K, zs, xq, xqs = borrow(z), borrow(K), borrow(zs), borrow(xq), borrow(xqs)
    p, pc, ctl, coef, nodes = borrow(p), borrow(pc), borrow(ctl), borrow(coef), borrow(nodes)
    px_b, g_b, de = guard_xq(xq, p, tg, step_height)
    if not (g_prev > 0.0 and px_b > margin and (g_b <= 0.0 or (de < 0.0 and -g_b / de <= SNAP))):
        return False, t, 0, nn, 0.0, g_b
    nfev = 0
    wabs = 0.0
    dt = -g_b / de if de < 0.0 else 0.0
    if dt > 0.0:
        wabs += heun(z, dt, K, zs, xqs, mode, exact, p, pc, ctl, coef)
        t += dt
        rhs(z, mode, exact, p, pc, ctl, coef, K[0], xq)
        nfev += 2
    _px, e_b, de = guard_xq(xq, p, tg, step_height)
    delta = -e_b / de if de != 0.0 else 0.0
    for i in range(NX):
        z[i] += delta * K[0, i]
    t += delta
    rhs(z, mode, exact, p, pc, ctl, coef, K[0], xq)
    nfev += 1
    if record:
        nn = record_node(nodes, nn, k, t, xq, z, K[0])
    return True, t, nfev, nn, wabs, g_b


@inline
def _back(x: Array, z: Array, xq: Array) -> None:
    """The original coordinates into ``x`` (state from ``xq``, integrals from ``z``)."""
    for i in range(4):
        x[i] = xq[i]
    x[Z_WORK] = z[Z_WORK]
    x[Z_COUPLING] = z[Z_COUPLING]


@jit
def step(x: Array, z: Array, K: Array, zs: Array, zn: Array, zi: Array, F: Array, xq: Array, xqn: Array,
          xqs: Array, p: Array, pc: Array, ctl: Array, coef: Array, exact: bool, rtol: float, atol: float,
          t_max: float, step_height: float, margin: float, h: float, k: int, nodes: Array, nn: int,
          record: bool, plan: Array) -> tuple[int, float, int, float, int, float]:
    """Integrate one single-support phase from ``x`` (6 components, integrals zeroed) to heel strike.

    DOP853 steps (:mod:`explorer.dop853`) in the output coordinates ``z = [y, q2, dy, dq2, E, J]`` (:func:`.field`),
    error norm over ``z[:4]``: on and near the zero-dynamics manifold ``y`` is small and smooth, and the rough part
    of the motion (the Bezier's high-order terms in ``q1(t)``) is exact, so the steps are longer than in ``q``.
    ``xq`` holds the current state in the original coordinates (with the sines and cosines its field evaluation
    computed: the guard and ``Fn`` at accepted steps need no trigonometric call), ``xqn`` the trial step's end,
    ``xqs`` is scratch.

    Two kinds of event end a step early: heel strike, and the phase ``tau`` leaving or entering ``[0, 1]``, where
    the constraint's second derivative jumps (its C1 linear extension; ``y`` and ``dy`` are continuous there): the
    right-hand side keeps the Bezier piece fixed over a step (:func:`.bezier_piece`), so every step integrates a smooth
    field. An accepted step whose end is past an event gets the order-7 dense output (3 more evaluations); the
    event's ``th`` is found on it, one exact DOP853 step of ``th h`` is taken from the step's start, and the end
    state is moved onto the event surface to second order (``z + delta f``, ``delta = -e / (de/dt)``, with ``delta``
    of the order of the tolerance).

    ``plan`` carries step sizes from one walking step to the next: ``plan[0]`` is a count, ``plan[1:]`` the sizes of
    the accepted trial steps of the previous walking step (before any event shortened them), which this one proposes
    in turn until a trial is rejected (then the controller's sizes, :mod:`.control`); it records its own in their
    place. On a limit cycle the next walking step so takes the same accepted steps without the rejections.

    On return ``x`` holds the pre-impact state (or the failing state). Returns ``(status, t, rhs
    evaluations, first accepted step size, node count, int |u dq1| dt)``.
    """
    x, z, K, zs, zn, zi, F = borrow(x), borrow(z), borrow(K), borrow(zs), borrow(zn), borrow(zi), borrow(F)
    xq, xqn, xqs, plan = borrow(xq), borrow(xqn), borrow(xqs), borrow(plan)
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
    st = failure(z, K[0], fn_xq(xq, p))
    if record:
        nn = record_node(nodes, nn, k, t, xq, z, K[0])
    if st != OK:
        _back(x, z, xq)
        return st, t, nfev, h, nn, 0.0
    h_first = -1.0
    wabs = 0.0
    rejected = False
    h_last = -1.0  # the last accepted step (none yet) and its error: what it allows (.control), when needed
    err_last = 0.0
    NS = dp.N_STAGES
    tg = tan_slope(p)
    weight = total_weight(p)
    kp = single_support_coefficients(p)  # the field's parameter-only values, once a walking step
    estrin = coef.shape[0] == 3 * ESTRIN + 4
    exact = exact and estrin  # the stage loop of any degree is the general one: _rhs (dense stages, nodes) too
    kind = (2 if exact else 1) if estrin else 0
    if mode != 0:  # a start just outside [0, 1] (a fixed point starts at tau ~ -1e-12): snap to the boundary
        dt = ((ctl[CTL_PHASE_START] if mode < 0 else ctl[CTL_PHASE_END]) - z[1]) / z[3]
        if 0.0 < dt <= SNAP:
            wabs += heun(z, dt, K, zs, xqs, mode, exact, p, pc, ctl, coef)
            t += dt
            mode = np.int64(0)  # type: ignore[assignment]  # not the literal 0: rhs would be compiled again for it
            rhs(z, mode, exact, p, pc, ctl, coef, K[0], xq)
            nfev += 2
            if record:
                nn = record_node(nodes, nn, k, t, xq, z, K[0])
            st = failure(z, K[0], fn_xq(xq, p))
            if st != OK:
                _back(x, z, xq)
                return st, t, nfev, h, nn, wabs
    px0, g_prev, de0 = guard_xq(xq, p, tg, step_height)
    if px0 > margin and de0 < 0.0 and abs(g_prev) <= GUARD_ROUNDING * p[P_L]:
        # a start on the guard (a pre-impact state: its height within rounding of the foothold's), the foot ahead
        # and descending, is a heel strike at once, on whichever side of zero the rounding put its height (the
        # crossing rule below needs g > 0 before the step, so it would integrate on below the ground)
        _back(x, z, xq)
        return OK, t, nfev, h_first, nn, wabs
    fn_x = fn_xq(xq, p)  # Fn at the current state, carried from step to step
    n_plan = int(plan[0])  # the previous walking step's accepted trial sizes, replayed until a rejection (then 0)
    n_acc = 0
    while t < t_max:
        h, st = trial_step(plan, n_plan, n_acc, h, t, t_max)
        if st != OK:
            _back(x, z, xq)
            return st, t, nfev, h_first, nn, wabs
        dp8_any(kind, z, h, K, zn, xqn, mode, p, kp, pc, ctl, coef)
        nfev += NS
        err = dp.error_norm(z, zn, h, K, rtol, atol, 4)
        if not np.isfinite(err):
            if h_first < 0.0:  # a non-finite trial step: retry smaller, then give up
                h *= 0.2
                rejected = True
                n_plan = 0
                continue
            for i in range(NX):
                z[i] = zn[i]
            _back(x, z, xqn)
            return NONFINITE, t + h, nfev, h_first, nn, wabs
        if err > 1.0:
            h *= dp.step_factor(err, True)
            rejected = True
            n_plan = 0
            continue
        if h_first < 0.0:
            h_first = h
        n_acc = plan_accepted(plan, n_acc, h)
        if n_acc < n_plan:  # the next trial is the plan's: the control's step would not be read
            h_next = h
        else:
            h_next, _allow = next_step(h, err, rejected, allowance(h_last, err_last) if h_last > 0.0 else np.inf)
        h_last = h
        err_last = err
        rejected = False
        xsw_new, g_new, _de = guard_xq(xqn, p, tg, step_height)
        hit = g_prev > 0.0 and g_new <= 0.0 and xsw_new > margin
        new_mode = bezier_piece(zn[1], ctl)
        if hit or new_mode != mode:  # the event: first of heel strike and the phase boundary, on the dense output
            guard_first, c, mode, ne, nn, dw = to_event(z, zn, zs, zi, K, F, xq, xqn, xqs, t, h, k, mode, new_mode,
                                                        hit, g_prev, g_new, kind, exact, p, kp, pc, ctl, coef,
                                                        tg, step_height, nodes, nn, record)
            nfev += ne
            wabs += dw
            t += c
            st = failure(z, K[0], fn_xq(xq, p))
            if guard_first or st != OK:
                _back(x, z, xq)
                return st, t, nfev, h_first, nn, wabs
            ended, t, ne, nn, dw, g_prev = strike_at_boundary(z, K, zs, xq, xqs, t, k, mode, exact, g_prev, p, pc,
                                                              ctl, coef, tg, step_height, margin, nodes, nn, record)
            nfev += ne
            wabs += dw
            if ended:
                _back(x, z, xq)
                return failure(z, K[0], fn_xq(xq, p)), t, nfev, h_first, nn, wabs
            fn_x = fn_xq(xq, p)
            h = max(h_next, 1e-3 * h)
            continue
        sign_change = power_turns(K)
        # a brief negative normal force between two accepted steps (near mid-stance) is looked for on
        # the dense output whenever Fn at either end is below FN_WATCH of the weight
        fn_new = fn_xq(xqn, p)
        fn_low = min(fn_x, fn_new) < FN_WATCH * weight
        if record or sign_change or fn_low:
            dense_output(z, zn, h, K, F, mode, exact, p, kp, pc, ctl, coef, not (record or fn_low))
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
            nn = record_inside(nodes, nn, k, t, h, 1.0, z, F, zi, K[NS + 1], xqs, mode, exact, p, pc, ctl, coef)
            nfev += 3
        if sign_change:
            wabs += abs_work_dense(z, F, 1.0, zn[4])
        else:
            wabs += abs(zn[4] - z[4])
        t += h
        for i in range(NX):
            z[i] = zn[i]
            K[0, i] = K[NS, i]
        for i in range(NXQ):
            xq[i] = xqn[i]
        if record:
            nn = record_node(nodes, nn, k, t, xq, z, K[0])
        st = failure(z, K[0], fn_new)
        if st != OK:
            _back(x, z, xq)
            return st, t, nfev, h_first, nn, wabs
        fn_x = fn_new
        g_prev = g_new
        h = h_next
    _back(x, z, xq)
    return NO_IMPACT, t, nfev, h_first, nn, wabs
