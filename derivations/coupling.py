"""Coupling coefficients ``B1..B5`` (rates of ``s``) and ``A1..A5`` (rates of ``w``), docs/conventions.md.

With ``<nabla_X Z, W>_M = W^T M (dZ/dq X) + Gamma_{l,ij} W^l X^i Z^j``:

- ``B1[a][p][b] = <nabla_{Y_a} Y_p, Yp_b>_M``, ``B2[a][r][b] = <nabla_{Y_a} Yp_r, Yp_b>_M``,
  ``B3[r][p][b] = <nabla_{Yp_r} Y_p, Yp_b>_M``, ``B4[r][k][b] = <nabla_{Yp_r} Yp_k, Yp_b>_M``,
  ``B5[b] = dV/dq . Yp_b``;
- ``ds_b/dt = - w_a w_p B1 - w_a s_r B2 - s_r w_p B3 - s_r s_k B4 - B5``;
- ``A1[b][c][a] = <nabla_{Yp_b} Yp_c, Y_a>_M``, ``A2[b][r][a] = <nabla_{Yp_b} Y_r, Y_a>_M``,
  ``A3[r][b][a] = <nabla_{Y_r} Yp_b, Y_a>_M``, ``A4[r][k][a] = <nabla_{Y_r} Y_k, Y_a>_M``,
  ``A5[a] = dV/dq . Y_a``;
- ``dw_a/dt = - s_b s_c A1 - s_b w_r A2 - w_r s_b A3 - w_r w_k A4 - A5 + u . F^T Y_a``.

``Y = M^-1 F T`` is never differentiated symbolically (that is what makes large models slow).
From ``M Z = F``: ``M dZ(X) = -(X.dM) Z + X.dF``, and ``<Z, Yp_b>_M = 0``, so

``<nabla_X Y_p, Yp_b>_M = X^T h_b Y_p + Yp_b^T (X.dF) T_p``, with
``h_b[i, j] = 1/2 Yp_b^l (d_j M_li - d_i M_lj - d_l M_ij)`` (only ``M`` and ``Yp``).

For the projections onto ``Y`` itself the normalisation matters: with ``P = Y^T (X.dM) Y``,
``Q = Y^T (X.dF) T`` and ``U`` the upper triangle (half diagonal) of ``-P + Q + Q^T``,
``<nabla_X Y_k, Y_a>_M = -P_ak + Gamma(Y_a; X, Y_k) + Q_ak - U_ak``, antisymmetric in ``a, k``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import sympy as sp

from .frame import Frame
from .lagrange import Mechanics
from .model import PlanarModel
from .simplify import polish, tidy

__all__ = ["Coupling", "coupling", "Tensor3"]

Tensor3 = list[list[list[sp.Expr]]]


@dataclass(frozen=True)
class Coupling:
    """The coefficients, indexed as in the module docstring."""

    B1: Tensor3
    B2: Tensor3
    B3: Tensor3
    B4: Tensor3
    B5: list[sp.Expr]
    A1: Tensor3
    A2: Tensor3
    A3: Tensor3
    A4: Tensor3
    A5: list[sp.Expr]
    input_term: list[sp.Expr]


def _gamma(gamma1: list[sp.Matrix], W: sp.Matrix, X: sp.Matrix, Z: sp.Matrix) -> sp.Expr:
    """``Gamma_{l,ij} W^l X^i Z^j``."""
    return sum(((X.T * gamma1[l] * Z)[0, 0] * W[l] for l in range(len(W)) if W[l] != 0),
               sp.Integer(0))


def coupling(model: PlanarModel, mech: Mechanics, fr: Frame) -> Coupling:
    """Derive ``B1..B5`` and ``A1..A5`` (see the module docstring for the formulas)."""
    n, m = model.n, model.m
    k = n - m
    q = model.q
    M, G, gamma1 = mech.M, mech.G, mech.gamma1
    F = sp.Matrix(model.inputs)
    Y, Yp, T = fr.Y, fr.Yp, fr.T
    dM = [M.diff(qi) for qi in q]
    dF = [F.diff(qi) for qi in q]
    has_dF = any(not d.is_zero_matrix for d in dF)
    fin: Callable[[sp.Expr], sp.Expr] = polish if model.simplify else (lambda e: e)
    col = Y.col
    pcol = Yp.col

    def along(X: sp.Matrix, mats: list[sp.Matrix]) -> sp.Matrix:
        return sum((X[i] * mats[i] for i in range(n) if X[i] != 0), sp.zeros(*mats[0].shape))

    # h_b (M and Yp only): <nabla_X Y_p, Yp_b> = X^T h_b Y_p (+ dF term)
    h = [sp.Matrix(n, n, lambda i, j, b=b: tidy(sum(
        pcol(b)[l] * (dM[j][l, i] - dM[i][l, j] - dM[l][i, j]) for l in range(n)) / 2))
        for b in range(k)]

    def nabla_Y_on_Yp(X: sp.Matrix, p: int, b: int) -> sp.Expr:
        out = (X.T * h[b] * col(p))[0, 0]
        if has_dF:
            out += (pcol(b).T * along(X, dF) * T.col(p))[0, 0]
        return fin(out)

    # k_rb covectors: <nabla_X Yp_r, W> = X . kv(W, r)
    dYp = [Yp.diff(qi) for qi in q]

    def kv(W: sp.Matrix, r: int) -> sp.Matrix:
        MW = M * W
        return sp.Matrix([(MW.T * dYp[i].col(r))[0, 0]
                          + sum((W[l] * (gamma1[l].row(i) * pcol(r))[0, 0] for l in range(n)
                                 if W[l] != 0), sp.Integer(0)) for i in range(n)])

    # With one unactuated direction, collecting makes the (vanishing) B2, B4 exactly zero.
    tidy_k = polish if (model.simplify or k == 1) else (lambda e: e)
    k_pp = [[kv(pcol(b), r).applyfunc(tidy_k) for b in range(k)] for r in range(k)]  # [r][b]

    B1 = [[[nabla_Y_on_Yp(col(a), p, b) for b in range(k)] for p in range(m)] for a in range(m)]
    B2 = [[[fin((col(a).T * k_pp[r][b])[0, 0]) for b in range(k)] for r in range(k)] for a in range(m)]
    B3 = [[[nabla_Y_on_Yp(pcol(r), p, b) for b in range(k)] for p in range(m)] for r in range(k)]
    B4 = [[[fin((pcol(r).T * k_pp[kk][b])[0, 0]) for b in range(k)] for kk in range(k)]
          for r in range(k)]
    B5 = [fin((G.T * pcol(b))[0, 0]) for b in range(k)]

    k_py = [[kv(col(a), c) for a in range(m)] for c in range(k)]  # [c][a]: <nabla_X Yp_c, Y_a>
    A1 = [[[fin((pcol(b).T * k_py[c][a])[0, 0]) for a in range(m)] for c in range(k)] for b in range(k)]
    A3 = [[[fin((col(r).T * k_py[b][a])[0, 0]) for a in range(m)] for b in range(k)] for r in range(m)]

    def nabla_Y_on_Y(X: sp.Matrix) -> sp.Matrix:
        """The ``m x m`` matrix ``<nabla_X Y_k, Y_a>_M`` indexed ``[a, k]``."""
        P = Y.T * along(X, dM) * Y
        Q = Y.T * along(X, dF) * T if has_dF else sp.zeros(m, m)
        S = -P + Q + Q.T
        U = sp.Matrix(m, m, lambda i, j: S[i, j] if i < j else (S[i, i] / 2 if i == j else 0))
        return sp.Matrix(m, m, lambda a, kk: -P[a, kk] + _gamma(gamma1, col(a), X, col(kk))
                         + Q[a, kk] - U[a, kk])

    if m == 1:  # antisymmetric in (a, k): identically zero
        A2 = [[[sp.Integer(0)] for _r in range(m)] for _b in range(k)]
        A4 = [[[sp.Integer(0)]]]
    else:
        NYp = [nabla_Y_on_Y(pcol(b)) for b in range(k)]
        NY = [nabla_Y_on_Y(col(r)) for r in range(m)]
        A2 = [[[fin(NYp[b][a, r]) for a in range(m)] for r in range(m)] for b in range(k)]
        A4 = [[[fin(NY[r][a, kk]) for a in range(m)] for kk in range(m)] for r in range(m)]
    A5 = [fin((G.T * col(a))[0, 0]) for a in range(m)]
    u = model.u
    FY = F.T * Y  # [c, a] = F_c . Y_a
    input_term = [fin(sum((u[c] * FY[c, a] for c in range(m)), sp.Integer(0))) for a in range(m)]
    return Coupling(B1, B2, B3, B4, B5, A1, A2, A3, A4, A5, input_term)
