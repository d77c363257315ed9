"""Impact map by extended coordinates, and contact kinematics (docs/conventions.md).

Extended coordinates ``qe = [q, xs, ys]`` add the stance-foot position: every point moves by
``(xs, ys)``. With ``Me`` the extended inertia matrix and ``E = d p_swing / d qe`` (``2 x (n+2)``),
a perfectly plastic impact without slip satisfies

    Me (dqe' - dqe-) = E^T Lambda,    E dqe' = 0,    dqe- = [dq-, 0, 0],

i.e. the linear system ``[[Me, -E^T], [E, 0]] [dqe'; Lambda] = [Me dqe-; 0]``. ``Lambda`` is the
impulse of the ground on the new stance foot and ``dqe'[n:]`` the old stance foot's velocity just
after. The legs then swap roles: ``q+ = S q-``, ``dq+ = S dq'[:n]``. The impact is valid when
``Lambda_y > 0`` and the old stance foot's vertical velocity is ``>= 0``.

Ground reaction in single support: ``F_grf = sum_i m_i a_i + M_tot g e_y``, ``a_i`` the CoM
accelerations (hip and each link), a function of ``q, dq, ddq``.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .lagrange import point_jacobian
from .model import PlanarModel
from .simplify import tidy

__all__ = ["ContactDynamics", "contact_dynamics"]


@dataclass(frozen=True)
class ContactDynamics:
    """Extended-coordinate impact data, swing-foot kinematics and ground reaction force."""

    Me: sp.Matrix
    E: sp.Matrix
    relabel: sp.Matrix
    swing_foot: sp.Matrix
    swing_foot_velocity: sp.Matrix
    swing_height: sp.Expr
    grf: sp.Matrix
    ddq: sp.Matrix
    total_mass: sp.Expr


def contact_dynamics(model: PlanarModel) -> ContactDynamics | None:
    """Derive the impact and contact quantities; ``None`` for a model without contact."""
    if model.contact is None:
        return None
    q, dq, n = model.q, model.dq, model.n
    xs, ys = sp.symbols("x_s y_s", real=True)
    qe = sp.Matrix(list(q) + [xs, ys])
    Me = sp.zeros(n + 2, n + 2)
    for body in model.bodies:
        J = point_jacobian((body.com[0] + xs, body.com[1] + ys), qe)
        Ja = sp.Matrix([[sp.diff(body.angle, qi) for qi in qe]])
        Me += body.mass * J.T * J + body.inertia * Ja.T * Ja
    for pm in model.point_masses:
        J = point_jacobian((pm.position[0] + xs, pm.position[1] + ys), qe)
        Me += pm.mass * J.T * J
    Me = Me.applyfunc(tidy)
    foot = model.contact.swing_foot
    E = point_jacobian((foot[0] + xs, foot[1] + ys), qe).applyfunc(tidy)
    p_sw = sp.Matrix(list(foot)).applyfunc(tidy)
    v_sw = (point_jacobian(foot, q) * dq).applyfunc(tidy)
    slope = model.contact.slope
    height = tidy(p_sw[1] + (p_sw[0] * sp.tan(slope) if slope is not None else 0))
    ddq = sp.Matrix([sp.Symbol("dd" + c.symbol.name, real=True) for c in model.coordinates])
    g = model.gravity
    total = sum((b.mass for b in model.bodies), sp.Integer(0)) + sum(
        (pm.mass for pm in model.point_masses), sp.Integer(0))
    force = sp.Matrix([0, total * g])
    for mass, pos in [(b.mass, b.com) for b in model.bodies] + [
            (pm.mass, pm.position) for pm in model.point_masses]:
        J = point_jacobian(pos, q)
        v = J * dq
        a = J * ddq + v.jacobian(q) * dq
        force += mass * a
    return ContactDynamics(Me, E, sp.Matrix(model.contact.relabel), p_sw, v_sw, height,
                           force.applyfunc(tidy), ddq, total)
