"""Hybrid walking dynamics of the biped models: flow, guard and reset as separate pure functions.

State ``x = [q, dq]`` in the coordinates of docs/conventions.md (stance foot at the origin).

- Flow (single support): ``ddq = M^-1 (B u - C dq - G)`` (:func:`flow`).
- Guard (:func:`guard`): the swing foot's height above the next foothold, ``h(x)``, crossing zero
  while descending, with the foot ahead of the stance foot by :data:`AHEAD_MARGIN` (the foot also
  touches height zero when the legs cross near ``x = 0``; those touches are not heel strikes).
- Reset (:func:`reset`): the impact map by extended coordinates, then the leg swap; an impact is
  valid when the ground's vertical impulse on the new stance foot is positive and the old stance
  foot's post-impact vertical velocity is non-negative.

This module is the reference (SciPy ``solve_ivp``) path: exact, simple and slow (tens of
milliseconds per step). The compiled integrator of the simulation issue is checked against it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from .model import NumericModel

__all__ = ["AHEAD_MARGIN", "Impact", "StepResult", "flow", "guard", "reset", "reference_step"]

AHEAD_MARGIN = 1e-3  # m: the swing foot must be this far ahead of the stance foot at heel strike

Array = NDArray[np.float64]
Controller = Callable[[float, Array], Array]


@dataclass(frozen=True)
class Impact:
    """The outcome of :func:`reset`."""

    x_plus: Array
    impulse: Array
    old_foot_velocity: Array

    @property
    def valid(self) -> bool:
        return bool(self.impulse[1] > 0.0 and self.old_foot_velocity[1] >= 0.0)


@dataclass(frozen=True)
class StepResult:
    """One single-support phase ending at heel strike (or a failure with its reason)."""

    ok: bool
    reason: str
    duration: float
    x_minus: Array
    impact: Impact | None
    step_length: float


def flow(model: NumericModel, p: Array, x: Array, u: Array) -> Array:
    """``dx/dt = [dq, M^-1 (B u - C dq - G)]``."""
    n = model.n
    ddq = model.module.forward_dynamics(x[:n], x[n:], u, p)
    return np.concatenate([x[n:], ddq])


def guard(model: NumericModel, p: Array, x: Array, step_height: float = 0.0) -> tuple[float, float, float]:
    """``(h, dh/dt, x_swing)``: swing-foot height above the next foothold, its rate, its position."""
    n = model.n
    pos, vel, height = model.module.swing_foot(x[:n], x[n:], p)
    slope = _slope(model, p)
    return float(height[0] - step_height), float(vel[1] + vel[0] * np.tan(slope)), float(pos[0])


def _slope(model: NumericModel, p: Array) -> float:
    names = model.parameter_names
    return float(p[names.index("gamma")]) if "gamma" in names else 0.0


def reset(model: NumericModel, p: Array, x: Array) -> Impact:
    """Impact map and leg swap at the pre-impact state ``x``."""
    n = model.n
    q_plus, dq_plus, impulse, foot_velocity = model.module.impact_map(x[:n], x[n:], p)
    return Impact(np.concatenate([q_plus, dq_plus]), np.asarray(impulse), np.asarray(foot_velocity))


def reference_step(model: NumericModel, p: Array, x0: Array, *, controller: Controller | None = None,
                   t_max: float = 3.0, rtol: float = 1e-10, atol: float = 1e-12,
                   step_height: float = 0.0) -> StepResult:
    """Integrate one step with ``solve_ivp`` (DOP853) until a valid heel strike, or report a fall.

    Downward zero crossings of the guard are located by the integrator's event finder; those
    with the foot not ahead of the stance foot (the legs crossing) are skipped.
    """
    n, m = model.n, model.m
    zero = np.zeros(m)

    def rhs(t: float, x: Array) -> Array:
        u = controller(t, x) if controller is not None else zero
        return flow(model, p, x, u)

    def h_event(t: float, x: Array) -> float:
        return guard(model, p, x, step_height)[0]

    stance = n + max(i for i, a in enumerate(model.module.ACTUATED) if not a)

    def fell(t: float, x: Array) -> float:
        return float(x[stance])  # the stance leg's rate must stay > 0 (walking forward)

    h_event.direction = -1  # type: ignore[attr-defined]
    fell.terminal = True  # type: ignore[attr-defined]
    fell.direction = -1  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (0.0, t_max), np.asarray(x0, float), method="DOP853", rtol=rtol, atol=atol,
                    events=[h_event, fell], dense_output=True)
    for t_ev, x_ev in zip(sol.t_events[0], sol.y_events[0]):
        if t_ev <= 1e-9:
            continue
        _h, dh, x_sw = guard(model, p, x_ev, step_height)
        if x_sw > AHEAD_MARGIN and dh < 0.0:
            impact = reset(model, p, x_ev)
            ok = impact.valid
            length = x_sw / np.cos(_slope(model, p))  # measured along the ground
            return StepResult(ok, "" if ok else "invalid impact (the impulse or the trailing foot's "
                              "velocity has the wrong sign)", float(t_ev), x_ev, impact, float(length))
    if len(sol.t_events[1]):
        return StepResult(False, "fell backwards (the stance leg's rate reached 0 before heel strike)",
                          float(sol.t_events[1][0]), sol.y_events[1][0], None, 0.0)
    return StepResult(False, f"no heel strike within {t_max:g} s", float(sol.t[-1]), sol.y[:, -1], None, 0.0)
