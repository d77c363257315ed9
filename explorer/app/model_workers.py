"""The jobs of the three-link and five-link bipeds, run in a job's worker process (:mod:`.jobs`): plain data in,
plain data out, as :mod:`.workers` does for the two-link biped.

- :func:`optimise_model`: :func:`explorer.optimize.ndof_driver.optimize_model_gait` (direct collocation, IPOPT),
  the gait as its JSON only when the solve succeeded and passed its re-check (a failed solve is never a gait);
- :func:`roa_model`: the reduced region of attraction of a gait at one phase, ``d_dtheta`` boundaries for a few
  ``d_theta`` offsets (docs/methods.md#region-of-attraction, in the model's phase variable ``theta``), through
  :func:`model_roa_bounds`, the one place that says which RoA function is used: the zero dynamics' closed form
  (:mod:`explorer.analysis.model_region`, milliseconds) when the plant is the gait's model and the gains the
  defaults, otherwise the brute force on the compiled walker (:mod:`explorer.model_roa`).

Neither solver reports while it works, so both jobs send a heartbeat (:func:`heartbeat`): the page hears of the
job at least every :data:`HEARTBEAT_S` seconds, with the time it has run.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np

from .jobs import Reporter
from .workers import roa_ground

__all__ = ["optimise_model", "roa_model", "model_roa_bounds", "fast_roa_applies", "heartbeat", "HEARTBEAT_S",
           "ROA_RESOLUTION", "ROA_SPAN"]

HEARTBEAT_S = 1.0  # the longest a running job stays silent
ROA_RESOLUTION = 1e-4  # rad/s: the boundaries' bisection tolerance, as the two-link's (each probe a walk)
ROA_SPAN = 0.01  # rad: the d_theta offsets span [-ROA_SPAN, ROA_SPAN]
OPTIMISE_PACE_S = {"three-link": 10.0, "five-link": 60.0}  # the scale of the optimise bar (IPOPT gives no total)


@contextlib.contextmanager
def heartbeat(report: Reporter, pace_s: float | None = None) -> Iterator[Reporter]:
    """A reporter that also repeats its last report every :data:`HEARTBEAT_S` with the seconds run so far. With
    ``pace_s`` the fraction between reports grows as ``1 - exp(-t / pace_s)`` (a solve of unknown length)."""
    t0 = time.monotonic()
    last: list[Any] = [0.0, "starting"]
    stop = threading.Event()
    lock = threading.Lock()

    def send(fraction: float, text: str) -> None:
        with lock:
            last[:] = [fraction, text]
            report(fraction, text)

    def beat() -> None:
        while not stop.wait(HEARTBEAT_S):
            elapsed = time.monotonic() - t0
            with lock:
                fraction = last[0] if pace_s is None else max(last[0], 1.0 - math.exp(-elapsed / pace_s))
                report(fraction, f"{last[1]} ({elapsed:.0f} s so far)")

    thread = threading.Thread(target=beat, name="job-heartbeat", daemon=True)
    thread.start()
    try:
        yield send
    finally:
        stop.set()
        thread.join(2 * HEARTBEAT_S)


def optimise_model(args: dict[str, Any], report: Reporter) -> dict[str, Any]:
    """``optimize_model_gait(model, speed, objective, params=...)`` as plain data (the gait as its JSON)."""
    from ..optimize.ndof_driver import optimize_model_gait

    model, speed, objective = str(args["model"]), float(args["speed"]), str(args["objective"])
    with heartbeat(report, OPTIMISE_PACE_S.get(model, 20.0)) as send:
        send(0.0, f"{model}: {objective} at {speed:g} m/s, direct collocation with IPOPT")
        res = optimize_model_gait(model, speed, objective, params=args.get("params") or None,
                                  name=f"{objective}-{speed:.2f} (optimised)")
    return {"success": res.success, "status": res.status, "message": res.message, "iterations": res.iterations,
            "solve_time_s": res.solve_time_s, "model": model,
            "gait": res.gait.to_json() if res.success and res.gait is not None else None}


def fast_roa_applies(gait: Any, options: Any) -> bool:
    """Whether the zero-dynamics RoA (:func:`explorer.analysis.model_region.model_region_of_attraction`, exact on
    the manifold) answers for these walk settings: the controller on with its default gains, no torque limit, and
    the plant the gait's model (the fast path knows no mismatch)."""
    from ..model_walk import ModelWalkOptions

    d = ModelWalkOptions()
    plant = dict(options.plant or {})
    same_plant = all(float(gait.parameters.get(k, math.nan)) == float(v) for k, v in plant.items())
    return bool(options.control and options.torque_limit is None and not options.controller and same_plant
                and options.Kp == d.Kp and options.Kd == d.Kd)


