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

__all__ = ["STATUS", "REC_COLUMNS", "NODE_COLUMNS", "walk_kernel", "many_kernel", "outputs_kernel", "RELABEL",
           "GAMMA_INDEX", "OK", "NODES_FULL"]

Array = NDArray[np.float64]

_jit = numba.njit(cache=True, fastmath=False, error_model="numpy")
# inlined at numba IR level into its callers: the per-stage right-hand side is called ~600 times per walking step,
# and a call with array arguments costs more than the arithmetic
_inline = numba.njit(cache=True, fastmath=False, error_model="numpy", inline="always")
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
# one row per accepted integration step (dense output): step index, local time, state, derivative
NODE_COLUMNS = ("step", "t", "q1", "q2", "dq1", "dq2", "ddq0", "ddq1", "ddq2", "ddq3")


_Me = _jit(_tl.extended_mass_matrix_flat)
_E = _jit(_tl.foot_jacobian_flat)


@_jit
def _impact(xm: Array, p: Array, S: Array) -> tuple[Any, Any, Any]:
    """Extended-coordinates impact and leg swap (the same equations as the generated ``impact_map``):
    ``(x_plus, impulse, old stance foot velocity)``."""
    q = xm[:2]
    Me = np.array(_Me(q, p)).reshape(4, 4)
    E = np.array(_E(q, p)).reshape(2, 4)
    A = np.zeros((6, 6))
    rhs = np.zeros(6)
    A[:4, :4] = Me
    A[:4, 4:] = -E.T
    A[4:, :4] = E
    for i in range(4):
        rhs[i] = Me[i, 0] * xm[2] + Me[i, 1] * xm[3]
    sol = np.linalg.solve(A, rhs)
    x_plus = np.empty(4)
    x_plus[:2] = S @ q
    x_plus[2:] = S @ sol[:2]
    return x_plus, sol[4:].copy(), sol[2:4].copy()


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


@_jit
def bezier_coefficients(alpha: Array) -> Array:
    """The Bezier ``alpha`` (degree ``M``) in Taylor form about ``tau = 1/2``, for :func:`_bezier`: three blocks of
    ``2 n`` coefficients (``n = M // 2 + 1``, zero-padded), of ``b``, ``db/dtau`` and ``d2b/dtau2`` as polynomials
    in ``v = tau - 1/2``, then the two linear extensions ``[b(0), b'(0), b(1), b'(1)]``. The Taylor coefficients
    ``c_k = C(M, k) sum_i (Delta^k alpha)_i B_(i, M-k)(1/2)`` (forward differences, de Casteljau at 1/2); about the
    midpoint, ``|v| <= 1/2`` keeps Horner's scheme as well conditioned as de Casteljau."""
    M = alpha.shape[0] - 1
    n = M // 2 + 1
    c = np.zeros(2 * n)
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
    out = np.zeros(6 * n + 4)
    for k in range(M + 1):
        out[k] = c[k]
        if k >= 1:
            out[2 * n + k - 1] = k * c[k]
        if k >= 2:
            out[4 * n + k - 2] = k * (k - 1) * c[k]
    out[6 * n] = alpha[0]
    out[6 * n + 1] = M * (alpha[1] - alpha[0])
    out[6 * n + 2] = alpha[M]
    out[6 * n + 3] = M * (alpha[M] - alpha[M - 1])
    return out


