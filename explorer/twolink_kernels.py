"""Hand-written numba kernels of the two-link biped for the walker (:mod:`explorer.walker`): the closed-loop field,
the virtual constraint, the ground reaction, the swing foot and the impact.

Each is checked against the generated model code (:mod:`explorer.generated.two_link`) in
``tests/test_walker_kernels.py``. The closed-loop field is what the walker evaluates ~400 times a walking step,
each Runge-Kutta stage waiting on the last, so it is written for latency:

- :func:`_field` takes scalars and is inlined into the walker's stage loops; the flags ``exact`` and ``estrin`` are
  constants there (a branch on a run-time flag cost ~7 ns of ~35);
- :func:`_sincos` is fdlibm's kernel polynomial pair, inlined (14 ns for the C library's two calls, 9 ns);
- :func:`_bezier16` evaluates the constraint and its two derivatives by Estrin's scheme (four levels instead of
  Horner's fifteen), from the Taylor form about ``tau = 1/2`` (:func:`bezier_coefficients`);
- FMA contraction and NumPy's error model (no zero-division checks).

The sines and cosines the field computes are handed on (:data:`XQ_COLUMNS`), so the guard and the normal force at
an accepted step need no trigonometric call (:func:`_foot_xq`, :func:`_fn_xq`).
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numba.core import cgutils, types
from numba.extending import intrinsic
from numpy.typing import NDArray

import explorer.generated.two_link as _tl

Array = NDArray[np.float64]

_jit = numba.njit(cache=True, fastmath={"contract"}, error_model="numpy")
# inlined at numba IR level into its callers: the per-stage right-hand side is called ~400 times per walking step,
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


_Me = _jit(_tl.extended_mass_matrix_flat)


_E = _jit(_tl.foot_jacobian_flat)


@_jit
def _impact(xm: Array, p: Array, S: Array, W: Array, out: Array) -> None:
    """Extended-coordinates impact and leg swap (the same equations as the generated ``impact_map``) into ``out =
    [x_plus (4), impulse (2), old stance foot velocity (2)]``; ``W`` is a 6 x 7 workspace.

    ``[[Me, -E^T], [E, 0]] [dqe+, F] = [Me dqe-, 0]`` by Gaussian elimination in place, without pivoting: the first
    four pivots are those of the positive definite ``Me``, the last two those of the positive definite Schur
    complement ``E Me^-1 E^T`` (no allocation and no LAPACK call: it was a microsecond a walking step)."""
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


@_inline
def _constraint(coef: Array, q2: float, mode: int, ctl: Array, estrin: bool) -> tuple[float, float, float]:
    """The virtual constraint at the stance angle ``q2`` on the piece ``mode``: ``(b, db/dq2, d2b/dq2^2)``, with
    ``tau = (q2 - q2s) / (q2e - q2s)`` from ``ctl``; ``estrin``: ``coef`` is of a degree below 16
    (:func:`_bezier16`, no test on the layout; a constant where the walker's stage loops inline it)."""
    ispan = 1.0 / (ctl[2] - ctl[1])
    if estrin:
        b, d1, d2 = _bezier16(coef, (q2 - ctl[1]) * ispan, mode)
    else:
        b, d1, d2 = _bezier(coef, (q2 - ctl[1]) * ispan, mode)
    return b, d1 * ispan, d2 * ispan * ispan


# fdlibm's __kernel_sin / __kernel_cos minimax coefficients on [-pi/4, pi/4] (Sun Microsystems, freely
# redistributable): errors below one ulp there
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04


_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10


_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05


_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@_inline
def _sincos(x: float) -> tuple[float, float]:
    """``(sin x, cos x)``: for ``|x| <= pi/4`` (the angles of a walking step, but for ``q1`` near the end of steps
    longer than about ``0.77 L``) fdlibm's kernel polynomials, evaluated by Estrin's scheme and inlined (a dependent
    chain of the two calls to the C library took 14 ns, this 9 ns); the C library's ``sin`` and ``cos`` beyond."""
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
    b, sl, s2d = _constraint(coef, q2, mode, ctl, False)
    a0, a1, u, M10, M11, det = _hzd(s1, c1, s2, s12, q1 - b, dq1, dq2, sl, s2d, p, pc, ctl)
    return a0, a1, u, M10, M11, det, _coupling(s1, dq1, dq2, M10, M11, p)


@_jit
def _closed_loop(x: Array, mode: int, p: Array, pc: Array, ctl: Array,
                 coef: Array) -> tuple[float, float, float, float, float, float, float]:
    """:func:`_closed_loop_s` at the state array ``x``."""
    return _closed_loop_s(x[0], x[1], x[2], x[3], mode, p, pc, ctl, coef)


@_inline
def _normal_force(x: Array, a0: float, a1: float, p: Array) -> float:
    """Hand-written ``Fn`` (vertical ground reaction, docs/conventions.md) at ``x`` with accelerations
    ``(a0, a1)``: the hip and stance-leg CoM move with ``cos q2``, the swing-leg CoM with
    ``L cos q2 - Lc cos(q1 - q2)``. Checked against the generated ``ground_reaction`` in the tests."""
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
    b, sl, s2d = _constraint(coef, q2, mode, ctl, estrin)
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
