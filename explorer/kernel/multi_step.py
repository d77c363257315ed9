"""The compiled n-DOF walker (three-link, five-link): the closed-loop field, one single-support phase by DOP853 with
heel strike located on the dense output, and the walk (steps and impacts) with every failure and its reason.

Integrated state ``z = [q, dq, E, A]`` (``2 n + 2``): the coordinates and rates, ``E = int u . dq_a dt`` (signed
actuator work) and ``A = int sum_i |u_i dq_(a_i)| dt`` (its absolute value, the SCOT numerator); the error norm is
over ``[q, dq]`` only. The Bezier piece (polynomial inside ``tau in [0, 1]``, C1 linear extension outside) is the
one of the evaluated state. Heel strike: the swing foot's height minus the step height crosses zero from above with
the foot ahead of the stance foot by ``margin``; the crossing is found on the step's order-7 dense output (Illinois
regula falsi), reached by one DOP853 step from the accepted step's start and projected onto the guard to second
order. Failure checks at every accepted step: non-finite state, the phase rate ``c . dq <= 0`` (fell back),
``|theta| > pi/2``, the hip below ``hip_min``, the normal force ``Fn < 0``, the swing foot below the ground behind
the margin when ``scuff`` (the five-link's knees lift it), no heel strike before ``t_max``; after the impact, an
invalid impact (vertical impulse <= 0 or the trailing foot's post-impact vertical velocity < 0).

Layouts: controller settings ``CTL_*`` (:mod:`.decoupling`), per-step records ``REC_*``, nodes ``NODE_*`` below.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import dop853 as dp
from . import status as ks
from .decoupling import CTL_KD, CTL_KP, CTL_PHASE_END, CTL_PHASE_START, control, outputs, phase_piece
from .events import illinois
from .jit import borrow, inline, jit
from .model_kernels import ground_reaction, impact, landmarks, mass_solve, phase_index, single_support, swing_foot, trig

__all__ = ["SWING_SCUFF", "SCUFF_DEPTH", "REC_DURATION", "REC_LENGTH", "REC_WORK", "REC_ABS_WORK", "REC_FOOT_X",
           "REC_FOOT_Y", "REC_X", "rec_width", "NODE_STEP", "NODE_T", "NODE_X", "node_width", "field", "field_inline",
           "exact_accelerations",
           "step", "walk", "Workspace"]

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
        self.s5 = np.zeros(8)
        self.imp_a = np.zeros((n + 2) * (n + 2) + 2 * (n + 2))
        self.imp_W = np.zeros((n + 4, n + 5))
        self.imp_out = np.zeros(2 * n + 4)
        self.pts = np.zeros(2 * n_points)


@inline
def _upper(i: int, j: int, n: int) -> int:
    """The position of ``M[i, j]`` in the upper triangle of ``M`` written row by row (``single_support``'s order)."""
    if i > j:
        i, j = j, i
    return i * n - (i * (i - 1)) // 2 + j - i


@inline
def exact_accelerations(n: int, ph: int, dq: Array, cvec: Array, act: Array, ctl: Array, Y: Array, dth: float,
                        mr: Array, b: Array, ddq: Array, u: Array) -> None:
    """The accelerations ``ddq`` and the input ``u`` where feedback linearisation holds exactly (controller on, its
    model the plant's, no torque limit), from the plant's ``M`` and ``r`` in ``mr`` (``single_support``'s order).

    The outputs then obey ``ddy = -Kp y - Kd dy``, so ``ddq_(a_i) = ddy_i + s h_i' ddtheta + s^2 h_i'' dtheta^2`` and,
    with ``ddtheta = c . ddq``, ``ddq = a + b ddtheta`` (``ph`` the unactuated coordinate: ``c_ph ddq_ph = ddtheta -
    sum_i c_(a_i) ddq_(a_i)``). The unactuated row of ``M ddq = r + B u`` (the left annihilator of ``B``) gives
    ``ddtheta = (r_ph - M_ph . a) / (M_ph . b)``: one division, no factorisation of ``M`` and no ``m x m`` solve;
    ``u = (M ddq - r)_a`` is off the critical path. ``b`` is scratch (``n``)."""
    m = act.shape[0]
    kp = ctl[CTL_KP]
    kd = ctl[CTL_KD]
    d2 = dth * dth
    sa = 0.0
    sb = 0.0
    for i in range(m):
        a = act[i]
        al = -kp * Y[0, i] - kd * Y[1, i] + Y[3, i] * d2
        ddq[a] = al
        b[a] = Y[2, i]
        sa += cvec[a] * al
        sb += cvec[a] * Y[2, i]
    icp = 1.0 / cvec[ph]
    ddq[ph] = -sa * icp
    b[ph] = (1.0 - sb) * icp
    k0 = n * (n + 1) // 2
    num = mr[k0 + ph]
    den = 0.0
    for j in range(n):
        mj = mr[_upper(ph, j, n)]
        num -= mj * ddq[j]
        den += mj * b[j]
    ddth = num / den
    for j in range(n):
        ddq[j] += b[j] * ddth
    for i in range(m):
        a = act[i]
        acc = -mr[k0 + a]
        for j in range(n):
            acc += mr[_upper(a, j, n)] * ddq[j]
        u[i] = acc


@inline
def field_inline(model: int, z: Array, mode: int, p: Array, pc: Array, same: bool, exact: bool, ctl: Array,
                 cvec: Array, act: Array, coef: Array, T: Array, mr: Array, A: Array, D: Array, Y: Array, u: Array,
                 out: Array) -> None:
    """The closed-loop field at ``z`` into ``out`` (``[dq, ddq, u . dq_a, sum |u_i dq_(a_i)|]``).

    ``exact`` (controller on, its model the plant's, no torque limit): the accelerations from the unactuated row of
    the plant's dynamics (:func:`exact_accelerations`). Otherwise the input from the controller's model ``pc``
    (:func:`~.decoupling.control`), the accelerations from the plant ``p`` (the same factorisation when ``same``)."""
    n = cvec.shape[0]
    m = act.shape[0]
    q = z[:n]
    dq = z[n:2 * n]
    trig(q, n, T)
    _th, dth = outputs(q, dq, cvec, act, coef, ctl, mode, Y)
    if exact:
        single_support(model, T, dq, p, mr)
        exact_accelerations(n, phase_index(model), dq, cvec, act, ctl, Y, dth, mr, A[0], out[n:2 * n], u)
    else:
        single_support(model, T, dq, pc, mr)
        mass_solve(model, mr, A)  # M^-1 [r, B] of the controller's model (the generated unrolled Cholesky solve)
        control(model, n, cvec, act, Y, dth, ctl, A, D, u)
        if not same:
            single_support(model, T, dq, p, mr)
            mass_solve(model, mr, A)  # M^-1 [r, B] of the plant
        for i in range(n):
            acc = A[i, n]
            for j in range(m):
                acc += A[i, n + 1 + j] * u[j]
            out[n + i] = acc
    pw = 0.0
    pa = 0.0
    for i in range(n):
        out[i] = dq[i]
    for j in range(m):
        e = u[j] * dq[act[j]]
        pw += e
        pa += abs(e)
    out[2 * n] = pw
    out[2 * n + 1] = pa


@jit
def field(model: int, z: Array, mode: int, p: Array, pc: Array, same: bool, exact: bool, ctl: Array, cvec: Array,
          act: Array, coef: Array, T: Array, mr: Array, A: Array, D: Array, Y: Array, u: Array, out: Array) -> None:
    """:func:`field_inline`, compiled on its own (for the calls outside the stage loop)."""
    field_inline(model, z, mode, p, pc, same, exact, ctl, cvec, act, coef, T, mr, A, D, Y, u, out)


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
def _guard(model: int, z: Array, p: Array, T: Array, s5: Array, step_height: float) -> tuple[float, float, float]:
    """``(swing foot x, height - step_height, d height/dt)`` at ``z``."""
    n = (z.shape[0] - 2) // 2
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
def _theta(z: Array, cvec: Array) -> float:
    th = 0.0
    for i in range(cvec.shape[0]):
        th += cvec[i] * z[i]
    return th


@jit
def _root(model: int, z: Array, F: Array, zi: Array, which: int, thb: float, p: Array, T: Array, s5: Array,
          cvec: Array, step_height: float, e0: float, e1: float) -> float:
    """Root ``th`` in ``(0, 1]`` of an event on the dense output ``F`` (Illinois regula falsi from the values ``e0``,
    ``e1`` at the ends, of opposite signs): ``which`` 0 the guard, 1 the phase boundary ``theta = thb``."""
    a, fa, b, fb = 0.0, e0, 1.0, e1
    side = 0
    c = 1.0
    for _ in range(60):
        c_old = c
        c = (a * fb - b * fa) / (fb - fa)
        dp.dense_eval(z, F, c, zi)
        if which == 0:
            _x, fc, _d = _guard(model, zi, p, T, s5, step_height)
        else:
            fc = _theta(zi, cvec) - thb
        if fc == 0.0 or abs(c - c_old) < 1e-14:
            break
        a, fa, b, fb, side = illinois(a, fa, b, fb, c, fc, side)
    return c


@jit
def _hip_height(model: int, p: Array, T: Array, pts: Array, hip_row: int) -> float:
    """The hip's height above the stance foot (landmark column ``hip_row`` of the generated points; ``T`` holds the
    state's sines and cosines)."""
    landmarks(model, T, p, pts)
    return pts[hip_row]


@jit
def step(model: int, x: Array, p: Array, pc: Array, same: bool, exact: bool, ctl: Array, cvec: Array, act: Array,
         coef: Array, K: Array, F: Array, Z: Array, T: Array, mr: Array, A: Array, D: Array, Y: Array, u: Array,
         s5: Array, pts: Array, rtol: float, atol: float, t_max: float, step_height: float, margin: float,
         hip_min: float, hip_row: int, scuff: bool, h: float, k: int, nodes: Array, nn: int,
         record: bool) -> tuple[int, float, int, float, int]:
    """One single-support phase from ``x`` (``2 n + 2`` components, the integrals zeroed) to heel strike; on return
    ``x`` holds the pre-impact (or failing) state. Returns ``(status, t, rhs evaluations, last step size, node
    count)``."""
    x, K, F, Z, T, mr, A, D, Y, u, s5 = (borrow(x), borrow(K), borrow(F), borrow(Z), borrow(T), borrow(mr), borrow(A),
                                        borrow(D), borrow(Y), borrow(u), borrow(s5))
    pts = borrow(pts)
    p, pc, ctl, cvec, act, coef, nodes = borrow(p), borrow(pc), borrow(ctl), borrow(cvec), borrow(act), \
        borrow(coef), borrow(nodes)
    n = cvec.shape[0]
    nz = 2 * n + 2
    z = Z[0]
    zn = Z[1]
    zs = Z[2]
    zi = Z[3]
    for i in range(nz):
        z[i] = x[i]
    t = 0.0
    mode = phase_piece(_theta(z, cvec), ctl)
    field(model, z, mode, p, pc, same, exact, ctl, cvec, act, coef, T, mr, A, D, Y, u, K[0])
    nfev = 1
    trig(z[:n], n, T)
    st = _checks(model, z, K[0], p, cvec, T, s5, _hip_height(model, p, T, pts, hip_row), hip_min)
    if record:
        nn = _node(nodes, nn, k, t, z, K[0], n)
    if st != ks.OK:
        return st, t, nfev, h, nn
    _px, g_prev, _de = _guard(model, z, p, T, s5, step_height)
    NS = dp.N_STAGES
    rejected = False
    while t < t_max:
        if t + h > t_max:
            h = t_max - t
            if h < 1e-12:
                break
        elif h < 1e-12:
            for i in range(nz):
                x[i] = z[i]
            return ks.UNDERFLOW, t, nfev, h, nn
        for s in range(1, NS):
            _stage_input(z, h, K, s, zs, nz)
            field_inline(model, zs, mode, p, pc, same, exact, ctl, cvec, act, coef, T, mr, A, D, Y, u, K[s])
        _stage_input(z, h, K, NS, zn, nz)
        field_inline(model, zn, mode, p, pc, same, exact, ctl, cvec, act, coef, T, mr, A, D, Y, u, K[NS])
        nfev += NS
        err = dp.error_norm(z, zn, h, K, rtol, atol, 2 * n)
        if not np.isfinite(err):
            h *= 0.2
            rejected = True
            continue
        if err > 1.0:
            h *= dp.step_factor(err, True)
            rejected = True
            continue
        h_next = h * dp.step_factor(err, rejected)
        rejected = False
        xsw, g_new, _de = _guard(model, zn, p, T, s5, step_height)
        hit = g_prev > 0.0 and g_new <= 0.0 and xsw > margin
        new_mode = phase_piece(_theta(zn, cvec), ctl)
        if hit or new_mode != mode:
            # an event inside [t, t + h] (heel strike, or the phase leaving or entering [0, 1], where the
            # constraint's second derivative jumps): dense output, the first root, one exact step to it, the
            # projection on its surface; a phase boundary switches the piece and the flow goes on
            for s in range(NS + 1, dp.N_STAGES_DENSE):
                dp.stage_input(z, h, K, s, zs)
                field(model, zs, mode, p, pc, same, exact, ctl, cvec, act, coef, T, mr, A, D, Y, u, K[s])
            nfev += dp.N_STAGES_DENSE - NS - 1
            dp.dense_coefficients(z, zn, h, K, F)
            th_g = 2.0
            th_m = 2.0
            next_mode = mode
            thb = 0.0
            if new_mode != mode:
                next_mode = new_mode if mode == 0 else 0
                thb = ctl[CTL_PHASE_END] if mode + next_mode > 0 else ctl[CTL_PHASE_START]
                th_m = _root(model, z, F, zi, 1, thb, p, T, s5, cvec, step_height, _theta(z, cvec) - thb,
                             _theta(zn, cvec) - thb)
            if hit:
                th_g = _root(model, z, F, zi, 0, thb, p, T, s5, cvec, step_height, g_prev, g_new)
            guard_first = hit and th_g <= th_m
            hc = (th_g if guard_first else th_m) * h
            for s in range(1, NS):
                dp.stage_input(z, hc, K, s, zs)
                field(model, zs, mode, p, pc, same, exact, ctl, cvec, act, coef, T, mr, A, D, Y, u, K[s])
            dp.advance(z, hc, K, zn)
            field(model, zn, mode, p, pc, same, exact, ctl, cvec, act, coef, T, mr, A, D, Y, u, K[NS])
            nfev += NS
            if guard_first:
                _x, e, de = _guard(model, zn, p, T, s5, step_height)
            else:
                e = _theta(zn, cvec) - thb
                de = 0.0
                for i in range(n):
                    de += cvec[i] * K[NS, i]
            delta = -e / de if de != 0.0 else 0.0
            for i in range(nz):
                zn[i] += delta * K[NS, i]
            t += hc + delta
            if hit and not guard_first:
                # heel strike at the phase boundary (an optimised gait strikes at theta_end): the two roots agree
                # to the root finder's tolerance and the guard may already be <= 0 on the boundary, where the next
                # step could not see it cross; then this is the heel strike, projected onto the guard
                xb, e, de = _guard(model, zn, p, T, s5, step_height)
                if e <= 0.0 and xb > margin:
                    guard_first = True
                    delta = -e / de if de != 0.0 else 0.0
                    for i in range(nz):
                        zn[i] += delta * K[NS, i]
                    t += delta
            if not guard_first:
                mode = next_mode
            field(model, zn, mode, p, pc, same, exact, ctl, cvec, act, coef, T, mr, A, D, Y, u, K[0])
            nfev += 1
            for i in range(nz):
                z[i] = zn[i]
                x[i] = zn[i]
            if record:
                nn = _node(nodes, nn, k, t, zn, K[0], n)
            trig(zn[:n], n, T)
            st = _checks(model, zn, K[0], p, cvec, T, s5, _hip_height(model, p, T, pts, hip_row), hip_min)
            if guard_first or st != ks.OK:
                return st, t, nfev, h, nn
            xsw, g_prev, _de = _guard(model, z, p, T, s5, step_height)
            h = max(h_next, 1e-3 * h)
            continue
        t += h
        for i in range(nz):
            z[i] = zn[i]
            K[0, i] = K[NS, i]
        if record:
            nn = _node(nodes, nn, k, t, z, K[0], n)
            if nn < 0:
                for i in range(nz):
                    x[i] = z[i]
                return ks.NODES_FULL, t, nfev, h, 0
        trig(z[:n], n, T)
        st = _checks(model, z, K[0], p, cvec, T, s5, _hip_height(model, p, T, pts, hip_row), hip_min)
        if st == ks.OK and scuff and g_new + step_height < -SCUFF_DEPTH and xsw <= margin:
            st = SWING_SCUFF
        if st != ks.OK:
            for i in range(nz):
                x[i] = z[i]
            return st, t, nfev, h, nn
        g_prev = g_new
        h = h_next
    for i in range(nz):
        x[i] = z[i]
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
         u: Array, s5: Array, pts: Array, imp_a: Array, imp_W: Array, imp_out: Array, rec: Array, nodes: Array,
         record: bool, x_end: Array) -> tuple[int, int, int, int, float]:
    """Walk ``steps`` steps from the post-impact state ``x0`` (``2 n``) on the step heights ``terrain``; one row of
    ``rec`` per completed step (``REC_*``), nodes when ``record``, the last state (pre-impact or failing) into
    ``x_end``. Returns ``(status, steps completed, rhs evaluations, nodes, time into the failing step)``."""
    n = cvec.shape[0]
    nz = 2 * n + 2
    x = np.zeros(nz)
    xs = np.zeros(2 * n)
    for i in range(2 * n):
        x[i] = x0[i]
    h = 1e-3
    nfev = 0
    nn = 0
    for k in range(steps):
        for i in range(2 * n):
            xs[i] = x[i]
        x[2 * n] = 0.0
        x[2 * n + 1] = 0.0
        st, t, nf, h_last, nn = step(model, x, p, pc, same, exact, ctl, cvec, act, coef, K, F, Z, T, mr, A, D, Y, u, s5,
                                     pts, rtol, atol, t_max, terrain[k], margin, hip_min, hip_row, scuff, h, k,
                                     nodes, nn, record)
        nfev += nf
        for i in range(2 * n):
            x_end[i] = x[i]
        if st != ks.OK:
            return st, k, nfev, nn, t
        h = min(h_last, 0.05)
        impact(model, x, p, T, imp_a, imp_W, imp_out)
        if not (imp_out[2 * n + 1] > 0.0) or imp_out[2 * n + 3] < 0.0:
            return ks.INVALID_IMPACT, k, nfev, nn, t
        _x, _g, _d = _guard(model, x, p, T, s5, 0.0)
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
