"""Compiled closed-loop walking steps for the two-link biped (numba).

The generated NumPy model code (``explorer/generated/two_link.py``) is compiled by numba as it is;
on top of it: the HZD feedback law, a Dormand-Prince 5(4) integrator with an adaptive step (PI
controller), and heel-strike location. An accepted step that brackets a valid guard crossing
(descending, foot ahead by :data:`.hybrid.AHEAD_MARGIN`) is refined by the secant method, each
trial point being a fresh Dormand-Prince step from the bracket's start, so that the event state is
as accurate as the integration itself. The reset is the same extended-coordinates impact map.

:func:`fast_step` mirrors :func:`.hybrid.reference_step` (the solve_ivp path): tests check they agree.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from math import comb
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

import explorer.generated.two_link as _tl

from .hybrid import AHEAD_MARGIN
from .hzd import VirtualConstraint

__all__ = ["FastStep", "fast_step", "compile_fastsim"]

Array = NDArray[np.float64]

_jit = numba.njit(cache=True, fastmath=False)
# The generated tuple-returning twins: no array is allocated on the hot path.
_MCGB = _jit(_tl.single_support_flat)
_foot = _jit(_tl.swing_foot_flat)
_Me = _jit(_tl.extended_mass_matrix_flat)
_E = _jit(_tl.foot_jacobian_flat)
_S = np.array(_tl.RELABEL, dtype=np.float64)
_GAMMA = _tl.PARAMETERS.index("gamma")  # the ground slope's position in the parameter vector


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
def _bezier(alpha: Array, binom: Array, tau: float) -> tuple[float, float, float]:
    M = alpha.shape[0] - 1
    if tau < 0.0:
        b0, d0, _ = _bezier(alpha, binom, 0.0)
        return b0 + d0 * tau, d0, 0.0
    if tau > 1.0:
        b1, d1, _ = _bezier(alpha, binom, 1.0)
        return b1 + d1 * (tau - 1.0), d1, 0.0
    b = 0.0
    d1 = 0.0
    d2 = 0.0
    for k in range(M + 1):
        b += alpha[k] * binom[M, k] * tau**k * (1 - tau) ** (M - k)
    for k in range(M):
        d1 += (alpha[k + 1] - alpha[k]) * binom[M - 1, k] * tau**k * (1 - tau) ** (M - 1 - k)
    for k in range(M - 1):
        d2 += (alpha[k + 2] - 2 * alpha[k + 1] + alpha[k]) * binom[M - 2, k] * tau**k * (1 - tau) ** (M - 2 - k)
    return b, M * d1, M * (M - 1) * d2


@_jit
def _drift(x: Array, p: Array) -> tuple[float, float, float, float]:
    """``f = M^-1 (-C dq - G)`` and ``g = M^-1 B`` of the two-link model (Cramer's rule, ``M > 0``)."""
    M00, M01, M10, M11, C00, C01, C10, C11, G0, G1, B0, B1 = _MCGB(x[:2], x[2:], p)
    dq = x[2:]
    r0 = -(C00 * dq[0] + C01 * dq[1]) - G0
    r1 = -(C10 * dq[0] + C11 * dq[1]) - G1
    det = M00 * M11 - M01 * M10
    return ((M11 * r0 - M01 * r1) / det, (M00 * r1 - M10 * r0) / det,
            (M11 * B0 - M01 * B1) / det, (M00 * B1 - M10 * B0) / det)


@_jit
def _rhs(x: Array, p: Array, pc: Array, ctl: Array, alpha: Array, binom: Array, out: Array) -> None:
    """Closed loop, written into ``out``: plant parameters ``p``, controller parameters ``pc``;
    ``ctl = [on, q2s, q2e, Kp, Kd, lim, same]`` (``same`` = 1 when the controller's model is the plant's)."""
    u = 0.0
    f0, f1, g0, g1 = _drift(x, p)
    if ctl[0] > 0.5:
        span = ctl[2] - ctl[1]
        b, d1, d2 = _bezier(alpha, binom, (x[1] - ctl[1]) / span)
        s = d1 / span
        s2 = d2 / span**2
        if ctl[6] > 0.5:
            cf0, cf1, cg0, cg1 = f0, f1, g0, g1
        else:
            cf0, cf1, cg0, cg1 = _drift(x, pc)
        Lf2h = cf0 - s * cf1 - s2 * x[3] ** 2
        LgLfh = cg0 - s * cg1
        u = (-ctl[3] * (x[0] - b) - ctl[4] * (x[2] - s * x[3]) - Lf2h) / LgLfh
        if ctl[5] > 0.0:
            u = min(max(u, -ctl[5]), ctl[5])
    out[0] = x[2]
    out[1] = x[3]
    out[2] = f0 + g0 * u
    out[3] = f1 + g1 * u


# Dormand-Prince 5(4) tableau
_A = np.array([[0, 0, 0, 0, 0, 0],
               [1 / 5, 0, 0, 0, 0, 0],
               [3 / 40, 9 / 40, 0, 0, 0, 0],
               [44 / 45, -56 / 15, 32 / 9, 0, 0, 0],
               [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0, 0],
               [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0]])
_B5 = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0])
_E5 = np.array([71 / 57600, 0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])


