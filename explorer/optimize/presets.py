"""Constraint presets: the limits of Table II (``spec``) and the named relaxations of it, and the
check of a request against them before any solve."""

from __future__ import annotations

import math

__all__ = ["LIMITS", "MARGINS", "InfeasibleRequest", "check_request"]

# Table II of the paper / docs/methods.md#gait-optimisation ("spec" preset); a relaxed preset must be named as such.
LIMITS: dict[str, dict[str, float]] = {
    "spec": {"q_max": math.pi / 3, "torque": 15.0, "slew": 15.0 / 0.01, "friction": 0.6, "fn_min": 20.0,
             "swing_speed": 0.10, "swing_window": 0.10, "D_min": 0.30, "D_max": 0.95, "T_min": 0.50, "T_max": 1.20},
}
LIMITS["relaxed-torque-30"] = {**LIMITS["spec"], "torque": 30.0}
LIMITS["relaxed-torque-65"] = {**LIMITS["spec"], "torque": 65.0}
# One limit of Table II lifted at a time (what each limit alone costs; explorer.analysis.bounds), and
# the actuator limits together (the impact-loss floor); "free" = far beyond any value a gait reaches.
LIMITS["relaxed-torque-free"] = {**LIMITS["spec"], "torque": 1e3}
LIMITS["relaxed-slew-free"] = {**LIMITS["spec"], "slew": 1e3 / 0.01}
LIMITS["relaxed-swing-speed-free"] = {**LIMITS["spec"], "swing_speed": 1e2}
LIMITS["relaxed-friction-free"] = {**LIMITS["spec"], "friction": 1e2}
LIMITS["relaxed-period-free"] = {**LIMITS["spec"], "T_min": 0.2, "T_max": 3.0}
LIMITS["relaxed-actuator-free"] = {**LIMITS["spec"], "torque": 1e3, "slew": 1e3 / 0.01}
LIMITS["relaxed-limits-free"] = {**LIMITS["spec"], "torque": 2e3, "slew": 2e3 / 0.01, "swing_speed": 1e2,
                                 "friction": 1e2, "fn_min": 0.0}  # the gait's definition and Fn >= 0 kept
MARGINS = {"dq2": 1e-3, "descent": 1e-3, "impulse": 1e-3}  # the strict inequalities: rad/s, m/s, N s


class InfeasibleRequest(ValueError):
    """A request refused before solving (e.g. a period outside the allowed range)."""


def check_request(speed: float, step_length: float | None, preset: str = "spec") -> None:
    """Refuse requests that cannot satisfy the step-length and period bounds (before any solve)."""
    if preset not in LIMITS:
        raise InfeasibleRequest(f"unknown constraint preset {preset!r} (known: {', '.join(LIMITS)})")
    lim = LIMITS[preset]
    if not (isinstance(speed, int | float) and math.isfinite(speed) and speed > 0):
        raise InfeasibleRequest(f"speed {speed!r} m/s must be a positive number")
    if step_length is None:
        lo, hi = lim["D_min"] / lim["T_max"], lim["D_max"] / lim["T_min"]
        if not lo <= speed <= hi:
            raise InfeasibleRequest(f"speed {speed:g} m/s is outside [{lo:.3g}, {hi:.3g}] m/s, the range that step "
                                    f"lengths in [{lim['D_min']}, {lim['D_max']}] m and periods in "
                                    f"[{lim['T_min']}, {lim['T_max']}] s allow")
        return
    if not (math.isfinite(step_length) and lim["D_min"] <= step_length <= lim["D_max"]):
        raise InfeasibleRequest(f"step length {step_length!r} m is outside [{lim['D_min']}, {lim['D_max']}] m")
    T = step_length / speed
    if not lim["T_min"] - 1e-12 <= T <= lim["T_max"] + 1e-12:
        raise InfeasibleRequest(f"speed {speed:g} m/s with step length {step_length:g} m gives a period of {T:.3f} s, "
                                f"outside [{lim['T_min']}, {lim['T_max']}] s: choose a step length between "
                                f"{lim['T_min'] * speed:.3f} and {lim['T_max'] * speed:.3f} m")
