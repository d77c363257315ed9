"""Compiled (numba) walking kernels of the two-link biped: many steps, failures, terrain, figures.

Closed loop (SPEC 4): ``ddq = f + g u`` with the plant's parameters ``p``; the HZD law
``u = (-Kp y - Kd dy - Lf2h) / LgLfh`` uses the controller's parameters ``pc``.

Integrated state (augmented, six components): ``x = [q1, q2, dq1, dq2, E, J]`` with
``dE/dt = u dq1`` (signed hip power) and ``dJ/dt = s w B3`` (the coupling). ``E`` and ``J`` ride
along in every Runge-Kutta stage (same order of accuracy as the state) but take no part in the
step-size control. The SCOT numerator ``int |u dq1| dt`` is accumulated at accepted steps from the
smooth ``E``: ``|E(t + h) - E(t)|`` where the power keeps its sign over the step, else split at the
power's zero on the cubic Hermite interpolant of ``E`` (integrating ``|u dq1|`` directly would put
kinks inside Runge-Kutta steps, which the error control does not see).
For the two-link model ``w = dq1 sqrt(det M / M22)`` and
``s = (M21 dq1 + M22 dq2) / sqrt(M22)`` (``Y = M^-1 F / ||M^-1 F||_M``, ``Yp = [0, 1] / sqrt(M22)``).

Integrator: Dormand-Prince 5(4), RMS error norm over ``q, dq``, step factor ``0.9 err^-1/5`` in
``[0.2, 5]``. Heel strike (guard ``h(x) = height - step_height`` crossing zero, foot ahead by the
margin): root on the cubic Hermite interpolant of the bracketing step, refined by secant iterations
on exact Dormand-Prince steps from the bracket's start.

Failure checks at every accepted step, inside the compiled loop (SPEC 5): ``dq2 <= 0``; ``|q2| >
pi/2``; hip height ``L cos q2 < L/2``; normal force ``Fn < 0`` (from the FSAL derivative, so no extra
evaluation); ``t > t_max``; non-finite state; invalid impact. Status codes are :data:`STATUS`.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

import explorer.generated.two_link as _tl

from .fastsim import _impact

__all__ = ["STATUS", "REC_COLUMNS", "NODE_COLUMNS", "walk_kernel", "many_kernel", "outputs_kernel", "RELABEL",
           "GAMMA_INDEX", "OK", "NODES_FULL"]

Array = NDArray[np.float64]

_jit = numba.njit(cache=True, fastmath=False)
_MCGB = _jit(_tl.single_support_flat)
_foot = _jit(_tl.swing_foot_flat)
_B = _jit(_tl.coupling_coefficients_flat)
_GRF = _jit(_tl.ground_reaction_flat)
RELABEL = np.array(_tl.RELABEL, dtype=np.float64)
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


@_jit
def _bezier(alpha: Array, work: Array, tau: float) -> tuple[float, float, float]:
    """``(b, db/dtau, d2b/dtau2)`` by de Casteljau's algorithm (stable, no powers); linear (C1) outside
    ``[0, 1]`` with the end slopes. ``work`` is a workspace of ``len(alpha)`` floats (no allocation here)."""
    M = alpha.shape[0] - 1
    if tau < 0.0:
        d0 = M * (alpha[1] - alpha[0])
        return alpha[0] + d0 * tau, d0, 0.0
    if tau > 1.0:
        d1 = M * (alpha[M] - alpha[M - 1])
        return alpha[M] + d1 * (tau - 1.0), d1, 0.0
    b = work
    for i in range(M + 1):
        b[i] = alpha[i]
    s = 1.0 - tau
    for r in range(1, M - 1):  # down to the three points of level M - 2
        for i in range(M + 1 - r):
            b[i] = s * b[i] + tau * b[i + 1]
    d2 = M * (M - 1) * (b[2] - 2.0 * b[1] + b[0])
    b0 = s * b[0] + tau * b[1]
    b1 = s * b[1] + tau * b[2]
    return s * b0 + tau * b1, M * (b1 - b0), d2


@_jit
def _closed_loop(x: Array, p: Array, pc: Array, ctl: Array, alpha: Array,
                 work: Array) -> tuple[float, float, float, float, float, float, float]:
    """``(ddq1, ddq2, u, M21, M22, det M, s w B3)`` at ``x``; ``ctl = [on, q2s, q2e, Kp, Kd, lim, same]``."""
    M00, M01, M10, M11, C00, C01, C10, C11, G0, G1, B0, B1 = _MCGB(x[0:2], x[2:4], p)
    dq1 = x[2]
    dq2 = x[3]
    r0 = -(C00 * dq1 + C01 * dq2) - G0
    r1 = -(C10 * dq1 + C11 * dq2) - G1
    det = M00 * M11 - M01 * M10
    f0 = (M11 * r0 - M01 * r1) / det
    f1 = (M00 * r1 - M10 * r0) / det
    g0 = (M11 * B0 - M01 * B1) / det
    g1 = (M00 * B1 - M10 * B0) / det
    u = 0.0
    if ctl[0] > 0.5:
        span = ctl[2] - ctl[1]
        b, d1, d2 = _bezier(alpha, work, (x[1] - ctl[1]) / span)
        sl = d1 / span
        s2 = d2 / (span * span)
        if ctl[6] > 0.5:
            cf0, cf1, cg0, cg1 = f0, f1, g0, g1
        else:
            P00, P01, P10, P11, D00, D01, D10, D11, H0, H1, E0, E1 = _MCGB(x[0:2], x[2:4], pc)
            e0 = -(D00 * dq1 + D01 * dq2) - H0
            e1 = -(D10 * dq1 + D11 * dq2) - H1
            cdet = P00 * P11 - P01 * P10
            cf0 = (P11 * e0 - P01 * e1) / cdet
            cf1 = (P00 * e1 - P10 * e0) / cdet
            cg0 = (P11 * E0 - P01 * E1) / cdet
            cg1 = (P00 * E1 - P10 * E0) / cdet
        Lf2h = cf0 - sl * cf1 - s2 * dq2 * dq2
        LgLfh = cg0 - sl * cg1
        u = (-ctl[3] * (x[0] - b) - ctl[4] * (dq1 - sl * dq2) - Lf2h) / LgLfh
        if ctl[5] > 0.0:
            u = min(max(u, -ctl[5]), ctl[5])
    _b1, _b2, B3, _b4, _b5 = _B(x[0:2], p)
    sq = np.sqrt(M11)
    coupling = (M10 * dq1 + M11 * dq2) / sq * dq1 * np.sqrt(det) / sq * B3
    return f0 + g0 * u, f1 + g1 * u, u, M10, M11, det, coupling


@_jit
def _rhs(x: Array, p: Array, pc: Array, ctl: Array, alpha: Array, work: Array, out: Array) -> None:
    a0, a1, u, _m10, _m11, _det, coupling = _closed_loop(x, p, pc, ctl, alpha, work)
    out[0] = x[2]
    out[1] = x[3]
    out[2] = a0
    out[3] = a1
    out[4] = u * x[2]
    out[5] = coupling


_A = np.array([[0, 0, 0, 0, 0, 0],
               [1 / 5, 0, 0, 0, 0, 0],
               [3 / 40, 9 / 40, 0, 0, 0, 0],
               [44 / 45, -56 / 15, 32 / 9, 0, 0, 0],
               [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0, 0],
               [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0]])
_B5 = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0])
_E5 = np.array([71 / 57600, 0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])
NX = 6


@_jit
def _dp_step(x: Array, h: float, K: Array, xs: Array, xn: Array, p: Array, pc: Array, ctl: Array,
             alpha: Array, work: Array) -> None:
    """Dormand-Prince step ``h`` from ``x`` (``K[0] = f(x)``): ``xn``, ``K[6] = f(xn)``, error in ``xs``."""
    for s in range(1, 6):
        for i in range(NX):
            acc = x[i]
            for j in range(s):
                acc += h * _A[s, j] * K[j, i]
            xs[i] = acc
        _rhs(xs, p, pc, ctl, alpha, work, K[s])
    for i in range(NX):
        acc = x[i]
        for j in range(6):
            acc += h * _B5[j] * K[j, i]
        xn[i] = acc
    _rhs(xn, p, pc, ctl, alpha, work, K[6])
    for i in range(4):
        acc = 0.0
        for j in range(7):
            acc += h * _E5[j] * K[j, i]
        xs[i] = acc


@_jit
def _hermite(x0: Array, f0: Array, x1: Array, f1: Array, h: float, th: float, out: Array) -> None:
    h00 = (1 + 2 * th) * (1 - th) ** 2
    h10 = th * (1 - th) ** 2
    h01 = th**2 * (3 - 2 * th)
    h11 = th**2 * (th - 1)
    for i in range(4):
        out[i] = h00 * x0[i] + h10 * h * f0[i] + h01 * x1[i] + h11 * h * f1[i]


@_jit
def _abs_work(w0: float, p0: float, w1: float, p1: float, h: float) -> float:
    """``int |P| dt`` over a step from ``E(t) = w0``, ``E(t + h) = w1`` and the power ``P = dE/dt`` at the ends."""
    if p0 * p1 >= 0.0:
        return abs(w1 - w0)
    lo, hi = 0.0, 1.0  # the zero of the Hermite interpolant's derivative (a quadratic with one root in (0, 1))
    for _ in range(60):
        th = 0.5 * (lo + hi)
        d = (6 * th * th - 6 * th) * (w0 - w1) / h + (3 * th * th - 4 * th + 1) * p0 + (3 * th * th - 2 * th) * p1
        if (d > 0.0) == (p0 > 0.0):
            lo = th
        else:
            hi = th
    th = 0.5 * (lo + hi)
    wm = ((1 + 2 * th) * (1 - th) ** 2 * w0 + th * (1 - th) ** 2 * h * p0 + th**2 * (3 - 2 * th) * w1
          + th**2 * (th - 1) * h * p1)
    return abs(wm - w0) + abs(w1 - wm)


@_jit
def _height(x: Array, p: Array, step_height: float) -> tuple[float, float]:
    px, _py, _vx, _vy, height = _foot(x[0:2], x[2:4], p)
    return height - step_height, px


@_jit
def _fails(x: Array, f: Array, p: Array) -> int:
    """Failure status of a state ``x`` with derivative ``f`` (0 when walking on)."""
    for i in range(4):
        if not np.isfinite(x[i]) or not np.isfinite(f[i]):
            return NONFINITE
    if x[3] <= 0.0:
        return FELL_BACK
    if abs(x[1]) > 0.5 * np.pi:
        return Q2_RANGE
    if np.cos(x[1]) < 0.5:
        return HIP_LOW
    _Ft, Fn = _GRF(x[0:2], x[2:4], f[2:4], p)
    if Fn < 0.0:
        return FN_NEGATIVE
    return OK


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
def _step(x: Array, K: Array, xs: Array, xn: Array, xi: Array, p: Array, pc: Array, ctl: Array, alpha: Array,
          work: Array, rtol: float, atol: float, t_max: float, step_height: float, margin: float, h: float,
          k: int, nodes: Array, nn: int, record: bool) -> tuple[int, float, int, float, int, float]:
    """Integrate one single-support phase from ``x`` (6 components, integrals zeroed) to heel strike.

    On return ``x`` holds the pre-impact state (or the failing state). Returns ``(status, t, rhs
    evaluations, first accepted step size, node count, int |u dq1| dt)``.
    """
    x[4] = 0.0
    x[5] = 0.0
    t = 0.0
    _rhs(x, p, pc, ctl, alpha, work, K[0])
    nfev = 1
    st = _fails(x, K[0], p)
    if record:
        nn = _record_node(nodes, nn, k, t, x, K[0])
    if st != OK:
        return st, t, nfev, h, nn, 0.0
    h_first = -1.0
    wabs = 0.0
    g_prev, _ = _height(x, p, step_height)
    while t < t_max:
        if h < 1e-12:
            return UNDERFLOW, t, nfev, h_first, nn, wabs
        _dp_step(x, h, K, xs, xn, p, pc, ctl, alpha, work)
        nfev += 6
        acc = 0.0
        for i in range(4):
            r = xs[i] / (atol + rtol * max(abs(x[i]), abs(xn[i])))
            acc += r * r
        err = np.sqrt(acc / 4)
        if not np.isfinite(err):
            if h_first < 0.0:  # a non-finite trial step: retry smaller, then give up
                h *= 0.2
                continue
            for i in range(NX):
                x[i] = xn[i]
            return NONFINITE, t + h, nfev, h_first, nn, wabs
        if err > 1.0:
            h = h * max(0.2, 0.9 * err ** -0.2)
            continue
        if h_first < 0.0:
            h_first = h
        g_new, xsw_new = _height(xn, p, step_height)
        if g_prev > 0.0 and g_new <= 0.0 and xsw_new > margin:
            # 1. root of the guard on the Hermite interpolant (no right-hand sides)
            lo, hi = 0.0, 1.0
            for _ in range(50):
                mid = 0.5 * (lo + hi)
                _hermite(x, K[0], xn, K[6], h, mid, xi)
                gm, _ = _height(xi, p, step_height)
                if gm > 0.0:
                    lo = mid
                else:
                    hi = mid
            c = 0.5 * (lo + hi) * h
            # 2. secant on exact steps from the bracket's start (K[0] is kept: stage 0 is f(x))
            a, ga = h, g_new
            for i in range(NX):
                xi[i] = xn[i]
            for _ in range(8):
                _dp_step(x, c, K, xs, xn, p, pc, ctl, alpha, work)
                nfev += 6
                gc, _ = _height(xn, p, step_height)
                for i in range(NX):
                    xi[i] = xn[i]
                if abs(gc) < 1e-13 or gc == ga:
                    break
                a, c, ga = c, c - gc * (c - a) / (gc - ga), gc
            w0, p0 = x[4], K[0, 4]
            for i in range(NX):
                x[i] = xi[i]
            _rhs(x, p, pc, ctl, alpha, work, K[0])
            nfev += 1
            wabs += _abs_work(w0, p0, x[4], K[0, 4], c)
            t += c
            if record:
                nn = _record_node(nodes, nn, k, t, x, K[0])
            st = _fails(x, K[0], p)
            return st, t, nfev, h_first, nn, wabs
        wabs += _abs_work(x[4], K[0, 4], xn[4], K[6, 4], h)
        t += h
        for i in range(NX):
            x[i] = xn[i]
            K[0, i] = K[6, i]
        if record:
            nn = _record_node(nodes, nn, k, t, x, K[0])
        st = _fails(x, K[0], p)
        if st != OK:
            return st, t, nfev, h_first, nn, wabs
        g_prev = g_new
        h = h * min(5.0, max(0.2, 0.9 * err ** -0.2)) if err > 0 else h * 5.0
    return NO_IMPACT, t, nfev, h_first, nn, wabs


@_jit
def walk_kernel(x0: Array, nsteps: int, heights: Array, p: Array, pc: Array, ctl: Array, alpha: Array, binom: Array,
                rtol: float, atol: float, t_max: float, margin: float, rec: Array, record_steps: bool, nodes: Array,
                record_nodes: bool) -> tuple[int, int, float, int, int, float, float, float]:
    """Walk up to ``nsteps`` steps from the post-impact state ``x0``; ``heights[k]`` is the next foothold's
    height for step ``k`` (relative to the current stance foot).

    Returns ``(status, steps completed, time in the failing step, node count, rhs evaluations,
    sum of step velocities, sum of SCOT, sum of step durations)``. With ``record_steps`` each completed
    step writes a row of :data:`REC_COLUMNS` into ``rec``; with ``record_nodes`` every accepted step
    writes a row of :data:`NODE_COLUMNS` into ``nodes`` (status :data:`NODES_FULL` when it is full).
    """
    work = np.empty(alpha.shape[0])  # the Bezier's workspace (``binom`` is not needed by de Casteljau)
    x = np.empty(NX)
    K = np.empty((7, NX))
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
        st, t, ne, h_first, nn, work_abs = _step(x, K, xs, xn, xi, p, pc, ctl, alpha, work, rtol, atol, t_max,
                                                 heights[k], margin, h, k, nodes, nn, record_nodes)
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


@numba.njit(cache=True, parallel=True)
def many_kernel(x0s: Array, heights: Array, p: Array, pc: Array, ctl: Array, alpha: Array, binom: Array,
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
        st, k, _t, _nn, _ne, sv, ss, _st = walk_kernel(x0s[i], nsteps, heights[i], p, pc, ctl, alpha, binom, rtol,
                                                       atol, t_max, margin, rec, False, nodes, False)
        status[i] = st
        done[i] = k
        mean_v[i] = sv / k if k > 0 else np.nan
        mean_scot[i] = ss / k if k > 0 else np.nan
    return status, done, mean_v, mean_scot


@_jit
def outputs_kernel(X: Array, p: Array, pc: Array, ctl: Array, alpha: Array, binom: Array) -> Array:
    """Rows ``[u, Fn, Ft, s, w, B3]`` at the states ``X[k] = [q1, q2, dq1, dq2]``."""
    out = np.empty((X.shape[0], 6))
    work = np.empty(alpha.shape[0])
    for k in range(X.shape[0]):
        x = X[k]
        a0, a1, u, M10, M11, det, _c = _closed_loop(x, p, pc, ctl, alpha, work)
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
