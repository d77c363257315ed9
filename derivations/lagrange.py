"""Lagrangian mechanics of a planar model: energies, ``M, C, G, B`` and Christoffel symbols.

Equation contract: ``M(q) ddq + C(q, dq) dq + G(q) = B u``, with

- ``T = 1/2 dq^T M(q) dq`` the kinetic energy and ``V(q)`` the potential energy,
- ``G = dV/dq``, ``B = F`` (the input covectors as columns, ``n x m``),
- ``Gamma_{l,ij} = 1/2 (d_j M_li + d_i M_lj - d_l M_ij)`` (first kind),
  ``Gamma^k_ij = M^kl Gamma_{l,ij}`` (second kind, the Levi-Civita connection of ``M``),
- ``C_kj = Gamma_{k,ij} dq^i``, so that ``dM/dt - 2 C`` is skew-symmetric.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .model import PlanarModel
from .simplify import tidy

__all__ = ["Mechanics", "mechanics", "christoffel_first_kind", "point_jacobian"]


def point_jacobian(position: tuple[sp.Expr, sp.Expr], q: sp.ImmutableMatrix) -> sp.Matrix:
    """The ``2 x n`` Jacobian of a point's position with respect to ``q``."""
    return sp.Matrix(list(position)).jacobian(q)


def christoffel_first_kind(M: sp.Matrix, q: sp.ImmutableMatrix) -> list[sp.Matrix]:
    """``Gamma[l][i, j] = 1/2 (d_j M_li + d_i M_lj - d_l M_ij)``; ``len == n``, each ``n x n``."""
    n = len(q)
    dM = [M.diff(qi) for qi in q]  # dM[k][i, j] = d M_ij / d q_k
    return [sp.Matrix(n, n, lambda i, j, l=l: tidy((dM[j][l, i] + dM[i][l, j] - dM[l][i, j]) / 2))
            for l in range(n)]


@dataclass(frozen=True)
class Mechanics:
    """The Lagrangian quantities of a model (all SymPy, parameters kept as symbols)."""

    kinetic: sp.Expr
    potential: sp.Expr
    lagrangian: sp.Expr
    M: sp.Matrix
    C: sp.Matrix
    G: sp.Matrix
    B: sp.Matrix
    gamma1: list[sp.Matrix]
    body_velocities: list[tuple[str, sp.Matrix]]


def mechanics(model: PlanarModel) -> Mechanics:
    """Derive energies and ``M, C, G, B`` from the model description."""
    q, dq = model.q, model.dq
    n = model.n
    M = sp.zeros(n, n)
    V = sp.Integer(0)
    velocities: list[tuple[str, sp.Matrix]] = []
    g = model.gravity
    for body in model.bodies:
        J = point_jacobian(body.com, q)
        Ja = sp.Matrix([[sp.diff(body.angle, qi) for qi in q]])
        M += body.mass * J.T * J + body.inertia * Ja.T * Ja
        V += body.mass * g * body.com[1]
        velocities.append((body.name, J * dq))
    for pm in model.point_masses:
        J = point_jacobian(pm.position, q)
        M += pm.mass * J.T * J
        V += pm.mass * g * pm.position[1]
        velocities.append((pm.name, J * dq))
    M = M.applyfunc(tidy)
    V = tidy(V)
    T = tidy((dq.T * M * dq)[0, 0] / 2) if model.simplify else (dq.T * M * dq)[0, 0] / 2
    gamma1 = christoffel_first_kind(M, q)
    C = sp.Matrix(n, n, lambda k, j: tidy(sum(gamma1[k][i, j] * dq[i] for i in range(n))))
    G = sp.Matrix([tidy(sp.diff(V, qi)) for qi in q])
    B = sp.Matrix(model.inputs)
    return Mechanics(T, V, T - V, M, C, G, B, gamma1, velocities)