def model_roa_bounds(gait: Any, phase: float, d_thetas: Sequence[float] | np.ndarray, options: Any,
                     progress: Callable[[int], None], method: str = "auto") -> tuple[list[tuple[float, float]], str]:
    """The lower and upper ``d_dtheta`` boundaries (rad/s; NaN where the cycle's own start at that ``d_theta``
    falls) at each of ``d_thetas``, at the time fraction ``phase`` of the closed-loop cycle's step, and the method
    used; ``progress(i)`` before offset ``i`` (brute force). ``method``: ``fast`` (the 1-D zero dynamics at any
    offsets, :func:`explorer.analysis.model_region.fast_bounds`, a few ms), ``brute`` (bisection on the compiled
    walker, :mod:`explorer.model_roa`: each probe a walk) or ``auto`` (fast where :func:`fast_roa_applies`, else
    brute force)."""
    if method == "auto":
        method = "fast" if fast_roa_applies(gait, options) else "brute"
    if method == "fast":
        from ..analysis.model_region import fast_bounds

        lower, upper, _th, _dth = fast_bounds(gait, 100.0 * phase, d_thetas)
        return [(float(lo), float(hi)) for lo, hi in zip(lower, upper)], "fast"
    from ..model_roa import dtheta_bounds, roa_setup

    setup = roa_setup(gait, phase, options=options)
    out = []
    for i, d_theta in enumerate(d_thetas):
        progress(i)
        out.append(dtheta_bounds(setup, float(d_theta), resolution=ROA_RESOLUTION))
    return out, "brute"


def roa_model(args: dict[str, Any], report: Reporter) -> dict[str, Any]:
    """The RoA of the gait (its JSON) under the walk's settings (``plant``, ``Kp``, ``Kd``) at ``phase``, with
    ``offsets`` values of ``d_theta``; the result has the keys of :func:`.workers.roa`'s, for the same figure. On
    level ground whatever ``terrain_sigma_cm`` (the page's rough ground, named in the message: see
    :func:`.workers.roa_ground`)."""
    from ..model_gait import model_gait_from_json
    from ..model_walk import ModelWalkOptions

    gait = model_gait_from_json(args["gait"], source="gait")
    options = ModelWalkOptions(plant=args.get("plant") or None, Kp=float(args.get("Kp", 500.0)),
                               Kd=float(args.get("Kd", 10.0)))
    count = max(1, int(args.get("offsets", 3)))
    d_thetas = np.linspace(-ROA_SPAN, ROA_SPAN, count) if count > 1 else np.zeros(1)
    phase = float(args["phase"])
    t0 = time.perf_counter()
    with heartbeat(report) as send:
        send(0.0, f"the closed-loop limit cycle of {gait.model} {gait.name} (the walker loads, or compiles once)")

        def progress(i: int) -> None:
            send(i / count, f"offset {i + 1} of {count}: d_theta = {d_thetas[i]:+.4f} rad, bisection of the "
                            f"d_dtheta boundaries to {ROA_RESOLUTION:g} rad/s (each probe a walk)")

        if fast_roa_applies(gait, options):
            send(0.0, f"the zero dynamics of {gait.model} {gait.name}: tables on a theta grid, then each offset's "
                      "boundaries in closed form")
        bounds, method = model_roa_bounds(gait, phase, d_thetas, options, progress)
    lower = [None if math.isnan(lo) else lo for lo, _ in bounds]
    upper = [None if math.isnan(hi) else hi for _, hi in bounds]
    inside = [(lo, hi) for lo, hi in bounds if not math.isnan(lo)]
    seconds = time.perf_counter() - t0
    widths = np.nan_to_num(np.array([hi - lo for lo, hi in bounds]))  # 0 where the start itself falls
    area = float(np.trapezoid(widths, d_thetas)) if count > 1 else float(widths[0])
    return {"gait": f"{gait.model} {gait.name}", "model": gait.model, "phase": phase,
            "dq2_off": [float(d) for d in d_thetas],
            "lower": lower, "upper": upper, "area": area, "seconds": seconds,
            "tightest_lower": max((lo for lo, _ in inside), default=float("nan")),
            "tightest_upper": min((hi for _, hi in inside), default=float("nan")),
            "x_label": "d_theta (rad)", "y_label": "d_dtheta (rad/s)",
            "message": f"phase {100 * phase:g} % of the closed-loop step "
                       f"{roa_ground(float(args.get('terrain_sigma_cm', 0.0)))}: "
                       + ("the 1-D zero dynamics (exact on the manifold; the plant is the gait's model)"
                          if method == "fast" else f"brute force (each probe a walk, boundaries to {ROA_RESOLUTION:g} "
                                                   "rad/s)")
                       + f", {count} offset{'s' if count > 1 else ''} of the phase variable theta, {seconds:.2f} s"}
