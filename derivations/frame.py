"""The M-orthonormal frame of the input directions and of their complement (docs/conventions.md).

- ``Z = M^-1 F`` (``n x m``): the input vector fields.
- ``Y = Z T``: Gram-Schmidt of ``Z`` in the ``M`` inner product. With ``Gz = Z^T M Z = F^T Z``
  and its Cholesky factor ``Gz = R^T R`` (``R`` upper triangular, positive diagonal),
  ``T = R^-1``, so ``<Y_a, Y_b>_M = delta_ab`` (normalised by the norm, not its square).
- ``Yp = N Tp``: the complement. ``<v, M^-1 F_a>_M = F_a^T v``, so the M-orthogonal complement of
  the input directions is the null space of ``F^T``, whatever ``M`` is. ``N`` is the basis of that
  null space with entry 1 on the b-th unactuated coordinate and 0 on the others; Gram-Schmidt in
  ``M`` keeps that component positive, which is the orientation convention of docs/conventions.md.
- Velocities: ``dq = w_a Y_a + s_b Yp_b``, ``w_a = <dq, Y_a>_M``, ``s_b = <dq, Yp_b>_M``.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .model import PlanarModel
from .simplify import polish, tidy

__all__ = ["Frame", "frame", "cholesky_upper"]


def cholesky_upper(G: sp.Matrix) -> sp.Matrix:
    """``R`` upper triangular with positive diagonal and ``G = R^T R`` (no simplification)."""
    k = G.shape[0]
    R = sp.zeros(k, k)
    for i in range(k):
        diag = G[i, i] - sum(R[j, i] ** 2 for j in range(i))
        R[i, i] = sp.sqrt(diag)
        for c in range(i + 1, k):
            R[i, c] = (G[i, c] - sum(R[j, i] * R[j, c] for j in range(i))) / R[i, i]
    return R


def upper_inverse(R: sp.Matrix) -> sp.Matrix:
    """Inverse of an upper-triangular matrix by back substitution."""
    k = R.shape[0]
    T = sp.zeros(k, k)
    for i in range(k - 1, -1, -1):
        T[i, i] = 1 / R[i, i]
        for c in range(i + 1, k):
            T[i, c] = -sum(R[i, j] * T[j, c] for j in range(i + 1, c + 1)) / R[i, i]
    return T


def spd_inverse(M: sp.Matrix) -> sp.Matrix:
    """``M^-1`` for a symmetric positive definite ``M`` by ``M = L D L^T`` (no pivoting, no zero tests).

    SymPy's own ``inv`` tests pivots for zero, which takes minutes on the five-link model; with a
    positive definite matrix every pivot is positive, so plain elimination is exact and, in floating
    point, stable.
    """
    n = M.shape[0]
    Lm = sp.eye(n)
    D: list[sp.Expr] = []
    for j in range(n):
        D.append(M[j, j] - sum((Lm[j, k] ** 2 * D[k] for k in range(j)), sp.Integer(0)))
        for i in range(j + 1, n):
            Lm[i, j] = (M[i, j] - sum((Lm[i, k] * Lm[j, k] * D[k] for k in range(j)), sp.Integer(0))) / D[j]
    # inverse of the unit lower-triangular L by forward substitution
    Li = sp.eye(n)
    for i in range(n):
        for c in range(i):
            Li[i, c] = -sum((Lm[i, k] * Li[k, c] for k in range(c, i)), sp.Integer(0))
    Dinv = sp.diag(*[1 / dj for dj in D])
    return Li.T * Dinv * Li


@dataclass(frozen=True)
class Frame:
    """``Y`` (``n x m``, columns ``Y_a``), ``Yp`` (``n x (n-m)``), and ``w``, ``s``."""

    Minv: sp.Matrix
    Z: sp.Matrix
    R: sp.Matrix
    T: sp.Matrix
    Y: sp.Matrix
    N: sp.Matrix
    Rp: sp.Matrix
    Yp: sp.Matrix
    w: sp.Matrix
    s: sp.Matrix


def null_basis(model: PlanarModel) -> sp.Matrix:
    """Basis of ``null(F^T)``: column b has 1 on the b-th unactuated coordinate."""
    F = sp.Matrix(model.inputs)
    A, U = list(model.actuated_indices), list(model.unactuated_indices)
    FA, FU = F.extract(A, list(range(model.m))), F.extract(U, list(range(model.m)))
    N = sp.zeros(model.n, len(U))
    vA = -(FA.T).inv() * FU.T if FU.T.is_zero_matrix is False else sp.zeros(len(A), len(U))
    for b, ub in enumerate(U):
        N[ub, b] = 1
        for ia, a in enumerate(A):
            N[a, b] = tidy(vA[ia, b])
    return N


def frame(model: PlanarModel, M: sp.Matrix) -> Frame:
    """Derive ``Y``, ``Yp``, ``w``, ``s`` for the model with inertia matrix ``M``.

    For small models ``M^-1 = adj(M) / det(M)`` keeps the closed forms compact: with
    ``H = F^T adj(M) F`` and its Cholesky factor ``H = Rh^T Rh``, ``Y = adj(M) F Rh^-1 / sqrt(det M)``
    (``det M > 0``), which for one input is ``Y = adj(M) F / sqrt(det(M) H)``.
    """
    F = sp.Matrix(model.inputs)
    if model.simplify:
        det = tidy(M.det(method="berkowitz"))
        adj = M.adjugate(method="berkowitz").applyfunc(tidy)
        Minv = adj / det
        adjF = (adj * F).applyfunc(tidy)
        Z = adjF / det
        H = (F.T * adjF).applyfunc(tidy)
        if model.m == 1:
            Rh = sp.Matrix([[sp.sqrt(H[0, 0])]])
            Y = adjF / sp.sqrt(det * H[0, 0])
        else:
            Rh = cholesky_upper(H)
            Y = adjF * upper_inverse(Rh) / sp.sqrt(det)
        R = Rh / sp.sqrt(det)
        T = upper_inverse(Rh) * sp.sqrt(det)
    else:
        # Large models: symbolic Gaussian elimination (no pivoting; stable for the positive
        # definite M) keeps the generated code accurate, where det/adjugate expansions cancel badly.
        Minv = spd_inverse(M)
        Z = Minv * F
        R = cholesky_upper(F.T * Z)
        T = upper_inverse(R)
        Y = Z * T
    N = null_basis(model)
    Gp = (N.T * M * N).applyfunc(tidy)
    Rp = cholesky_upper(Gp)
    Yp = N * upper_inverse(Rp)
    dq = sp.Matrix(model.dq)
    w = (Y.T * M * dq)
    s = (Yp.T * M * dq)
    if model.simplify:
        w, s = w.applyfunc(polish), s.applyfunc(polish)
    return Frame(Minv, Z, R, T, Y, N, Rp, Yp, w, s)