@_inline
def _bezier(coef: Array, tau: float, mode: int) -> tuple[float, float, float]:
    """``(b, db/dtau, d2b/dtau2)`` from :func:`bezier_coefficients`. ``mode`` picks the piece: 0 the polynomial
    (also slightly outside ``[0, 1]``, inside an integration step that the walker cuts at the boundary), -1 / 1
    the linear (C1) extension below 0 / above 1.

    The three polynomials are evaluated together, each split into its even and odd parts in ``v^2`` (six
    independent Horner chains of length ``M / 2``): the right-hand side waits on this latency at every stage."""
    e = coef.shape[0] - 4
    if mode < 0:
        return coef[e] + coef[e + 1] * tau, coef[e + 1], 0.0
    if mode > 0:
        return coef[e + 2] + coef[e + 3] * (tau - 1.0), coef[e + 3], 0.0
    n2 = e // 3  # 2 n
    v = tau - 0.5
    w = v * v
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
def _mode(q2: float, ctl: Array) -> int:
    """The Bezier piece for the phase ``tau(q2)``: -1 below 0, 0 in ``[0, 1]``, 1 above 1 (0 without control)."""
    if ctl[0] <= 0.5:
        return 0
    tau = (q2 - ctl[1]) / (ctl[2] - ctl[1])
    if tau < 0.0:
        return -1
    if tau > 1.0:
        return 1
    return 0


@_inline
def _drift(s1: float, c1: float, s2: float, s12: float, dq1: float, dq2: float,
           p: Array) -> tuple[float, float, float, float, float]:
    """Hand-written two-link single support from the shared ``sin q1, cos q1, sin q2, sin(q1 - q2)``, without
    divisions: ``(N0, N1, M21, M22, det M)`` with ``M^-1 (-C dq - G) = N / det M`` and ``M^-1 B = [M22, -M21] /
    det M``. Checked against the generated ``single_support`` in the tests."""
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
    r0 = ks * dq2 * dq2 - G0
    r1 = ks * dq1 * (dq1 - 2.0 * dq2) - G1
    return M11 * r0 - M01 * r1, a * r1 - M01 * r0, M01, M11, a * M11 - M01 * M01


@_inline
def _closed_loop_s(q1: float, q2: float, dq1: float, dq2: float, mode: int, p: Array, pc: Array, ctl: Array,
                   coef: Array) -> tuple[float, float, float, float, float, float, float]:
    """``(ddq1, ddq2, u, M21, M22, det M, s w B3)`` at ``x`` on the Bezier piece ``mode`` (``coef`` from
    :func:`bezier_coefficients`, see :func:`_bezier`); ``ctl = [on, q2s, q2e, Kp, Kd, lim, same]`` (``lim <= 0``: no
    torque limit; ``same`` is 1 when ``pc`` equals ``p``, informational).

    One sine and cosine per angle, two divisions on the critical path: with ``f = N / det``, ``g = [M22, -M21] /
    det`` (controller's model), ``u = (-Kp y - Kd dy - Lf2h) / LgLfh = ((v + s2 dq2^2) det - N0 + sl N1) / (M22 + sl
    M21)``. ``s w B3 = (M21 dq1 + M22 dq2) dq1 L Lc m sin q1 / M22^(3/2)`` (``B3 = L Lc m sin q1 / sqrt(M22 det
    M)``)."""
    s1 = np.sin(q1)
    c1 = np.cos(q1)
    s2 = np.sin(q2)
    c2 = np.cos(q2)
    s12 = s1 * c2 - c1 * s2
    N0, N1, M10, M11, det = _drift(s1, c1, s2, s12, dq1, dq2, p)
    # Branch-free: the control law is evaluated even when the controller is off (``ctl[0] = 0``, where ``ctl[1] =
    # ctl[2]`` may make it inf or NaN: the kernels use NumPy's error model) and then selected; the controller's
    # model always comes from ``pc`` (the same array as ``p`` when ``ctl[6]`` says so). A branch on any of these
    # flags costs more latency than the arithmetic it skips (measured: 79 ns against 53 ns per evaluation).
    ispan = 1.0 / (ctl[2] - ctl[1])
    b, d1, d2 = _bezier(coef, (q2 - ctl[1]) * ispan, mode)
    sl = d1 * ispan
    s2d = d2 * ispan * ispan
    cN0, cN1, cM10, cM11, cdet = _drift(s1, c1, s2, s12, dq1, dq2, pc)
    v = -ctl[3] * (q1 - b) - ctl[4] * (dq1 - sl * dq2)
    u = ((v + s2d * dq2 * dq2) * cdet - cN0 + sl * cN1) / (cM11 + sl * cM10)
    lim = ctl[5] if ctl[5] > 0.0 else np.inf
    u = min(max(u, -lim), lim)
    u = u if ctl[0] > 0.5 else 0.0
    idet = 1.0 / det
    coupling = (M10 * dq1 + M11 * dq2) * dq1 * (p[0] * p[1] * p[2] * s1) / (M11 * np.sqrt(M11))
    return (N0 + M11 * u) * idet, (N1 - M10 * u) * idet, u, M10, M11, det, coupling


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
    L = p[0]
    Lc = p[1]
    m = p[2]
    mH = p[3]
    s2 = np.sin(x[1])
    c2 = np.cos(x[1])
    e = x[0] - x[1]
    w = x[2] - x[3]
    A = -s2 * a1 - c2 * x[3] * x[3]  # d2/dt2 cos q2
    Bq = -np.sin(e) * (a0 - a1) - np.cos(e) * w * w  # d2/dt2 cos(q1 - q2)
    return (mH * L + m * (2.0 * L - Lc)) * A - m * Lc * Bq + (mH + 2.0 * m) * p[5]


