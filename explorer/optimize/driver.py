"""The driver of a gait optimisation: initial guesses tried in turn, each solve re-checked in NumPy
and walked for an early heel strike, until one passes; the gait built from it, or a failed result
with the attempts made (never a gait)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

import explorer.generated.two_link as _np_model

from ..gait import Gait, gait_from_trajectory
from ..model import ModelError, load_model
from .collocation import DEGREE, ELEMENTS, dense_solution
from .guesses import Guess, clearance_weights, guess_from_gait, initial_clearance_weights, swing_guesses
from .hzd import HZD_DEGREE, HZD_SMOOTHING, hzd_constraint
from .nlp import Transcription, alpha, check_solution, pack, transcription, unpack
from .objectives import OBJECTIVE_REGISTRY, OBJECTIVES
from .presets import LIMITS, MARGINS, InfeasibleRequest, check_request
from .result import OptimizeResult

__all__ = ["Progress", "CheckedSolve", "solve_checked", "optimize_gait", "RECHECK_TOL"]

Array = NDArray[np.float64]
RECHECK_TOL = 1e-6  # a solve passes when its re-checked violations are all below this

Progress = Callable[[int, int, str, int, float], None]
"""``progress(attempt, attempts, guess, iteration, objective)`` of :func:`optimize_gait`: after each
IPOPT iteration (0 is the starting point) of each attempt; ``attempts`` is the most that will be made."""


@dataclass(frozen=True)
class CheckedSolve:
    """One IPOPT solve of a transcription and its NumPy re-check (:func:`solve_checked`)."""

    z: Array
    T: float
    X: Array
    U: Array
    status: str
    success: bool  # IPOPT's own verdict
    iterations: int
    seconds: float
    objective: float
    defect: float
    violations: dict[str, float]
    active: list[str]

    @property
    def worst(self) -> float:
        return max(self.violations.values())


def solve_checked(tr: Transcription, z0: Array, P: Array, p: Array, speed: float, D_fixed: float | None,
                  W: Array) -> CheckedSolve:
    """Solve ``tr`` from ``z0`` with parameters ``P`` and re-check every constraint of the solution in NumPy."""
    t0 = time.perf_counter()
    sol = tr.solver(x0=z0, p=P, lbx=tr.lbz, ubx=tr.ubz, lbg=tr.lbg, ubg=tr.ubg)
    elapsed = time.perf_counter() - t0
    stats = tr.solver.stats()
    z = np.array(sol["x"]).ravel()
    T, X, U = unpack(tr, z)
    defect, viol, active = check_solution(tr, T, X, U, p, speed, D_fixed, W, z=z)
    return CheckedSolve(z, T, X, U, str(stats.get("return_status", "unknown")), bool(stats.get("success", False)),
                        int(stats.get("iter_count", 0)), elapsed, float(sol["f"]), defect, viol, active)


def _early_strike(T: float, X: Array, U: Array, p: Array) -> float | None:
    """The earliest normalised time at which the swing foot, ahead of the stance foot, comes down to
    the ground before ``T`` on the dense solution (the simulator's guard would fire there), or None."""
    from ..hybrid import AHEAD_MARGIN

    t, Xd, _ = dense_solution(T, X, U, per_element=10)
    feet = [_np_model.swing_foot(x[:2], x[2:], p) for x in Xd]
    h = np.array([height[0] for _pos, _vel, height in feet])
    xs = np.array([pos[0] for pos, _vel, _height in feet])
    for i in range(1, len(t) - 1):
        if h[i - 1] > 0 and h[i] <= 0 and xs[i] > AHEAD_MARGIN and t[i] < T * (1 - 1e-3):
            return float(t[i] / T)
    return None


def _rescaled(gait: Gait, label: str, speed: float, step_length: float | None, preset: str) -> Guess:
    lim = LIMITS[preset]
    T = min(max((step_length or gait.figures["step_length"]) / speed, lim["T_min"]), lim["T_max"])
    return (label, T, *guess_from_gait(gait, T))


def _screen(speed: float, step_length: float | None, objective: str, params: Mapping[str, float] | None,
            warm_start: Gait | None, preset: str, hzd: bool, expect_infeasible: bool) -> OptimizeResult | Guess:
    """The feasibility screen of :func:`optimize_gait`: a failed result, or the first guess of the full solve."""
    screened = optimize_gait(speed=speed, step_length=step_length, objective="min-peak-torque", params=params,
                             warm_start=warm_start, preset=preset, max_attempts=2, hzd=hzd,
                             expect_infeasible=expect_infeasible)
    limit = LIMITS[preset]["torque"]
    peak = (float(np.max(np.abs(screened.gait.extra["collocation"]["U"])))
            if screened.success and screened.gait is not None else math.inf)
    if peak > limit * (1 + 1e-6):
        where = f"{speed:g} m/s" + (f" and {step_length:g} m" if step_length is not None else "")
        why = (f"the smallest peak torque found is {peak:.2f} N m, above the {limit:g} N m limit"
               if math.isfinite(peak) else "no gait was found even without a torque limit")
        return OptimizeResult.failed(
            "screened-infeasible", f"no gait at {where} under the {preset!r} constraints: {why} (feasibility "
            "screen; a local optimum, so evidence, not proof)", screened.iterations or 0, screened.solve_time_s,
            speed, step_length, objective, preset,
            [{"screen": "min-peak-torque", "peak_torque": peak if math.isfinite(peak) else None},
             *screened.attempts], active=screened.active)
    assert screened.gait is not None
    T_s = screened.gait.figures["step_period"]
    return ("feasibility screen (min-peak-torque)", T_s, *guess_from_gait(screened.gait, T_s))


def optimize_gait(*, speed: float, step_length: float | None = None, objective: str = "scot",
                  params: Mapping[str, float] | None = None, warm_start: Gait | OptimizeResult | None = None,
                  preset: str = "spec", name: str | None = None, max_attempts: int = 4,
                  screen: bool = False, progress: Progress | None = None, hzd: bool = False,
                  expect_infeasible: bool = False, screen_expect_infeasible: bool = True) -> OptimizeResult:
    """Optimise one step of the two-link biped at ``speed`` (and ``step_length`` if given).

    Tries the warm start first (if any), then heuristic guesses, until one converges to a point
    that passes the NumPy re-check of every constraint (violations below :data:`RECHECK_TOL`) and
    walks without an early heel strike. A failed or infeasible solve is returned with
    ``success=False``, the reason and the attempts made; it never carries a gait.

    ``screen=True`` (grid studies) first solves the feasibility problem ``min-peak-torque`` at the
    same speed and step length (one fast solve). If it finds no gait at any torque, or its smallest
    peak torque exceeds the preset's limit, the point is reported infeasible with that evidence
    (status ``screened-infeasible``; the peak-torque problem is non-convex, so this is evidence from a
    local optimum, said so in the message) without the slower attempts of the full objective;
    otherwise its solution is the first initial guess of the full solve.

    The screen's NLP is built with IPOPT's ``expect_infeasible_problem`` heuristic
    (``screen_expect_infeasible``, :func:`explorer.optimize.nlp.transcription`): a point with no gait at
    any torque is given up after fewer iterations; ``expect_infeasible`` does the same for this solve.

    ``progress`` (:data:`Progress`) follows the attempts and IPOPT's iterations (the solver is then
    built with an iteration callback, a separate cached build).

    ``hzd=True`` solves for the virtual constraint too (:mod:`.hzd`, degree :data:`HZD_DEGREE`):
    the gait carries the solved constraint instead of one fitted afterwards, so that the HZD
    controller walks the optimiser's trajectory (the built-in gaits are solved this way).
    """
    check_request(speed, step_length, preset)
    if objective not in OBJECTIVES:
        raise InfeasibleRequest(f"unknown objective {objective!r} (known: {', '.join(OBJECTIVES)})")
    obj = OBJECTIVE_REGISTRY[objective]
    model = load_model("two-link")
    try:
        p = model.parameters(params)
    except ModelError as exc:
        raise InfeasibleRequest(str(exc)) from None
    tr = transcription(objective, preset, step_length is not None, watch=progress is not None,
                       hzd=HZD_DEGREE if hzd else 0, expect_infeasible=expect_infeasible)
    L = float(p[0])
    guesses: list[Guess] = []
    if isinstance(warm_start, OptimizeResult):
        warm_start = warm_start.gait
    if screen and objective != "min-peak-torque":
        first = _screen(speed, step_length, objective, params, warm_start, preset, hzd, screen_expect_infeasible)
        if isinstance(first, OptimizeResult):
            return first
        guesses.append(first)
    if warm_start is not None:
        guesses.append(_rescaled(warm_start, "warm start from " + warm_start.name, speed, step_length, preset))
    for guess in swing_guesses(speed, step_length, preset, L):
        if all(g[0] != guess[0] for g in guesses):
            guesses.append(guess)
    if warm_start is None:  # the nearest shipped gait, rescaled, as a last resort
        from ..gait import builtin_gaits, load_gait

        for ref_name in [n for n in builtin_gaits() if n.startswith("scot-")][:1]:
            guesses.append(_rescaled(load_gait(ref_name), f"built-in gait {ref_name}, rescaled", speed, step_length,
                                     preset))
    attempts: list[dict[str, Any]] = []
    total_time = 0.0
    total_iter = 0
    best: tuple[str, Array, dict[str, Any]] | None = None
    for k, (label, T0, X0, U0) in enumerate(guesses[:max_attempts]):
        W = initial_clearance_weights()
        z0 = pack(tr, T0, X0, U0, p)
        for _refine in range(3):
            P = np.concatenate([p, [speed, step_length or 0.0], W])
            if progress is not None and tr.iterations is not None:
                n_att = min(max_attempts, len(guesses))
                tr.iterations.iteration = -1  # IPOPT reports its starting point as iteration 0
                tr.iterations.report = lambda i, f, k=k, n=n_att, g=label: progress(k + 1, n, g, i, f)
            try:
                r = solve_checked(tr, z0, P, p, speed, step_length, W)
            finally:
                if tr.iterations is not None:
                    tr.iterations.report = None
            total_time += r.seconds
            total_iter += r.iterations
            attempt = {"guess": label, "status": r.status, "iterations": r.iterations, "time_s": r.seconds,
                       "max_violation": r.worst, "objective": r.objective}
            early = _early_strike(r.T, r.X, r.U, p) if r.worst < RECHECK_TOL else None
            if early is not None:
                attempt["early_heel_strike_at"] = early
            attempts.append(attempt)
            if early is not None:  # enforce clearance from where the foot first rises ahead, and re-solve
                W = np.maximum(W, clearance_weights(r.X, p))
                z0 = r.z
                continue
            break
        if r.success and r.worst < RECHECK_TOL and early is None:
            best = (label, r.z, {"status": r.status, "defect": r.defect, "viol": r.violations, "active": r.active,
                                 "objective": r.objective})
            break
    if best is None:
        worst_attempt = min(attempts, key=lambda a: a["max_violation"])
        n_guesses = len({a["guess"] for a in attempts})
        msg = (f"no gait found at {speed:g} m/s" + (f" and {step_length:g} m" if step_length else "")
               + f" under the {preset!r} constraints: {len(attempts)} attempts from {n_guesses}"
               f" initial guesses; the best reached a largest constraint violation of "
               f"{worst_attempt['max_violation']:.3g} ({worst_attempt['status']}).")
        return OptimizeResult.failed(attempts[-1]["status"] if attempts else "not solved", msg, total_iter,
                                     total_time, speed, step_length, objective, preset, attempts)
    label, z, info = best
    T, X, U = unpack(tr, z)
    t, Xd, ud = dense_solution(T, X, U)
    lim = LIMITS[preset]
    last = t >= (1.0 - lim["swing_window"]) * T - 1e-12
    vx = np.array([_np_model.swing_foot(x[:2], x[2:], p)[1][0] for x in Xd[last]])
    between = {"max_abs_torque": float(np.max(np.abs(ud))), "max_swing_speed_last_window": float(np.max(np.abs(vx))),
               "note": "the constraints hold at the collocation points (docs/methods.md#gait-optimisation); these are "
                       "the extremes of "
                       "the solution's polynomials sampled 20 times per element"}
    solver_report = {"status": info["status"], "success": True, "between_points": between, "iterations": total_iter,
                     "solve_time_s": total_time, "max_defect": info["defect"], "violations": info["viol"],
                     "active": info["active"], "guess": label, "attempts": attempts,
                     "transcription": f"{ELEMENTS} elements, degree-{DEGREE} Lagrange polynomials, Radau IIA points"
                     + (f"; HZD-consistent (degree-{tr.hzd} virtual constraint in the NLP)" if tr.hzd else ""),
                     "hzd_consistent": bool(tr.hzd),
                     "solver": "IPOPT (MUMPS) via CasADi " + str(getattr(ca, "__version__", "?"))}
    objective_info = {"name": objective, "regularizer": obj.regularizer,
                      "torque_rate_weight": obj.rate_weight,
                      **({"constraint_smoothing": HZD_SMOOTHING} if tr.hzd else {}),
                      "coupling": obj.coupling,
                      "optimiser_value": info["objective"],
                      "note": "the optimiser's value uses the slacks and the Radau quadrature; the figures are "
                              "recomputed from the solution's polynomials"}
    constraints = {"preset": preset, **LIMITS[preset], "margins": MARGINS, "speed": speed,
                   "step_length": step_length}
    gait_name = name or f"{objective}-{speed:g}" + (f"-{step_length:g}" if step_length is not None else "")
    if preset != "spec" and preset not in gait_name:  # a relaxed preset is named wherever its results appear
        gait_name += f"-{preset}"
    vc = hzd_constraint(X, alpha(tr, z)) if tr.hzd else None
    gait = gait_from_trajectory(gait_name, "two-link", dict(zip(model.parameter_names, map(float, p))), t, Xd, ud,
                                objective=objective_info, constraints=constraints, solver=solver_report,
                                extra={"collocation": {"T": T, "X": X.T.tolist(), "U": U.tolist()}}, constraint=vc)
    f = gait.figures
    return OptimizeResult(True, info["status"], "solved", gait, total_iter, total_time, info["defect"], info["viol"],
                          info["active"], speed, f["step_length"], f["step_period"], f["scot"], f["j_coup"], label,
                          objective, preset, attempts)
