"""The description of a planar Lagrangian model, from which everything else is derived.

A model is a set of generalised coordinates ``q`` (with their velocities ``dq``), a set of
physical parameters (symbols with defaults, units and valid ranges), rigid links and point masses
whose positions are functions of ``q``, the input covectors ``F`` (so that the generalised force is
``B u`` with ``B = F``), gravity along ``-y`` and, for walkers, a contact description: the swing
foot position, the leg relabelling applied at impact, and an optional ground slope.

Everything in :mod:`derivations` is computed from this description; nothing is entered by hand.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import sympy as sp

__all__ = [
    "Coordinate",
    "Parameter",
    "RigidBody",
    "PointMass",
    "Contact",
    "PlanarModel",
]


@dataclass(frozen=True)
class Coordinate:
    """One generalised coordinate ``q_i`` and its velocity ``dq_i``.

    ``symbol`` and ``rate`` are the SymPy symbols used in every derived expression; ``latex`` is
    how the walkthrough writes the coordinate (its rate is written with a dot on top).
    """

    symbol: sp.Symbol
    rate: sp.Symbol
    description: str
    unit: str
    actuated: bool
    latex: str

    @staticmethod
    def make(name: str, description: str, *, actuated: bool, unit: str = "rad",
             latex: str | None = None) -> Coordinate:
        tex = latex if latex is not None else sp.latex(sp.Symbol(name))
        return Coordinate(sp.Symbol(name, real=True), sp.Symbol("d" + name, real=True),
                          description, unit, actuated, tex)


@dataclass(frozen=True)
class Parameter:
    """A physical parameter: symbol, default value, unit and valid range.

    ``low < value <= high`` is required (``low <= value`` where ``low_inclusive``, ``value < high``
    where not ``high_inclusive``). The range is exported with the generated code, where the numeric
    side (``explorer``) refuses a wrong value with a message naming the field and the range.
    """

    symbol: sp.Symbol
    default: float
    unit: str
    description: str
    low: float = float("-inf")
    high: float = float("inf")
    low_inclusive: bool = False
    high_inclusive: bool = True

    @staticmethod
    def make(name: str, default: float, unit: str, description: str, *, low: float = 0.0,
             high: float = float("inf"), low_inclusive: bool = False,
             high_inclusive: bool = True) -> Parameter:
        return Parameter(sp.Symbol(name, real=True), float(default), unit, description,
                         float(low), float(high), low_inclusive, high_inclusive)

    @property
    def name(self) -> str:
        return self.symbol.name


@dataclass(frozen=True)
class RigidBody:
    """A rigid link: mass, inertia about its own centre of mass, CoM position and absolute angle.

    Its kinetic energy is ``1/2 m |d com/dt|^2 + 1/2 I (d angle/dt)^2``.
    """

    name: str
    mass: sp.Expr
    inertia: sp.Expr
    com: tuple[sp.Expr, sp.Expr]
    angle: sp.Expr


@dataclass(frozen=True)
class PointMass:
    """A point mass at ``position(q)``."""

    name: str
    mass: sp.Expr
    position: tuple[sp.Expr, sp.Expr]


@dataclass(frozen=True)
class Contact:
    """What a walker needs for its impact map and guard.

    - ``swing_foot``: position of the swing foot with the stance foot at the origin;
    - ``relabel``: the constant matrix ``S`` of the leg swap, ``q+ = S q-`` and ``dq+ = S dq'``
      (``dq'`` the post-impulse velocities in the old labels);
    - ``slope``: the ground slope symbol (the ground is ``y = -x tan(slope)`` through the stance
      foot), or ``None`` for flat ground.
    """

    swing_foot: tuple[sp.Expr, sp.Expr]
    relabel: sp.ImmutableMatrix
    slope: sp.Symbol | None = None


@dataclass(frozen=True)
class PlanarModel:
    """A planar Lagrangian system ``M(q) ddq + C(q, dq) dq + G(q) = B u`` with ``B = F``.

    ``inputs`` is the ``n x m`` matrix whose columns are the input covectors ``F_a`` (generalised
    force of input ``u_a``). ``gravity`` is the symbol of the gravitational acceleration, acting
    along ``-y``. ``points`` names landmarks (joints, feet) for drawing. ``relations``
    are constraints between parameters, ``(left, "<=" or "<", right, reason)``, such as
    ``("Lc", "<=", "L", "the CoM lies on the leg")``.
    """

    name: str
    title: str
    description: str
    coordinates: tuple[Coordinate, ...]
    parameters: tuple[Parameter, ...]
    bodies: tuple[RigidBody, ...]
    point_masses: tuple[PointMass, ...]
    inputs: sp.ImmutableMatrix
    gravity: sp.Symbol
    input_names: tuple[str, ...]
    contact: Contact | None = None
    points: tuple[tuple[str, tuple[sp.Expr, sp.Expr]], ...] = ()
    relations: tuple[tuple[str, str, str, str], ...] = ()
    simplify: bool = True

    def __post_init__(self) -> None:
        n, m = self.inputs.shape
        if n != len(self.coordinates):
            raise ValueError(f"{self.name}: inputs has {n} rows for {len(self.coordinates)} coordinates")
        if m != len(self.input_names):
            raise ValueError(f"{self.name}: {m} input columns but {len(self.input_names)} input names")
        if m != sum(c.actuated for c in self.coordinates):
            raise ValueError(f"{self.name}: {m} inputs but {sum(c.actuated for c in self.coordinates)} "
                             "coordinates marked actuated")
        if m >= n:
            raise ValueError(f"{self.name}: a model with {m} inputs and {n} coordinates is not underactuated")

    # --- shapes and symbols -------------------------------------------------------------------
    @property
    def n(self) -> int:
        return len(self.coordinates)

    @property
    def m(self) -> int:
        return int(self.inputs.shape[1])

    @property
    def q(self) -> sp.ImmutableMatrix:
        return sp.ImmutableMatrix([c.symbol for c in self.coordinates])

    @property
    def dq(self) -> sp.ImmutableMatrix:
        return sp.ImmutableMatrix([c.rate for c in self.coordinates])

    @property
    def u(self) -> sp.ImmutableMatrix:
        return sp.ImmutableMatrix([sp.Symbol(name, real=True) for name in self.input_names])

    @property
    def parameter_symbols(self) -> tuple[sp.Symbol, ...]:
        return tuple(p.symbol for p in self.parameters)

    @property
    def actuated_indices(self) -> tuple[int, ...]:
        return tuple(i for i, c in enumerate(self.coordinates) if c.actuated)

    @property
    def unactuated_indices(self) -> tuple[int, ...]:
        return tuple(i for i, c in enumerate(self.coordinates) if not c.actuated)

    # --- parameters -----------------------------------------------------------------------------
    def defaults(self) -> dict[str, float]:
        return {p.name: p.default for p in self.parameters}

    # --- identity -------------------------------------------------------------------------------
    def fingerprint(self) -> str:
        """A hash of everything the derivation depends on (the cache key)."""
        parts: list[str] = [self.name, str(self.simplify)]
        parts += [sp.srepr(c.symbol) + sp.srepr(c.rate) + str(c.actuated) for c in self.coordinates]
        parts += [sp.srepr(p.symbol) for p in self.parameters]
        for b in self.bodies:
            parts += [sp.srepr(b.mass), sp.srepr(b.inertia), sp.srepr(sp.Tuple(*b.com)), sp.srepr(b.angle)]
        for pm in self.point_masses:
            parts += [sp.srepr(pm.mass), sp.srepr(sp.Tuple(*pm.position))]
        parts += [sp.srepr(self.inputs), sp.srepr(self.gravity), ",".join(self.input_names)]
        if self.contact is not None:
            parts += [sp.srepr(sp.Tuple(*self.contact.swing_foot)), sp.srepr(self.contact.relabel),
                      sp.srepr(self.contact.slope)]
        parts += [name + sp.srepr(sp.Tuple(*pos)) for name, pos in self.points]
        parts += [repr(self.parameters), repr(self.relations)]
        return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:24]

    def latex_names(self) -> dict[sp.Symbol, str]:
        """How each coordinate and rate is written in LaTeX."""
        names: dict[sp.Symbol, str] = {}
        for c in self.coordinates:
            names[c.symbol] = c.latex
            names[c.rate] = r"\dot{" + c.latex + "}"
        return names