@_jit
def _dp_step(x: Array, h: float, K: Array, xs: Array, xn: Array, p: Array, pc: Array, ctl: Array,
             alpha: Array, binom: Array) -> None:
    """One Dormand-Prince step of size ``h`` from ``x`` (``K[0] = f(x)``): writes the new state into
    ``xn``, ``K[6] = f(xn)`` (first same as last) and the embedded local error estimate into ``xs``."""
    for s in range(1, 6):
        for i in range(4):
            acc = x[i]
            for j in range(s):
                acc += h * _A[s, j] * K[j, i]
            xs[i] = acc
        _rhs(xs, p, pc, ctl, alpha, binom, K[s])
    for i in range(4):
        acc = x[i]
        for j in range(6):
            acc += h * _B5[j] * K[j, i]
        xn[i] = acc
    _rhs(xn, p, pc, ctl, alpha, binom, K[6])
    for i in range(4):
        acc = 0.0
        for j in range(7):
            acc += h * _E5[j] * K[j, i]
        xs[i] = acc


@_jit
def _guard(x: Array, p: Array, step_height: float) -> tuple[float, float, float]:
    px, py, vx, vy, height = _foot(x[:2], x[2:], p)
    return height - step_height, vy + vx * np.tan(p[_GAMMA]), px


@_jit
def _hermite(x0: Array, f0: Array, x1: Array, f1: Array, h: float, th: float, out: Array) -> None:
    """Cubic Hermite interpolation on ``[t, t + h]`` at the fraction ``th`` (written into ``out``)."""
    h00 = (1 + 2 * th) * (1 - th) ** 2
    h10 = th * (1 - th) ** 2
    h01 = th**2 * (3 - 2 * th)
    h11 = th**2 * (th - 1)
    for i in range(4):
        out[i] = h00 * x0[i] + h10 * h * f0[i] + h01 * x1[i] + h11 * h * f1[i]


