"""Orbital stability of a closed-loop gait: the Poincare Jacobian and its Floquet multipliers
(docs/methods.md#stability).

Poincare section just after impact; the nominal fixed point is the closed-loop limit cycle (Newton on the
map, :func:`explorer.simulate.limit_cycle`), not the optimiser's trajectory, and the difference between the
two is reported. ``A = dP/dx`` by one-sided finite differences, each of the four coordinates perturbed by
``-0.001`` (rad or rad/s) in turn; the gait is stable when every ``|eig(A)| < 1``.

What the four multipliers are, for the HZD closed loop on flat ground:

- one is ~0: perturbing a configuration moves the start off the post-impact section (the post-impact
  configuration is fixed by the guard ``q1 = 2 q2``), so ``P`` has rank 3 on the 4-D state;
- the slowest is the zero-dynamics multiplier ``lam = (I(q2+) delta / I(q2-))^2`` of the restricted map,
  computed here independently by quadrature (:mod:`explorer.analysis.zero_dynamics`) as a check;
- the other two belong to the output dynamics ``ddy + Kd dy + Kp y = 0`` over one step, of order
  ``exp(-Kd T / 2)`` (about 0.05 for ``Kd = 10``, ``T = 0.6 s``), folded through the impact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..gait import Gait
from ..jsonio import json_number as num  # NaN and infinities as null
from ..simulate import LimitCycle, limit_cycle, walk
from .zero_dynamics import ZeroDynamicsError, zero_dynamics

__all__ = ["FloquetResult", "floquet", "plot_floquet", "NEAR_ZERO"]

Array = NDArray[np.float64]
NEAR_ZERO = 1e-6  # |multiplier| below this is the off-section multiplier


@dataclass(frozen=True)
class FloquetResult:
    gait: str
    ok: bool
    message: str
    fixed_point: Array
    jacobian: Array
    multipliers: NDArray[np.complex128]
    fd_step: float
    distance_to_optimised: float  # max |x* - x+_opt|
    optimised_x_plus: Array
    closed_loop: dict[str, float]  # step length, period, speed, SCOT of the closed-loop cycle
    optimised: dict[str, float]  # the optimiser's figures
    zero_dynamics_multiplier: float  # nan when the fast path does not apply
    output_decay: float  # exp(-Kd T / 2)

    @property
    def largest(self) -> float:
        return float(np.max(np.abs(self.multipliers))) if self.ok else float("nan")

    @property
    def stable(self) -> bool:
        return self.ok and self.largest < 1.0

    def to_json(self) -> dict[str, Any]:
        mult = [{"re": float(z.real), "im": float(z.imag), "abs": float(abs(z)),
                 "kind": ("off-section (~0, expected)" if abs(z) < NEAR_ZERO else
                          "zero dynamics" if i == 0 else "output dynamics")}
                for i, z in enumerate(self.multipliers)]
        return {"gait": self.gait, "ok": self.ok, "message": self.message, "stable": self.stable,
                "floquet_max": num(self.largest), "multipliers": mult, "jacobian": self.jacobian.tolist(),
                "fd_step": self.fd_step, "fixed_point": self.fixed_point.tolist(),
                "optimised_x_plus": self.optimised_x_plus.tolist(),
                "distance_to_optimised": num(self.distance_to_optimised),
                "closed_loop": {k: num(v) for k, v in self.closed_loop.items()},
                "optimised": {k: num(v) for k, v in self.optimised.items()},
                "zero_dynamics_multiplier": num(self.zero_dynamics_multiplier),
                "output_decay_exp_minus_Kd_T_over_2": num(self.output_decay),
                "note": "one multiplier is near zero because perturbing a configuration moves the state off the "
                        "post-impact section; it is expected and not a sign of anything"}


def floquet(gait: Gait, *, fd_step: float = 1e-3, cycle: LimitCycle | None = None) -> FloquetResult:
    """Floquet analysis of ``gait`` under the default HZD controller (``Kp = 500``, ``Kd = 10``, no torque
    limit, plant = controller model). ``fd_step`` is the size of the ``-fd_step`` perturbations."""
    if not (math.isfinite(fd_step) and fd_step > 0):
        raise ValueError(f"fd_step must be a positive number, got {fd_step!r}")
    lc = cycle if cycle is not None and fd_step == 1e-3 else limit_cycle(gait, floquet_step=fd_step)
    optimised = {k: float(gait.figures[k]) for k in ("step_length", "step_period", "speed", "scot", "j_coup")}
    nan = float("nan")
    closed = {"step_length": nan, "step_period": nan, "speed": nan, "scot": nan, "j_coup": nan}
    if lc.ok:
        w = walk(gait, 1, x0=lc.fixed_point)
        s = w.steps[0]
        closed = {"step_length": s.length, "step_period": s.duration, "speed": s.velocity, "scot": s.scot,
                  "j_coup": s.j_coup}
    try:
        lam = zero_dynamics(gait).lam
    except ZeroDynamicsError:
        lam = nan
    T = closed["step_period"] if lc.ok else optimised["step_period"]
    return FloquetResult(gait.name, lc.ok, lc.message, lc.fixed_point, lc.jacobian, lc.multipliers, fd_step,
                         lc.distance_to_optimised, gait.x_plus, closed, optimised, lam, math.exp(-10.0 * T / 2))


def plot_floquet(results: list[FloquetResult], path: str) -> None:
    """The multipliers of each gait in the complex plane, with the unit circle."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..files import save_figure

    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    th = np.linspace(0, 2 * np.pi, 200)
    ax.plot(np.cos(th), np.sin(th), "k-", lw=0.6)
    for r in results:
        ax.plot(r.multipliers.real, r.multipliers.imag, "o", label=f"{r.gait} (max {r.largest:.4f})", alpha=0.7)
    ax.set_aspect("equal")
    ax.set_xlabel("Re")
    ax.set_ylabel("Im")
    ax.legend(fontsize=7)
    ax.set_title("Floquet multipliers (one ~0: off-section)", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
