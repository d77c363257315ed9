"""The record of one model's whole derivation (:class:`Derivation`), made by :func:`.derive.derive` and stored
by :mod:`.cache`; parameters stay symbols throughout."""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .coupling import Coupling
from .frame import Frame
from .impact import ContactDynamics
from .lagrange import Mechanics
from .model import PlanarModel

__all__ = ["Derivation"]


@dataclass(frozen=True)
class Derivation:
    """Everything derived for one model; parameters stay symbols throughout."""

    model: PlanarModel
    mech: Mechanics
    gamma2: list[sp.Matrix]
    frame: Frame
    coupling: Coupling
    contact: ContactDynamics | None
