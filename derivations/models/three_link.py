"""A three-link biped with a torso: two legs and a torso, two hip motors (n = 3, m = 2).

Same leg conventions as the two-link biped: ``q2`` the stance-leg angle from the vertical
(unactuated), ``q1`` the relative hip angle of the swing leg (actuated, torque between the legs).
``q3`` is the torso angle relative to the stance leg (actuated, torque between torso and stance
leg); the torso's absolute angle from the vertical is ``q2 + q3`` and its CoM is at
``hip + Lt (sin(q2 + q3), cos(q2 + q3))``. ``q = [q1, q2, q3]``.
At impact the legs swap: ``q1+ = -q1``, ``q2+ = q2 - q1``, ``q3+ = q3 + q1`` (torso unchanged).
"""

from __future__ import annotations

import sympy as sp

from ..model import Contact, Coordinate, Parameter, PlanarModel, PointMass, RigidBody

__all__ = ["three_link"]


def three_link() -> PlanarModel:
    c1 = Coordinate.make("q1", "relative hip angle of the swing leg", actuated=True)
    c2 = Coordinate.make("q2", "stance-leg angle from the vertical", actuated=False)
    c3 = Coordinate.make("q3", "torso angle relative to the stance leg", actuated=True)
    q1, q2, q3 = c1.symbol, c2.symbol, c3.symbol
    P = [
        Parameter.make("L", 1.0, "m", "leg length", high=10.0),
        Parameter.make("Lc", 0.5, "m", "leg CoM distance from the hip", high=10.0),
        Parameter.make("Lt", 0.5, "m", "torso CoM distance from the hip", high=10.0),
        Parameter.make("m", 5.0, "kg", "leg mass", high=1e3),
        Parameter.make("mH", 15.0, "kg", "hip point mass", high=1e3, low_inclusive=True),
        Parameter.make("mT", 10.0, "kg", "torso mass", high=1e3),
        Parameter.make("I", 0.05, "kg m^2", "leg inertia about its CoM", high=1e2, low_inclusive=True),
        Parameter.make("IT", 0.2, "kg m^2", "torso inertia about its CoM", high=1e2, low_inclusive=True),
        Parameter.make("g", 9.81, "m/s^2", "gravity", high=100.0),
    ]
    L, Lc, Lt, m, mH, mT, I, IT, g = (p.symbol for p in P)
    hip = (L * sp.sin(q2), L * sp.cos(q2))
    sw = (sp.sin(q2 - q1), sp.cos(q2 - q1))
    torso = (hip[0] + Lt * sp.sin(q2 + q3), hip[1] + Lt * sp.cos(q2 + q3))
    swing_foot = (hip[0] - L * sw[0], hip[1] - L * sw[1])
    return PlanarModel(
        name="three-link",
        title="Three-link biped with a torso",
        description="Two legs and a torso on a hip with two motors: three links, two inputs.",
        coordinates=(c1, c2, c3),
        parameters=tuple(P),
        bodies=(RigidBody("stance leg", m, I, ((L - Lc) * sp.sin(q2), (L - Lc) * sp.cos(q2)), q2),
                RigidBody("swing leg", m, I, (hip[0] - Lc * sw[0], hip[1] - Lc * sw[1]), q2 - q1),
                RigidBody("torso", mT, IT, torso, q2 + q3)),
        point_masses=(PointMass("hip", mH, hip),),
        inputs=sp.ImmutableMatrix([[1, 0], [0, 0], [0, 1]]),
        gravity=g,
        input_names=("u_hip", "u_torso"),
        contact=Contact(swing_foot=swing_foot,
                        relabel=sp.ImmutableMatrix([[-1, 0, 0], [-1, 1, 0], [1, 0, 1]])),
        points=(("stance foot", (sp.Integer(0), sp.Integer(0))), ("hip", hip),
                ("swing foot", swing_foot),
                ("torso top", (hip[0] + 2 * Lt * sp.sin(q2 + q3), hip[1] + 2 * Lt * sp.cos(q2 + q3)))),
        relations=(("Lc", "<=", "L", "the leg's centre of mass lies on the leg"),),
        simplify=True,
    )