@_inline
def _rhs_s(q1: float, q2: float, dq1: float, dq2: float, mode: int, p: Array, pc: Array, ctl: Array,
           coef: Array) -> tuple[float, float, float, float, float, float]:
    """The augmented closed-loop field ``(dq1, dq2, ddq1, ddq2, u dq1, s w B3)`` at a state given as scalars."""
    a0, a1, u, _m10, _m11, _det, coupling = _closed_loop_s(q1, q2, dq1, dq2, mode, p, pc, ctl, coef)
    return dq1, dq2, a0, a1, u * dq1, coupling


@_jit
def _rhs(x: Array, mode: int, p: Array, pc: Array, ctl: Array, coef: Array, out: Array) -> None:
    f0, f1, f2, f3, f4, f5 = _rhs_s(x[0], x[1], x[2], x[3], mode, p, pc, ctl, coef)
    out[0] = f0
    out[1] = f1
    out[2] = f2
    out[3] = f3
    out[4] = f4
    out[5] = f5


NX = 6
FN_WATCH = 0.1  # fraction of the weight below which Fn is also checked inside accepted steps
FN_SAMPLES = 6  # dense-output points per accepted step for that check


_NZ_START, _NZ_COL, _NZ_VAL = dp.NZ_START, dp.NZ_COL, dp.NZ_VAL  # module-level constants: frozen into the code


@_inline
def _dp8(x: Array, h: float, K: Array, xs: Array, xn: Array, mode: int, p: Array, pc: Array, ctl: Array,
         coef: Array) -> None:
    """DOP853 step ``h`` from ``x`` (``K[0] = f(x)``): ``xn`` and ``K[1..12]`` (``K[12] = f(xn)``).

    The stage inputs are formed in scalars and the right-hand side (:func:`_rhs_s`) is inlined: one call per
    step instead of one per stage (a compiled call with array arguments costs more than the stage's
    arithmetic). ``xs`` is unused (kept for the callers' signature)."""
    for s in range(1, dp.N_STAGES + 1):
        y0 = x[0]
        y1 = x[1]
        y2 = x[2]
        y3 = x[3]
        y4 = x[4]
        y5 = x[5]
        for e in range(_NZ_START[s], _NZ_START[s + 1]):  # the nonzero A[s, j] (no test on zeros)
            j = _NZ_COL[e]
            ha = h * _NZ_VAL[e]
            y0 += ha * K[j, 0]
            y1 += ha * K[j, 1]
            y2 += ha * K[j, 2]
            y3 += ha * K[j, 3]
            y4 += ha * K[j, 4]
            y5 += ha * K[j, 5]
        f0, f1, f2, f3, f4, f5 = _rhs_s(y0, y1, y2, y3, mode, p, pc, ctl, coef)
        K[s, 0] = f0
        K[s, 1] = f1
        K[s, 2] = f2
        K[s, 3] = f3
        K[s, 4] = f4
        K[s, 5] = f5
        if s == dp.N_STAGES:
            xn[0] = y0
            xn[1] = y1
            xn[2] = y2
            xn[3] = y3
            xn[4] = y4
            xn[5] = y5


