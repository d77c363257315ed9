"""The hybrid zero dynamics of a gait: the closed-form restricted Poincare map (Westervelt, Grizzle, Koditschek).

On the zero-dynamics manifold ``Z = {q1 = phi(q2), dq1 = phi'(q2) dq2}`` of the virtual constraint
``y = q1 - phi(q2)`` the closed loop (plant = controller model, so the feedback linearisation is exact and
``y = dy = 0`` stays zero) reduces to two states, ``(q2, dq2)``. With ``q2`` the stance leg's absolute angle,
``M`` depends on ``q1`` only, so the momentum conjugate to ``q2`` (the angular momentum about the stance foot)

    sigma = M21 dq1 + M22 dq2 = I(q2) dq2,     I(q2) = M21(phi) phi' + M22(phi)

obeys ``dsigma/dt = -dV/dq2 = -G2(phi(q2), q2) = kappa(q2)``, and ``zeta = sigma^2 / 2`` is an energy:

    d zeta / d q2 = kappa(q2) I(q2),    zeta(q2) = zeta(q2_0) + W(q2) - W(q2_0),   W = int kappa I dq2

computed once by quadrature on a fine grid. Along a step ``dq2 = sqrt(2 zeta) / I`` and the step time is
``int I / sqrt(2 zeta) dq2``. Heel strike is where the swing-foot height ``H(q2)`` on ``Z`` crosses the next
foothold going down with the foot ahead (the walker's guard); a start within :data:`ON_GUARD` of a crossing
is on the guard (the pre-impact state) and its step is the impact itself, as in the walker. Because the
constraint is impact invariant the impact (linear in the velocity) maps ``Z`` onto itself at the single guard
point ``q2^-``: ``dq2^+ = delta dq2^-`` and ``zeta^+ = lam zeta^-`` with ``lam = (I(q2^+) delta / I(q2^-))^2``,
the zero-dynamics multiplier (the slowest Floquet multiplier of the full closed loop). The restricted map
``zeta^+_{k+1} = lam (zeta^+_k + W(q2^-) - W(q2^+))`` is affine.

Failure conditions, as the walker checks them (docs/methods.md#simulation-and-failure), on ``Z``:

- ``dq2 > 0`` along the step: ``zeta > 0`` at every grid point (the start's sign is checked separately);
- ``Fn >= 0``: on ``Z`` ``ddq2 = A(q2) + Bq(q2) dq2^2`` (the unactuated row of ``M ddq + C dq + G = B u``),
  so ``Fn = F0(q2) + F1(q2) dq2^2``, linear in ``zeta``;
- heel strike within ``3 T`` (the nominal step period of the gait file), ``T`` from the time quadrature;
- a valid impact: the impulse and the trailing foot's velocity scale with ``dq2^-``, so validity is a
  property of the guard point alone.

Where the fast path does NOT apply (:class:`ZeroDynamicsError` or the ``applicable`` flag): off the manifold
(any start with ``y != 0`` or ``dy != 0``), a plant that differs from the controller's model (mass
mismatch), a torque limit (saturation breaks the exact cancellation), uneven terrain (a foothold at another
height meets ``Z`` at another guard point, where impact invariance does not hold), and a gait whose
constraint is not impact invariant (reported as ``invariance_error``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from math import comb
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

import explorer.generated.two_link as _tl

from ..gait import Gait
from ..generated.two_link_walker import X_Q1, X_Q2
from ..hybrid import AHEAD_MARGIN
from ..hzd import VirtualConstraint

__all__ = ["ZeroDynamics", "ZeroDynamicsError", "zero_dynamics", "STEP_OK", "STEP_FELL_BACK", "STEP_FN",
           "STEP_NO_IMPACT", "STEP_INVALID_IMPACT", "STEP_STATUS"]

Array = NDArray[np.float64]
ON_GUARD = 1e-14  # rad: a start this close to a guard crossing (found to 1e-15) is on it: the step is the impact

# positions in the generated *_flat tuples (row-major outputs from the generated offsets): the phase
# coordinate's row of M and C against the actuated (X_Q1) and the phase (X_Q2) columns, its entry of G, the
# normal force (F = [Fx, Fy]), the swing foot's x and its height
_M_PA = _tl.SINGLE_SUPPORT_FLAT_M + X_Q2 * _tl.N + X_Q1
_M_PP = _tl.SINGLE_SUPPORT_FLAT_M + X_Q2 * _tl.N + X_Q2
_C_PA = _tl.SINGLE_SUPPORT_FLAT_C + X_Q2 * _tl.N + X_Q1
_C_PP = _tl.SINGLE_SUPPORT_FLAT_C + X_Q2 * _tl.N + X_Q2
_G_P = _tl.SINGLE_SUPPORT_FLAT_G + X_Q2
_FN = _tl.GROUND_REACTION_FLAT_F + 1
_FOOT_X = _tl.SWING_FOOT_FLAT_POSITION
_FOOT_H = _tl.SWING_FOOT_FLAT_HEIGHT

STEP_OK, STEP_FELL_BACK, STEP_FN, STEP_NO_IMPACT, STEP_INVALID_IMPACT = range(5)
STEP_STATUS = {STEP_OK: "", STEP_FELL_BACK: "fell backwards (dq2 reached 0)", STEP_FN: "normal force negative",
               STEP_NO_IMPACT: "no heel strike within 3 nominal step durations", STEP_INVALID_IMPACT: "invalid impact"}


class ZeroDynamicsError(ValueError):
    """The fast (zero-dynamics) path does not apply to this gait or these conditions."""


def _phi(vc: VirtualConstraint, q2: Array) -> tuple[Array, Array, Array]:
    """``(phi, phi', phi'')`` at the points ``q2`` (vectorised; C1 linear extension outside the phase range)."""
    a = np.asarray(vc.bezier.alpha)
    M = len(a) - 1
    span = vc.q2_end - vc.q2_start
    tau = (np.asarray(q2, float) - vc.q2_start) / span
    tc = np.clip(tau, 0.0, 1.0)

    def basis(deg: int) -> Array:
        k = np.arange(deg + 1)
        c = np.array([comb(deg, j) for j in k], float)
        return c[None, :] * tc[:, None] ** k[None, :] * (1 - tc[:, None]) ** (deg - k[None, :])

    b = basis(M) @ a
    d1 = M * (basis(M - 1) @ np.diff(a))
    d2 = M * (M - 1) * (basis(M - 2) @ np.diff(a, 2))
    lo, hi = tau < 0, tau > 1
    b = np.where(lo, a[0] + M * (a[1] - a[0]) * tau, b)
    b = np.where(hi, a[M] + M * (a[M] - a[M - 1]) * (tau - 1), b)
    d1 = np.where(lo, M * (a[1] - a[0]), np.where(hi, M * (a[M] - a[M - 1]), d1))
    d2 = np.where(lo | hi, 0.0, d2)
    return b, d1 / span, d2 / span**2


def _flat(fn: Any, *args: Any, n: int) -> list[Array]:
    return [np.broadcast_to(np.asarray(v, float), (n,)).copy() for v in fn(*args)]


@numba.njit(cache=True)
def _step_kernel(q2_0: float, zeta0: float, c: float, q: Array, W: Array, dW: Array, I: Array, F0: Array,
                 F1: Array, t_max: float) -> tuple[int, float, float]:
    """One step on ``Z`` from ``(q2_0, zeta0)`` to the guard point ``c``: ``(status, zeta at c, duration)``.

    Grid quantities are linear between points (``W`` by the trapezoidal rule of ``dW``); the checks run at
    the start, at every grid point inside ``(q2_0, c)`` and at ``c``."""
    n = q.shape[0]
    h = q[1] - q[0]
    i0 = int(math.floor((q2_0 - q[0]) / h))
    ig = int(math.floor((c - q[0]) / h))
    if i0 < 0 or ig >= n - 1 or c < q2_0:
        return STEP_NO_IMPACT, 0.0, 0.0
    # values at the start (inside cell i0)
    th = (q2_0 - q[i0]) / h
    dW0 = dW[i0] + th * (dW[i0 + 1] - dW[i0])
    W0 = W[i0] + 0.5 * (q2_0 - q[i0]) * (dW[i0] + dW0)
    prev_q = q2_0
    prev_I = I[i0] + th * (I[i0 + 1] - I[i0])
    prev_z = zeta0
    if prev_z <= 0.0:
        return STEP_FELL_BACK, 0.0, 0.0
    F = F0[i0] + th * (F0[i0 + 1] - F0[i0]) + (F1[i0] + th * (F1[i0 + 1] - F1[i0])) * 2.0 * prev_z / (prev_I * prev_I)
    if F < 0.0:
        return STEP_FN, 0.0, 0.0
    t = 0.0
    prev_f = prev_I / math.sqrt(2.0 * prev_z)
    for i in range(i0 + 1, ig + 2):
        if i == ig + 1:  # the guard point
            thc = (c - q[ig]) / h
            Ii = I[ig] + thc * (I[ig + 1] - I[ig])
            dWc = dW[ig] + thc * (dW[ig + 1] - dW[ig])
            z = zeta0 - W0 + W[ig] + 0.5 * (c - q[ig]) * (dW[ig] + dWc)
            Fi = F0[ig] + thc * (F0[ig + 1] - F0[ig])
            Gi = F1[ig] + thc * (F1[ig + 1] - F1[ig])
            qi = c
        else:
            Ii = I[i]
            z = zeta0 - W0 + W[i]
            Fi = F0[i]
            Gi = F1[i]
            qi = q[i]
        if z <= 0.0:
            return STEP_FELL_BACK, z, t
        if Fi + Gi * 2.0 * z / (Ii * Ii) < 0.0:
            return STEP_FN, z, t
        f = Ii / math.sqrt(2.0 * z)
        t += 0.5 * (qi - prev_q) * (prev_f + f)
        if t >= t_max:
            return STEP_NO_IMPACT, z, t
        prev_q = qi
        prev_f = f
        prev_z = z
    return STEP_OK, prev_z, t


@dataclass(frozen=True)
class ZeroDynamics:
    """The gait's zero dynamics on a grid of ``q2`` (see the module docstring for the equations)."""

    gait_name: str
    vc: VirtualConstraint
    p: Array
    q: Array  # grid of q2 (uniform)
    W: Array  # int kappa I dq2 from q[0]
    dW: Array  # kappa I
    I: Array  # sigma / dq2 on Z
    F0: Array  # Fn = F0 + F1 dq2^2
    F1: Array
    H: Array  # swing-foot height above the next foothold on Z
    crossings: Array  # downward guard crossings with the foot ahead (sorted)
    q2_minus: float  # the nominal guard point (the crossing nearest q2_end)
    q2_plus: float  # post-impact q2 from q2_minus
    delta: float  # dq2^+ / dq2^-
    lam: float  # zero-dynamics multiplier (I(q2+) delta / I(q2-))^2
    impact_valid: bool
    invariance_error: float  # |y+| + |dy+| / dq2+ after the impact from Z at q2_minus
    t_max: float
    zeta_star: float  # fixed point of the restricted map (post-impact)
    full_step_interval: tuple[float, float]  # zeta+ for which a step from q2_plus succeeds

    def interpolate(self, arr: Array, x: float) -> float:
        return float(np.interp(x, self.q, arr))

    def W_at(self, x: float) -> float:
        """``W(x)`` as the step kernel computes it (trapezoidal rule of ``dW``, linear inside a cell)."""
        h = self.q[1] - self.q[0]
        i = min(max(int(math.floor((x - self.q[0]) / h)), 0), len(self.q) - 2)
        dWx = self.dW[i] + (x - self.q[i]) / h * (self.dW[i + 1] - self.dW[i])
        return float(self.W[i] + 0.5 * (x - self.q[i]) * (self.dW[i] + dWx))

    def inertia(self, q2: float) -> float:
        """``I(q2) = M21 phi' + M22`` on ``Z``, exactly (not interpolated)."""
        b, s, _ = self.vc.evaluate(q2)
        ss = _tl.single_support_flat((b, q2), (0.0, 0.0), self.p)
        return float(ss[_M_PA] * s + ss[_M_PP])

    def zeta(self, q2: float, dq2: float) -> float:
        return 0.5 * (self.inertia(q2) * dq2) ** 2

    def dq2(self, q2: float, zeta: float) -> float:
        return math.sqrt(2.0 * max(zeta, 0.0)) / self.inertia(q2)

    def height(self, q2: float) -> tuple[float, float]:
        """Exact ``(H, x_swing)`` at ``q2`` on ``Z`` (flat ground: the next foothold at height 0)."""
        b, _d1, _d2 = self.vc.evaluate(q2)
        out = _tl.swing_foot_flat((b, q2), (0.0, 0.0), self.p)
        return float(out[_FOOT_H]), float(out[_FOOT_X])

    def guard_for(self, q2_0: float) -> float:
        """The guard point the walker meets from a start at ``q2_0`` (``nan`` when there is none ahead): the
        first crossing ahead, or the start itself when a crossing is within :data:`ON_GUARD` of it (the
        pre-impact state at phase 100 %, whose step is the impact itself)."""
        for c in self.crossings:
            if c >= q2_0 - ON_GUARD:
                return float(max(c, q2_0))
        return float("nan")

    def step(self, q2_0: float, zeta0: float, c: float | None = None) -> tuple[int, float, float]:
        """One step on ``Z``: ``(status, zeta^- at the guard, duration)`` (see :data:`STEP_STATUS`)."""
        cc = self.guard_for(q2_0) if c is None else c
        if not math.isfinite(cc):
            return STEP_NO_IMPACT, 0.0, 0.0
        st, z, t = _step_kernel(float(q2_0), float(zeta0), float(cc), self.q, self.W, self.dW, self.I, self.F0,
                                self.F1, self.t_max)
        if st == STEP_OK and abs(cc - self.q2_minus) > 1e-9:
            raise ZeroDynamicsError(f"a step reaches the guard at q2 = {cc:.6f}, not at the impact-invariant point "
                                    f"{self.q2_minus:.6f}: the fast path does not apply")
        if st == STEP_OK and not self.impact_valid:
            return STEP_INVALID_IMPACT, z, t
        return int(st), float(z), float(t)

    def to_json(self) -> dict[str, Any]:
        return {"gait": self.gait_name, "q2_minus": self.q2_minus, "q2_plus": self.q2_plus, "delta": self.delta,
                "multiplier": self.lam, "impact_valid": self.impact_valid, "invariance_error": self.invariance_error,
                "zeta_star": self.zeta_star, "dq2_star": self.dq2(self.q2_plus, self.zeta_star),
                "full_step_interval": list(self.full_step_interval), "grid_points": len(self.q)}


def zero_dynamics(gait: Gait, *, q2_lo: float | None = None, q2_hi: float | None = None,
                  spacing: float = 2e-5) -> ZeroDynamics:
    """Tabulate the zero dynamics of ``gait`` (its nominal model, flat ground) on ``[q2_lo, q2_hi]``.

    The default range is the phase range widened by 0.05 rad on both sides. Raises
    :class:`ZeroDynamicsError` when the fast path cannot describe the gait (not the two-link model, a
    sloped ground... see the module docstring)."""
    if gait.model != "two-link":
        raise ZeroDynamicsError(f"the zero-dynamics fast path covers the two-link model only, not {gait.model!r}")
    vc = gait.constraint
    p = gait.p
    lo = vc.q2_start - 0.05 if q2_lo is None else q2_lo
    hi = vc.q2_end + 0.05 if q2_hi is None else q2_hi
    # uniform grid with q2_start and q2_end on grid points: phi'' jumps there (the linear extension), so I
    # has kinks that linear interpolation must not straddle
    span = vc.q2_end - vc.q2_start
    h = span / math.ceil(span / spacing)
    k_lo = max(int(math.ceil((vc.q2_start - lo) / h - 1e-9)), 0)
    k_hi = max(int(math.ceil((hi - vc.q2_end) / h - 1e-9)), 0)
    lo = vc.q2_start - k_lo * h
    n = int(round(span / h)) + k_lo + k_hi + 1
    q = np.asarray(lo + h * np.arange(n), dtype=np.float64)
    b, d1, d2 = _phi(vc, q)
    zero = np.zeros(n)
    mcgb = _flat(_tl.single_support_flat, (b, q), (d1, np.ones(n)), p, n=n)
    M10, M11, C10, C11, G1 = mcgb[_M_PA], mcgb[_M_PP], mcgb[_C_PA], mcgb[_C_PP], mcgb[_G_P]
    Iq = M10 * d1 + M11
    if not np.all(Iq > 0):
        raise ZeroDynamicsError("sigma / dq2 = M21 phi' + M22 changes sign on the grid: dq2 is not a function of "
                                "the momentum there")
    kappa = -G1
    dW = kappa * Iq
    W = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(q) * (dW[1:] + dW[:-1]))])
    A = -G1 / Iq  # ddq2 = A + Bq dq2^2 on Z
    Cdq = C10 * d1 + C11  # (C(q, v) v)_2 with v = [phi', 1]
    Bq = -(M10 * d2 + Cdq) / Iq
    F0 = _flat(_tl.ground_reaction_flat, (b, q), (zero, zero), (d1 * A, A), p, n=n)[_FN]
    Fv = _flat(_tl.ground_reaction_flat, (b, q), (d1, np.ones(n)), (d1 * (A + Bq) + d2, A + Bq), p, n=n)[_FN]
    F1 = Fv - F0
    foot = _flat(_tl.swing_foot_flat, (b, q), (zero, zero), p, n=n)
    H = foot[_FOOT_H]

    def height(x: float) -> float:
        bb, _s, _s2 = vc.evaluate(x)
        return float(_tl.swing_foot_flat((bb, x), (0.0, 0.0), p)[_FOOT_H])

    crossings = []
    for i in np.nonzero((H[:-1] > 0) & (H[1:] <= 0))[0]:
        c = brentq(height, q[i], q[i + 1], xtol=1e-15, rtol=1e-15) if H[i + 1] < 0 else float(q[i + 1])
        bb = vc.evaluate(c)[0]
        if float(_tl.swing_foot_flat((bb, c), (0.0, 0.0), p)[_FOOT_X]) > AHEAD_MARGIN:
            crossings.append(c)
    if not crossings:
        raise ZeroDynamicsError("the swing foot never reaches the ground ahead on the zero-dynamics manifold")
    cr = np.array(crossings)
    q2m = float(cr[np.argmin(np.abs(cr - vc.q2_end))])
    bm, sm, _ = vc.evaluate(q2m)
    qp, dqp, impulse, foot_v = _tl.impact_map(np.array([bm, q2m]), np.array([sm, 1.0]), p)
    # a coordinate's position in q and in dq is its position in x = [q, dq]: X_Q1, X_Q2
    delta = float(dqp[X_Q2])
    if not delta > 0:
        raise ZeroDynamicsError("the impact reverses the stance leg's rate (dq2+ <= 0)")
    q2p = float(qp[X_Q2])
    bp, sp, _ = vc.evaluate(q2p)
    inv_err = abs(float(qp[X_Q1]) - bp) + abs(float(dqp[X_Q1]) - sp * delta) / delta
    if inv_err > 1e-6:
        raise ZeroDynamicsError(f"the virtual constraint is not impact invariant (error {inv_err:.2e}): the "
                                "fast path does not apply")
    if not (lo <= q2p <= hi):
        raise ZeroDynamicsError("the post-impact q2 lies outside the tabulated range")
    period = float(gait.figures["step_period"])
    zd = ZeroDynamics(gait.name, vc, p, q, W, dW, Iq, F0, F1, H, cr, q2m, q2p, delta, float("nan"),
                      bool(impulse[1] > 0 and foot_v[1] >= 0), inv_err, 3.0 * period, float("nan"), (0.0, 0.0))
    lam = (zd.inertia(q2p) * delta / zd.inertia(q2m)) ** 2
    dWstep = zd.W_at(q2m) - zd.W_at(q2p)
    zstar = lam * dWstep / (1.0 - lam) if lam < 1 else float("nan")
    interval = _full_step_interval(zd, zstar)
    return ZeroDynamics(gait.name, vc, p, q, W, dW, Iq, F0, F1, H, cr, q2m, q2p, delta, lam, zd.impact_valid,
                        inv_err, 3.0 * period, zstar, interval)


