"""Designed (not optimised) gaits for the n-DOF bipeds: impact-invariant Bezier constraints from a pre-impact
configuration, and a symmetric guess for each model (the swing leg mirrors the stance leg, plus a lift; the torso held
at a constant absolute angle). They walk, but are no optimum of anything: test gaits and starting points, with the
attributes of the shared gait record that the walker reads (:class:`DesignedGait`). Gait files (the optimiser's) are
read by :func:`explorer.model_gait.load_model_gait`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .model import load_model

__all__ = ["DesignedGait", "impact_invariant", "symmetric_gait"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class DesignedGait:
    """A gait with the walker's attributes (those of the shared n-DOF gait record)."""

    name: str
    model: str
    parameters: dict[str, float]
    phase: tuple[float, ...]
    theta_start: float
    theta_end: float
    alpha: Array
    x_minus: Array
    x_plus: Array
    figures: dict[str, float] = field(default_factory=dict)
    fit_error: float = 0.0

    @property
    def n(self) -> int:
        return len(self.phase)

    @property
    def m(self) -> int:
        return int(self.alpha.shape[0])


def _unactuated(mod: Any) -> int:
    (u,) = [i for i, a in enumerate(mod.ACTUATED) if not a]
    return u


def impact_invariant(model: str, p: Array, phase: Array, alpha: Array, theta_end: float,
                     dtheta_minus: float) -> tuple[Array, float, Array, Array]:
    """Make the Bezier ``alpha`` (m x (M + 1), columns 2.. kept) impact invariant: the pre-impact state on the
    constraint at ``theta_end`` with the phase rate ``dtheta_minus``, its impact, and the first two columns set to
    the post-impact outputs and slopes. Returns ``(alpha, theta_start, x_minus, x_plus)``."""
    mod = load_model(model).module
    n = mod.N
    act = [i for i, a in enumerate(mod.ACTUATED) if a]
    iu = _unactuated(mod)
    c = np.asarray(phase, dtype=np.float64)
    a = np.array(alpha, dtype=np.float64)
    M = a.shape[1] - 1
    q = np.zeros(n)
    q[act] = a[:, M]
    q[iu] = (theta_end - sum(c[i] * q[i] for i in act)) / c[iu]
    qp_conf = np.asarray(mod.impact_map(q, np.zeros(n), p)[0])
    theta_start = float(c @ qp_conf)
    span = theta_end - theta_start
    dq = np.zeros(n)
    dq[act] = M * (a[:, M] - a[:, M - 1]) / span * dtheta_minus
    dq[iu] = (dtheta_minus - sum(c[i] * dq[i] for i in act)) / c[iu]
    qp, dqp, _imp, _v = mod.impact_map(q, dq, p)
    qp, dqp = np.asarray(qp), np.asarray(dqp)
    dth_p = float(c @ dqp)
    a[:, 0] = qp[act]
    a[:, 1] = qp[act] + dqp[act] / dth_p * span / M
    return a, theta_start, np.concatenate([q, dq]), np.concatenate([qp, dqp])


def symmetric_gait(model: str, *, theta0: float = 0.2, torso: float = 0.1, lift: float = 0.15,
                   dtheta: float = 1.0, degree: int = 6) -> DesignedGait:
    """A symmetric designed gait of ``model`` (``three-link`` or ``five-link``): the stance leg from ``-theta0`` to
    ``theta0`` (rad), the torso at ``torso`` rad from the vertical, the swing leg mirroring the stance leg plus
    ``lift`` (three-link: the swing leg ``lift`` rad further forward before the strike; five-link: the swing thigh
    ``lift`` rad further forward and the swing knee bent by ``4 lift`` rad mid-swing), pre-impact phase rate
    ``dtheta`` rad/s."""
    nm = load_model(model)
    p = nm.parameters()
    M = degree
    k = np.arange(M + 1) / M
    th_lin = -theta0 + 2.0 * theta0 * k  # the Bezier coefficients of theta(tau) (a linear function of tau)
    bump = np.zeros(M + 1)
    phase: tuple[float, ...]
    if model == "three-link":
        phase = (0.0, 1.0, 0.0)
        bump[2:M] = lift
        alpha = np.array([2.0 * th_lin + bump, torso - th_lin])  # q1 (hip), q3 (torso relative to the stance leg)
    elif model == "five-link":
        phase = (0.5, 0.0, 0.0, 0.0, 1.0)
        bump[2:M] = lift
        knee = np.zeros(M + 1)
        knee[2:M - 1] = 4.0 * lift
        zero = np.zeros(M + 1)
        alpha = np.array([zero, torso - th_lin, -th_lin - torso - bump, knee])  # ks, hs, hw, kw
    else:
        raise ValueError(f"no symmetric gait for {model!r}: three-link or five-link")
    a, ts, xm, xp = impact_invariant(model, p, np.asarray(phase), alpha, theta0, dtheta)
    name = f"symmetric-{model}"
    params = dict(zip(nm.module.PARAMETERS, map(float, p)))
    return DesignedGait(name, model, params, phase, ts, theta0, a, xm, xp,
                        {"step_period": 2.0 * theta0 / dtheta})