@_jit
def _abs_work_dense(x: Array, F: Array, th_end: float, p0: float, w1: float) -> float:
    """``int |P| dt`` over ``[t, t + th_end h]`` where the power ``P = dE/dt`` changes sign (``p0`` its sign at
    the start): split at the power's zero, found on the order-7 dense output ``F`` of ``E`` (component 4)."""
    lo, hi = 0.0, th_end
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        _e, de = dp.dense_component(x, F, mid, 4)
        if (de > 0.0) == (p0 > 0.0):
            lo = mid
        else:
            hi = mid
    wm, _de = dp.dense_component(x, F, 0.5 * (lo + hi), 4)
    return abs(wm - x[4]) + abs(w1 - wm)


@_inline
def _height(x: Array, p: Array, step_height: float) -> tuple[float, float]:
    px, _py, _vx, _vy, height = _foot((x[0], x[1]), (x[2], x[3]), p)  # tuples: no array views to build
    return height - step_height, px


@_inline
def _fails_fn(x: Array, f: Array, fn: float) -> int:
    """Failure status of a state ``x`` with derivative ``f`` and normal force ``fn`` (0 when walking on)."""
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


@_inline
def _fails(x: Array, f: Array, p: Array) -> int:
    """Failure status of a state ``x`` with derivative ``f`` (0 when walking on)."""
    return _fails_fn(x, f, _normal_force(x, f[2], f[3], p))


@_jit
def _record_node(nodes: Array, n: int, k: int, t: float, x: Array, f: Array) -> int:
    if n >= nodes.shape[0]:
        return n + 1
    nodes[n, 0] = k
    nodes[n, 1] = t
    for i in range(4):
        nodes[n, 2 + i] = x[i]
        nodes[n, 6 + i] = f[i]
    return n + 1


@_jit
def _event_root(x: Array, F: Array, xi: Array, which: int, q2b: float, p: Array, step_height: float, e0: float,
                e1: float) -> float:
    """Root ``th`` in ``(0, 1]`` of an event function on the dense output ``F`` of the bracketing step
    (Illinois regula falsi, ``e0``, ``e1`` its values at the ends, of opposite signs): ``which`` 0 is the guard
    ``height - step_height``, 1 the phase boundary ``q2 - q2b``."""
    a, fa, b, fb = 0.0, e0, 1.0, e1
    side = 0
    c = 1.0
    for _ in range(60):
        c_old = c
        c = (a * fb - b * fa) / (fb - fa)
        dp.dense_eval(x, F, c, xi)
        if which == 0:
            fc, _ = _height(xi, p, step_height)
        else:
            fc = xi[1] - q2b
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
def _record_inside(nodes: Array, nn: int, k: int, t: float, h: float, frac: float, x: Array, F: Array, xi: Array,
                   fi: Array, mode: int, p: Array, pc: Array, ctl: Array, coef: Array) -> int:
    """Nodes inside a step (dense output ``F`` of ``[t, t + h]``) at ``t + j frac h / 4``, ``j = 1, 2, 3``, so
    that the cubic Hermite resampling of :func:`explorer.simulate.walk` stays accurate over long steps."""
    for j in range(1, 4):
        th = 0.25 * j * frac
        dp.dense_eval(x, F, th, xi)
        _rhs(xi, mode, p, pc, ctl, coef, fi)
        nn = _record_node(nodes, nn, k, t + th * h, xi, fi)
    return nn