@_jit
def _step(x0: Array, p: Array, pc: Array, ctl: Array, alpha: Array, binom: Array, rtol: float, atol: float,
          t_max: float, step_height: float, margin: float) -> tuple[int, float, Array, int]:
    """Integrate to heel strike. Returns (status, t, x_minus, rhs_evals); status 0 ok, 1 fell back,
    2 no impact within t_max, 3 integration failed.

    Error control: Hairer's RMS norm of the embedded estimate, PI-free step factor 0.9 err^-1/5 in
    [0.2, 5]. Heel strike: the bracketing accepted step is searched on its cubic Hermite interpolant
    (free), then refined by exact Dormand-Prince steps from the bracket's start (secant on the
    guard), so the event state has the accuracy of the integration.
    """
    x = x0.copy()
    K = np.empty((7, 4))
    xs = np.empty(4)
    xn = np.empty(4)
    xi = np.empty(4)
    t = 0.0
    _rhs(x, p, pc, ctl, alpha, binom, K[0])
    nfev = 1
    h = 0.01
    g_prev, _, _ = _guard(x, p, step_height)
    while t < t_max:
        if h < 1e-12:
            return 3, t, x, nfev
        _dp_step(x, h, K, xs, xn, p, pc, ctl, alpha, binom)
        nfev += 6
        acc = 0.0
        for i in range(4):
            r = xs[i] / (atol + rtol * max(abs(x[i]), abs(xn[i])))
            acc += r * r
        err = np.sqrt(acc / 4)
        if err <= 1.0:
            g_new, _, xsw_new = _guard(xn, p, step_height)
            if xn[3] <= 0.0:
                return 1, t + h, xn.copy(), nfev
            if g_prev > 0.0 and g_new <= 0.0 and xsw_new > margin:
                f1 = K[6].copy()
                x1 = xn.copy()
                # 1. root of the guard on the Hermite interpolant (bisection, no right-hand sides)
                lo, hi = 0.0, 1.0
                for _ in range(50):
                    mid = 0.5 * (lo + hi)
                    _hermite(x, K[0], x1, f1, h, mid, xi)
                    gm, _, _ = _guard(xi, p, step_height)
                    if gm > 0.0:
                        lo = mid
                    else:
                        hi = mid
                c = 0.5 * (lo + hi) * h
                # 2. secant on exact steps from the bracket's start
                a, ga = h, g_new
                xb = x1
                for _ in range(8):
                    _dp_step(x, c, K, xs, xn, p, pc, ctl, alpha, binom)
                    nfev += 6
                    gc, _, _ = _guard(xn, p, step_height)
                    xb = xn.copy()
                    if abs(gc) < 1e-13 or gc == ga:
                        break
                    a, c, ga = c, c - gc * (c - a) / (gc - ga), gc
                return 0, t + c, xb, nfev
            t += h
            x[:] = xn
            K[0] = K[6]
            g_prev = g_new
            h = h * min(5.0, max(0.2, 0.9 * err ** -0.2)) if err > 0 else h * 5.0
        else:
            h = h * max(0.2, 0.9 * err ** -0.2)
    return 2, t, x, nfev


@dataclass(frozen=True)
class FastStep:
    ok: bool
    reason: str
    duration: float
    x_minus: Array
    x_plus: Array
    impulse: Array
    rhs_evals: int


_REASONS = {1: "fell backwards (the stance leg's rate reached 0 before heel strike)",
            2: "no heel strike within the time limit", 3: "integration failed (step size underflow)"}


@lru_cache(maxsize=16)
def _binomials(n: int) -> Array:
    return np.array([[comb(i, k) if k <= i else 0 for k in range(n + 1)] for i in range(n + 1)], dtype=np.float64)


def fast_step(p: Array, x0: Array, *, constraint: VirtualConstraint | None = None, p_controller: Array | None = None,
              Kp: float = 500.0, Kd: float = 10.0, torque_limit: float | None = None, rtol: float = 1e-10,
              atol: float = 1e-12, t_max: float = 3.0, step_height: float = 0.0) -> FastStep:
    """One compiled step of the two-link biped, passive (no ``constraint``) or under HZD control."""
    p = np.asarray(p, dtype=np.float64)
    pc = p if p_controller is None else np.asarray(p_controller, dtype=np.float64)
    if constraint is None:
        ctl = np.zeros(7)
        alpha = np.zeros(2)
    else:
        same = 1.0 if p_controller is None or np.array_equal(pc, p) else 0.0
        ctl = np.array([1.0, constraint.q2_start, constraint.q2_end, Kp, Kd, torque_limit or 0.0, same])
        alpha = np.asarray(constraint.bezier.alpha, dtype=np.float64)
    binom = _binomials(max(len(alpha), 3))
    status, t, xm, nfev = _step(np.asarray(x0, dtype=np.float64), p, pc, ctl, alpha, binom, rtol, atol, t_max,
                                step_height, AHEAD_MARGIN)
    if status != 0:
        return FastStep(False, _REASONS[status], t, xm, np.full(4, np.nan), np.full(2, np.nan), nfev)
    x_plus, impulse, foot_velocity = _impact(xm, p, _S)
    valid = impulse[1] > 0 and foot_velocity[1] >= 0
    return FastStep(bool(valid), "" if valid else "invalid impact (the impulse or the trailing foot's velocity "
                    "has the wrong sign)", t, xm, x_plus, impulse, nfev)


def compile_fastsim() -> float:
    """Compile (or load from numba's cache) the kernels; returns the seconds it took."""
    import time

    t = time.perf_counter()
    fast_step(np.array(_tl.DEFAULTS), np.array([-0.5421, -0.2187, 0.7146, 1.0918]), t_max=0.01)
    return time.perf_counter() - t
