"""The acrobot: the classic two-link teaching example of underactuation (Spong; Tedrake's notes).

``q1`` is the shoulder angle of the first link from the downward vertical (unactuated, the
first link's tip at ``l1 (sin q1, -cos q1)``); ``q2`` the elbow angle of the second link relative
to the first (actuated). ``q = [q1, q2]``, ``B = [0, 1]^T``. No contact: it hangs from a pivot.
"""

from __future__ import annotations

import sympy as sp

from ..model import Coordinate, Parameter, PlanarModel, RigidBody

__all__ = ["acrobot"]


def acrobot() -> PlanarModel:
    c1 = Coordinate.make("q1", "shoulder angle from the downward vertical", actuated=False)
    c2 = Coordinate.make("q2", "elbow angle relative to the first link", actuated=True)
    q1, q2 = c1.symbol, c2.symbol
    P = [
        Parameter.make("l1", 1.0, "m", "first link length", high=10.0),
        Parameter.make("lc1", 0.5, "m", "first link CoM distance from the shoulder", high=10.0),
        Parameter.make("lc2", 1.0, "m", "second link CoM distance from the elbow", high=10.0),
        Parameter.make("m1", 1.0, "kg", "first link mass", high=1e3),
        Parameter.make("m2", 1.0, "kg", "second link mass", high=1e3),
        Parameter.make("I1", 0.083, "kg m^2", "first link inertia about its CoM", high=1e2,
                       low_inclusive=True),
        Parameter.make("I2", 0.33, "kg m^2", "second link inertia about its CoM", high=1e2,
                       low_inclusive=True),
        Parameter.make("g", 9.81, "m/s^2", "gravity", high=100.0),
    ]
    l1, lc1, lc2, m1, m2, I1, I2, g = (p.symbol for p in P)
    elbow = (l1 * sp.sin(q1), -l1 * sp.cos(q1))
    com1 = (lc1 * sp.sin(q1), -lc1 * sp.cos(q1))
    com2 = (elbow[0] + lc2 * sp.sin(q1 + q2), elbow[1] - lc2 * sp.cos(q1 + q2))
    return PlanarModel(
        name="acrobot",
        title="Acrobot",
        description="Two links hanging from a passive shoulder, with a motor at the elbow.",
        coordinates=(c1, c2),
        parameters=tuple(P),
        bodies=(RigidBody("link 1", m1, I1, com1, q1), RigidBody("link 2", m2, I2, com2, q1 + q2)),
        point_masses=(),
        inputs=sp.ImmutableMatrix([[0], [1]]),
        gravity=g,
        input_names=("u",),
        points=(("shoulder", (sp.Integer(0), sp.Integer(0))), ("elbow", elbow),
                ("tip", (elbow[0] + 2 * lc2 * sp.sin(q1 + q2), elbow[1] - 2 * lc2 * sp.cos(q1 + q2)))),
        relations=(("lc1", "<=", "l1", "the first link's centre of mass lies on the link"),),
        simplify=True,
    )
