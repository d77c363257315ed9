"""The collocation scheme of the gait NLP: 30 elements of degree-3 Lagrange polynomials through each
element's start and the three Radau IIA points ``tau = 0.155, 0.645, 1``.

An element's last collocation point is its end, and the next element starts there, so states and
torque are continuous. The points of a step are numbered element by element: the first element's
start (0), then each element's three Radau points (``3 k + 1 .. 3 k + 3``); integrals use the Radau
quadrature (exact to degree 4).
"""

from __future__ import annotations

from collections.abc import Mapping

import casadi as ca
import numpy as np
from numpy.typing import NDArray

__all__ = ["ELEMENTS", "DEGREE", "TAU", "C_MAT", "QUAD", "basis", "points", "times", "element_points",
           "window_start", "dense_solution", "dense_polynomials", "MIDPOINTS", "basis_derivative"]

Array = NDArray[np.float64]

ELEMENTS = 30
DEGREE = 3
TAU = np.array([0.0, *ca.collocation_points(DEGREE, "radau")])


MIDPOINTS = 0.5 * (TAU[1:] + TAU[:-1])
"""The element times halfway between consecutive points, where the checks between the nodes are made."""


def _polynomials() -> list[np.poly1d]:
    """The Lagrange polynomials ``l_j`` of an element's points."""
    out = []
    for j in range(DEGREE + 1):
        coeff = np.poly1d([1.0])
        for r in range(DEGREE + 1):
            if r != j:
                coeff *= np.poly1d([1.0, -TAU[r]]) / (TAU[j] - TAU[r])
        out.append(coeff)
    return out


def _lagrange() -> tuple[Array, Array]:
    """``C[j, r] = dl_j/dtau(tau_r)`` and the quadrature weights ``w_j = int_0^1 l_j``."""
    C = np.zeros((DEGREE + 1, DEGREE + 1))
    w = np.zeros(DEGREE + 1)
    for j, coeff in enumerate(_polynomials()):
        d = np.polyder(coeff)
        C[j] = [d(t) for t in TAU]
        w[j] = np.polyint(coeff)(1.0)
    return C, w


C_MAT, QUAD = _lagrange()


def basis_derivative(tau: Array) -> Array:
    """``dl_j/dtau`` at ``tau`` (rows: tau, columns: j); divided by the element's length it is the time derivative."""
    return np.column_stack([np.polyder(c)(np.asarray(tau, dtype=float)) for c in _polynomials()])


def basis(tau: Array) -> Array:
    """Lagrange basis values ``l_j(tau)`` (rows: tau, columns: j)."""
    out = np.ones((len(tau), DEGREE + 1))
    for j in range(DEGREE + 1):
        for r in range(DEGREE + 1):
            if r != j:
                out[:, j] *= (tau - TAU[r]) / (TAU[j] - TAU[r])
    return out


def points() -> int:
    """The number of points of a step: the first element's start and three Radau points per element."""
    return 1 + ELEMENTS * DEGREE


def times() -> Array:
    """Normalised times (0..1) of the points: element starts plus Radau points."""
    return np.concatenate([[0.0], *[(k + TAU[1:]) / ELEMENTS for k in range(ELEMENTS)]])


def element_points(k: int) -> list[int]:
    """The indices of element ``k``'s points: its start (shared with the element before) and its Radau points."""
    return [k * DEGREE + j for j in range(DEGREE + 1)]


def window_start(lim: Mapping[str, float]) -> int:
    """Index of the first point of the final ``swing_window`` fraction of the step (element starts
    are the points ``3 k``)."""
    return int(round((1.0 - lim["swing_window"]) * ELEMENTS)) * DEGREE


def dense_polynomials(T: float, X: Array, U: Array, per_element: int = 20) -> tuple[Array, Array, Array]:
    """The polynomials of a solution with states ``X`` (rows x points) and inputs ``U`` (m x points) sampled
    ``per_element`` times per element and at ``T``: ``(t (N,), X (rows x N), U (m x N))``."""
    tau = np.linspace(0.0, 1.0, per_element + 1)[:-1]
    Bm = basis(tau)
    ts, xs, us = [], [], []
    for k in range(ELEMENTS):
        idx = element_points(k)
        ts.append((k + tau) * T / ELEMENTS)
        xs.append(X[:, idx] @ Bm.T)
        us.append(U[:, idx] @ Bm.T)
    return np.concatenate([*ts, [T]]), np.hstack([*xs, X[:, -1:]]), np.hstack([*us, U[:, -1:]])


def dense_solution(T: float, X: Array, U: Array, per_element: int = 20) -> tuple[Array, Array, Array]:
    """The two-link solution's polynomials sampled ``per_element`` times per element: ``(t, X (N, 4), u (N,))``."""
    t, Xd, Ud = dense_polynomials(T, X, np.asarray(U, dtype=float).reshape(1, -1), per_element)
    return t, Xd.T, Ud[0]
