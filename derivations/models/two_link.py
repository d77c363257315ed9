"""The two-link hip-actuated biped (compass gait with a hip motor), docs/conventions.md.

Coordinates: stance foot at the origin, ``x`` forward, ``y`` up. ``q2`` is the absolute angle of
the stance leg from the vertical (hip at ``L (sin q2, cos q2)``, unactuated); ``q1`` the relative
hip angle, zero when the legs coincide and positive when the swing foot is ahead (swing foot at
``L (sin q2 - sin(q2 - q1), cos q2 - cos(q2 - q1))``, actuated). ``q = [q1, q2]``, ``B = [1, 0]^T``.
"""

from __future__ import annotations

import sympy as sp

from ..model import Contact, Coordinate, Parameter, PlanarModel, PointMass, RigidBody

__all__ = ["two_link"]


def two_link() -> PlanarModel:
    """The model of docs/conventions.md with the Table I defaults."""
    c1 = Coordinate.make("q1", "relative hip angle (swing foot ahead > 0)", actuated=True)
    c2 = Coordinate.make("q2", "stance-leg angle from the vertical (hip ahead > 0)", actuated=False)
    q1, q2 = c1.symbol, c2.symbol
    P = {
        "L": Parameter.make("L", 1.0, "m", "leg length", high=10.0),
        "Lc": Parameter.make("Lc", 0.5, "m", "leg CoM distance from the hip", high=10.0),
        "m": Parameter.make("m", 3.0, "kg", "leg mass", high=1e3),
        "mH": Parameter.make("mH", 10.0, "kg", "hip point mass", high=1e3, low_inclusive=True),
        "I": Parameter.make("I", 0.02, "kg m^2", "leg inertia about its own CoM", high=1e2,
                            low_inclusive=True),
        "g": Parameter.make("g", 9.81, "m/s^2", "gravity", high=100.0),
        "gamma": Parameter.make("gamma", 0.0, "rad", "ground slope (downhill > 0)", low=-0.5,
                                high=0.5, low_inclusive=True),
    }
    L, Lc, m, mH, I, g, gamma = (P[k].symbol for k in ("L", "Lc", "m", "mH", "I", "g", "gamma"))
    hip = (L * sp.sin(q2), L * sp.cos(q2))
    swing_dir = (sp.sin(q2 - q1), sp.cos(q2 - q1))
    stance_com = ((L - Lc) * sp.sin(q2), (L - Lc) * sp.cos(q2))
    swing_com = (hip[0] - Lc * swing_dir[0], hip[1] - Lc * swing_dir[1])
    swing_foot = (hip[0] - L * swing_dir[0], hip[1] - L * swing_dir[1])
    return PlanarModel(
        name="two-link",
        title="Two-link hip-actuated biped",
        description=("A planar compass-gait biped with point feet, a point hip mass and one hip "
                     "motor: two links, one input, one degree of underactuation."),
        coordinates=(c1, c2),
        parameters=tuple(P.values()),
        bodies=(RigidBody("stance leg", m, I, stance_com, q2),
                RigidBody("swing leg", m, I, swing_com, q2 - q1)),
        point_masses=(PointMass("hip", mH, hip),),
        inputs=sp.ImmutableMatrix([[1], [0]]),
        gravity=g,
        input_names=("u",),
        contact=Contact(swing_foot=swing_foot,
                        relabel=sp.ImmutableMatrix([[-1, 0], [-1, 1]]),
                        slope=gamma),
        points=(("stance foot", (sp.Integer(0), sp.Integer(0))), ("hip", hip),
                ("swing foot", swing_foot)),
        relations=(("Lc", "<=", "L", "the leg's centre of mass is measured from the hip along the leg"),),
        simplify=True,
    )
