"""A five-link planar biped (torso, two thighs, two shins; RABBIT-like proportions).

Every leg segment's absolute angle ``beta`` is that of the vector from its lower to its upper end,
``(sin beta, cos beta)``; the torso's points up from the hip. Coordinates are relative angles along
the chain from the stance foot, so that each joint torque acts on exactly one coordinate:

- ``th``: stance shin from the vertical (``beta1 = th``), unactuated;
- ``ks``: stance knee (``beta2 = beta1 + ks``, stance thigh);
- ``hs``: stance hip (``beta3 = beta2 + hs``, torso);
- ``hw``: swing hip (``beta4 = beta3 + hw``, swing thigh, pointing from knee to hip);
- ``kw``: swing knee (``beta5 = beta4 + kw``, swing shin).

``q = [ks, hs, hw, kw, th]``. ``five-link``: hips and knees actuated (m = 4, n - m = 1);
``five-link-passive-knees``: only the hips (m = 2), so ``th, ks, kw`` are unactuated (n - m = 3).
At impact the legs swap: ``th+ = th + ks + hs + hw + kw``, ``ks+ = -kw``, ``hs+ = -hw``,
``hw+ = -hs``, ``kw+ = -ks``.
"""

from __future__ import annotations

import sympy as sp

from ..model import Contact, Coordinate, Parameter, PlanarModel, RigidBody

__all__ = ["five_link", "five_link_passive_knees"]


def _five_link(passive_knees: bool) -> PlanarModel:
    knees_actuated = not passive_knees
    cks = Coordinate.make("ks", "stance knee angle", actuated=knees_actuated, latex=r"k_s")
    chs = Coordinate.make("hs", "stance hip angle (torso to stance thigh)", actuated=True, latex=r"h_s")
    chw = Coordinate.make("hw", "swing hip angle (swing thigh to torso)", actuated=True, latex=r"h_w")
    ckw = Coordinate.make("kw", "swing knee angle", actuated=knees_actuated, latex=r"k_w")
    cth = Coordinate.make("th", "stance shin angle from the vertical", actuated=False, latex=r"\theta")
    ks, hs, hw, kw, th = (c.symbol for c in (cks, chs, chw, ckw, cth))
    P = [
        Parameter.make("lT", 0.625, "m", "torso length", high=10.0),
        Parameter.make("lf", 0.4, "m", "thigh length", high=10.0),
        Parameter.make("lt", 0.4, "m", "shin length", high=10.0),
        Parameter.make("cT", 0.24, "m", "torso CoM distance from the hip", high=10.0),
        Parameter.make("cf", 0.11, "m", "thigh CoM distance from the hip", high=10.0),
        Parameter.make("ct", 0.24, "m", "shin CoM distance from the knee", high=10.0),
        Parameter.make("mT", 12.0, "kg", "torso mass", high=1e3),
        Parameter.make("mf", 6.8, "kg", "thigh mass", high=1e3),
        Parameter.make("mt", 3.2, "kg", "shin mass", high=1e3),
        Parameter.make("IT", 1.33, "kg m^2", "torso inertia about its CoM", high=1e2, low_inclusive=True),
        Parameter.make("If", 0.47, "kg m^2", "thigh inertia about its CoM", high=1e2, low_inclusive=True),
        Parameter.make("It", 0.20, "kg m^2", "shin inertia about its CoM", high=1e2, low_inclusive=True),
        Parameter.make("g", 9.81, "m/s^2", "gravity", high=100.0),
    ]
    lT, lf, lt, cT, cf, ct, mT, mf, mt, IT, If, It, g = (p.symbol for p in P)
    b1 = th
    b2 = b1 + ks
    b3 = b2 + hs
    b4 = b3 + hw
    b5 = b4 + kw

    def d(beta: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
        return sp.sin(beta), sp.cos(beta)

    def add(p: tuple[sp.Expr, sp.Expr], s: sp.Expr, beta: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
        return p[0] + s * d(beta)[0], p[1] + s * d(beta)[1]

    origin = (sp.Integer(0), sp.Integer(0))
    knee_s = add(origin, lt, b1)
    hip = add(knee_s, lf, b2)
    knee_w = add(hip, -lf, b4)
    foot_w = add(knee_w, -lt, b5)
    bodies = (
        RigidBody("stance shin", mt, It, add(knee_s, -ct, b1), b1),
        RigidBody("stance thigh", mf, If, add(hip, -cf, b2), b2),
        RigidBody("torso", mT, IT, add(hip, cT, b3), b3),
        RigidBody("swing thigh", mf, If, add(hip, -cf, b4), b4),
        RigidBody("swing shin", mt, It, add(knee_w, -ct, b5), b5),
    )
    columns = [0, 1, 2, 3] if knees_actuated else [1, 2]
    F = sp.zeros(5, len(columns))
    for c, i in enumerate(columns):
        F[i, c] = 1
    names = ("u_ks", "u_hs", "u_hw", "u_kw") if knees_actuated else ("u_hs", "u_hw")
    relabel = sp.ImmutableMatrix([
        [0, 0, 0, -1, 0],
        [0, 0, -1, 0, 0],
        [0, -1, 0, 0, 0],
        [-1, 0, 0, 0, 0],
        [1, 1, 1, 1, 1],
    ])
    return PlanarModel(
        name="five-link-passive-knees" if passive_knees else "five-link",
        title="Five-link biped" + (" with passive knees" if passive_knees else ""),
        description=("Torso, thighs and shins with point feet; "
                     + ("hip motors only, free knees (three degrees of underactuation)."
                        if passive_knees else "hip and knee motors (one degree of underactuation).")),
        coordinates=(cks, chs, chw, ckw, cth),
        parameters=tuple(P),
        bodies=bodies,
        point_masses=(),
        inputs=sp.ImmutableMatrix(F),
        gravity=g,
        input_names=names,
        contact=Contact(swing_foot=foot_w, relabel=relabel),
        points=(("stance foot", origin), ("stance knee", knee_s), ("hip", hip),
                ("torso top", add(hip, lT, b3)), ("swing knee", knee_w), ("swing foot", foot_w)),
        relations=(("cT", "<=", "lT", "the torso's centre of mass lies on the torso"),
                   ("cf", "<=", "lf", "the thigh's centre of mass lies on the thigh"),
                   ("ct", "<=", "lt", "the shin's centre of mass lies on the shin")),
        simplify=False,
    )


def five_link() -> PlanarModel:
    """Hips and knees actuated: ``n = 5``, ``m = 4``."""
    return _five_link(passive_knees=False)


def five_link_passive_knees() -> PlanarModel:
    """Hips actuated, knees free: ``n = 5``, ``m = 2``."""
    return _five_link(passive_knees=True)
