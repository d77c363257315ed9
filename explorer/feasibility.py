"""Feasibility of walking speeds under a constraint preset (docs/methods.md#gait-optimisation, "Feasibility is a
result").

For each speed (step length free): the SCOT solve under the preset (IPOPT's verdict from several
initial guesses and the smallest constraint violation reached), and the feasibility objective
``min-peak-torque``: the smallest torque bound for which all *other* constraints admit a gait,
with the constraints that bind there. The peak-torque problem is non-convex, so it is solved by
continuation in both directions along the speed list (each solve warm-started from its
neighbour) as well as from the heuristic guesses, and the smallest value found is reported: an
upper bound on the true minimum, which is the honest direction for a feasibility claim ("at least
this speed is reachable with this torque"). A speed whose smallest peak torque exceeds the
preset's torque limit is infeasible on this evidence.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .files import save_figure
from .gait import Gait
from .generated.two_link_walker import P_L
from .optimize import LIMITS, optimize_gait

__all__ = ["SpeedFeasibility", "feasibility_scan", "speed_limit", "plot_feasibility", "RelaxedPeak",
           "relaxed_peak_torque", "RECHECK_TOL"]

RECHECK_TOL = 1e-6  # largest constraint violation of the NumPy re-check for a converged solve (as optimize_gait)


@dataclass(frozen=True)
class SpeedFeasibility:
    speed: float
    feasible: bool
    status: str
    smallest_violation: float
    scot: float
    step_length: float
    min_peak_torque: float
    peak_step_length: float
    binding: list[str]

    def to_json(self) -> dict[str, Any]:
        def num(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {"speed": self.speed, "feasible": self.feasible, "status": self.status,
                "smallest_violation": num(self.smallest_violation), "scot": num(self.scot),
                "step_length": num(self.step_length), "min_peak_torque": num(self.min_peak_torque),
                "peak_step_length": num(self.peak_step_length), "binding": self.binding}


def _peak(gait: Gait | None) -> float:
    if gait is None:
        return math.inf
    return float(np.max(np.abs(gait.extra["collocation"]["U"])))


def feasibility_scan(speeds: Sequence[float], *, preset: str = "spec",
                     progress: Callable[[int, int], None] | None = None) -> list[SpeedFeasibility]:
    """SCOT solve and smallest peak torque at every speed (step length free)."""
    speeds = [float(v) for v in speeds]
    n = len(speeds)
    best: list[tuple[float, Gait | None, list[str]]] = [(math.inf, None, [])] * n

    def consider(i: int, warm: Gait | None) -> None:
        r = optimize_gait(speed=speeds[i], objective="min-peak-torque", preset=preset, warm_start=warm,
                          max_attempts=1 if warm is not None else 4)
        if r.success and _peak(r.gait) < best[i][0]:
            best[i] = (_peak(r.gait), r.gait, r.active)

    total = 4 * n
    done = 0
    for order in (range(n), range(n - 1, -1, -1)):  # continuation upwards, then downwards
        prev: Gait | None = None
        for i in order:
            consider(i, None if prev is None else prev)
            if prev is not None:
                consider(i, None)
            prev = best[i][1]
            done += 2
            if progress:
                progress(done, total)
    out = []
    for i, v in enumerate(speeds):
        r = optimize_gait(speed=v, objective="scot", preset=preset)
        violation = 0.0 if r.success else min((a["max_violation"] for a in r.attempts), default=math.inf)
        peak, gait, binding = best[i]
        out.append(SpeedFeasibility(v, r.success, r.status, violation, r.scot, r.step_length, peak,
                                    gait.figures["step_length"] if gait is not None else math.nan, binding))
    return out


def speed_limit(results: Sequence[SpeedFeasibility], preset: str = "spec") -> float:
    """The speed at which the smallest peak torque reaches the preset's torque limit (linear
    interpolation between the scanned speeds), or NaN if it is not bracketed."""
    limit = LIMITS[preset]["torque"]
    for a, b in zip(results, results[1:]):
        if a.min_peak_torque <= limit < b.min_peak_torque and math.isfinite(b.min_peak_torque):
            return a.speed + (limit - a.min_peak_torque) * (b.speed - a.speed) / (b.min_peak_torque
                                                                                  - a.min_peak_torque)
        if a.min_peak_torque <= limit and not math.isfinite(b.min_peak_torque):
            return a.speed
    return math.nan


def plot_feasibility(results: Sequence[SpeedFeasibility], path: str, preset: str = "spec") -> None:
    """Smallest peak torque against speed, with the preset's torque limit (PNG or SVG by suffix)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    v = [r.speed for r in results]
    peak = [r.min_peak_torque if math.isfinite(r.min_peak_torque) else np.nan for r in results]
    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=120)
    ax.plot(v, peak, "o-", label="smallest peak torque admitting a gait (other limits kept)")
    ok = [r for r in results if r.feasible]
    ax.plot([r.speed for r in ok], [r.min_peak_torque for r in ok], "s", color="C2", ms=8, mfc="none",
            label=f"SCOT gait found under '{preset}'")
    ax.axhline(LIMITS[preset]["torque"], color="C3", ls="--", label=f"torque limit ({preset})")
    none = [r.speed for r in results if not math.isfinite(r.min_peak_torque)]
    for i, s in enumerate(none):
        ax.axvline(s, color="0.6", ls=":", label="no gait at any torque" if i == 0 else None)
    ax.set_xlabel("walking speed v (m/s), step length free")
    ax.set_ylabel("peak hip torque (N m)")
    ax.set_title("Which speeds can the two-link biped reach?")
    ax.legend(loc="upper left", fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


@dataclass(frozen=True)
class RelaxedPeak:
    """The ``min-peak-torque`` problem at one speed with the step length free: the relaxation of
    every fixed-``(v, D)`` problem at that speed (see :func:`relaxed_peak_torque`).

    ``peak_torque`` is the smallest ``max |u|`` over the collocation points among the converged
    attempts (``inf`` where none converged); ``solution`` is that attempt's NLP solution
    ``z = [T, X, U, S]`` (for warm starts at a neighbouring speed), ``None`` where none converged.
    """

    speed: float
    converged: bool
    peak_torque: float
    step_length: float
    step_period: float
    status: str
    iterations: int
    solve_time_s: float
    solution: tuple[float, ...] | None
    attempts: list[dict[str, Any]]


def _rescaled(z: Sequence[float], v_from: float, v_to: float, n_z: int, npt: int, lim: dict[str, float]) -> Any:
    """A solution at ``v_from`` as the initial guess at ``v_to``: the same step length (``T`` scaled
    by ``v_from / v_to``, within the period bounds) and the velocities scaled to the new period."""
    z0 = np.array(z, dtype=float)
    if z0.shape != (n_z,):
        raise ValueError(f"warm start has {z0.size} values, the NLP has {n_z}")
    T = float(z0[0])
    T_new = min(max(T * v_from / v_to, lim["T_min"]), lim["T_max"])
    # z = [T, X (npt x 4, point by point), U (npt), S]
    X = z0[1:1 + 4 * npt].reshape(npt, 4)
    X[:, 2:] *= T / T_new
    z0[1:1 + 4 * npt] = X.ravel()
    z0[0] = T_new
    return z0


def relaxed_peak_torque(speed: float, *, preset: str = "spec", params: dict[str, float] | None = None,
                        warm: Sequence[float] | None = None, warm_speed: float | None = None,
                        max_attempts: int = 4) -> RelaxedPeak:
    """Solve ``min-peak-torque`` at ``speed`` with ``D`` free, as a relaxation of the grid's fixed-``D`` points.

    The NLP is the one :func:`explorer.optimize.optimize_gait` builds for ``min-peak-torque`` with
    ``D`` free: every constraint of the preset but the torque bound, ``D`` in ``[D_min, D_max]``,
    ``T`` in ``[T_min, T_max]``, ``D = v T``, and the swing clearance on the initial weights
    (:func:`explorer.optimize.initial_clearance_weights`). A fixed-``(v, D)`` problem with ``D`` and
    ``D / v`` in those bounds is the same NLP plus the equality ``D = D_fixed``, and its clearance
    weights only grow from the initial ones (after an early heel strike), so its feasible set is a
    subset of this one: no gait at ``(v, D)`` has a smaller peak torque than the global minimum
    here. There is therefore no early-heel-strike re-solve (that would tighten the problem).

    IPOPT finds local minima, so ``peak_torque`` is an upper bound on that global minimum; the
    caller adds evidence (several starts, continuation from neighbouring speeds).

    With ``warm`` (a ``solution`` found at ``warm_speed``): that one start only. Without: the
    heuristic swings of the optimiser, all of them up to ``max_attempts`` (not just the first that
    converges: the smallest peak found is kept).
    """
    from .model import load_model
    from .optimize import check_request, initial_clearance_weights, solve_checked, swing_guesses, transcription
    from .optimize.nlp import pack

    check_request(speed, None, preset)
    lim = LIMITS[preset]
    p = load_model("two-link").parameters(params)
    tr = transcription("min-peak-torque", preset, False)
    W = initial_clearance_weights()
    P = np.concatenate([p, [speed, 0.0], W])
    starts: list[tuple[str, Any]] = []
    if warm is not None:
        v_from = speed if warm_speed is None else float(warm_speed)
        z0 = _rescaled(warm, v_from, speed, tr.n_z, tr.index["npt"], lim)
        starts.append((f"continuation from {v_from:g} m/s", z0))
    else:
        for label, T0, X0, U0 in swing_guesses(speed, None, preset, float(p[P_L]))[:max_attempts]:
            starts.append((label, pack(tr, T0, X0, U0, p)))
    attempts: list[dict[str, Any]] = []
    best: tuple[float, Any, float, str] | None = None
    total_time, total_iter = 0.0, 0
    for label, z0 in starts:
        r = solve_checked(tr, z0, P, p, speed, None, W)
        total_time += r.seconds
        total_iter += r.iterations
        ok = r.success and r.worst < RECHECK_TOL
        peak = float(np.max(np.abs(r.U))) if ok else math.inf
        attempts.append({"guess": label, "status": r.status, "converged": ok, "iterations": r.iterations,
                         "time_s": r.seconds, "max_violation": r.worst, "peak_torque": peak if ok else None})
        if ok and (best is None or peak < best[0]):
            best = (peak, r.z, r.T, r.status)
    if best is None:
        last = attempts[-1]["status"] if attempts else "not solved"
        return RelaxedPeak(speed, False, math.inf, math.nan, math.nan, last, total_iter, total_time, None, attempts)
    peak, z, T, status = best
    return RelaxedPeak(speed, True, peak, speed * T, T, status, total_iter, total_time,
                       tuple(float(x) for x in z), attempts)