SNAP = 1e-6  # s: an event this close is reached by one Heun step instead of a DOP853 step + dense output


@_jit
def _heun(x: Array, dt: float, K: Array, xs: Array, mode: int, p: Array, pc: Array, ctl: Array,
          coef: Array) -> float:
    """Advance ``x`` in place by ``dt`` (``<= SNAP``) with Heun's method (``K[0] = f(x)``, ``K[1]`` is overwritten;
    local error ``O(dt^3)``, far below the tolerances for ``dt <= 1e-6`` s); returns ``|E(t + dt) - E(t)|``."""
    for i in range(NX):
        xs[i] = x[i] + dt * K[0, i]
    _rhs(xs, mode, p, pc, ctl, coef, K[1])
    e0 = x[4]
    for i in range(NX):
        x[i] += 0.5 * dt * (K[0, i] + K[1, i])
    return abs(x[4] - e0)


@_jit
def _step(x: Array, K: Array, xs: Array, xn: Array, xi: Array, F: Array, p: Array, pc: Array, ctl: Array,
          coef: Array, rtol: float, atol: float, t_max: float, step_height: float, margin: float,
          h: float, k: int, nodes: Array, nn: int, record: bool) -> tuple[int, float, int, float, int, float]:
    """Integrate one single-support phase from ``x`` (6 components, integrals zeroed) to heel strike.

    DOP853 steps (:mod:`explorer.dop853`), error norm over ``q, dq``. Two kinds of event end a step early:
    heel strike, and the phase ``tau`` leaving or entering ``[0, 1]``, where the constraint's second
    derivative jumps (its C1 linear extension): the right-hand side keeps the Bezier piece fixed over a
    step (:func:`_mode`), so every step integrates a smooth field. An accepted step whose end is past an
    event gets the order-7 dense output (3 more evaluations); the event's ``th`` is found on it, one exact
    DOP853 step of ``th h`` is taken from the step's start, and the end state is moved onto the event surface
    to second order (``x + delta f``, ``delta = -e / (de/dt)``, with ``delta`` of the order of the tolerance).

    On return ``x`` holds the pre-impact state (or the failing state). Returns ``(status, t, rhs
    evaluations, first accepted step size, node count, int |u dq1| dt)``.
    """
    x, K, xs, xn, xi, F = _borrow(x), _borrow(K), _borrow(xs), _borrow(xn), _borrow(xi), _borrow(F)
    p, pc, ctl, coef, nodes = _borrow(p), _borrow(pc), _borrow(ctl), _borrow(coef), _borrow(nodes)
    x[4] = 0.0
    x[5] = 0.0
    t = 0.0
    mode = _mode(x[1], ctl)
    _rhs(x, mode, p, pc, ctl, coef, K[0])
    nfev = 1
    st = _fails(x, K[0], p)
    if record:
        nn = _record_node(nodes, nn, k, t, x, K[0])
    if st != OK:
        return st, t, nfev, h, nn, 0.0
    h_first = -1.0
    wabs = 0.0
    rejected = False
    NS = dp.N_STAGES
    tg = np.tan(p[GAMMA_INDEX])
    if mode != 0:  # a start just outside [0, 1] (a fixed point starts at tau ~ -1e-12): snap to the boundary
        dt = ((ctl[1] if mode < 0 else ctl[2]) - x[1]) / x[3]
        if 0.0 < dt <= SNAP:
            wabs += _heun(x, dt, K, xs, mode, p, pc, ctl, coef)
            t += dt
            mode = 0
            _rhs(x, mode, p, pc, ctl, coef, K[0])
            nfev += 2
            if record:
                nn = _record_node(nodes, nn, k, t, x, K[0])
            st = _fails(x, K[0], p)
            if st != OK:
                return st, t, nfev, h, nn, wabs
    g_prev, _ = _height(x, p, step_height)
    fn_x = _normal_force(x, K[0, 2], K[0, 3], p)  # Fn at x, carried from step to step
    while t < t_max:
        if h < 1e-12:
            return UNDERFLOW, t, nfev, h_first, nn, wabs
        _dp8(x, h, K, xs, xn, mode, p, pc, ctl, coef)
        nfev += NS
        err = dp.error_norm(x, xn, h, K, rtol, atol, 4)
        if not np.isfinite(err):
            if h_first < 0.0:  # a non-finite trial step: retry smaller, then give up
                h *= 0.2
                rejected = True
                continue
            for i in range(NX):
                x[i] = xn[i]
            return NONFINITE, t + h, nfev, h_first, nn, wabs
        if err > 1.0:
            h *= dp.step_factor(err, True)
            rejected = True
            continue
        if h_first < 0.0:
            h_first = h
        h_next = h * dp.step_factor(err, rejected)
        rejected = False
        g_new, xsw_new = _height(xn, p, step_height)
        hit = g_prev > 0.0 and g_new <= 0.0 and xsw_new > margin
        new_mode = _mode(xn[1], ctl)
        if hit or new_mode != mode:
            for s in range(NS + 1, dp.N_STAGES_DENSE):
                dp.stage_input(x, h, K, s, xs)
                _rhs(xs, mode, p, pc, ctl, coef, K[s])
            nfev += dp.N_STAGES_DENSE - NS - 1
            dp.dense_coefficients(x, xn, h, K, F)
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
                th_m = _event_root(x, F, xi, 1, q2b, p, step_height, x[1] - q2b, xn[1] - q2b)
            if hit:
                th_g = _event_root(x, F, xi, 0, q2b, p, step_height, g_prev, g_new)
            guard_first = th_g <= th_m
            c = (th_g if guard_first else th_m) * h
            if record:
                nn = _record_inside(nodes, nn, k, t, h, c / h, x, F, xi, K[NS + 1], mode, p, pc, ctl, coef)
                nfev += 3
            _dp8(x, c, K, xs, xn, mode, p, pc, ctl, coef)
            nfev += NS
            f = K[NS]
            if guard_first:  # e = height - step_height, de/dt = vy + vx tan(gamma)
                _px, _py, vx, vy, hh = _foot(xn[0:2], xn[2:4], p)
                e, de = hh - step_height, vy + vx * tg
            else:
                e, de = xn[1] - q2b, f[1]
            delta = -e / de if de != 0.0 else 0.0
            for i in range(NX):
                xn[i] += delta * f[i]
            c += delta
            p0 = K[0, 4]
            if p0 * f[4] < 0.0:
                wabs += _abs_work_dense(x, F, c / h, p0, xn[4])
            else:
                wabs += abs(xn[4] - x[4])
            for i in range(NX):
                x[i] = xn[i]
            t += c
            if not guard_first:
                mode = next_mode
            _rhs(x, mode, p, pc, ctl, coef, K[0])
            nfev += 1
            if record:
                nn = _record_node(nodes, nn, k, t, x, K[0])
            st = _fails(x, K[0], p)
            if guard_first or st != OK:
                return st, t, nfev, h_first, nn, wabs
            # Heel strike right at the phase boundary (a nominal step strikes at tau = 1, so the two events are
            # ~1e-12 s apart and their order is decided by rounding): a guard already crossed at the boundary, or
            # within SNAP ahead, ends the step here (Heun to the guard's linear estimate, then the projection).
            g_b, px_b = _height(x, p, step_height)
            if g_prev > 0.0 and px_b > margin:
                _px, _py, vx, vy, _hh = _foot(x[0:2], x[2:4], p)
                de = vy + vx * tg
                if g_b <= 0.0 or (de < 0.0 and -g_b / de <= SNAP):
                    dt = -g_b / de if de < 0.0 else 0.0
                    if dt > 0.0:
                        wabs += _heun(x, dt, K, xs, mode, p, pc, ctl, coef)
                        t += dt
                        _rhs(x, mode, p, pc, ctl, coef, K[0])
                        nfev += 2
                    _px, _py, vx, vy, hh = _foot(x[0:2], x[2:4], p)
                    de = vy + vx * tg
                    delta = -(hh - step_height) / de if de != 0.0 else 0.0
                    for i in range(NX):
                        x[i] += delta * K[0, i]
                    t += delta
                    _rhs(x, mode, p, pc, ctl, coef, K[0])
                    nfev += 1
                    if record:
                        nn = _record_node(nodes, nn, k, t, x, K[0])
                    return _fails(x, K[0], p), t, nfev, h_first, nn, wabs
            g_prev = g_b
            fn_x = _normal_force(x, K[0, 2], K[0, 3], p)
            h = max(h_next, 1e-3 * h)
            continue
        sign_change = K[0, 4] * K[NS, 4] < 0.0
        # a brief negative normal force between two accepted steps (near mid-stance) is looked for on
        # the dense output whenever Fn at either end is below FN_WATCH of the weight
        fn_new = _normal_force(xn, K[NS, 2], K[NS, 3], p)
        fn_low = min(fn_x, fn_new) < FN_WATCH * (p[3] + 2.0 * p[2]) * p[5]
        if record or sign_change or fn_low:
            for s in range(NS + 1, dp.N_STAGES_DENSE):
                dp.stage_input(x, h, K, s, xs)
                _rhs(xs, mode, p, pc, ctl, coef, K[s])
            dp.dense_coefficients(x, xn, h, K, F)
            nfev += 3
        if fn_low:
            for j in range(1, FN_SAMPLES + 1):
                th = j / (FN_SAMPLES + 1.0)
                dp.dense_eval(x, F, th, xi)
                _rhs(xi, mode, p, pc, ctl, coef, K[NS + 1])
                nfev += 1
                if _normal_force(xi, K[NS + 1, 2], K[NS + 1, 3], p) < 0.0:
                    for i in range(NX):
                        x[i] = xi[i]
                    return FN_NEGATIVE, t + th * h, nfev, h_first, nn, wabs
        if record:
            nn = _record_inside(nodes, nn, k, t, h, 1.0, x, F, xi, K[NS + 1], mode, p, pc, ctl, coef)
            nfev += 3
        if sign_change:
            wabs += _abs_work_dense(x, F, 1.0, K[0, 4], xn[4])
        else:
            wabs += abs(xn[4] - x[4])
        t += h
        for i in range(NX):
            x[i] = xn[i]
            K[0, i] = K[NS, i]
        if record:
            nn = _record_node(nodes, nn, k, t, x, K[0])
        st = _fails_fn(x, K[0], fn_new)
        if st != OK:
            return st, t, nfev, h_first, nn, wabs
        fn_x = fn_new
        g_prev = g_new
        h = h_next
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
    coef = bezier_coefficients(alpha)  # Taylor form about tau = 1/2
    x = np.empty(NX)
    K = np.empty((dp.N_STAGES_DENSE, NX))
    F = np.empty((7, NX))
    xs = np.empty(NX)
    xn = np.empty(NX)
    xi = np.empty(NX)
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
        st, t, ne, h_first, nn, work_abs = _step(x, K, xs, xn, xi, F, p, pc, ctl, coef, rtol, atol,
                                                 t_max, heights[k], margin, h, k, nodes, nn, record_nodes)
        nfev += ne
        if record_nodes and nn > nodes.shape[0]:
            return NODES_FULL, k, t, nn, nfev, sum_v, sum_scot, sum_t
        if st != OK:
            return st, k, t, nn, nfev, sum_v, sum_scot, sum_t
        if h_first > 0.0:
            h = h_first
        xp, impulse, foot_v = _impact(x[0:4], p, RELABEL)
        if not (impulse[1] > 0.0 and foot_v[1] >= 0.0):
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
