"""The compiled n-DOF walker (three-link, five-link): the closed-loop field, one single-support phase by DOP853 with
heel strike located on the dense output, and the walk (steps and impacts) with every failure and its reason.

Integrated state ``z`` (``2 n + 2``): the output coordinates (:func:`to_x`: the outputs ``y_i`` where ``q`` has the
actuated coordinates, the phase ``theta`` where it has the unactuated one, their rates likewise), ``E = int u . dq_a
dt`` (signed actuator work) and ``A = int sum_i |u_i dq_(a_i)| dt`` (its absolute value, the SCOT numerator); the
error norm is over the first ``2 n`` only. The Bezier piece (polynomial inside ``tau in [0, 1]``, C1 linear extension
outside) is held over each integration step; the phase crossing ``tau = 0`` or ``1`` is an event. Heel strike: the
swing foot's height minus the step height crosses zero from above with the foot ahead of the stance foot by
``margin``; the crossing is found on the step's order-7 dense output (Illinois regula falsi), reached by one DOP853
step from the accepted step's start and projected onto the guard to second order. Failure checks at every accepted
step: non-finite state, the phase rate ``c . dq <= 0`` (fell back), ``|theta| > pi/2``, the hip below ``hip_min``,
the normal force ``Fn < 0``, the swing foot below the ground (the lower of the stance foot's and the previous
foothold's levels) behind the margin when ``scuff`` (the five-link's knees lift it), no heel strike before
``t_max``; after the impact, an invalid impact (vertical impulse <= 0 or the trailing foot's post-impact vertical
velocity < 0).

Layouts: controller settings ``CTL_*`` (:mod:`.decoupling`), per-step records ``REC_*``, nodes ``NODE_*`` below.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import dop853 as dp
from ..generated import five_link_walker as g5
from ..generated import three_link_walker as g3
from . import status as ks
from .control import PLAN_STEPS, plan_accepted, trial_step
from .decoupling import (
    CTL_KD,
    CTL_KP,
    CTL_PHASE_END,
    CTL_PHASE_START,
    control,
    exact_accelerations,
    exact_state,
    from_x,
    phase_piece,
    state_of,
    to_x,
)
from .events import GUARD_EVENT, PHASE_EVENT, illinois_root
from .jit import borrow, inline, jit
from .model_kernels import (
    FIVE_LINK_ACTUATED,
    FIVE_LINK_N,
    THREE_LINK,
    THREE_LINK_ACTUATED,
    THREE_LINK_N,
    ground_reaction,
    impact,
    landmarks,
    mass_solve,
    phase_index,
    single_support,
    support_five_link,
    support_three_link,
    swing_foot,
    trig,
)

__all__ = ["PLAN_STEPS", "SWING_SCUFF", "SCUFF_DEPTH", "REC_DURATION", "REC_LENGTH", "REC_WORK", "REC_ABS_WORK",
           "REC_FOOT_X", "REC_FOOT_Y", "REC_X", "rec_width", "NODE_STEP", "NODE_T", "NODE_X", "node_width", "field",
           "field_inline", "step", "walk", "Workspace"]

Array = NDArray[np.float64]

SWING_SCUFF = 10  # a status beyond kernel.status's: the swing foot went below the ground before the step's end
SCUFF_DEPTH = 1e-4  # m: how far below the ground the swing foot may graze (an optimised gait's clearance constraint
# holds at its collocation nodes; the optimised five-link gait dips 12 um between them one step after its x_plus)

# per completed step: duration, length (swing foot x at heel strike), signed and absolute work, the foot's
# position; then the start (post-impact), pre-impact and post-impact (relabelled) states, 2n columns each
REC_DURATION, REC_LENGTH, REC_WORK, REC_ABS_WORK, REC_FOOT_X, REC_FOOT_Y = range(6)
REC_X = 6


def rec_width(n: int) -> int:
    return REC_X + 6 * n


# per recorded node: the step, the time since it began, the state [q, dq] and its derivative [dq, ddq]
NODE_STEP, NODE_T, NODE_X = 0, 1, 2


def node_width(n: int) -> int:
    return NODE_X + 4 * n


class Workspace:
    """The scratch arrays of one walk (allocated once in Python, passed to :func:`walk`)."""

    def __init__(self, n: int, m: int, n_points: int) -> None:
        nz = 2 * n + 2
        self.K = np.zeros((dp.N_STAGES_DENSE, nz))
        self.F = np.zeros((7, nz))
        self.Z = np.zeros((5, nz))  # z, zn, zs, zi, spare
        self.T = np.zeros(2 * n)
        self.mr = np.zeros(n * (n + 1) // 2 + n + 1)
        self.A = np.zeros((n, n + 2 + m))
        self.D = np.zeros((m, m + 1))
        self.Y = np.zeros((4, m))
        self.u = np.zeros(m)
        self.X = np.zeros(3 * n)  # [q, dq, ddq] from the output coordinates
        self.s5 = np.zeros(8)
        self.imp_a = np.zeros((n + 2) * (n + 2) + 2 * (n + 2))
        self.imp_W = np.zeros((n + 4, n + 5))
        self.imp_out = np.zeros(2 * n + 4)
        self.pts = np.zeros(2 * n_points)


@inline
def field_inline(model: int, z: Array, mode: int, p: Array, pc: Array, same: bool, exact: bool, ctl: Array,
                 cvec: Array, act: Array, coef: Array, T: Array, mr: Array, A: Array, D: Array, Y: Array,
                 u: Array, xw: Array, out: Array) -> None:
    """The closed-loop field at the output coordinates ``z`` (:func:`to_x`) into ``out`` (``[dy, dtheta, ddy,
    ddtheta, u . dq_a, sum |u_i dq_(a_i)|]`` in ``z``'s order), the state ``[q, dq, ddq]`` into ``xw``.

    ``exact`` (controller on, its model the plant's, no torque limit): ``ddy = -Kp y - Kd dy`` and ``ddtheta`` from the
    unactuated row of the plant's dynamics (:func:`exact_state`, :func:`exact_accelerations`; ``A[0]`` scratch, ``Y``
    and ``T`` not written). Otherwise the input from the controller's
    model ``pc`` (:func:`~.decoupling.control`), the accelerations from the plant ``p`` (the same factorisation when
    ``same``), ``ddy = ddq_a - s h' ddtheta - s^2 h'' dtheta^2``."""
    n = cvec.shape[0]
    m = act.shape[0]
    ph = phase_index(model)
    dq = xw[n:2 * n]
    if exact:
        # the model's size, phase and actuated coordinates as constants (the loops unroll), M and r as the
        # generated function's tuple (no arrays in between)
        if model == THREE_LINK:
            dth = exact_state(z, THREE_LINK_N, g3.PHASE, THREE_LINK_ACTUATED, mode, cvec, coef, ctl, xw, A[0])
            ddth = exact_accelerations(THREE_LINK_N, g3.PHASE, THREE_LINK_ACTUATED, support_three_link(xw, p), xw,
                                       A[0], u)
        else:
            dth = exact_state(z, FIVE_LINK_N, g5.PHASE, FIVE_LINK_ACTUATED, mode, cvec, coef, ctl, xw, A[0])
            ddth = exact_accelerations(FIVE_LINK_N, g5.PHASE, FIVE_LINK_ACTUATED, support_five_link(xw, p), xw,
                                       A[0], u)
        for i in range(m):
            out[n + act[i]] = -ctl[CTL_KP] * z[act[i]] - ctl[CTL_KD] * z[n + act[i]]
    else:
        dth = to_x(z, n, ph, mode, cvec, act, coef, ctl, Y, xw)
        ddq = xw[2 * n:3 * n]
        trig(xw[:n], n, T)
        single_support(model, T, dq, pc, mr)
        mass_solve(model, mr, A)  # M^-1 [r, B] of the controller's model (the generated unrolled Cholesky solve)
        control(model, n, cvec, act, Y, dth, ctl, A, D, u)
        if not same:
            single_support(model, T, dq, p, mr)
            mass_solve(model, mr, A)  # M^-1 [r, B] of the plant
        ddth = 0.0
        for i in range(n):
            acc = A[i, n]
            for j in range(m):
                acc += A[i, n + 1 + j] * u[j]
            ddq[i] = acc
            ddth += cvec[i] * acc
        for i in range(m):
            out[n + act[i]] = ddq[act[i]] - Y[2, i] * ddth - Y[3, i] * dth * dth
    out[n + ph] = ddth
    pw = 0.0
    pa = 0.0
    for i in range(n):
        out[i] = z[n + i]
    for j in range(m):
        e = u[j] * dq[act[j]]
        pw += e
        pa += abs(e)
    out[2 * n] = pw
    out[2 * n + 1] = pa


@jit
def field(model: int, z: Array, mode: int, p: Array, pc: Array, same: bool, exact: bool, ctl: Array, cvec: Array,
          act: Array, coef: Array, T: Array, mr: Array, A: Array, D: Array, Y: Array, u: Array, xw: Array,
          out: Array) -> None:
    """:func:`field_inline`, compiled on its own (for the calls outside the stage loop)."""
    field_inline(model, z, mode, p, pc, same, exact, ctl, cvec, act, coef, T, mr, A, D, Y, u, xw, out)


_NZ_START, _NZ_COL, _NZ_VAL = dp.NZ_START, dp.NZ_COL, dp.NZ_VAL  # module-level: frozen into the code


@inline
def _stage_input(z: Array, h: float, K: Array, s: int, out: Array, nz: int) -> None:
    """``out = z + h sum_(j < s) A[s, j] K[j]`` (:func:`explorer.dop853.stage_input`), inlined into the stage loop with
    one accumulator per component (``s = N_STAGES``: the eighth-order solution, :func:`explorer.dop853.advance`)."""
    for i in range(nz):
        acc = z[i]
        for e in range(_NZ_START[s], _NZ_START[s + 1]):
            acc += h * _NZ_VAL[e] * K[_NZ_COL[e], i]
        out[i] = acc


@jit
def _guard(model: int, x: Array, n: int, p: Array, T: Array, s5: Array,
           step_height: float) -> tuple[float, float, float]:
    """``(swing foot x, height - step_height, d height/dt)`` at the state ``x`` (``[q, dq, ...]``)."""
    z = x
    trig(z[:n], n, T)
    swing_foot(model, T, z[n:2 * n], p, s5)
    return s5[0], s5[4] - step_height, s5[3]


@jit
def _checks(model: int, z: Array, f: Array, p: Array, cvec: Array, T: Array, s5: Array, hip_y: float,
            hip_min: float) -> int:
    """Failure status at an accepted state ``z`` with field ``f`` (``T`` holds its sines and cosines)."""
    n = cvec.shape[0]
    for i in range(2 * n):
        if not np.isfinite(z[i]) or not np.isfinite(f[i]):
            return ks.NONFINITE
    th = 0.0
    dth = 0.0
    for k in range(n):
        th += cvec[k] * z[k]
        dth += cvec[k] * z[n + k]
    if dth <= 0.0:
        return ks.FELL_BACK
    if abs(th) > 0.5 * np.pi:
        return ks.Q2_RANGE
    if hip_y < hip_min:
        return ks.HIP_LOW
    ground_reaction(model, T, z[n:2 * n], f[n:2 * n], p, s5)
    if s5[1] < 0.0:
        return ks.FN_NEGATIVE
    return ks.OK


@inline
def _event(zi: Array, args: Any) -> float:
    """:func:`_root`'s event at the dense output ``zi``: the guard or the phase boundary ``theta = thb``
    (``which``)."""
    which, model, thb, ph, p, step_height, T, s5, cvec, act, mode, coef, ctl, Y, xw = args
    if which == GUARD_EVENT:
        n = cvec.shape[0]
        return _guard_z(model, zi, n, ph, mode, cvec, act, coef, ctl, Y, xw, p, T, s5, step_height)[1]
    return zi[ph] - thb


@jit
def _root(model: int, z: Array, F: Array, zi: Array, which: np.int64, thb: float, p: Array, T: Array, s5: Array,
          step_height: float, e0: float, e1: float, ph: int, mode: int, cvec: Array, act: Array, coef: Array,
          ctl: Array, Y: Array, xw: Array) -> float:
    """Root ``th`` in ``(0, 1]`` of an event on the dense output ``F`` (:func:`~.events.illinois_root` from the
    values ``e0``, ``e1`` at the ends, of opposite signs): ``which`` :data:`~.events.GUARD_EVENT` the guard,
    :data:`~.events.PHASE_EVENT` the phase boundary ``theta = thb``."""
    return illinois_root(_event, (which, model, thb, ph, p, step_height, T, s5, cvec, act, mode, coef, ctl, Y, xw),
                         z, F, zi, e0, e1)


@jit
def _guard_z(model: int, z: Array, n: int, ph: int, mode: int, cvec: Array, act: Array, coef: Array, ctl: Array,
             Y: Array, xw: Array, p: Array, T: Array, s5: Array, step_height: float) -> tuple[float, float, float]:
    """:func:`_guard` at the output coordinates ``z`` on the piece ``mode``."""
    to_x(z, n, ph, mode, cvec, act, coef, ctl, Y, xw)
    return _guard(model, xw, n, p, T, s5, step_height)


@jit
def _back(x: Array, z: Array, f: Array, n: int, ph: int, mode: int, cvec: Array, act: Array, coef: Array,
          ctl: Array, Y: Array, xw: Array) -> None:
    """The state ``[q, dq]`` and the integrals of the output coordinates ``z`` into ``x`` (``xw`` as
    :func:`state_of`)."""
    state_of(z, f, n, ph, mode, cvec, act, coef, ctl, Y, xw)
    for i in range(2 * n):
        x[i] = xw[i]
    x[2 * n] = z[2 * n]
    x[2 * n + 1] = z[2 * n + 1]


@jit
def _hip_height(model: int, p: Array, T: Array, pts: Array, hip_row: int) -> float:
    """The hip's height above the stance foot (landmark column ``hip_row`` of the generated points; ``T`` holds the
    state's sines and cosines)."""
    landmarks(model, T, p, pts)
    return pts[hip_row]


@jit
def step(model: int, x: Array, p: Array, pc: Array, same: bool, exact: bool, ctl: Array, cvec: Array,
         act: Array, coef: Array, K: Array, F: Array, Z: Array, T: Array, mr: Array, A: Array, D: Array, Y: Array,
         u: Array, xw: Array, s5: Array, pts: Array, rtol: float, atol: float, t_max: float, step_height: float,
         prev_height: float, margin: float, hip_min: float, hip_row: int, scuff: bool, h: float, k: int, nodes: Array,
         nn: int, record: bool, plan: Array) -> tuple[int, float, int, float, int]:
    """One single-support phase from ``x`` (``[q, dq, E, A]``, the integrals zeroed) to heel strike; on return ``x``
    holds the pre-impact (or failing) state. Returns ``(status, t, rhs evaluations, last step size, node count)``.
    ``step_height``: the landing point's height over the stance foot; ``prev_height``: the stance foot's over the
    previous foothold (the ground behind the stance foot, where the swing foot starts, for the scuff check).

    Integrated in the output coordinates (:func:`to_x`; error norm over ``[y, theta, dy, dtheta]``): on and near the
    zero-dynamics manifold ``y`` is small and smooth and the Bezier's high-order terms of ``q_a(t)`` are exact, so
    the steps are longer than in ``q``. ``xw`` holds ``[q, dq, ddq]`` of the last conversion.

    ``plan`` carries step sizes from one walking step to the next (as the two-link walker's,
    :func:`explorer.kernel.step.step`): ``plan[0]`` is a count, ``plan[1:]`` the sizes of the previous walking step's
    accepted trial steps (before an event shortened them), which this one proposes in turn until a trial is rejected
    (then the step-size control's sizes); it records its own in their place. On a limit cycle the walking steps after
    a walk's first two (:func:`walk` drops the first's plan) so take the same accepted steps without the rejected
    trials."""
    x, K, F, Z, T, mr, A, D, Y, u, s5 = (borrow(x), borrow(K), borrow(F), borrow(Z), borrow(T), borrow(mr), borrow(A),
                                        borrow(D), borrow(Y), borrow(u), borrow(s5))
    pts, xw, plan = borrow(pts), borrow(xw), borrow(plan)
    p, pc, ctl, cvec, act, coef, nodes = borrow(p), borrow(pc), borrow(ctl), borrow(cvec), borrow(act), \
        borrow(coef), borrow(nodes)
    n = cvec.shape[0]
    nz = 2 * n + 2
    ph = phase_index(model)
    z = Z[0]
    zn = Z[1]
    zs = Z[2]
    zi = Z[3]
    xf = xw[n:3 * n]  # [dq, ddq]: the field in the original coordinates
    t = 0.0
    mode = from_x(x, n, ph, cvec, act, coef, ctl, Y, z)
    field(model, z, mode, p, pc, same, exact, ctl, cvec, act, coef, T, mr, A, D, Y, u, xw, K[0])
    nfev = 1
    trig(xw[:n], n, T)
    st = _checks(model, xw, xf, p, cvec, T, s5, _hip_height(model, p, T, pts, hip_row), hip_min)
    if record:
        nn = _node(nodes, nn, k, t, xw, xf, n)
    if st != ks.OK:
        _back(x, z, K[0], n, ph, mode, cvec, act, coef, ctl, Y, xw)
        return st, t, nfev, h, nn
    _px, g_prev, _de = _guard(model, xw, n, p, T, s5, step_height)
    NS = dp.N_STAGES
    rejected = False
    n_plan = int(plan[0])  # the previous walking step's accepted trial sizes, replayed until a rejection (then 0)
    n_acc = 0
    while t < t_max:
        h, st = trial_step(plan, n_plan, n_acc, h, t, t_max)
        if st != ks.OK:
            _back(x, z, K[0], n, ph, mode, cvec, act, coef, ctl, Y, xw)
            return st, t, nfev, h, nn
        for s in range(1, NS + 1):
            # the last stage's input is the eighth-order solution zn: one inlined field serves all the stages (a
            # second inlined copy for the last stage was as much code again to compile)
            zo = zn if s == NS else zs
            _stage_input(z, h, K, s, zo, nz)
            field_inline(model, zo, mode, p, pc, same, exact, ctl, cvec, act, coef, T, mr, A, D, Y, u, xw, K[s])
        nfev += NS
        err = dp.error_norm(z, zn, h, K, rtol, atol, 2 * n)
        if not np.isfinite(err):
            h *= 0.2
            rejected = True
            n_plan = 0
            continue
        if err > 1.0:
            h *= dp.step_factor(err, True)
            rejected = True
            n_plan = 0
            continue
        n_acc = plan_accepted(plan, n_acc, h)
        h_next = h * dp.step_factor(err, rejected)
        rejected = False
        xsw, g_new, _de = _guard(model, xw, n, p, T, s5, step_height)  # xw: the state at zn (the last stage's)
        hit = g_prev > 0.0 and g_new <= 0.0 and xsw > margin
        new_mode = phase_piece(zn[ph], ctl)
        if hit or new_mode != mode:
            # an event inside [t, t + h] (heel strike, or the phase leaving or entering [0, 1], where the
            # constraint's second derivative jumps): dense output, the first root, one exact step to it, the
            # projection on its surface; a phase boundary switches the piece and the flow goes on
            for s in range(NS + 1, dp.N_STAGES_DENSE):
                dp.stage_input(z, h, K, s, zs)
                field(model, zs, mode, p, pc, same, exact, ctl, cvec, act, coef, T, mr, A, D, Y, u, xw, K[s])
            nfev += dp.N_STAGES_DENSE - NS - 1
            dp.dense_coefficients(z, zn, h, K, F)
            th_g = 2.0
            th_m = 2.0
            next_mode = mode
            thb = 0.0
            if new_mode != mode:
                next_mode = new_mode if mode == 0 else 0
                thb = ctl[CTL_PHASE_END] if mode + next_mode > 0 else ctl[CTL_PHASE_START]
                th_m = _root(model, z, F, zi, PHASE_EVENT, thb, p, T, s5, step_height, z[ph] - thb,
                             zn[ph] - thb, ph, mode, cvec, act, coef, ctl, Y, xw)
            if hit:
                th_g = _root(model, z, F, zi, GUARD_EVENT, thb, p, T, s5, step_height, g_prev, g_new, ph,
                             mode, cvec, act, coef, ctl, Y, xw)
            guard_first = hit and th_g <= th_m
            hc = (th_g if guard_first else th_m) * h
            for s in range(1, NS):
                dp.stage_input(z, hc, K, s, zs)
                field(model, zs, mode, p, pc, same, exact, ctl, cvec, act, coef, T, mr, A, D, Y, u, xw, K[s])
            dp.advance(z, hc, K, zn)
            field(model, zn, mode, p, pc, same, exact, ctl, cvec, act, coef, T, mr, A, D, Y, u, xw, K[NS])
            nfev += NS
            if guard_first:
                _x, e, de = _guard(model, xw, n, p, T, s5, step_height)
            else:
                e = zn[ph] - thb
                de = K[NS, ph]
            delta = -e / de if de != 0.0 else 0.0
            for i in range(nz):
                zn[i] += delta * K[NS, i]
            t += hc + delta
            g_bound = -1.0
            if hit and not guard_first:
                # heel strike at the phase boundary (an optimised gait strikes at theta_end): the two roots agree
                # to the root finder's tolerance and the guard may already be <= 0 on the boundary, where the next
                # step could not see it cross; then this is the heel strike, projected onto the guard
                xb, e, de = _guard_z(model, zn, n, ph, mode, cvec, act, coef, ctl, Y, xw, p, T, s5, step_height)
                if e <= 0.0 and xb > margin:
                    guard_first = True
                    delta = -e / de if de != 0.0 else 0.0
                    for i in range(nz):
                        zn[i] += delta * K[NS, i]
                    t += delta
                else:  # the guard seen above zero here stays the one the next step's crossing is looked for from
                    # (recomputed on the next piece it may round to <= 0, and no crossing would be seen)
                    g_bound = e
            if not guard_first:
                mode = next_mode
            field(model, zn, mode, p, pc, same, exact, ctl, cvec, act, coef, T, mr, A, D, Y, u, xw, K[0])
            nfev += 1
            for i in range(nz):
                z[i] = zn[i]
            _back(x, z, K[0], n, ph, mode, cvec, act, coef, ctl, Y, xw)
            if record:
                nn = _node(nodes, nn, k, t, xw, xf, n)
            trig(xw[:n], n, T)
            st = _checks(model, xw, xf, p, cvec, T, s5, _hip_height(model, p, T, pts, hip_row), hip_min)
            if guard_first or st != ks.OK:
                return st, t, nfev, h, nn
            xsw, g_prev, _de = _guard(model, xw, n, p, T, s5, step_height)
            if g_bound > 0.0:
                g_prev = g_bound
            h = max(h_next, 1e-3 * h)
            continue
        if record:  # a node mid-step too, from the dense output (the steps in the output coordinates are long)
            for s in range(NS + 1, dp.N_STAGES_DENSE):
                dp.stage_input(z, h, K, s, zs)
                field(model, zs, mode, p, pc, same, exact, ctl, cvec, act, coef, T, mr, A, D, Y, u, xw, K[s])
            dp.dense_coefficients(z, zn, h, K, F)
            dp.dense_eval(z, F, 0.5, zi)
            field(model, zi, mode, p, pc, same, exact, ctl, cvec, act, coef, T, mr, A, D, Y, u, xw, K[NS + 1])
            nfev += dp.N_STAGES_DENSE - NS
            nn = _node(nodes, nn, k, t + 0.5 * h, xw, xf, n)
        t += h
        for i in range(nz):
            z[i] = zn[i]
            K[0, i] = K[NS, i]
        if record:
            state_of(z, K[0], n, ph, mode, cvec, act, coef, ctl, Y, xw)
            nn = _node(nodes, nn, k, t, xw, xf, n)
            if nn < 0:
                _back(x, z, K[0], n, ph, mode, cvec, act, coef, ctl, Y, xw)
                return ks.NODES_FULL, t, nfev, h, 0
            trig(xw[:n], n, T)  # the mid-step node's field moved xw (and T)
        # else T holds the sines and cosines of xw (the state at zn) from the guard above
        st = _checks(model, xw, xf, p, cvec, T, s5, _hip_height(model, p, T, pts, hip_row), hip_min)
        # behind the stance foot the ground is the stance foot's level or, after a step up, the previous foothold's
        # (prev_height below it), whichever is lower (where the edge between them lies is not modelled)
        if st == ks.OK and scuff and g_new + step_height - min(0.0, -prev_height) < -SCUFF_DEPTH and xsw <= margin:
            st = SWING_SCUFF
        if st != ks.OK:
            _back(x, z, K[0], n, ph, mode, cvec, act, coef, ctl, Y, xw)
            return st, t, nfev, h, nn
        g_prev = g_new
        h = h_next
    _back(x, z, K[0], n, ph, mode, cvec, act, coef, ctl, Y, xw)
    return ks.NO_IMPACT, t, nfev, h, nn


@jit
def _node(nodes: Array, nn: int, k: int, t: float, z: Array, f: Array, n: int) -> int:
    """Record a node (``NODE_*`` layout); -1 when the buffer is full."""
    if nn < 0 or nn >= nodes.shape[0]:
        return -1
    nodes[nn, NODE_STEP] = k
    nodes[nn, NODE_T] = t
    for i in range(2 * n):
        nodes[nn, NODE_X + i] = z[i]
        nodes[nn, NODE_X + 2 * n + i] = f[i]
    return nn + 1


@jit
def walk(model: int, x0: Array, steps: int, p: Array, pc: Array, same: bool, exact: bool, ctl: Array, cvec: Array,
         act: Array, coef: Array, terrain: Array, rtol: float, atol: float, t_max: float, margin: float, hip_min: float,
         hip_row: int, scuff: bool, K: Array, F: Array, Z: Array, T: Array, mr: Array, A: Array, D: Array, Y: Array,
         u: Array, xw: Array, s5: Array, pts: Array, imp_a: Array, imp_W: Array, imp_out: Array, rec: Array,
         nodes: Array, record: bool, x_end: Array) -> tuple[int, int, int, int, float]:
    """Walk ``steps`` steps from the post-impact state ``x0`` (``2 n``) on the step heights ``terrain``; one row of
    ``rec`` per completed step (``REC_*``), nodes when ``record``, the last state (pre-impact or failing) into
    ``x_end``. Returns ``(status, steps completed, rhs evaluations, nodes, time into the failing step)``."""
    n = cvec.shape[0]
    nz = 2 * n + 2
    x = np.zeros(nz)
    xs = np.zeros(2 * n)
    plan = np.zeros(PLAN_STEPS + 1)  # the step sizes one walking step leaves the next (:func:`step`)
    for i in range(2 * n):
        x[i] = x0[i]
    h = 1e-3
    nfev = 0
    # int64, not the literal 0: numba compiles a call for its arguments' types as they are first seen, and the
    # node count's first type at the call of step, before step's return type joins it, was Literal[int](0), so
    # step was compiled twice (for Literal[int](0) and for int64), each as long as the other
    nn: int = np.int64(0)  # type: ignore[assignment]
    for k in range(steps):
        for i in range(2 * n):
            xs[i] = x[i]
        x[2 * n] = 0.0
        x[2 * n + 1] = 0.0
        prev = terrain[k - 1] if k > 0 else 0.0
        st, t, nf, h_last, nn = step(model, x, p, pc, same, exact, ctl, cvec, act, coef, K, F, Z, T, mr, A, D, Y,
                                     u, xw, s5, pts, rtol, atol, t_max, terrain[k], prev,
                                     margin, hip_min, hip_row, scuff, h, k, nodes, nn, record, plan)
        nfev += nf
        for i in range(2 * n):
            x_end[i] = x[i]
        if st != ks.OK:
            return st, k, nfev, nn, t
        h = min(h_last, 0.05)
        if k == 0:
            # the first walking step's sizes grow from the walk's arbitrary first trial (h = 1e-3, five trial steps
            # of ramp on three-link scot-0.70): the second step, started at the first's last size, leaves the plan
            plan[0] = 0.0
        impact(model, x, p, T, imp_a, imp_W, imp_out)
        if not (imp_out[2 * n + 1] > 0.0) or imp_out[2 * n + 3] < 0.0:
            return ks.INVALID_IMPACT, k, nfev, nn, t
        _x, _g, _d = _guard(model, x, n, p, T, s5, 0.0)
        rec[k, REC_DURATION] = t
        rec[k, REC_LENGTH] = s5[0]
        rec[k, REC_WORK] = x[2 * n]
        rec[k, REC_ABS_WORK] = x[2 * n + 1]
        rec[k, REC_FOOT_X] = s5[0]
        rec[k, REC_FOOT_Y] = s5[1]
        for i in range(2 * n):
            rec[k, REC_X + i] = xs[i]
            rec[k, REC_X + 2 * n + i] = x[i]
            rec[k, REC_X + 4 * n + i] = imp_out[i]
        for i in range(2 * n):
            x[i] = imp_out[i]
        for i in range(2 * n):
            x_end[i] = x[i]
    return ks.OK, steps, nfev, nn, 0.0
