"""A walk's set-up for the compiled walker: the settings a user gives (:class:`WalkOptions`), the problem checked and
built once from a gait and those settings (:class:`WalkerProblem`, what the compiled walker takes), the controller
settings array (:func:`controller_settings`) and the error raised for bad simulation input
(:class:`SimulationError`). The simulation entry points (:mod:`explorer.simulate`) take a :class:`WalkOptions` or a
:class:`WalkerProblem`, and re-export all four.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

from .gait import Gait
from .generated.two_link_walker import CTL_KD, CTL_KP, CTL_ON, CTL_PHASE_END, CTL_PHASE_START, CTL_TORQUE_LIMIT, NCTL
from .hybrid import AHEAD_MARGIN
from .kernel.mechanics import total_weight
from .model import ModelError
from .walk_settings import WalkSettings, step_time_limit
from .walker import KernelProblem

__all__ = ["SimulationError", "WalkerProblem", "WalkOptions", "controller_settings", "resolve_problem",
           "no_loose_settings"]

Array = NDArray[np.float64]


class SimulationError(ModelError):
    """Bad simulation input (NaN state, negative step count, unknown or unphysical parameter)."""


@dataclass(frozen=True)
class WalkerProblem:
    """A walk's set-up, checked and built once: the plant's and the controller's parameters (arrays in the
    generated ``P_*`` layout), the controller settings (``CTL_*``, :func:`controller_settings`), the constraint's
    Bezier coefficients, the tolerances and the time allowed a step. :attr:`kernel` is what the compiled walker
    takes (:data:`explorer.walker.KernelProblem`)."""

    gait: Gait
    p: Array
    pc: Array
    ctl: Array
    alpha: Array
    t_max: float
    rtol: float
    atol: float
    margin: float = AHEAD_MARGIN

    @property
    def kernel(self) -> KernelProblem:
        return KernelProblem(self.p, self.pc, self.ctl, self.alpha, self.rtol, self.atol, self.t_max, self.margin)

    @property
    def weight(self) -> float:
        """The plant's weight ``M_tot g`` (N)."""
        return float(total_weight(self.p))

    @staticmethod
    def build(gait: Gait, options: WalkOptions | None = None) -> WalkerProblem:
        """The problem of walking ``gait`` under ``options`` (default :class:`WalkOptions`); bad input raises
        :class:`SimulationError` with what to change."""
        o = WalkOptions() if options is None else options
        if gait.model != "two-link":
            raise SimulationError(f"the compiled walker handles the two-link model only, this gait is for "
                                  f"{gait.model!r}")
        model = gait.numeric_model
        try:
            p = model.parameters({**gait.parameters, **dict(o.plant or {})})
            pc = model.parameters({**gait.parameters, **dict(o.controller or {})})
        except ModelError as exc:
            raise SimulationError(f"plant/controller parameters: {exc}") from None
        o.check(SimulationError)
        t_max = step_time_limit(gait.name, gait.figures, SimulationError)
        ctl = controller_settings(gait.q2_start, gait.q2_end, float(o.Kp), float(o.Kd), o.torque_limit)
        alpha = np.asarray(gait.alpha, dtype=np.float64)
        return WalkerProblem(gait, p, pc, ctl, alpha, t_max, float(o.rtol), float(o.atol))


@dataclass(frozen=True)
class WalkOptions(WalkSettings):
    """How a two-link gait is walked (the fields of :class:`explorer.walk_settings.WalkSettings`): ``plant``
    overrides the simulated model's parameters (model mismatch, e.g. ``{"mH": 13.0}``), ``controller`` the
    controller's model (both default to the gait's parameters), the HZD gains, the torque limit (N m, ``None``:
    none) and the integration tolerances (default ``rtol = 1e-10``, ``atol = 1e-12``)."""


def resolve_problem(gait: Gait, options: WalkOptions | None, problem: WalkerProblem | None) -> WalkerProblem:
    """The problem a walk runs: ``problem`` as given, else built from ``options`` (default :class:`WalkOptions`)."""
    if options is not None and problem is not None:
        raise SimulationError("give the walk's settings once: a WalkOptions (options=) or a WalkerProblem (problem=)")
    if options is not None and not isinstance(options, WalkOptions):
        raise TypeError(f"options must be a WalkOptions, got {type(options).__name__}")
    if problem is not None:
        if not isinstance(problem, WalkerProblem):
            raise TypeError(f"problem must be a WalkerProblem (WalkerProblem.build(gait, WalkOptions(...))), got "
                            f"{type(problem).__name__}")
        if problem.gait is not gait:
            raise SimulationError(f"the WalkerProblem was built for the gait {problem.gait.name!r}, not "
                                  f"{gait.name!r}")
        return problem
    return WalkerProblem.build(gait, options)


def no_loose_settings(where: str, extra: Mapping[str, object]) -> None:
    """A :class:`TypeError` for keywords ``where`` does not take, saying where the walk's settings go."""
    if not extra:
        return
    settings = [f.name for f in fields(WalkOptions)]
    loose = sorted(k for k in extra if k in settings)
    unknown = sorted(k for k in extra if k not in settings)
    parts = []
    if loose:
        given = ", ".join(f"{k}=..." for k in loose)
        parts.append(f"{', '.join(loose)} {'is a setting' if len(loose) == 1 else 'are settings'} of the walk: pass "
                     f"options=WalkOptions({given})")
    if unknown:
        parts.append(f"unknown keyword{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))} (the walk's "
                     f"settings are WalkOptions({', '.join(settings)}), passed as options=)")
    raise TypeError(f"{where}(): " + "; ".join(parts))


def controller_settings(phase_start: float, phase_end: float, Kp: float, Kd: float,
                        torque_limit: float | None = None, on: bool = True) -> Array:
    """The controller settings array of the compiled walker (layout ``CTL_*`` of the generated walker module):
    the HZD controller on or off, the phase interval of the constraint (``q2`` at ``tau = 0`` and ``1``), the
    gains and the torque limit (N m; ``None``: no limit)."""
    ctl = np.zeros(NCTL)
    ctl[CTL_ON] = 1.0 if on else 0.0
    ctl[CTL_PHASE_START] = phase_start
    ctl[CTL_PHASE_END] = phase_end
    ctl[CTL_KP] = Kp
    ctl[CTL_KD] = Kd
    ctl[CTL_TORQUE_LIMIT] = 0.0 if torque_limit is None else torque_limit
    return ctl


