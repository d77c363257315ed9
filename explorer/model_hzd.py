"""Designed (not optimised) gaits for the n-DOF bipeds: impact-invariant Bezier constraints from a pre-impact
configuration, and a symmetric guess for each model (the swing leg mirrors the stance leg, plus a lift; the torso held
at a constant absolute angle). They walk, but are no optimum of anything: test gaits and starting points, with the
attributes of the shared gait record that the walker reads (:class:`DesignedGait`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .model import ModelError, load_model

__all__ = ["DesignedGait", "impact_invariant", "symmetric_gait", "gait_from_json", "load_gait_file"]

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


def gait_from_json(data: Any, source: str = "gait") -> DesignedGait:
    """A gait from the JSON of the shared n-DOF gait record (format ``coupling-explorer-model-gait``, version 1):
    the attributes the walker reads, validated with messages that say what is wrong."""
    if not isinstance(data, dict) or data.get("format") != "coupling-explorer-model-gait":
        raise ModelError(f"{source}: not a coupling-explorer-model-gait file (its 'format' must be "
                         "'coupling-explorer-model-gait')")
    if data.get("version") != 1:
        raise ModelError(f"{source}: version {data.get('version')!r} is not supported (1 is)")
    try:
        model = str(data["model"])
        nm = load_model(model)
        n = nm.module.N
        tr, vc = data["trajectory"], data["virtual_constraints"]
        q = np.asarray(tr["q"], dtype=np.float64)
        dq = np.asarray(tr["dq"], dtype=np.float64)
        alpha = np.asarray(vc["alpha"], dtype=np.float64)
        phase = tuple(float(c) for c in vc["phase"])
        ts, te = float(vc["theta_start"]), float(vc["theta_end"])
        params = {str(k): float(v) for k, v in data.get("parameters", {}).items()}
        figures = {str(k): float(v) for k, v in data.get("figures", {}).items() if isinstance(v, int | float)}
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelError(f"{source}: missing or malformed field ({exc}); see the shared gait format") from None
    if q.ndim != 2 or q.shape[1] != n or dq.shape != q.shape or q.shape[0] < 2:
        raise ModelError(f"{source}: trajectory q and dq must be K x {n} arrays (K >= 2), got {q.shape}, {dq.shape}")
    if len(phase) != n:
        raise ModelError(f"{source}: virtual_constraints.phase must have {n} entries, got {len(phase)}")
    if "step_period" not in figures:
        t = np.asarray(tr.get("t", []), dtype=np.float64)
        if t.size >= 2:
            figures["step_period"] = float(t[-1] - t[0])
    return DesignedGait(str(data.get("name", source)), model, params, phase, ts, te, alpha,
                        np.concatenate([q[-1], dq[-1]]), np.concatenate([q[0], dq[0]]), figures,
                        float(vc.get("fit_error", 0.0)))


def load_gait_file(path: str) -> DesignedGait:
    """:func:`gait_from_json` of the file ``path``."""
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except OSError as exc:
        raise ModelError(f"cannot read the gait file {path!r}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise ModelError(f"{path}: not valid JSON ({exc})") from None
    return gait_from_json(data, path)
