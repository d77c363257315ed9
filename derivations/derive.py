"""One entry point, :func:`derive`: the whole pipeline from a model description.

``model -> Lagrangian -> M, C, G, B -> Christoffel symbols -> Y, Yp, w, s -> B1..B5, A1..A5 ->
impact map and contact``, cached on disk by the model's fingerprint (see :mod:`.cache`). The result is a
:class:`~.derivation.Derivation` (re-exported here).
"""

from __future__ import annotations

import sympy as sp

from . import cache
from .coupling import coupling
from .derivation import Derivation
from .frame import frame
from .impact import contact_dynamics
from .lagrange import mechanics
from .model import PlanarModel
from .simplify import polish

__all__ = ["Derivation", "derive", "derive_uncached"]


def christoffel_second_kind(Minv: sp.Matrix, gamma1: list[sp.Matrix], simplify: bool) -> list[sp.Matrix]:
    """``Gamma^k_ij = M^kl Gamma_{l,ij}``."""
    n = len(gamma1)
    out = []
    for kk in range(n):
        mat = sp.Matrix(n, n, lambda i, j: sum((Minv[kk, l] * gamma1[l][i, j] for l in range(n)
                                                 if gamma1[l][i, j] != 0), sp.Integer(0)))
        if simplify:
            mat = mat.applyfunc(polish)
        out.append(mat)
    return out


def derive_uncached(model: PlanarModel) -> Derivation:
    """Run the whole derivation (no cache)."""
    mech = mechanics(model)
    fr = frame(model, mech.M)
    cp = coupling(model, mech, fr)
    gamma2 = christoffel_second_kind(fr.Minv, mech.gamma1, model.simplify)
    return Derivation(model, mech, gamma2, fr, cp, contact_dynamics(model))


def derive(model: PlanarModel, *, use_cache: bool = True) -> Derivation:
    """The whole derivation of ``model``, from the on-disk cache when it is there."""
    if use_cache:
        hit = cache.load_derivation(model)
        if hit is not None:
            return hit
    d = derive_uncached(model)
    if use_cache:
        try:
            cache.store_derivation(d)
        except OSError:
            pass  # no writable cache: derive again next time
    return d
