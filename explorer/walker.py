"""Compiled (numba) walking kernels of the two-link biped: many steps, failures, terrain, figures.

Closed loop (SPEC 4): ``ddq = f + g u`` with the plant's parameters ``p``; the HZD law
``u = (-Kp y - Kd dy - Lf2h) / LgLfh`` uses the controller's parameters ``pc``.

Integrated state (augmented, six components): ``x = [q1, q2, dq1, dq2, E, J]`` with
``dE/dt = u dq1`` (signed hip power) and ``dJ/dt = s w B3`` (the coupling). ``E`` and ``J`` ride
along in every Runge-Kutta stage (same order of accuracy as the state) but take no part in the
step-size control. The SCOT numerator ``int |u dq1| dt`` is accumulated at accepted steps from the
smooth ``E``: ``|E(t + h) - E(t)|`` where the power keeps its sign over the step, else split at the
power's zero on the step's order-7 dense output of ``E`` (integrating ``|u dq1|`` directly would put
kinks inside Runge-Kutta steps, which the error control does not see).
For the two-link model ``w = dq1 sqrt(det M / M22)`` and
``s = (M21 dq1 + M22 dq2) / sqrt(M22)`` (``Y = M^-1 F / ||M^-1 F||_M``, ``Yp = [0, 1] / sqrt(M22)``).

Integrator: DOP853 (:mod:`explorer.dop853`, Dormand-Prince 8(5,3)), RMS error norm over ``q, dq``,
step factor ``0.8 err^-1/8`` in ``[0.2, 3]``. The Bezier piece (polynomial inside ``tau in [0, 1]``, C1
linear extension outside) is held fixed over a step and its boundary is an event, so no step straddles
the jump in the constraint's second derivative. Heel strike (guard ``h(x) = height - step_height``
crossing zero, foot ahead by the margin) and the phase boundary are located on the order-7 dense
output of the bracketing step, reached by one exact DOP853 step, and projected onto the event surface
with ``x + delta f``. With ``record_nodes`` each accepted step also records three interior nodes from
its dense output (for the cubic Hermite resampling of the trajectory).

Right-hand side: hand-written for the two-link model (:func:`_closed_loop`: one sine and cosine per angle, the
HZD law with two divisions on its critical path, ``B3`` in closed form; :func:`_normal_force`), checked against the
generated code in ``tests/test_walker_kernels.py``; the Bezier in Taylor form about ``tau = 1/2``
(:func:`bezier_coefficients`, even/odd Horner: six short independent chains). The integration is latency-bound
(each Runge-Kutta stage waits on the previous one), so the field is written for latency: taking scalars, inlined
into the stage loop of :func:`_dp8` (no compiled calls with array arguments), branch-free in the controller flags,
NumPy's error model (no zero-division checks). An event closer than :data:`SNAP` (1e-6 s) is reached
by one Heun step instead: a post-impact state just below ``tau = 0`` (a fixed point starts at ``tau ~ -1e-12``), and
heel strike right after the ``tau = 1`` boundary (a nominal step strikes at ``tau = 1``; a guard already crossed at
the boundary ends the step there, where the walker used to miss the strike and walk on into a spurious fall).

Failure checks at every accepted step, inside the compiled loop (SPEC 5): ``dq2 <= 0``; ``|q2| >
pi/2``; hip height ``L cos q2 < L/2``; normal force ``Fn < 0`` (from the FSAL derivative, so no extra
evaluation, carried from one accepted step to the next); ``t > t_max``; non-finite state; invalid impact.
Status codes are :data:`STATUS`.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numba.core import cgutils, types
from numba.extending import intrinsic
from numpy.typing import NDArray

import explorer.generated.two_link as _tl

from . import dop853 as dp

__all__ = ["STATUS", "REC_COLUMNS", "NODE_COLUMNS", "walk_kernel", "many_kernel", "outputs_kernel",
           "constraint_kernel", "RELABEL",
           "GAMMA_INDEX", "OK", "NODES_FULL"]

Array = NDArray[np.float64]

_jit = numba.njit(cache=True, fastmath={"contract"}, error_model="numpy")
# inlined at numba IR level into its callers: the per-stage right-hand side is called ~600 times per walking step,
# and a call with array arguments costs more than the arithmetic
_inline = numba.njit(cache=True, fastmath={"contract"}, error_model="numpy", inline="always")
_MCGB = _jit(_tl.single_support_flat)
_foot = _jit(_tl.swing_foot_flat)
_B = _jit(_tl.coupling_coefficients_flat)
_GRF = _jit(_tl.ground_reaction_flat)
RELABEL = np.array(_tl.RELABEL, dtype=np.float64)


def _borrow_typer(typingctx: Any, arr: Any) -> Any:
    """A view of ``arr`` without a reference count (null meminfo): the caller keeps ``arr`` alive.

    Numba counts references to every array variable, also inside inlined functions, with atomic
    instructions; in the integration loop, where each stage's inlined right-hand side passes four arrays on,
    those atomics took 35-40 % of the time (``perf``: ``lock inc`` / ``lock dec`` in ``NRT_incref``/``NRT_decref``)
    and serialise the pipeline. On a view with a null meminfo they are skipped."""
    if not isinstance(arr, types.Array):
        return None

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        src = context.make_array(arr)(context, builder, value=args[0])
        out = context.make_array(arr)(context, builder)
        for name in ("nitems", "itemsize", "data", "shape", "strides"):
            setattr(out, name, getattr(src, name))
        out.meminfo = cgutils.get_null_value(out.meminfo.type)
        out.parent = cgutils.get_null_value(out.parent.type)
        return out._getvalue()

    return arr(arr), codegen


_borrow: Any = intrinsic(_borrow_typer)
GAMMA_INDEX = _tl.PARAMETERS.index("gamma")
_L, _M, _MH, _G = (_tl.PARAMETERS.index(k) for k in ("L", "m", "mH", "g"))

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
# one row per completed step
REC_COLUMNS = ("duration", "length", "work", "j_coup", "foot_x", "foot_y", "xs0", "xs1", "xs2", "xs3",
               "xm0", "xm1", "xm2", "xm3", "xp0", "xp1", "xp2", "xp3")
# one row per accepted integration step (dense output): step index, local time, state, derivative, and the output
# y = q1 - b(q2) with its first two derivatives (the integrated coordinates: resample these, then q1 = y + b)
NODE_COLUMNS = ("step", "t", "q1", "q2", "dq1", "dq2", "ddq0", "ddq1", "ddq2", "ddq3", "y", "dy", "ddy")


_Me = _jit(_tl.extended_mass_matrix_flat)
_E = _jit(_tl.foot_jacobian_flat)


@_jit
def _impact(xm: Array, p: Array, S: Array, W: Array, out: Array) -> None:
    """Extended-coordinates impact and leg swap (the same equations as the generated ``impact_map``) into ``out =
    [x_plus (4), impulse (2), old stance foot velocity (2)]``; ``W`` is a 6 x 7 workspace.

    ``[[Me, -E^T], [E, 0]] [dqe+, F] = [Me dqe-, 0]`` by Gaussian elimination in place, without pivoting: the first
    four pivots are those of the positive definite ``Me``, the last two those of the negative definite Schur
    complement ``-E Me^-1 E^T`` (no allocation and no LAPACK call: it was a microsecond a walking step)."""
    me = _Me((xm[0], xm[1]), p)  # flat tuples of mixed types (literal zeros): constant indices only
    e = _E((xm[0], xm[1]), p)
    W[4:, 4:] = 0.0
    W[0, 0], W[0, 1], W[0, 2], W[0, 3] = me[0], me[1], me[2], me[3]
    W[1, 0], W[1, 1], W[1, 2], W[1, 3] = me[4], me[5], me[6], me[7]
    W[2, 0], W[2, 1], W[2, 2], W[2, 3] = me[8], me[9], me[10], me[11]
    W[3, 0], W[3, 1], W[3, 2], W[3, 3] = me[12], me[13], me[14], me[15]
    W[4, 0], W[4, 1], W[4, 2], W[4, 3] = e[0], e[1], e[2], e[3]
    W[5, 0], W[5, 1], W[5, 2], W[5, 3] = e[4], e[5], e[6], e[7]
    for i in range(4):
        W[i, 4] = -W[4, i]
        W[i, 5] = -W[5, i]
        W[i, 6] = W[i, 0] * xm[2] + W[i, 1] * xm[3]
    for c in range(6):
        inv = 1.0 / W[c, c]
        for r in range(c + 1, 6):
            f = W[r, c] * inv
            if f != 0.0:
                for j in range(c, 7):
                    W[r, j] -= f * W[c, j]
    for c in range(5, -1, -1):
        acc = W[c, 6]
        for j in range(c + 1, 6):
            acc -= W[c, j] * W[j, 6]
        W[c, 6] = acc / W[c, c]
    for i in range(2):
        out[i] = S[i, 0] * xm[0] + S[i, 1] * xm[1]
        out[2 + i] = S[i, 0] * W[0, 6] + S[i, 1] * W[1, 6]
        out[4 + i] = W[4 + i, 6]
        out[6 + i] = W[2 + i, 6]


@_jit
def hermite(x0: Array, f0: Array, x1: Array, f1: Array, h: float, th: float, out: Array) -> None:
    """Cubic Hermite interpolation of ``(q, dq)`` on ``[t, t + h]`` at the fraction ``th`` (into ``out``), from
    the states and derivatives at both ends (the recorded nodes)."""
    h00 = (1 + 2 * th) * (1 - th) ** 2
    h10 = th * (1 - th) ** 2
    h01 = th**2 * (3 - 2 * th)
    h11 = th**2 * (th - 1)
    for i in range(4):
        out[i] = h00 * x0[i] + h10 * h * f0[i] + h01 * x1[i] + h11 * h * f1[i]


ESTRIN = 16  # coefficients per block for constraints of degree < 16 (evaluated by Estrin's scheme)


@_jit
def bezier_coefficients(alpha: Array) -> Array:
    """The Bezier ``alpha`` (degree ``M``) in Taylor form about ``tau = 1/2``, for :func:`_bezier`: three blocks of
    ``nb`` coefficients (zero-padded; ``nb = 16`` for ``M < 16``, else ``2 (M // 2 + 1)``), of ``b``, ``db/dtau`` and
    ``d2b/dtau2`` as polynomials in ``v = tau - 1/2``, then the two linear extensions ``[b(0), b'(0), b(1), b'(1)]``.
    The Taylor coefficients ``c_k = C(M, k) sum_i (Delta^k alpha)_i B_(i, M-k)(1/2)`` (forward differences, de
    Casteljau at 1/2); about the midpoint, ``|v| <= 1/2`` keeps the evaluation as well conditioned as de
    Casteljau."""
    M = alpha.shape[0] - 1
    nb = ESTRIN if M < ESTRIN else 2 * (M // 2 + 1)
    c = np.zeros(M + 1)
    d = alpha.copy()
    w = np.empty(M + 1)
    binom = 1.0  # C(M, k)
    for k in range(M + 1):
        m = M - k
        for i in range(m + 1):
            w[i] = d[i]
        for r in range(m):
            for i in range(m - r):
                w[i] = 0.5 * (w[i] + w[i + 1])
        c[k] = binom * w[0]
        binom = binom * (M - k) / (k + 1)
        for i in range(m):
            d[i] = d[i + 1] - d[i]
    out = np.zeros(3 * nb + 4)
    for k in range(M + 1):
        out[k] = c[k]
        if k >= 1:
            out[nb + k - 1] = k * c[k]
        if k >= 2:
            out[2 * nb + k - 2] = k * (k - 1) * c[k]
    out[3 * nb] = alpha[0]
    out[3 * nb + 1] = M * (alpha[1] - alpha[0])
    out[3 * nb + 2] = alpha[M]
    out[3 * nb + 3] = M * (alpha[M] - alpha[M - 1])
    return out


@_inline
def _estrin(c: Array, o: int, v: float, v2: float, v4: float, v8: float) -> float:
    """``sum_k c[o + k] v^k`` over 16 coefficients by Estrin's scheme: four levels deep instead of Horner's 15."""
    p0 = c[o] + c[o + 1] * v
    p1 = c[o + 2] + c[o + 3] * v
    p2 = c[o + 4] + c[o + 5] * v
    p3 = c[o + 6] + c[o + 7] * v
    p4 = c[o + 8] + c[o + 9] * v
    p5 = c[o + 10] + c[o + 11] * v
    p6 = c[o + 12] + c[o + 13] * v
    p7 = c[o + 14] + c[o + 15] * v
    return ((p0 + p1 * v2) + (p2 + p3 * v2) * v4) + ((p4 + p5 * v2) + (p6 + p7 * v2) * v4) * v8


@_inline
def _bezier16(coef: Array, tau: float, mode: int) -> tuple[float, float, float]:
    """:func:`_bezier` for a constraint of degree < 16 (``coef`` of :data:`ESTRIN` coefficients a block), without
    the test on the layout: the walker's stage loop (a branch there costs more than the arithmetic)."""
    if mode < 0:
        return coef[3 * ESTRIN] + coef[3 * ESTRIN + 1] * tau, coef[3 * ESTRIN + 1], 0.0
    if mode > 0:
        return coef[3 * ESTRIN + 2] + coef[3 * ESTRIN + 3] * (tau - 1.0), coef[3 * ESTRIN + 3], 0.0
    v = tau - 0.5
    w = v * v
    w2 = w * w
    w4 = w2 * w2
    return (_estrin(coef, 0, v, w, w2, w4), _estrin(coef, ESTRIN, v, w, w2, w4),
            _estrin(coef, 2 * ESTRIN, v, w, w2, w4))


@_inline
def _bezier(coef: Array, tau: float, mode: int) -> tuple[float, float, float]:
    """``(b, db/dtau, d2b/dtau2)`` from :func:`bezier_coefficients`. ``mode`` picks the piece: 0 the polynomial
    (also slightly outside ``[0, 1]``, inside an integration step that the walker cuts at the boundary), -1 / 1
    the linear (C1) extension below 0 / above 1.

    The right-hand side waits on this latency at every stage (``q1 = y + b`` comes before the sines), so the three
    polynomials are evaluated by Estrin's scheme (degree < 16), or else each split into its even and odd parts in
    ``v^2`` (six independent Horner chains of length ``M / 2``)."""
    e = coef.shape[0] - 4
    if mode < 0:
        return coef[e] + coef[e + 1] * tau, coef[e + 1], 0.0
    if mode > 0:
        return coef[e + 2] + coef[e + 3] * (tau - 1.0), coef[e + 3], 0.0
    n2 = e // 3  # coefficients per block
    v = tau - 0.5
    w = v * v
    if n2 == ESTRIN:
        w2 = w * w
        w4 = w2 * w2
        return (_estrin(coef, 0, v, w, w2, w4), _estrin(coef, n2, v, w, w2, w4),
                _estrin(coef, 2 * n2, v, w, w2, w4))
    be = 0.0
    bo = 0.0
    de = 0.0
    do = 0.0
    ee = 0.0
    eo = 0.0
    for i in range(n2 - 2, -1, -2):
        be = be * w + coef[i]
        bo = bo * w + coef[i + 1]
        de = de * w + coef[n2 + i]
        do = do * w + coef[n2 + i + 1]
        ee = ee * w + coef[2 * n2 + i]
        eo = eo * w + coef[2 * n2 + i + 1]
    return be + v * bo, de + v * do, ee + v * eo


# fdlibm's __kernel_sin / __kernel_cos minimax coefficients on [-pi/4, pi/4] (Sun Microsystems, freely
# redistributable): errors below one ulp there
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@_inline
def _sincos(x: float) -> tuple[float, float]:
    """``(sin x, cos x)``: for ``|x| <= pi/4`` (every angle of a walking step) fdlibm's kernel polynomials, evaluated
    by Estrin's scheme and inlined (a dependent chain of the two calls to the C library took 14 ns, this 9 ns);
    the C library's ``sin`` and ``cos`` beyond."""
    if abs(x) > 0.7853981633974483:
        return np.sin(x), np.cos(x)
    z = x * x
    z2 = z * z
    rs = (_S1 + z * _S2) + z2 * ((_S3 + z * _S4) + z2 * (_S5 + z * _S6))
    rc = (_C1 + z * _C2) + z2 * ((_C3 + z * _C4) + z2 * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return x + x * z * rs, w + (((1.0 - w) - hz) + z2 * rc)


@_inline
def _mode(q2: float, ctl: Array) -> int:
    """The Bezier piece for the phase ``tau(q2)``: -1 below 0, 0 in ``[0, 1]``, 1 above 1 (0 without control)."""
    if ctl[0] <= 0.5:
        return 0
    span = ctl[2] - ctl[1]
    if (q2 - ctl[1]) * span < 0.0:  # tau < 0, without a division
        return -1
    if (q2 - ctl[2]) * span > 0.0:  # tau > 1
        return 1
    return 0


@_inline
def _mass_rhs(s1: float, c1: float, s2: float, s12: float, dq1: float, dq2: float,
              p: Array) -> tuple[float, float, float, float, float]:
    """Hand-written two-link single support from the shared ``sin q1, cos q1, sin q2, sin(q1 - q2)``:
    ``(M11, M12, M22, r1, r2)`` with ``M = [[M11, M12], [M12, M22]]`` and ``r = -C dq - G`` (so that
    ``M ddq = r + B u``, ``B = [1, 0]``)."""
    L = p[0]
    Lc = p[1]
    m = p[2]
    mH = p[3]
    In = p[4]
    gr = p[5]
    k = L * Lc * m
    a = In + Lc * Lc * m
    M01 = k * c1 - a
    M11 = 2.0 * a - 2.0 * k * c1 + L * L * (2.0 * m + mH) - 2.0 * k
    G0 = Lc * gr * m * s12
    G1 = (Lc * m - L * (2.0 * m + mH)) * gr * s2 - G0
    ks = k * s1
    return a, M01, M11, ks * dq2 * dq2 - G0, ks * dq1 * (dq1 - 2.0 * dq2) - G1


@_inline
def _drift(s1: float, c1: float, s2: float, s12: float, dq1: float, dq2: float,
           p: Array) -> tuple[float, float, float, float, float]:
    """:func:`_mass_rhs` without divisions: ``(N0, N1, M21, M22, det M)`` with ``M^-1 (-C dq - G) = N / det M``
    and ``M^-1 B = [M22, -M21] / det M``. Checked against the generated ``single_support`` in the tests."""
    a, M01, M11, r0, r1 = _mass_rhs(s1, c1, s2, s12, dq1, dq2, p)
    return M11 * r0 - M01 * r1, a * r1 - M01 * r0, M01, M11, a * M11 - M01 * M01


@_inline
def _hzd(s1: float, c1: float, s2: float, s12: float, y: float, dq1: float, dq2: float, sl: float, s2d: float,
         p: Array, pc: Array, ctl: Array) -> tuple[float, float, float, float, float, float]:
    """The general closed loop at a state with output ``y = q1 - b`` (slope ``sl = db/dq2``, curvature ``s2d``):
    ``(ddq1, ddq2, u, M21, M22, det M)``, the HZD law from the controller's model ``pc``, torque-limited, the plant's
    ``p``. Two divisions on the critical path: with ``f = N / det``, ``g = [M22, -M21] / det`` (controller's
    model), ``u = (-Kp y - Kd dy - Lf2h) / LgLfh = ((v + s2d dq2^2) det - N0 + sl N1) / (M22 + sl M21)``.

    Branch-free: the control law is evaluated even when the controller is off (``ctl[0] = 0``) and then selected;
    a branch on these flags costs more latency than the arithmetic it skips (measured: 79 ns against 53 ns per
    evaluation)."""
    N0, N1, M10, M11, det = _drift(s1, c1, s2, s12, dq1, dq2, p)
    cN0, cN1, cM10, cM11, cdet = _drift(s1, c1, s2, s12, dq1, dq2, pc)
    v = -ctl[3] * y - ctl[4] * (dq1 - sl * dq2)
    u = ((v + s2d * dq2 * dq2) * cdet - cN0 + sl * cN1) / (cM11 + sl * cM10)
    lim = ctl[5] if ctl[5] > 0.0 else np.inf
    u = min(max(u, -lim), lim)
    u = u if ctl[0] > 0.5 else 0.0
    idet = 1.0 / det
    return (N0 + M11 * u) * idet, (N1 - M10 * u) * idet, u, M10, M11, det


@_inline
def _coupling(s1: float, dq1: float, dq2: float, M10: float, M11: float, p: Array) -> float:
    """``s w B3 = (M21 dq1 + M22 dq2) dq1 L Lc m sin q1 / M22^(3/2)`` (``B3 = L Lc m sin q1 / sqrt(M22 det M)``)."""
    return (M10 * dq1 + M11 * dq2) * dq1 * (p[0] * p[1] * p[2] * s1) / (M11 * np.sqrt(M11))


@_inline
def _closed_loop_s(q1: float, q2: float, dq1: float, dq2: float, mode: int, p: Array, pc: Array, ctl: Array,
                   coef: Array) -> tuple[float, float, float, float, float, float, float]:
    """``(ddq1, ddq2, u, M21, M22, det M, s w B3)`` at ``x`` on the Bezier piece ``mode`` (``coef`` from
    :func:`bezier_coefficients`, see :func:`_bezier`); ``ctl = [on, q2s, q2e, Kp, Kd, lim, same]`` (``lim <= 0``: no
    torque limit; ``same`` is informational: the kernels compare ``p`` and ``pc`` themselves)."""
    s1 = np.sin(q1)
    c1 = np.cos(q1)
    s2 = np.sin(q2)
    c2 = np.cos(q2)
    s12 = s1 * c2 - c1 * s2
    ispan = 1.0 / (ctl[2] - ctl[1])
    b, d1, d2 = _bezier(coef, (q2 - ctl[1]) * ispan, mode)
    sl = d1 * ispan
    a0, a1, u, M10, M11, det = _hzd(s1, c1, s2, s12, q1 - b, dq1, dq2, sl, d2 * ispan * ispan, p, pc, ctl)
    return a0, a1, u, M10, M11, det, _coupling(s1, dq1, dq2, M10, M11, p)


@_jit
def _closed_loop(x: Array, mode: int, p: Array, pc: Array, ctl: Array,
                 coef: Array) -> tuple[float, float, float, float, float, float, float]:
    """:func:`_closed_loop_s` at the state array ``x``."""
    return _closed_loop_s(x[0], x[1], x[2], x[3], mode, p, pc, ctl, coef)


@_inline
def _normal_force(x: Array, a0: float, a1: float, p: Array) -> float:
    """Hand-written ``Fn`` (vertical ground reaction, SPEC 2) at ``x`` with accelerations ``(a0, a1)``: the hip
    and stance-leg CoM move with ``cos q2``, the swing-leg CoM with ``L cos q2 - Lc cos(q1 - q2)``. Checked against
    the generated ``ground_reaction`` in the tests."""
    e = x[0] - x[1]
    return _normal_force_t(np.sin(x[1]), np.cos(x[1]), np.sin(e), np.cos(e), x[2], x[3], a0, a1, p)


@_inline
def _normal_force_t(s2: float, c2: float, s12: float, c12: float, dq1: float, dq2: float, a0: float, a1: float,
                    p: Array) -> float:
    """:func:`_normal_force` from ``sin q2, cos q2, sin(q1 - q2), cos(q1 - q2)``."""
    L = p[0]
    Lc = p[1]
    m = p[2]
    mH = p[3]
    w = dq1 - dq2
    A = -s2 * a1 - c2 * dq2 * dq2  # d2/dt2 cos q2
    Bq = -s12 * (a0 - a1) - c12 * w * w  # d2/dt2 cos(q1 - q2)
    return (mH * L + m * (2.0 * L - Lc)) * A - m * Lc * Bq + (mH + 2.0 * m) * p[5]


@_inline
def _field(y: float, q2: float, dy: float, dq2: float, mode: int, exact: bool, estrin: bool, p: Array, pc: Array,
           ctl: Array, coef: Array) -> tuple[float, float, float, float, float, float, float, float, float, float,
                                             float]:
    """The closed loop in the output coordinates ``z = [y, q2, dy, dq2]`` (``y = q1 - b(tau(q2))``):
    ``(ddy, ddq2, u dq1, s w B3, q1, dq1, ddq1, sin q1, cos q1, sin q2, cos q2)``.

    ``exact`` (controller on, its model the plant's, no torque limit): feedback linearisation makes the output
    dynamics exactly ``ddy = -Kp y - Kd dy``, and the unactuated row of ``M ddq = r + B u`` with ``ddq1 = s2d dq2^2
    + sl ddq2 + ddy`` gives ``ddq2 = (r2 - M12 (s2d dq2^2 + ddy)) / (M22 + M12 sl)``: one division, no ``det M``;
    ``u = M11 ddq1 + M12 ddq2 - r1`` is off the critical path. Otherwise :func:`_hzd` and ``ddy = ddq1 - s2d dq2^2 -
    sl ddq2``. With the controller off the walker passes a zero ``coef`` (``y = q1``). ``estrin``: ``coef`` has the
    layout of a constraint of degree < 16 (:func:`_bezier16`).

    ``exact`` and ``estrin`` are constants in the stage loops (:func:`_dp8_x16` and its siblings): a branch on a
    run-time flag in the field costs ~7 ns of its ~35."""
    ispan = 1.0 / (ctl[2] - ctl[1])
    if estrin:
        b, d1, d2 = _bezier16(coef, (q2 - ctl[1]) * ispan, mode)
    else:
        b, d1, d2 = _bezier(coef, (q2 - ctl[1]) * ispan, mode)
    sl = d1 * ispan
    s2d = d2 * ispan * ispan
    q1 = y + b
    dq1 = dy + sl * dq2
    s1, c1 = _sincos(q1)
    s2, c2 = _sincos(q2)
    s12 = s1 * c2 - c1 * s2
    if exact:
        a, M10, M11, r0, r1 = _mass_rhs(s1, c1, s2, s12, dq1, dq2, p)
        ddy = -ctl[3] * y - ctl[4] * dy
        acc = s2d * dq2 * dq2 + ddy
        ddq2 = (r1 - M10 * acc) / (M11 + M10 * sl)
        ddq1 = acc + sl * ddq2
        u = a * ddq1 + M10 * ddq2 - r0
    else:
        ddq1, ddq2, u, M10, M11, _det = _hzd(s1, c1, s2, s12, y, dq1, dq2, sl, s2d, p, pc, ctl)
        ddy = ddq1 - s2d * dq2 * dq2 - sl * ddq2
    return ddy, ddq2, u * dq1, _coupling(s1, dq1, dq2, M10, M11, p), q1, dq1, ddq1, s1, c1, s2, c2


@_jit
def _rhs(z: Array, mode: int, exact: bool, p: Array, pc: Array, ctl: Array, coef: Array, out: Array,
         xq: Array) -> None:
    """The augmented field ``(dy, dq2, ddy, ddq2, u dq1, s w B3)`` at ``z`` into ``out``, and the state in the
    original coordinates into ``xq`` (:data:`XQ_COLUMNS`)."""
    ddy, ddq2, pw, cp, q1, dq1, ddq1, s1, c1, s2, c2 = _field(z[0], z[1], z[2], z[3], mode, exact, False, p, pc,
                                                               ctl, coef)
    out[0] = z[2]
    out[1] = z[3]
    out[2] = ddy
    out[3] = ddq2
    out[4] = pw
    out[5] = cp
    _set_xq(xq, q1, z[1], dq1, z[3], ddq1, ddq2, s1, c1, s2, c2)


@_inline
def _set_xq(xq: Array, q1: float, q2: float, dq1: float, dq2: float, ddq1: float, ddq2: float, s1: float,
            c1: float, s2: float, c2: float) -> None:
    xq[0] = q1
    xq[1] = q2
    xq[2] = dq1
    xq[3] = dq2
    xq[4] = ddq1
    xq[5] = ddq2
    xq[6] = s1
    xq[7] = c1
    xq[8] = s2
    xq[9] = c2


# a state in the original coordinates, with its accelerations and the sines and cosines the field computed
XQ_COLUMNS = ("q1", "q2", "dq1", "dq2", "ddq1", "ddq2", "s1", "c1", "s2", "c2")
NXQ = len(XQ_COLUMNS)
NX = 6
FN_WATCH = 0.1  # fraction of the weight below which Fn is also checked inside accepted steps
FN_SAMPLES = 6  # dense-output points per accepted step for that check


_NZ_START, _NZ_COL, _NZ_VAL = dp.NZ_START, dp.NZ_COL, dp.NZ_VAL  # module-level constants: frozen into the code


@_inline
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
        ddy, ddq2, pw, cp, q1, dq1, ddq1, s1, c1, s2, c2 = _field(y0, y1, y2, y3, mode, exact, estrin, p, pc,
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
            _set_xq(xqn, q1, y1, dq1, y3, ddq1, ddq2, s1, c1, s2, c2)


@_jit
def _dp8_x16(z: Array, h: float, K: Array, zn: Array, xqn: Array, mode: int, p: Array, pc: Array, ctl: Array,
             coef: Array) -> None:
    """:func:`_dp8` with the exact output dynamics and a constraint of degree < 16."""
    _dp8(z, h, K, zn, xqn, mode, True, True, p, pc, ctl, coef)


@_jit
def _dp8_g16(z: Array, h: float, K: Array, zn: Array, xqn: Array, mode: int, p: Array, pc: Array, ctl: Array,
             coef: Array) -> None:
    """:func:`_dp8` with the general closed loop and a constraint of degree < 16."""
    _dp8(z, h, K, zn, xqn, mode, False, True, p, pc, ctl, coef)


@_jit
def _dp8_g(z: Array, h: float, K: Array, zn: Array, xqn: Array, mode: int, p: Array, pc: Array, ctl: Array,
           coef: Array) -> None:
    """:func:`_dp8` with the general closed loop and a constraint of any degree."""
    _dp8(z, h, K, zn, xqn, mode, False, False, p, pc, ctl, coef)


@_inline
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


@_jit
def _abs_work_dense(x: Array, F: Array, th_end: float, w1: float) -> float:
    """``int |P| dt`` over ``[t, t + th_end h]`` (``w1`` is ``E`` at its end) where the power ``P = dE/dt`` changes
    sign: split at the power's zero, found on the order-7 dense output ``F`` of ``E`` (component 4) by the
    Illinois method on ``dE/dth`` (a few iterations; the 60 bisections it replaced cost ~1 us a sign change)."""
    a, b = 0.0, th_end
    _e, fa = dp.dense_component(x, F, a, 4)
    _e, fb = dp.dense_component(x, F, b, 4)
    c = b
    if (fa > 0.0) == (fb > 0.0):  # no sign change of the interpolant's slope: split where it is smallest
        c = a if abs(fa) < abs(fb) else b
    else:
        side = 0
        for _ in range(60):
            c_old = c
            c = (a * fb - b * fa) / (fb - fa)
            _e, fc = dp.dense_component(x, F, c, 4)
            if fc == 0.0 or abs(c - c_old) < 1e-15:
                break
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
    wm, _de = dp.dense_component(x, F, c, 4)
    return abs(wm - x[4]) + abs(w1 - wm)


@_inline
def _foot_xq(xq: Array, L: float, tg: float) -> tuple[float, float, float, float]:
    """Swing foot ``(x, vx, vy, height above the slope's line)`` from :data:`XQ_COLUMNS` (no trigonometric
    calls: ``sin/cos(q1 - q2)`` from the angle-difference identities); the generated ``swing_foot``'s formulas."""
    return _foot_t(xq[6], xq[7], xq[8], xq[9], xq[2], xq[3], L, tg)


@_inline
def _foot_t(s1: float, c1: float, s2: float, c2: float, dq1: float, dq2: float, L: float,
            tg: float) -> tuple[float, float, float, float]:
    """:func:`_foot_xq` from the sines and cosines of ``q1, q2`` and the rates."""
    s12 = s1 * c2 - c1 * s2
    c12 = c1 * c2 + s1 * s2
    px = L * (s2 + s12)
    w = dq1 - dq2
    return px, L * (c2 * dq2 + c12 * w), L * (s12 * w - s2 * dq2), px * tg + L * (c2 - c12)


@_inline
def _fn_xq(xq: Array, p: Array) -> float:
    """``Fn`` (:func:`_normal_force`) from :data:`XQ_COLUMNS`."""
    s1 = xq[6]
    c1 = xq[7]
    s2 = xq[8]
    c2 = xq[9]
    return _normal_force_t(s2, c2, s1 * c2 - c1 * s2, c1 * c2 + s1 * s2, xq[2], xq[3], xq[4], xq[5], p)


@_inline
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


@_jit
def _record_node(nodes: Array, n: int, k: int, t: float, xq: Array, z: Array, f: Array) -> int:
    """A row of :data:`NODE_COLUMNS` from :data:`XQ_COLUMNS` and the output coordinates ``z`` with their rates
    ``f``."""
    if n >= nodes.shape[0]:
        return n + 1
    nodes[n, 10] = z[0]
    nodes[n, 11] = z[2]
    nodes[n, 12] = f[2]
    nodes[n, 0] = k
    nodes[n, 1] = t
    for i in range(4):
        nodes[n, 2 + i] = xq[i]
    nodes[n, 6] = xq[2]
    nodes[n, 7] = xq[3]
    nodes[n, 8] = xq[4]
    nodes[n, 9] = xq[5]
    return n + 1


@_jit
def _guard_at(z: Array, mode: int, ctl: Array, coef: Array, L: float, tg: float, step_height: float) -> float:
    """The guard ``height - step_height`` at a state ``z`` in output coordinates."""
    b, _d1, _d2 = _bezier(coef, (z[1] - ctl[1]) / (ctl[2] - ctl[1]), mode)
    s1, c1 = _sincos(z[0] + b)
    s2, c2 = _sincos(z[1])
    _px, _vx, _vy, height = _foot_t(s1, c1, s2, c2, 0.0, 0.0, L, tg)
    return height - step_height


@_jit
def _event_root(z: Array, F: Array, zi: Array, which: int, q2b: float, mode: int, ctl: Array, coef: Array,
                L: float, tg: float, step_height: float, e0: float, e1: float) -> float:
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
            fc = _guard_at(zi, mode, ctl, coef, L, tg, step_height)
        else:
            fc = zi[1] - q2b
        if fc == 0.0 or abs(c - c_old) < 1e-14:
            break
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
    return c


@_jit
def _record_inside(nodes: Array, nn: int, k: int, t: float, h: float, frac: float, z: Array, F: Array, zi: Array,
                   fi: Array, xq: Array, mode: int, exact: bool, p: Array, pc: Array, ctl: Array,
                   coef: Array) -> int:
    """Nodes inside a step (dense output ``F`` of ``[t, t + h]``) at ``t + j frac h / 4``, ``j = 1, 2, 3``, so
    that the cubic Hermite resampling of :func:`explorer.simulate.walk` stays accurate over long steps."""
    for j in range(1, 4):
        th = 0.25 * j * frac
        dp.dense_eval(z, F, th, zi)
        _rhs(zi, mode, exact, p, pc, ctl, coef, fi, xq)
        nn = _record_node(nodes, nn, k, t + th * h, xq, zi, fi)
    return nn


SNAP = 1e-6  # s: an event this close is reached by one Heun step instead of a DOP853 step + dense output


@_jit
def _heun(z: Array, dt: float, K: Array, zs: Array, xq: Array, mode: int, exact: bool, p: Array, pc: Array,
          ctl: Array, coef: Array) -> float:
    """Advance ``z`` in place by ``dt`` (``<= SNAP``) with Heun's method (``K[0] = f(z)``, ``K[1]`` and ``xq`` are
    overwritten; local error ``O(dt^3)``, far below the tolerances for ``dt <= 1e-6`` s); returns ``|E(t + dt) -
    E(t)|``."""
    for i in range(NX):
        zs[i] = z[i] + dt * K[0, i]
    _rhs(zs, mode, exact, p, pc, ctl, coef, K[1], xq)
    e0 = z[4]
    for i in range(NX):
        z[i] += 0.5 * dt * (K[0, i] + K[1, i])
    return abs(z[4] - e0)


@_inline
def _back(x: Array, z: Array, xq: Array) -> None:
    """The original coordinates into ``x`` (state from ``xq``, integrals from ``z``)."""
    for i in range(4):
        x[i] = xq[i]
    x[4] = z[4]
    x[5] = z[5]


@_jit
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
    x, z, K, zs, zn, zi, F = _borrow(x), _borrow(z), _borrow(K), _borrow(zs), _borrow(zn), _borrow(zi), _borrow(F)
    xq, xqn, xqs = _borrow(xq), _borrow(xqn), _borrow(xqs)
    p, pc, ctl, coef, nodes = _borrow(p), _borrow(pc), _borrow(ctl), _borrow(coef), _borrow(nodes)
    t = 0.0
    mode = _mode(x[1], ctl)
    ispan = 1.0 / (ctl[2] - ctl[1])
    b, d1, _d2 = _bezier(coef, (x[1] - ctl[1]) * ispan, mode)
    z[0] = x[0] - b
    z[1] = x[1]
    z[2] = x[2] - d1 * ispan * x[3]
    z[3] = x[3]
    z[4] = 0.0
    z[5] = 0.0
    _rhs(z, mode, exact, p, pc, ctl, coef, K[0], xq)
    nfev = 1
    st = _fails_fn(z, K[0], _fn_xq(xq, p))
    if record:
        nn = _record_node(nodes, nn, k, t, xq, z, K[0])
    if st != OK:
        _back(x, z, xq)
        return st, t, nfev, h, nn, 0.0
    h_first = -1.0
    wabs = 0.0
    rejected = False
    NS = dp.N_STAGES
    L = p[_L]
    tg = np.tan(p[GAMMA_INDEX])
    estrin = coef.shape[0] == 3 * ESTRIN + 4
    kind = (2 if exact else 1) if estrin else 0
    if mode != 0:  # a start just outside [0, 1] (a fixed point starts at tau ~ -1e-12): snap to the boundary
        dt = ((ctl[1] if mode < 0 else ctl[2]) - z[1]) / z[3]
        if 0.0 < dt <= SNAP:
            wabs += _heun(z, dt, K, zs, xqs, mode, exact, p, pc, ctl, coef)
            t += dt
            mode = 0
            _rhs(z, mode, exact, p, pc, ctl, coef, K[0], xq)
            nfev += 2
            if record:
                nn = _record_node(nodes, nn, k, t, xq, z, K[0])
            st = _fails_fn(z, K[0], _fn_xq(xq, p))
            if st != OK:
                _back(x, z, xq)
                return st, t, nfev, h, nn, wabs
    _px, _vx, _vy, g_prev = _foot_xq(xq, L, tg)
    g_prev -= step_height
    fn_x = _fn_xq(xq, p)  # Fn at the current state, carried from step to step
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
        xsw_new, _vx, _vy, g_new = _foot_xq(xqn, L, tg)
        g_new -= step_height
        hit = g_prev > 0.0 and g_new <= 0.0 and xsw_new > margin
        new_mode = _mode(zn[1], ctl)
        if hit or new_mode != mode:
            for s in range(NS + 1, dp.N_STAGES_DENSE):
                dp.stage_input(z, h, K, s, zs)
                _rhs(zs, mode, exact, p, pc, ctl, coef, K[s], xqs)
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
                q2b = ctl[2] if (mode + next_mode) > 0 else ctl[1]
                th_m = _event_root(z, F, zi, 1, q2b, mode, ctl, coef, L, tg, step_height, z[1] - q2b, zn[1] - q2b)
            if hit:
                th_g = _event_root(z, F, zi, 0, q2b, mode, ctl, coef, L, tg, step_height, g_prev, g_new)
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
                _px, vx, vy, hh = _foot_xq(xqn, L, tg)
                e, de = hh - step_height, vy + vx * tg
            else:
                e, de = zn[1] - q2b, f[1]
            delta = -e / de if de != 0.0 else 0.0
            for i in range(NX):
                zn[i] += delta * f[i]
            c += delta
            if K[0, 4] * f[4] < 0.0:
                wabs += _abs_work_dense(z, F, c / h, zn[4])
            else:
                wabs += abs(zn[4] - z[4])
            for i in range(NX):
                z[i] = zn[i]
            t += c
            if not guard_first:
                mode = next_mode
            _rhs(z, mode, exact, p, pc, ctl, coef, K[0], xq)
            nfev += 1
            if record:
                nn = _record_node(nodes, nn, k, t, xq, z, K[0])
            st = _fails_fn(z, K[0], _fn_xq(xq, p))
            if guard_first or st != OK:
                _back(x, z, xq)
                return st, t, nfev, h_first, nn, wabs
            # Heel strike right at the phase boundary (a nominal step strikes at tau = 1, so the two events are
            # ~1e-12 s apart and their order is decided by rounding): a guard already crossed at the boundary, or
            # within SNAP ahead, ends the step here (Heun to the guard's linear estimate, then the projection).
            px_b, vx, vy, g_b = _foot_xq(xq, L, tg)
            g_b -= step_height
            if g_prev > 0.0 and px_b > margin:
                de = vy + vx * tg
                if g_b <= 0.0 or (de < 0.0 and -g_b / de <= SNAP):
                    dt = -g_b / de if de < 0.0 else 0.0
                    if dt > 0.0:
                        wabs += _heun(z, dt, K, zs, xqs, mode, exact, p, pc, ctl, coef)
                        t += dt
                        _rhs(z, mode, exact, p, pc, ctl, coef, K[0], xq)
                        nfev += 2
                    _px, vx, vy, hh = _foot_xq(xq, L, tg)
                    de = vy + vx * tg
                    delta = -(hh - step_height) / de if de != 0.0 else 0.0
                    for i in range(NX):
                        z[i] += delta * K[0, i]
                    t += delta
                    _rhs(z, mode, exact, p, pc, ctl, coef, K[0], xq)
                    nfev += 1
                    if record:
                        nn = _record_node(nodes, nn, k, t, xq, z, K[0])
                    _back(x, z, xq)
                    return _fails_fn(z, K[0], _fn_xq(xq, p)), t, nfev, h_first, nn, wabs
            g_prev = g_b
            fn_x = _fn_xq(xq, p)
            h = max(h_next, 1e-3 * h)
            continue
        sign_change = K[0, 4] * K[NS, 4] < 0.0
        # a brief negative normal force between two accepted steps (near mid-stance) is looked for on
        # the dense output whenever Fn at either end is below FN_WATCH of the weight
        fn_new = _fn_xq(xqn, p)
        fn_low = min(fn_x, fn_new) < FN_WATCH * (p[3] + 2.0 * p[2]) * p[5]
        if record or sign_change or fn_low:
            for s in range(NS + 1, dp.N_STAGES_DENSE):
                dp.stage_input(z, h, K, s, zs)
                _rhs(zs, mode, exact, p, pc, ctl, coef, K[s], xqs)
            dp.dense_coefficients(z, zn, h, K, F)
            nfev += 3
        if fn_low:
            for j in range(1, FN_SAMPLES + 1):
                th = j / (FN_SAMPLES + 1.0)
                dp.dense_eval(z, F, th, zi)
                _rhs(zi, mode, exact, p, pc, ctl, coef, K[NS + 1], xqs)
                nfev += 1
                if _fn_xq(xqs, p) < 0.0:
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


@_jit
def walk_kernel(x0: Array, nsteps: int, heights: Array, p: Array, pc: Array, ctl: Array, alpha: Array,
                rtol: float, atol: float, t_max: float, margin: float, rec: Array, record_steps: bool, nodes: Array,
                record_nodes: bool) -> tuple[int, int, float, int, int, float, float, float]:
    """Walk up to ``nsteps`` steps from the post-impact state ``x0``; ``heights[k]`` is the next foothold's
    height for step ``k`` (relative to the current stance foot).

    Returns ``(status, steps completed, time in the failing step, node count, rhs evaluations,
    sum of step velocities, sum of SCOT, sum of step durations)``. With ``record_steps`` each completed
    step writes a row of :data:`REC_COLUMNS` into ``rec``; with ``record_nodes`` every accepted step
    writes a row of :data:`NODE_COLUMNS` into ``nodes`` (status :data:`NODES_FULL` when it is full).
    """
    cz = ctl.copy()
    if ctl[0] > 0.5:
        coef = bezier_coefficients(alpha)  # Taylor form about tau = 1/2
    else:  # no controller: b = 0, so the output coordinates are the original ones (y = q1)
        coef = np.zeros_like(bezier_coefficients(alpha))
        cz[1] = 0.0
        cz[2] = 1.0
    same = p.shape[0] == pc.shape[0]
    if same:
        for i in range(p.shape[0]):
            same = same and p[i] == pc[i]
    exact = ctl[0] > 0.5 and same and not ctl[5] > 0.0  # see _field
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
    Wi = np.empty((6, 7))
    xp = np.empty(8)
    for i in range(4):
        x[i] = x0[i]
    cg = np.cos(p[GAMMA_INDEX])
    weight = (p[_MH] + 2.0 * p[_M]) * p[_G]
    h = 0.01
    nn = 0
    nfev = 0
    sum_v = 0.0
    sum_scot = 0.0
    sum_t = 0.0
    for k in range(nsteps):
        xstart0, xstart1, xstart2, xstart3 = x[0], x[1], x[2], x[3]
        st, t, ne, h_first, nn, work_abs = _step(x, z, K, zs, zn, zi, F, xq, xqn, xqs, p, pc, cz, coef, exact,
                                                 rtol, atol, t_max, heights[k], margin, h, k, nodes, nn,
                                                 record_nodes)
        nfev += ne
        if record_nodes and nn > nodes.shape[0]:
            return NODES_FULL, k, t, nn, nfev, sum_v, sum_scot, sum_t
        if st != OK:
            return st, k, t, nn, nfev, sum_v, sum_scot, sum_t
        if h_first > 0.0:
            h = h_first
        _impact(x, p, RELABEL, Wi, xp)
        if not (xp[5] > 0.0 and xp[7] >= 0.0):  # the vertical impulse, the trailing foot's vertical velocity
            return INVALID_IMPACT, k, t, nn, nfev, sum_v, sum_scot, sum_t
        px, py, _vx, _vy, _hh = _foot(x[0:2], x[2:4], p)
        length = px / cg
        scot = work_abs / (weight * length)
        sum_v += length / t
        sum_scot += scot
        sum_t += t
        if record_steps:
            r = rec[k]
            r[0] = t
            r[1] = length
            r[2] = work_abs
            r[3] = x[5]
            r[4] = px
            r[5] = py
            r[6] = xstart0
            r[7] = xstart1
            r[8] = xstart2
            r[9] = xstart3
            for i in range(4):
                r[10 + i] = x[i]
                r[14 + i] = xp[i]
        for i in range(4):
            x[i] = xp[i]
        for i in range(4):
            if not np.isfinite(x[i]):
                return NONFINITE, k + 1, 0.0, nn, nfev, sum_v, sum_scot, sum_t
    return OK, nsteps, 0.0, nn, nfev, sum_v, sum_scot, sum_t


@numba.njit(cache=True, parallel=True, error_model="numpy")
def many_kernel(x0s: Array, heights: Array, p: Array, pc: Array, ctl: Array, alpha: Array,
                rtol: float, atol: float, t_max: float, margin: float) -> tuple[Any, Any, Any, Any]:
    """Trials in parallel: row ``i`` starts at ``x0s[i]`` on the terrain ``heights[i]`` (its length is the
    step budget). Returns per-trial ``(status, steps completed, mean step velocity, mean SCOT)``."""
    n = x0s.shape[0]
    nsteps = heights.shape[1]
    status = np.empty(n, dtype=np.int64)
    done = np.empty(n, dtype=np.int64)
    mean_v = np.empty(n)
    mean_scot = np.empty(n)
    rec = np.empty((1, len(REC_COLUMNS)))
    nodes = np.empty((1, len(NODE_COLUMNS)))
    for i in numba.prange(n):
        st, k, _t, _nn, _ne, sv, ss, _st = walk_kernel(x0s[i], nsteps, heights[i], p, pc, ctl, alpha, rtol,
                                                       atol, t_max, margin, rec, False, nodes, False)
        status[i] = st
        done[i] = k
        mean_v[i] = sv / k if k > 0 else np.nan
        mean_scot[i] = ss / k if k > 0 else np.nan
    return status, done, mean_v, mean_scot


@_jit
def constraint_kernel(Q2: Array, ctl: Array, alpha: Array) -> Array:
    """Rows ``[b, db/dq2, d2b/dq2^2]`` of the constraint at the stance angles ``Q2``, on the piece the walker uses
    there (:func:`_mode`); zeros without a controller (``ctl[0] = 0``, where the walker's ``y`` is ``q1``)."""
    out = np.zeros((Q2.shape[0], 3))
    if ctl[0] <= 0.5:
        return out
    coef = bezier_coefficients(alpha)
    ispan = 1.0 / (ctl[2] - ctl[1])
    for k in range(Q2.shape[0]):
        b, d1, d2 = _bezier(coef, (Q2[k] - ctl[1]) * ispan, _mode(Q2[k], ctl))
        out[k, 0] = b
        out[k, 1] = d1 * ispan
        out[k, 2] = d2 * ispan * ispan
    return out


@_jit
def outputs_kernel(X: Array, p: Array, pc: Array, ctl: Array, alpha: Array) -> Array:
    """Rows ``[u, Fn, Ft, s, w, B3]`` at the states ``X[k] = [q1, q2, dq1, dq2]``."""
    out = np.empty((X.shape[0], 6))
    coef = bezier_coefficients(alpha)
    for k in range(X.shape[0]):
        x = X[k]
        a0, a1, u, M10, M11, det, _c = _closed_loop(x, _mode(x[1], ctl), p, pc, ctl, coef)
        ddq = np.empty(2)
        ddq[0] = a0
        ddq[1] = a1
        Ft, Fn = _GRF(x[0:2], x[2:4], ddq, p)
        _b1, _b2, B3, _b4, _b5 = _B(x[0:2], p)
        sq = np.sqrt(M11)
        out[k, 0] = u
        out[k, 1] = Fn
        out[k, 2] = Ft
        out[k, 3] = (M10 * x[2] + M11 * x[3]) / sq
        out[k, 4] = x[2] * np.sqrt(det) / sq
        out[k, 5] = B3
    return out
