"""The driver of an n-DOF gait optimisation (``optimize --model three-link|five-link``): the request
checked, initial guesses tried in turn, each solve re-checked in NumPy (collocation defects of all
``2n`` rows, every constraint row and bound, the virtual constraints, under the limits it was solved with), and a
:class:`ModelGait` built from the first that passes, or a failed result with the attempts made (never a gait)."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from ..model import load_model
from ..model_gait import ModelGait
from .collocation import DEGREE, ELEMENTS, MIDPOINTS, basis, dense_polynomials, element_points, points, times
from .hzd import HZD_SMOOTHING
from .ndof_models import SPEC_SPEED_RANGES, model_spec, speed_range_text
from .ndof_nlp import (
    NDOF_HZD_DEGREE,
    NTranscription,
    defects_between,
    ndof_transcription,
    point_terms,
    recheck_ndof,
    recompute_objective,
    unpack_ndof,
)
from .ndof_start import closed_loop_between, one_blas_thread, project_start
from .objectives import objective
from .presets import MARGINS, InfeasibleRequest

__all__ = ["NDofResult", "optimize_model_gait", "model_gait_figures", "check_ndof_request", "NDOF_RECHECK_TOL",
           "NDOF_BETWEEN_TOL", "DESCENT_MIN_MAX"]

Array = NDArray[np.float64]
NDOF_RECHECK_TOL = 1e-6  # largest recomputed defect or violation of an accepted solve
NDOF_BETWEEN_TOL = 1.0  # rad/s^2: largest residual of the unactuated dynamics between the points (defects_between)
_OK = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
DESCENT_MIN_MAX = 5.0  # m/s: the largest descent_min a request may ask for
"""``limits={"descent_min": v}`` (:func:`optimize_model_gait`): the swing foot's velocity normal to the ground at
touch-down ``<= -v`` instead of the ``descending`` row's margin of 1e-3 m/s. A gait at that margin touches down
grazing, at the end of its virtual constraints, where the walker may not see the heel strike: it looks for a sign
change of the foot's height over each integration step, held on the Bezier polynomial, which continued past ``tau =
1`` may lift the foot above the ground again (the five-link's ``min-coupling-1.10``, docs/models-robustness.md)."""
_FROM_SCOT = ("min-abs-coupling",)  # objectives warm-started from the SCOT gait when no warm start is given


@dataclass(frozen=True)
class NDofResult:
    """The outcome: ``gait`` is a :class:`ModelGait` only if ``success``."""

    success: bool
    status: str
    message: str
    gait: ModelGait | None
    iterations: int
    solve_time_s: float
    attempts: list[dict[str, Any]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"success": self.success, "status": self.status, "message": self.message,
                               "iterations": self.iterations, "solve_time_s": self.solve_time_s,
                               "attempts": self.attempts}
        if self.gait is not None:
            out.update(model=self.gait.model, name=self.gait.name, figures=self.gait.figures,
                       fit_error=self.gait.fit_error, active=self.gait.solver.get("active", []))
        return out


def check_ndof_request(model: str, speed: float, objective_name: str, preset: str, *, swept: bool = True) -> None:
    """Refuse, before any solve, what cannot be solved: unknown model, objective or preset, a speed
    outside what the step-length and period bounds allow, and (``swept``) under ``spec`` a speed at or above
    the first one the speed sweep found no gait at (:data:`.ndof_models.SPEC_SPEED_RANGES`)."""
    from .ndof_nlp import NDOF_OBJECTIVES

    try:
        spec = model_spec(model)
        lim = spec.limits(preset)
    except ValueError as exc:
        raise InfeasibleRequest(str(exc)) from None
    if objective_name not in NDOF_OBJECTIVES:
        raise InfeasibleRequest(f"objective {objective_name!r} is not available for {model} (available: "
                                f"{', '.join(NDOF_OBJECTIVES)})")
    if not (isinstance(speed, int | float) and math.isfinite(speed) and speed > 0):
        raise InfeasibleRequest(f"speed {speed!r} m/s must be a positive number")
    lo, hi = lim["D_min"] / lim["T_max"], lim["D_max"] / lim["T_min"]
    if not lo <= speed <= hi:
        raise InfeasibleRequest(f"speed {speed:g} m/s is outside [{lo:.3g}, {hi:.3g}] m/s, the range that step "
                                f"lengths in [{lim['D_min']}, {lim['D_max']}] m and periods in "
                                f"[{lim['T_min']}, {lim['T_max']}] s allow")
    none = SPEC_SPEED_RANGES[model][2]
    if swept and preset == "spec" and none is not None and speed >= none:
        raise InfeasibleRequest(f"speed {speed:g} m/s: no gait is expected, {speed_range_text(model)}; choose a "
                                "speed in that range, or lift the actuator limits with --preset relaxed-actuator-free")


def model_gait_figures(model: str, p: Array, T: float, X: Array, U: Array) -> dict[str, float]:
    """Figures recomputed in NumPy from the solution's polynomials (20 samples per element, trapezoidal rule):
    ``step_length`` (swing-foot position at ``T``), ``step_period``, ``speed``, ``scot = int sum_j |u_j dq_a,j| dt
    / (M_tot g D)``, ``j_coup = int s sum_p w_p B3[0, p, 0] dt`` (and ``j_coup_abs``), ``torque2 = int |u|^2 dt``,
    ``peak_torque = max_j,t |u_j|``."""
    spec = model_spec(model)
    n, mod = spec.n, spec.numpy
    t, Xd, Ud = dense_polynomials(T, X, U)
    zeros = np.zeros(n)
    weight = float(mod.ground_reaction(X[:n, 0], zeros, zeros, p)[1])
    D = float(mod.swing_foot(X[:n, -1], X[n:, -1], p)[0][0])
    power = np.array([sum(abs(Ud[j, k] * Xd[n + a, k]) for j, a in enumerate(spec.actuated)) for k in range(len(t))])
    coup = np.array([point_terms(mod, spec, Xd[:, k], Ud[:, k], p, zeros, True)["coupling"] for k in range(len(t))],
                    dtype=float)
    return {"speed": D / T, "step_length": D, "step_period": T, "scot": float(np.trapezoid(power, t)) / (weight * D),
            "j_coup": float(np.trapezoid(coup, t)), "j_coup_abs": float(np.trapezoid(np.abs(coup), t)),
            "torque2": float(np.trapezoid(np.sum(Ud**2, axis=0), t)), "peak_torque": float(np.max(np.abs(Ud)))}


def _guesses(model: str, speed: float, lim: Mapping[str, float], warm: ModelGait | None,
             hzd: int) -> list[tuple[str, float, Array, Array, Array]]:
    spec = model_spec(model)
    s = times()
    out = []
    if warm is not None and warm.model == model:
        T = float(np.clip(warm.figures["step_length"] / speed, lim["T_min"], lim["T_max"]))
        s_old = warm.t / warm.t[-1]
        scale = warm.t[-1] / T
        X = np.vstack([np.interp(s, s_old, c) for c in warm.q.T] + [np.interp(s, s_old, c) * scale for c in warm.dq.T])
        U = np.vstack([np.interp(s, s_old, c) for c in warm.u.T])
        out.append((f"warm start from {warm.name}", T, X, U))
    for T in (0.7, 0.55, 0.9):
        D = min(max(speed * T, lim["D_min"]), lim["D_max"])
        out.append((f"symmetric step (T = {T:.2f} s, D = {D:.2f} m)", T, *spec.guess(T, D, s)))
    res = []
    for label, T, X, U in out:
        A = _alpha_fit(model, X, hzd) if hzd else np.zeros((spec.m, 0))
        res.append((label, T, X, U, A))
    return res


def _alpha_fit(model: str, X: Array, degree: int) -> Array:
    """Least-squares Bezier coefficients of every actuated coordinate over the phase of ``X``."""
    from ..hzd import bernstein_basis

    spec = model_spec(model)
    th = np.asarray(spec.phase) @ X[:spec.n]
    span = th[-1] - th[0]
    tau = np.clip((th - th[0]) / span, 0.0, 1.0) if abs(span) > 1e-9 else np.linspace(0.0, 1.0, X.shape[1])
    Bm = bernstein_basis(degree, tau)
    return np.vstack([np.linalg.lstsq(Bm, X[a], rcond=None)[0] for a in spec.actuated])


def _pack(tr: NTranscription, T: float, X: Array, U: Array, A: Array, p: Array) -> Array:
    spec = tr.spec
    n = spec.n
    z = np.zeros(tr.n_z)
    ix = tr.index
    z[0] = T
    z[ix["X"]:ix["U"]] = X.T.ravel()
    z[ix["U"]:ix["S"]] = U.T.ravel()
    if tr.objective == "scot":
        z[ix["S"]:ix["Q"]] = np.abs(U * X[[spec.n + a for a in spec.actuated]]).T.ravel()
    elif tr.objective == "min-abs-coupling":  # sigma = |c| of the guess
        zeros = np.zeros(n)
        z[ix["S"]:ix["Q"]] = [abs(float(point_terms(spec.numpy, spec, X[:, i], U[:, i], p, zeros, True)["coupling"]))
                              for i in range(X.shape[1])]
    if ix["W"] > ix["Q"]:  # implicit dynamics: the accelerations of the guess
        z[ix["Q"]:ix["W"]] = np.concatenate([spec.numpy.forward_dynamics(X[:n, i], X[n:, i], U[:, i], p)
                                             for i in range(X.shape[1])])
    if ix["A"] > ix["W"]:  # the torques (and accelerations) between the points: the guess interpolated
        implicit = ix["W"] > ix["Q"]
        B = basis(MIDPOINTS)
        cols = []
        for k in range(ELEMENTS):
            idx = element_points(k)
            for xm, um in zip((X[:, idx] @ B.T).T, (U[:, idx] @ B.T).T):
                acc = spec.numpy.forward_dynamics(xm[:n], xm[n:], um, p) if implicit else np.zeros(0)
                cols.append(np.concatenate([um, acc]))
        z[ix["W"]:ix["A"]] = np.concatenate(cols)
    if tr.hzd:
        z[ix["A"]:] = A.T.ravel()
    return np.clip(z, tr.lbz, tr.ubz)


NDOF_PROJECT_START = False
"""``True``: the HZD-consistent solve of a model that starts from the free one
(:attr:`.ndof_models.ModelSpec.hzd_from_free`) starts from the free solve projected onto its fitted virtual
constraints (:func:`.ndof_start.project_start`). Not the default: over four starts of the five-link's solve
(``benchmarks/optimize.py --models-only --model-list five-link --starts 3 --variants projected``) it took 112.5
iterations (median, 94-123) against 77.5 (71-141) from the free solve as it is, to the same optimum
(docs/performance.md)."""
NDOF_ONE_BLAS_THREAD = True
"""The n-DOF solves run with one thread of CasADi's OpenBLAS (:func:`.ndof_start.one_blas_thread`), set and
restored around each IPOPT call (the two-link's solves keep its default): the same iterations, an iteration of the
five-link's solve 77 against 100 ms CPU with two threads on two cores (docs/performance.md)."""


def _projected(tr: NTranscription, T: float, X: Array, A: Array, p: Array) -> Array:
    """The decision vector of the HZD-consistent NLP at ``X`` projected onto the virtual constraints of ``A``:
    the torques and accelerations at the points and between them the closed loop's."""
    Xp, Up = project_start(tr.spec, X, A, p)
    z = _pack(tr, T, Xp, Up, A, p)
    ix = tr.index
    if ix["A"] > ix["W"]:
        z[ix["W"]:ix["A"]] = np.concatenate(closed_loop_between(tr.spec, Xp, A, p, ix["W_rows"] > tr.spec.m))
    return np.clip(z, tr.lbz, tr.ubz)


def _narrowed_limits(preset_limits: Mapping[str, float], over: Mapping[str, float], speed: float) -> dict[str, float]:
    """The preset's limits with ``D_min``, ``D_max``, ``T_min``, ``T_max`` narrowed by ``over`` (each within the
    preset's range) and ``descent_min`` added (:data:`DESCENT_MIN_MAX`); :class:`InfeasibleRequest` for another key,
    a value outside, or a box without ``speed``."""
    lim = dict(preset_limits)
    for k, val in over.items():
        if k == "descent_min":
            if not (isinstance(val, int | float) and MARGINS["descent"] <= val <= DESCENT_MIN_MAX):
                raise InfeasibleRequest(f"limits: descent_min = {val!r} must be a number of m/s in "
                                        f"[{MARGINS['descent']:g}, {DESCENT_MIN_MAX:g}]")
            continue
        if k not in ("D_min", "D_max", "T_min", "T_max"):
            raise InfeasibleRequest(f"limits: {k!r} is not one of D_min, D_max, T_min, T_max, descent_min")
        lo, hi = lim[k[0] + "_min"], lim[k[0] + "_max"]
        if not (isinstance(val, int | float) and lo <= val <= hi):
            raise InfeasibleRequest(f"limits: {k} = {val!r} must be a number in the preset's [{lo:g}, {hi:g}]")
    lim.update(over)
    if not (lim["D_min"] <= lim["D_max"] and lim["T_min"] <= lim["T_max"]
            and lim["D_min"] / lim["T_max"] <= speed <= lim["D_max"] / lim["T_min"]):
        raise InfeasibleRequest(f"limits {dict(over)}: no step length in [{lim['D_min']:g}, {lim['D_max']:g}] m and "
                                f"period in [{lim['T_min']:g}, {lim['T_max']:g}] s gives {speed:g} m/s")
    return lim


def optimize_model_gait(model: str, speed: float, objective_name: str = "scot", *, preset: str = "spec",
                        hzd: int = NDOF_HZD_DEGREE, params: Mapping[str, float] | None = None,
                        warm_start: ModelGait | None = None, name: str | None = None,
                        max_attempts: int = 4, swept: bool = True,
                        limits: Mapping[str, float] | None = None) -> NDofResult:
    """One gait of ``model`` at ``speed`` minimising ``objective_name``; ``hzd``: the Bezier degree of the
    virtual constraints inside the NLP (0: fitted after the solve, by least squares). For a model whose
    HZD-consistent solve is warm-started from the free one (:attr:`ModelSpec.hzd_from_free`) and no
    ``warm_start``, the free solve comes first. ``swept=False`` solves above the swept range too (the sweep itself,
    :mod:`.ndof_range`). ``limits``: the preset's ``D_min``, ``D_max``, ``T_min``, ``T_max`` narrowed (``D_min =
    D_max`` fixes the step length) and ``descent_min`` (m/s, :data:`DESCENT_MIN_MAX`: the swing foot's least
    descent speed at touch-down), imposed on the solve, re-checked and recorded in the gait's constraints.
    ``min-abs-coupling`` without ``warm_start`` solves the SCOT gait first and starts from it (as the built-in
    coupling gaits are); a failed SCOT solve is returned as the result."""
    check_ndof_request(model, speed, objective_name, preset, swept=swept)
    spec = model_spec(model)
    over = dict(limits or {})
    lim = _narrowed_limits(spec.limits(preset), over, speed)
    if warm_start is None and objective_name in _FROM_SCOT:
        first = optimize_model_gait(model, speed, "scot", preset=preset, hzd=hzd, params=params,
                                    max_attempts=max_attempts, swept=swept, limits=over)
        if not first.success:
            return first
        warm_start = first.gait
    project = False
    if hzd and warm_start is None and spec.hzd_from_free:
        project = NDOF_PROJECT_START
        free = optimize_model_gait(model, speed, objective_name, preset=preset, hzd=0, params=params,
                                   max_attempts=max_attempts, swept=swept, limits=over)
        if not free.success:
            return free
        warm_start = free.gait
    nm = load_model(model)
    p = nm.parameters(dict(params or {}))
    tr = ndof_transcription(model, objective_name, preset, hzd)
    lbz, ubz, lbg, ubg = tr.bounds(lim if over else None)
    P = np.concatenate([p, [speed]])
    attempts: list[dict[str, Any]] = []
    total_iter, total_time = 0, 0.0
    for k, (label, T0, X0, U0, A0) in enumerate(_guesses(model, speed, lim, warm_start, hzd)[:max_attempts]):
        z0 = _projected(tr, T0, X0, A0, p) if project and k == 0 else _pack(tr, T0, X0, U0, A0, p)
        t0 = time.perf_counter()
        with one_blas_thread(NDOF_ONE_BLAS_THREAD):
            sol = tr.solver(x0=z0, p=P, lbx=lbz, ubx=ubz, lbg=lbg, ubg=ubg)
        dt = time.perf_counter() - t0
        stats = tr.solver.stats()
        status, it = str(stats.get("return_status", "?")), int(stats.get("iter_count", 0))
        total_iter += it
        total_time += dt
        z = np.array(sol["x"]).ravel()
        T, X, U, A = unpack_ndof(tr, z)
        defect, every, viol, active = recheck_ndof(spec, preset, objective_name, T, X, U, A, p, speed, limits=lim)
        worst = max([defect, *viol.values()])
        between = defects_between(spec, T, X, U, A, p)
        # the residual between the points holds back an HZD-consistent gait only (a free solve's torques are
        # interpolated there, not the closed loop's; it is reported all the same)
        ok = status in _OK and worst <= NDOF_RECHECK_TOL and (between <= NDOF_BETWEEN_TOL or not tr.hzd)
        attempts.append({"guess": label, "status": status, "iterations": it, "solve_time_s": dt,
                         "objective": float(sol["f"]),
                         "objective_recomputed": recompute_objective(spec, objective_name, T, X, U, A, p),
                         "max_defect": defect,
                         "max_defect_all_rows": every, "max_defect_between": between,
                         "worst_violation": max(viol.values()),
                         "worst_constraint": max(viol, key=lambda k: viol[k]), "active": active, "accepted": ok})
        if ok:
            gait = _build_gait(model, nm.parameter_names, p, speed, objective_name, preset, tr, T, X, U, A,
                               float(sol["f"]), defect, viol, active, status, total_iter, total_time, label,
                               attempts, name)
            if over:
                gait = dataclasses.replace(gait, constraints={**gait.constraints, **over, "narrowed": sorted(over)})
            return NDofResult(True, status, "solved", gait, total_iter, total_time, attempts)
    worst_msg = "; ".join(f"{a['guess']}: {a['status']} (worst recomputed violation {a['worst_violation']:.2g}, "
                          f"residual between the points {a['max_defect_between']:.2g} rad/s^2)" for a in attempts)
    return NDofResult(False, attempts[-1]["status"] if attempts else "not solved",
                      f"no gait of {model} at {speed:g} m/s for {objective_name} under preset {preset}: {worst_msg}; "
                      f"{speed_range_text(model)}: try a speed in that range or a relaxed preset",
                      None, total_iter, total_time, attempts)


def _build_gait(model: str, pnames: tuple[str, ...], p: Array, speed: float, objective_name: str, preset: str,
                tr: NTranscription, T: float, X: Array, U: Array, A: Array, fval: float, defect: float,
                viol: dict[str, float], active: list[str], status: str, iters: int, solve_time: float, label: str,
                attempts: list[dict[str, Any]], name: str | None) -> ModelGait:
    spec = model_spec(model)
    n = spec.n
    obj = objective(objective_name)
    th = np.asarray(spec.phase) @ X[:n]
    if not A.size:  # fitted after the solve
        A = _alpha_fit(model, X, NDOF_HZD_DEGREE)
    from ..hzd import bernstein_basis

    tau = (th - th[0]) / (th[-1] - th[0])
    Bm = bernstein_basis(A.shape[1] - 1, np.clip(tau, 0.0, 1.0))
    fit_error = float(max(np.max(np.abs(Bm @ A[j] - X[a])) for j, a in enumerate(spec.actuated)))
    figures = model_gait_figures(model, p, T, X, U)
    solver = {"status": status, "success": True, "iterations": iters, "solve_time_s": solve_time,
              "max_defect": defect, "max_defect_all_rows": attempts[-1]["max_defect_all_rows"],
              "max_defect_between": attempts[-1]["max_defect_between"], "violations": viol,
              "active": active, "guess": label, "attempts": attempts,
              "transcription": f"{ELEMENTS} elements, degree-{DEGREE} Lagrange polynomials, Radau IIA points"
              + (f"; HZD-consistent (degree-{tr.hzd} virtual constraints in the NLP)" if tr.hzd else ""),
              "hzd_consistent": bool(tr.hzd),
              "solver": "IPOPT (MUMPS) via CasADi " + str(getattr(ca, "__version__", "?"))}
    objective_info = {"name": objective_name, "regularizer": obj.regularizer, "torque_rate_weight": obj.rate_weight,
                      **({"constraint_smoothing": HZD_SMOOTHING} if tr.hzd else {}), "coupling": obj.coupling,
                      "coupling_contraction": "c = s_0 sum_p w_p B3[0, p, 0]", "optimiser_value": fval,
                      "recomputed_value": attempts[-1]["objective_recomputed"]}
    constraints = {"preset": preset, **spec.limits(preset), "margins": MARGINS, "speed": speed}
    gname = name or f"{objective_name}-{speed:.2f}" + (f"-{preset}" if preset != "spec" else "")
    t = times() * T
    assert len(t) == points()
    return ModelGait(gname, model, dict(zip(pnames, map(float, p))), objective_info, constraints, solver, t,
                     X[:n].T.copy(), X[n:].T.copy(), U.T.copy(), tuple(float(c) for c in spec.phase), float(th[0]),
                     float(th[-1]), A, fit_error=fit_error, figures=figures)
