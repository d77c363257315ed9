"""Hybrid-zero-dynamics feedback control of the two-link biped (docs/methods.md#feedback-control).

Virtual constraint ``y = h(q) = q1 - q1d(q2)``, with the phase ``tau = (q2 - q2_start) /
(q2_end - q2_start)`` and ``q1d`` a Bezier polynomial in ``tau``, extended linearly (C1) outside
``[0, 1]`` with its end slopes. With ``ddq = f + g u`` (``f = M^-1 (-C dq - G)``, ``g = M^-1 B``):

    dy  = dq1 - q1d'(q2) dq2
    ddy = Lf2h + LgLfh u,  Lf2h = [1, -q1d'] f - q1d'' dq2^2,  LgLfh = [1, -q1d'] g
    u   = (v - Lf2h) / LgLfh,  v = -Kp y - Kd dy   (defaults Kp = 500, Kd = 10)

so that ``ddy + Kd dy + Kp y = 0`` exactly. The controller uses its own (nominal) parameters; the
plant may use others. An optional torque limit saturates ``u``.

:func:`impact_invariant_constraint` builds a constraint whose zero-dynamics manifold is invariant
under the nominal impact: the end position and slope are given (the pre-impact state), and the
first two Bezier coefficients follow from the impact map.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb

import numpy as np
from numpy.typing import NDArray

from .generated.two_link_walker import X_DQ1, X_DQ2, X_Q1, X_Q2, N
from .model import ModelError, NumericModel

__all__ = ["MAX_DEGREE", "Bezier", "VirtualConstraint", "HZDController", "impact_invariant_constraint",
           "fit_virtual_constraint", "bernstein_basis"]

Array = NDArray[np.float64]

# The highest Bezier degree accepted. The fits use degrees 6-12; at degree 30 the largest binomial
# coefficient is 1.6e8, far from the float range, while a degree of 1,000 or more overflows it.
MAX_DEGREE = 30


@dataclass(frozen=True)
class Bezier:
    """``b(tau) = sum_k alpha_k C(M, k) tau^k (1 - tau)^(M - k)``, linear (C1) outside ``[0, 1]``;
    degree ``M`` from 1 to :data:`MAX_DEGREE`."""

    alpha: tuple[float, ...]

    def __post_init__(self) -> None:
        if not 1 <= self.degree <= MAX_DEGREE:
            raise ModelError(f"a Bezier virtual constraint needs 2 to {MAX_DEGREE + 1} coefficients "
                             f"(degree 1 to {MAX_DEGREE}), got {len(self.alpha)}")

    @property
    def degree(self) -> int:
        return len(self.alpha) - 1

    def _inside(self, tau: float) -> tuple[float, float, float]:
        a = np.asarray(self.alpha)
        M = self.degree
        b = sum(a[k] * comb(M, k) * tau**k * (1 - tau) ** (M - k) for k in range(M + 1))
        d1 = M * sum((a[k + 1] - a[k]) * comb(M - 1, k) * tau**k * (1 - tau) ** (M - 1 - k) for k in range(M))
        d2 = M * (M - 1) * sum((a[k + 2] - 2 * a[k + 1] + a[k]) * comb(M - 2, k) * tau**k
                               * (1 - tau) ** (M - 2 - k) for k in range(M - 1)) if M >= 2 else 0.0
        return float(b), float(d1), float(d2)

    def __call__(self, tau: float) -> tuple[float, float, float]:
        """``(b, db/dtau, d2b/dtau2)``; outside ``[0, 1]`` the linear extension (second derivative 0)."""
        if tau < 0.0:
            b0, d0, _ = self._inside(0.0)
            return b0 + d0 * tau, d0, 0.0
        if tau > 1.0:
            b1, d1, _ = self._inside(1.0)
            return b1 + d1 * (tau - 1.0), d1, 0.0
        return self._inside(tau)


@dataclass(frozen=True)
class VirtualConstraint:
    """``q1d(q2) = b((q2 - q2_start) / (q2_end - q2_start))``."""

    bezier: Bezier
    q2_start: float
    q2_end: float

    def __post_init__(self) -> None:
        if not self.q2_end > self.q2_start:
            raise ModelError(f"the phase needs q2_end > q2_start, got {self.q2_start} and {self.q2_end}")

    def evaluate(self, q2: float) -> tuple[float, float, float]:
        """``(q1d, dq1d/dq2, d2q1d/dq2^2)`` at ``q2``."""
        span = self.q2_end - self.q2_start
        b, d1, d2 = self.bezier((q2 - self.q2_start) / span)
        return b, d1 / span, d2 / span**2

    def output(self, x: Array) -> tuple[float, float]:
        """``(y, dy)`` at the state ``x = [q1, q2, dq1, dq2]``."""
        q1d, s, _ = self.evaluate(float(x[X_Q2]))
        return float(x[X_Q1] - q1d), float(x[X_DQ1] - s * x[X_DQ2])


@dataclass(frozen=True)
class HZDController:
    """Feedback linearisation of ``y = q1 - q1d(q2)`` on the nominal model (parameters ``p``)."""

    model: NumericModel
    p: Array
    constraint: VirtualConstraint
    Kp: float = 500.0
    Kd: float = 10.0
    torque_limit: float | None = None

    def __call__(self, t: float, x: Array) -> Array:
        mod = self.model.module
        q, dq = x[:N], x[N:]  # a coordinate's position in q and in dq is its position in x: X_Q1, X_Q2
        _q1d, s, s2 = self.constraint.evaluate(float(q[X_Q2]))
        M = mod.mass_matrix(q, self.p)
        f = np.linalg.solve(M, -mod.coriolis_matrix(q, dq, self.p) @ dq - mod.gravity_vector(q, self.p))
        g = np.linalg.solve(M, mod.input_matrix(q, self.p)[:, 0])
        row = np.zeros(N)  # dy/d(dq): 1 on q1, -db/dq2 on q2
        row[X_Q1], row[X_Q2] = 1.0, -s
        Lf2h = row @ f - s2 * dq[X_Q2] ** 2
        LgLfh = row @ g
        y, dy = self.constraint.output(x)
        u = (-self.Kp * y - self.Kd * dy - Lf2h) / LgLfh
        if self.torque_limit is not None:
            u = float(np.clip(u, -self.torque_limit, self.torque_limit))
        return np.array([u])


def impact_invariant_constraint(model: NumericModel, p: Array, q_minus: Array, slope_end: float,
                                interior: list[float]) -> VirtualConstraint:
    """A constraint ending at the pre-impact configuration ``q_minus`` with slope ``dq1/dq2 = slope_end``,
    whose post-impact state lies on the constraint again (impact invariance).

    The pre-impact velocity on the manifold is ``dq- = [slope_end, 1] dq2``; the impact map is linear
    in the velocity, so ``dq+ = D [slope_end, 1] dq2`` fixes the start slope ``dq1+/dq2+``, and the
    start position is ``q+ = S q-``. ``interior`` are the free Bezier coefficients in between.
    """
    mod = model.module
    q_minus = np.asarray(q_minus, float)
    q_plus, dq_plus, _, _ = mod.impact_map(q_minus, np.array([slope_end, 1.0]), p)
    if dq_plus[X_Q2] <= 0:
        raise ModelError("this pre-impact slope makes the stance leg roll backwards after impact")
    slope_start = dq_plus[X_Q1] / dq_plus[X_Q2]
    q2_start, q2_end = float(q_plus[X_Q2]), float(q_minus[X_Q2])
    span = q2_end - q2_start
    M = len(interior) + 3
    a0, aM = float(q_plus[X_Q1]), float(q_minus[X_Q1])
    a1 = a0 + float(slope_start) * span / M
    aM1 = aM - slope_end * span / M
    return VirtualConstraint(Bezier((a0, a1, *map(float, interior), aM1, aM)), q2_start, q2_end)


def bernstein_basis(degree: int, tau: Array) -> Array:
    """The Bernstein basis ``C(M, k) tau^k (1 - tau)^(M - k)`` at the points ``tau`` (rows), ``k = 0..M``."""
    tau = np.asarray(tau, dtype=float)[:, None]
    k = np.arange(degree + 1)[None, :]
    binom = np.array([comb(degree, j) for j in range(degree + 1)], dtype=float)[None, :]
    return binom * tau**k * (1 - tau) ** (degree - k)


def fit_virtual_constraint(model: NumericModel, p: Array, q1: Array, q2: Array, x_minus: Array, *,
                           degrees: tuple[int, ...] = tuple(range(6, 13)), tolerance: float = 5e-3,
                           smoothing: float = 1e-6) -> tuple[VirtualConstraint, float]:
    """Fit ``q1d(tau)`` to samples ``(q2, q1)`` of a step, impact-invariant by construction.

    The end position and slope are pinned to the pre-impact state ``x_minus`` (slope
    ``dq1/dq2 = dq1-/dq2-``), the first two coefficients follow from the impact map
    (:func:`impact_invariant_constraint`), and the interior coefficients are a least-squares fit
    with a small penalty ``smoothing * N * ||second differences of alpha||^2`` (``N`` samples), which
    keeps the coefficients of high degrees from oscillating (an unpenalised degree-20 fit reaches
    coefficients of +-270 rad for an optimised gait, and a closed loop that is slow to integrate).
    The degree is the lowest of ``degrees`` whose largest error is below ``tolerance`` rad, else the
    most accurate. Returns the constraint and its largest fit error (rad) at the samples.
    """
    q1 = np.asarray(q1, dtype=float)
    q2 = np.asarray(q2, dtype=float)
    x_minus = np.asarray(x_minus, dtype=float)
    if x_minus[X_DQ2] <= 0:
        raise ModelError("the pre-impact stance-leg rate must be positive to fit a virtual constraint in q2")
    slope_end = float(x_minus[X_DQ1] / x_minus[X_DQ2])
    best: tuple[VirtualConstraint, float] | None = None
    for degree in degrees:
        frame = impact_invariant_constraint(model, p, x_minus[:N], slope_end, [0.0] * (degree - 3))
        tau = (q2 - frame.q2_start) / (frame.q2_end - frame.q2_start)
        if np.any(tau < -1e-6) or np.any(tau > 1 + 1e-6):
            raise ModelError("the stance-leg angle q2 must increase monotonically over the step from its "
                             "post-impact to its pre-impact value to serve as the phase")
        basis = bernstein_basis(degree, np.clip(tau, 0.0, 1.0))
        fixed = np.array(frame.bezier.alpha)
        free = list(range(2, degree - 1))
        pinned = [0, 1, degree - 1, degree]
        D2 = np.diff(np.eye(degree + 1), 2, axis=0) * np.sqrt(smoothing * len(tau))
        A = np.vstack([basis[:, free], D2[:, free]])
        b = np.concatenate([q1 - basis[:, pinned] @ fixed[pinned], -D2[:, pinned] @ fixed[pinned]])
        interior, *_ = np.linalg.lstsq(A, b, rcond=None)
        alpha = fixed.copy()
        alpha[free] = interior
        error = float(np.max(np.abs(basis @ alpha - q1)))
        vc = VirtualConstraint(Bezier(tuple(map(float, alpha))), frame.q2_start, frame.q2_end)
        if best is None or error < best[1]:
            best = (vc, error)
        if error < tolerance:
            return vc, error
    assert best is not None
    return best
