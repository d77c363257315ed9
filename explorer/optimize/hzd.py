"""HZD-consistent collocation: the virtual constraint as part of the gait NLP.

A virtual constraint fitted to an optimised trajectory after the solve
(:func:`explorer.hzd.fit_virtual_constraint`) does not make the HZD controller walk that
trajectory exactly: fit errors of several 1e-2 rad, closed-loop SCOT off by up to 10 %. With
``hzd=True`` (:func:`explorer.optimize.driver.optimize_gait`) the constraint is solved for together with
the trajectory, so the closed loop walks the optimiser's gait:

- decision variables: the Bezier coefficients ``alpha_0 .. alpha_M`` of ``q1d(tau)`` (degree
  ``M``, :data:`HZD_DEGREE` by default), appended to the NLP's decision vector;
- the phase ``tau_i = (q2_i - q2(0)) / (q2(T) - q2(0))``: its range is the step's own post- and
  pre-impact stance angle, themselves decision variables;
- at every point ``i`` (element starts and Radau points) the output and its first two
  derivatives vanish: ``virtual-constraint`` ``y = q1 - q1d(tau) = 0``, ``dy = dq1 - q1d'(q2) dq2 = 0``
  and ``ddy = ddq1 - q1d''(q2) dq2^2 - q1d'(q2) ddq2 = 0`` (``ddq`` from the dynamics at the point's
  torque). So the torque at each point is the one that keeps the gait on the constraint, as the
  closed loop's is, and the collocation equations are imposed on the unactuated pair ``(q2, dq2)``
  only: a Radau IIA collocation of the hybrid zero dynamics (imposing ``y = 0`` alone with all four
  collocation rows makes an index-3 problem that IPOPT does not solve);
- ``impact-invariance``: ``dy = 0`` at ``t = 0`` and ``t = T``, i.e. the start slope
  ``M (alpha_1 - alpha_0) / span`` equals ``dq1/dq2`` of the post-impact state and the end slope
  ``M (alpha_M - alpha_{M-1}) / span`` that of the pre-impact state; with ``y = 0`` there
  (``alpha_0 = q1(0)``, ``alpha_M = q1(T)``) and periodicity through the impact map, these are the
  conditions of :func:`explorer.hzd.impact_invariant_constraint`: the nominal impact maps the
  zero-dynamics manifold into itself;
- ``phase-span``: ``q2(T) - q2(0) >= 1e-3 rad`` (the phase advances);
- the objective carries ``HZD_SMOOTHING * sum_k (alpha_{k+2} - 2 alpha_{k+1} + alpha_k)^2``
  (:func:`constraint_roughness`, recorded in the gait as ``constraint_smoothing``). Without it the
  coefficients of degree 15 oscillate by +-17 rad, the torque the constraint demands varies faster
  than the degree-3 polynomials of an element follow, and the closed loop's step differs from the
  collocation's (7e-4 rad/s in ``dq2+`` after one step for the coupling-minimising gait at 0.40 m/s,
  which a zero-dynamics multiplier of 0.87 amplifies about 8-fold at the fixed point); for a
  smooth constraint the term is of order 1e-6, far below every objective.

The constraints are rows of :data:`explorer.optimize.constraints.TABLE` (those marked ``hzd``), written once
over :func:`outputs`: the same rows build the NLP and re-check a solution in NumPy.
"""

from __future__ import annotations

from math import comb
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..hzd import Bezier, VirtualConstraint, bernstein_basis

__all__ = ["HZD_DEGREE", "PHASE_MARGIN", "alpha_guess", "hzd_constraint", "HZD_SMOOTHING", "constraint_roughness",
           "outputs", "bezier"]

Array = NDArray[np.float64]

HZD_DEGREE = 15  # Bezier degree of q1d(tau) in the NLP: the highest below 16 (the walker's fast stage loop)
PHASE_MARGIN = 1e-3  # rad: the smallest advance of the stance angle over a step
HZD_SMOOTHING = 1e-4  # weight of the squared second differences of alpha in the objective


def constraint_roughness(alpha: Any) -> Any:
    """``HZD_SMOOTHING * sum_k (alpha_{k+2} - 2 alpha_{k+1} + alpha_k)^2`` (symbolic or numeric)."""
    n = int(alpha.numel()) if hasattr(alpha, "numel") else len(alpha)
    return HZD_SMOOTHING * sum((alpha[k + 2] - 2 * alpha[k + 1] + alpha[k]) ** 2 for k in range(n - 2))


def bezier(alpha: Any, tau: Any) -> tuple[Any, Any, Any]:
    """``(b, db/dtau, d2b/dtau2)`` of ``b = sum_k alpha_k C(M, k) tau^k (1 - tau)^(M - k)`` on symbolic
    (or numeric) values."""
    M = int(alpha.numel()) - 1 if hasattr(alpha, "numel") else len(alpha) - 1

    def bern(n: int, k: int) -> Any:
        return comb(n, k) * tau**k * (1 - tau) ** (n - k)

    b = sum(alpha[k] * bern(M, k) for k in range(M + 1))
    d1 = M * sum((alpha[k + 1] - alpha[k]) * bern(M - 1, k) for k in range(M))
    d2 = M * (M - 1) * sum((alpha[k + 2] - 2 * alpha[k + 1] + alpha[k]) * bern(M - 2, k) for k in range(M - 1))
    return b, d1, d2


def outputs(X: Any, ddq: Any, alpha: Any, i: int, npt: int) -> tuple[Any, Any, Any]:
    """``(y, dy, ddy)`` of the virtual constraint at point ``i`` of ``npt`` (states ``X``, accelerations ``ddq``)."""
    q2_0, q2_N = X[1, 0], X[1, npt - 1]
    span = q2_N - q2_0
    tau = 0 if i == 0 else (1 if i == npt - 1 else (X[1, i] - q2_0) / span)
    b, d1, d2 = bezier(alpha, tau)
    s1, s2 = d1 / span, d2 / span**2
    return X[0, i] - b, X[2, i] - s1 * X[3, i], ddq[0] - s2 * X[3, i] ** 2 - s1 * ddq[1]


def _tau(X: Array) -> Array:
    return (X[1] - X[1, 0]) / (X[1, -1] - X[1, 0])


def alpha_guess(X: Array, degree: int = HZD_DEGREE) -> Array:
    """Initial coefficients: the least-squares Bezier fit of ``q1`` over the guess's own phase
    (clipped to ``[0, 1]`` where the guess's ``q2`` is not monotonic)."""
    span = X[1, -1] - X[1, 0]
    tau = np.clip(_tau(X), 0.0, 1.0) if abs(span) > 1e-9 else np.linspace(0.0, 1.0, X.shape[1])
    alpha, *_ = np.linalg.lstsq(bernstein_basis(degree, tau), X[0], rcond=None)
    return np.asarray(alpha, dtype=float)


def hzd_constraint(X: Array, alpha: Array) -> VirtualConstraint:
    """The solved virtual constraint: ``alpha`` over the step's own phase range ``[q2(0), q2(T)]``."""
    return VirtualConstraint(Bezier(tuple(float(a) for a in alpha)), float(X[1, 0]), float(X[1, -1]))