def _full_step_interval(zd: ZeroDynamics, zstar: float) -> tuple[float, float]:
    """``(lo, hi]``: the post-impact energies from which a full step (``q2+`` to ``q2-``) succeeds."""
    if not (math.isfinite(zstar) and zstar > 0):
        return (float("nan"), float("nan"))

    def ok(z: float) -> bool:
        return zd.step(zd.q2_plus, z, zd.q2_minus)[0] == STEP_OK

    if not ok(zstar):
        return (float("nan"), float("nan"))
    _in, lo = _bisect(ok, zstar, 0.0, 1e-14 * zstar)  # lo: the largest failing energy found below
    hi_in, hi_out = zstar, zstar * 2.0
    while ok(hi_out) and hi_out < 1e6:
        hi_in, hi_out = hi_out, hi_out * 2.0
    if hi_out >= 1e6:
        return (lo, float("inf"))
    hi_in, _out = _bisect(ok, hi_in, hi_out, 1e-14 * zstar)
    return (lo, hi_in)


def _bisect(ok: Callable[[float], bool], inside: float, outside: float, tol: float) -> tuple[float, float]:
    """Bisect between a point where ``ok`` holds and one where it does not (either order) until they are
    ``tol`` apart, at most 200 halvings; returns ``(inside, outside)``."""
    for _ in range(200):
        m = 0.5 * (inside + outside)
        if ok(m):
            inside = m
        else:
            outside = m
        if abs(inside - outside) < tol:
            break
    return inside, outside
