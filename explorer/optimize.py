"""Gait optimisation of the two-link biped by direct collocation (docs/methods.md#gait-optimisation), CasADi + IPOPT.

One step of single support from just after an impact (``t = 0``) to just before the next
(``t = T``), periodic through the impact map: ``x(0) = Delta(x(T))``.

Transcription: 30 finite elements of length ``h = T / 30``; in each, the state ``x = [q, dq]`` and
the input ``u`` are degree-3 Lagrange polynomials through the element start and the three
**Radau IIA** points ``tau = 0.155, 0.645, 1`` (so an element's last collocation point is its end,
and the next element starts there: states and torque are continuous). The dynamics
``M(q) ddq + C dq + G = B u`` hold at every collocation point; integrals use the Radau
quadrature (exact to degree 4). The symbolic dynamics are the generated CasADi module
(``explorer/generated/two_link_casadi.py``): the same expressions as the NumPy code.

Constraints (each named; :mod:`.constraints` evaluates them again in NumPy after the solve, so a
report can say which are active or violated). Path constraints hold at every collocation point
and at the first element's start; strict inequalities use the margins of :data:`MARGINS`.

- ``q-bounds``: ``-pi/3 <= q1, q2 <= pi/3``; ``dq2-positive``: ``dq2 >= 1e-3 rad/s``;
- ``torque``: ``|u| <= 15 N m``; ``torque-slew``: ``|du/dt| <= 15 N m / 0.01 s``;
- ``friction``: ``|Ft| <= 0.6 Fn``; ``normal-force``: ``Fn >= 20 N``;
- ``swing-speed``: ``|dx_sw| <= 0.10 m/s`` over the last 10 % of the step (the last 3 elements);
- ``swing-clearance``: swing-foot height ``>= 0`` once the foot is ahead of the stance foot (the
  points where it applies are found iteratively, see :func:`optimize_gait`), so that the
  simulator's guard is not reached before ``T``;
- ``step-length``: ``0.30 <= D <= 0.95 m``; ``step-period``: ``0.50 <= T <= 1.20 s``;
  ``speed``: ``D = v T``; ``fixed-step-length``: ``D`` given (grid studies);
- ``heel-strike``: the swing foot on the ground at ``T``, ``descending``: its normal velocity
  ``<= -1e-3 m/s``; ``impact-impulse``: vertical impulse ``>= 1e-3 N s``; ``trailing-foot-lifts``:
  the old stance foot's vertical velocity after impact ``>= 0``; ``periodicity``.

Objectives: ``scot`` (``1/(M_tot g D) int |u dq1| dt`` with slack variables: ``sigma >= +-u dq1``),
``torque2`` (``int u^2 dt``), ``max-coupling`` / ``min-coupling`` (``J_coup = int s w B3 dt``, signed,
plus the regulariser ``1e-4 int u^2 dt``), ``min-abs-coupling`` (``int |s w B3| dt`` with slacks,
plus the regulariser). Every objective also carries ``1e-8 int (du/dt)^2 dt`` (:data:`RATE_WEIGHT`),
which damps the ringing of the torque polynomials at the torque bound. The reported SCOT and
``J_coup`` are recomputed from the solution's polynomials, not taken from the slacks.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

import explorer.generated.two_link as _np_model
import explorer.generated.two_link_casadi as _ca_model

from .gait import Gait, gait_from_trajectory
from .hzd_nlp import (
    HZD_DEGREE,
    HZD_SMOOTHING,
    add_hzd_constraints,
    alpha_guess,
    constraint_roughness,
    hzd_constraint,
    hzd_violations,
)
from .iterations import IterationCallback
from .model import ModelError, load_model
from .optimize_result import OptimizeResult

__all__ = ["OBJECTIVES", "LIMITS", "MARGINS", "OptimizeResult", "InfeasibleRequest", "optimize_gait",
           "check_request", "Transcription", "ELEMENTS", "Progress", "CheckedSolve", "solve_checked"]

Array = NDArray[np.float64]

ELEMENTS = 30
DEGREE = 3
TAU = np.array([0.0, *ca.collocation_points(DEGREE, "radau")])
OBJECTIVES = ("scot", "torque2", "max-coupling", "min-coupling", "max-abs-coupling", "min-abs-coupling",
              "min-peak-torque", "min-impact-loss")
RATE_WEIGHT = 1e-8  # weight of int (du/dt)^2 dt added to every objective: damps the ringing of the
# degree-3 torque polynomials at the torque bound without changing the optimum visibly (recorded)
REGULARIZER = 1e-4  # weight of int u^2 dt added to the coupling objectives (recorded in the gait)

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
MARGINS = {"dq2": 1e-3, "descent": 1e-3, "impulse": 1e-3}


class InfeasibleRequest(ValueError):
    """A request refused before solving (e.g. a period outside the allowed range)."""


Progress = Callable[[int, int, str, int, float], None]
"""``progress(attempt, attempts, guess, iteration, objective)`` of :func:`optimize_gait`: after each
IPOPT iteration (0 is the starting point) of each attempt; ``attempts`` is the most that will be made."""


def _lagrange() -> tuple[Array, Array]:
    """``C[j, r] = dl_j/dtau(tau_r)`` and the quadrature weights ``w_j = int_0^1 l_j``."""
    C = np.zeros((DEGREE + 1, DEGREE + 1))
    w = np.zeros(DEGREE + 1)
    for j in range(DEGREE + 1):
        coeff = np.poly1d([1.0])
        for r in range(DEGREE + 1):
            if r != j:
                coeff *= np.poly1d([1.0, -TAU[r]]) / (TAU[j] - TAU[r])
        d = np.polyder(coeff)
        C[j] = [d(t) for t in TAU]
        w[j] = np.polyint(coeff)(1.0)
    return C, w


C_MAT, QUAD = _lagrange()


def _basis(tau: Array) -> Array:
    """Lagrange basis values ``l_j(tau)`` (rows: tau, columns: j)."""
    out = np.ones((len(tau), DEGREE + 1))
    for j in range(DEGREE + 1):
        for r in range(DEGREE + 1):
            if r != j:
                out[:, j] *= (tau - TAU[r]) / (TAU[j] - TAU[r])
    return out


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


# --------------------------------------------------------------------------------------------------
# Terms shared by the CasADi build and the NumPy check: ``mod`` is either generated module.

def _terms(mod: Any, x: Any, u: Any, p: Any, ddq: Any) -> dict[str, Any]:
    q, dq = x[0:2], x[2:4]
    pos, vel, height = mod.swing_foot(q, dq, p)
    F = mod.ground_reaction(q, dq, ddq, p)
    w, s = mod.velocities(q, dq, p)
    B3 = mod.coupling_coefficients(q, p)[2]
    return {"x_sw": pos[0], "vx_sw": vel[0], "vy_sw": vel[1], "h_sw": height[0], "Ft": F[0], "Fn": F[1],
            "coupling": s[0] * w[0] * B3[0][0, 0], "power": u * dq[0]}


@dataclass(frozen=True)
class Transcription:
    """The NLP of one problem structure (objective, preset, fixed or free step length), built once.

    Decision vector ``z = [T, X (31 x 4 at element boundaries and 90 collocation points), U, slacks]``;
    parameters ``P = [model parameters (7), v, D, clearance weights (91)]``.
    """

    objective: str
    preset: str
    fixed_length: bool
    solver: Any
    n_z: int
    lbz: Array
    ubz: Array
    lbg: Array
    ubg: Array
    index: dict[str, Any]
    g_names: list[str]
    build_time_s: float
    iterations: IterationCallback | None = None  # the iteration callback, where the solver was built with one
    hzd: int = 0  # Bezier degree of the virtual constraint inside the NLP (:mod:`.hzd_nlp`); 0: not HZD-consistent


def _window_start(lim: Mapping[str, float]) -> int:
    """Index of the first point of the final ``swing_window`` fraction of the step (element starts
    are the points ``3 k``)."""
    return int(round((1.0 - lim["swing_window"]) * ELEMENTS)) * DEGREE


def _points() -> int:
    return 1 + ELEMENTS * DEGREE


@lru_cache(maxsize=16)
def transcription(objective: str, preset: str = "spec", fixed_length: bool = False,
                  symbolic: str = "SX", watch: bool = False, hzd: int = 0) -> Transcription:
    """Build (once per structure) the collocation NLP and its IPOPT solver.

    ``symbolic="SX"`` (default) builds scalar expression graphs, which CasADi evaluates fastest;
    ``"MX"`` builds the same NLP on matrix expressions (the benchmark's baseline). ``watch=True``
    gives the solver an iteration callback (:attr:`Transcription.iterations`), for progress reports.
    ``hzd=M > 0`` adds the virtual constraint of degree ``M`` to the NLP (:mod:`.hzd_nlp`)."""
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r} (known: {', '.join(OBJECTIVES)})")
    t0 = time.perf_counter()
    lim = LIMITS[preset]
    npt = _points()
    n_par = len(_ca_model.PARAMETERS)
    sym: Any = {"SX": ca.SX, "MX": ca.MX}[symbolic]
    P = sym.sym("P", n_par + 2 + npt)
    p, v, D_fixed, W = P[:n_par], P[n_par], P[n_par + 1], P[n_par + 2:]
    T = sym.sym("T")
    X = sym.sym("X", 4, npt)
    U = sym.sym("U", 1, npt)
    uses_slack = objective in ("scot", "min-abs-coupling")
    peak = objective == "min-peak-torque"  # feasibility study: the smallest torque bound admitting a gait
    split = objective == "max-abs-coupling"  # c = c+ - c-, c+ c- = 0 (complementarity), maximise c+ + c-
    S = sym.sym("S", 1, npt if uses_slack else (1 if peak else 0)) if not split else sym.sym("S", 2, npt)
    A = sym.sym("A", hzd + 1 if hzd else 0)
    h = T / ELEMENTS

    g: list[Any] = []
    lbg: list[float] = []
    ubg: list[float] = []
    names: list[str] = []

    def add(name: str, expr: Any, lo: float, hi: float) -> None:
        g.append(expr)
        lbg.append(lo)
        ubg.append(hi)
        names.append(name)

    # accelerations and terms at every point
    xs, us, ps = sym.sym("x", 4), sym.sym("u"), sym.sym("p", n_par)
    qdd = ca.Function("qdd", [xs, us, ps], [_ca_model.forward_dynamics(xs[0:2], xs[2:4], us, ps)])
    acc = [qdd(X[:, i], U[0, i], p) for i in range(npt)]  # accelerations, built once per point
    terms_at = [_terms(_ca_model, X[:, i], U[0, i], p, acc[i]) for i in range(npt)]

    # 1. dynamics (collocation equations) and torque slew, element by element
    integral: dict[str, Any] = {"power_slack": 0, "u2": 0, "coupling": 0, "du2": 0}
    for k in range(ELEMENTS):
        idx = [k * DEGREE + j for j in range(DEGREE + 1)]  # element start (shared) + 3 Radau points
        for r in range(1, DEGREE + 1):
            xp = sum(C_MAT[j, r] * X[:, idx[j]] for j in range(DEGREE + 1))
            xi = X[:, idx[r]]
            ddq = acc[idx[r]]
            f = ca.vertcat(xi[2], xi[3], ddq[0], ddq[1])
            add("dynamics", (xp - h * f)[[1, 3]] if hzd else xp - h * f, 0.0, 0.0)  # HZD: (q2, dq2) only
            for name in ("power_slack", "u2", "coupling"):
                val = {"power_slack": S[0, idx[r]] if uses_slack else (S[0, idx[r]] + S[1, idx[r]] if split else 0),
                       "u2": U[0, idx[r]] ** 2,
                       "coupling": terms_at[idx[r]]["coupling"]}[name]
                integral[name] = integral[name] + h * QUAD[r] * val
        for r in range(DEGREE + 1):
            du = sum(C_MAT[j, r] * U[0, idx[j]] for j in range(DEGREE + 1))
            if r > 0:
                integral["du2"] = integral["du2"] + QUAD[r] * du**2 / h  # int (du/dt)^2 dt
            add("torque-slew", du - h * lim["slew"], -ca.inf, 0.0)
            add("torque-slew", du + h * lim["slew"], 0.0, ca.inf)

    # 2. path constraints at every point
    window_start = _window_start(lim)
    for i in range(npt):
        tm = terms_at[i]
        add("friction", tm["Ft"] - lim["friction"] * tm["Fn"], -ca.inf, 0.0)
        add("friction", tm["Ft"] + lim["friction"] * tm["Fn"], 0.0, ca.inf)
        add("normal-force", tm["Fn"], lim["fn_min"], ca.inf)
        if i >= window_start:
            add("swing-speed", tm["vx_sw"], -lim["swing_speed"], lim["swing_speed"])
        if i < npt - 1:
            add("swing-clearance", W[i] * tm["h_sw"], 0.0, ca.inf)
        if objective == "scot":
            add("slack", S[0, i] - tm["power"], 0.0, ca.inf)
            add("slack", S[0, i] + tm["power"], 0.0, ca.inf)
        elif objective == "min-abs-coupling":
            add("slack", S[0, i] - tm["coupling"], 0.0, ca.inf)
            add("slack", S[0, i] + tm["coupling"], 0.0, ca.inf)
        elif split:
            add("slack", S[0, i] - S[1, i] - tm["coupling"], 0.0, 0.0)
            add("complementarity", S[0, i] * S[1, i], -ca.inf, 0.0)
        elif peak:
            add("slack", S[0, 0] - U[0, i], 0.0, ca.inf)
            add("slack", S[0, 0] + U[0, i], 0.0, ca.inf)

    # 3. heel strike, impact and periodicity
    end = terms_at[-1]
    gamma = p[_ca_model.PARAMETERS.index("gamma")]
    D = end["x_sw"] / ca.cos(gamma)
    add("heel-strike", end["h_sw"], 0.0, 0.0)
    add("descending", end["vy_sw"] + end["vx_sw"] * ca.tan(gamma), -ca.inf, -MARGINS["descent"])
    q_plus, dq_plus, impulse, foot_vel = _ca_model.impact_map(X[0:2, -1], X[2:4, -1], p)
    add("impact-impulse", impulse[1], MARGINS["impulse"], ca.inf)
    add("trailing-foot-lifts", foot_vel[1], 0.0, ca.inf)
    add("periodicity", X[:, 0] - ca.vertcat(q_plus, dq_plus), 0.0, 0.0)
    add("step-length", D, lim["D_min"], lim["D_max"])
    add("speed", D - v * T, 0.0, 0.0)
    if fixed_length:
        add("fixed-step-length", D - D_fixed, 0.0, 0.0)
    if hzd:
        add_hzd_constraints(add, X, acc, A)

    # 4. objective
    weight = _ca_model.ground_reaction(X[0:2, 0], ca.DM.zeros(2), ca.DM.zeros(2), p)[1]  # M_tot g
    reg = REGULARIZER * integral["u2"]
    rate = 0.0 if objective == "min-impact-loss" else RATE_WEIGHT  # the loss alone: no term that changes it
    smooth = rate * integral["du2"] + (constraint_roughness(A) if hzd else 0)
    J = smooth + {"scot": integral["power_slack"] / (weight * D), "torque2": integral["u2"],
         "max-coupling": -integral["coupling"] + reg, "min-coupling": integral["coupling"] + reg,
         "min-abs-coupling": integral["power_slack"] + reg, "max-abs-coupling": -integral["power_slack"] + reg,
         "min-peak-torque": S[0, 0] if peak else 0,  # heel-strike loss per M_tot g D (a SCOT floor):
         "min-impact-loss": (_ca_model.energy(X[0:2, -1], X[2:4, -1], p)[0] - _ca_model.energy(
             X[0:2, 0], X[2:4, 0], p)[0]) / (weight * D)}[objective]

    z = ca.vertcat(T, ca.vec(X), ca.vec(U), ca.vec(S), A)
    sizes = [(g_.numel() if hasattr(g_, "numel") else 1) for g_ in g]
    g_names = [n for n, size in zip(names, sizes) for _ in range(size)]
    lbg_full = np.concatenate([np.full(size, lo) for lo, size in zip(lbg, sizes)])
    ubg_full = np.concatenate([np.full(size, hi) for hi, size in zip(ubg, sizes)])
    nlp = {"x": z, "p": P, "f": J, "g": ca.vertcat(*g)}
    opts: dict[str, Any] = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": 3000,
            "ipopt.tol": 1e-9, "ipopt.acceptable_tol": 1e-6, "ipopt.linear_solver": "mumps",
            "ipopt.mu_strategy": "adaptive"}
    iterations = IterationCallback("iterations_" + objective.replace("-", "_"), int(z.numel()), len(g_names)) \
        if watch else None
    if iterations is not None:
        opts["iteration_callback"] = iterations
    solver = ca.nlpsol("gait_" + objective.replace("-", "_") + ("_hzd" if hzd else ""), "ipopt", nlp, opts)
    n_z = int(z.numel())
    lbz = np.full(n_z, -np.inf)
    ubz = np.full(n_z, np.inf)
    index = {"T": 0, "X": 1, "U": 1 + 4 * npt, "S": 1 + 5 * npt, "A": n_z - int(A.numel()), "npt": npt}
    lbz[0], ubz[0] = lim["T_min"], lim["T_max"]
    Xlb = np.tile(np.array([-lim["q_max"], -lim["q_max"], -np.inf, MARGINS["dq2"]])[:, None], (1, npt))
    Xub = np.tile(np.array([lim["q_max"], lim["q_max"], np.inf, np.inf])[:, None], (1, npt))
    lbz[1:1 + 4 * npt] = Xlb.T.ravel()  # ca.vec is column-major: point by point
    ubz[1:1 + 4 * npt] = Xub.T.ravel()
    lbz[index["U"]:index["S"]] = -lim["torque"]
    ubz[index["U"]:index["S"]] = lim["torque"]
    if uses_slack or peak or split:
        lbz[index["S"]:index["A"]] = 0.0
    if peak:  # the torque bound is the objective, not a constraint
        lbz[index["U"]:index["S"]] = -1e3
        ubz[index["U"]:index["S"]] = 1e3
    return Transcription(objective, preset, fixed_length, solver, n_z, lbz, ubz, lbg_full, ubg_full, index,
                         g_names, time.perf_counter() - t0, iterations, hzd)


# --------------------------------------------------------------------------------------------------
# Initial guesses

def _times() -> Array:
    """Normalised times (0..1) of the points: element starts plus Radau points."""
    return np.concatenate([[0.0], *[(k + TAU[1:]) / ELEMENTS for k in range(ELEMENTS)]])


def _guess_swing(T: float, D: float, L: float, shape: str = "cosine") -> tuple[Array, Array]:
    """A symmetric swing with ``D = 2 L sin a``: ``q2`` linear from ``-a`` to ``a``, and ``q1`` from
    ``-2a`` to ``2a`` as ``-2a cos(pi s)`` (``shape="cosine"``) or ``2a (2 S(s) - 1)`` with the
    smoothstep ``S = 3 s^2 - 2 s^3`` (``"smoothstep"``), ``s = t / T``; zero torque."""
    a = math.asin(min(0.95, D / (2 * L)))
    s = _times()
    q2 = -a + 2 * a * s
    dq2 = np.full_like(s, 2 * a / T)
    if shape == "cosine":
        q1 = -2 * a * np.cos(np.pi * s)
        dq1 = 2 * a * np.pi / T * np.sin(np.pi * s)
    else:
        q1 = 2 * a * (2 * (3 * s**2 - 2 * s**3) - 1)
        dq1 = 2 * a * 2 * (6 * s - 6 * s**2) / T
    return np.vstack([q1, q2, dq1, dq2]), np.zeros(len(s))


def swing_guesses(speed: float, step_length: float | None, preset: str, L: float
                  ) -> list[tuple[str, float, Array, Array]]:
    """The heuristic initial guesses ``(label, T, X, U)``: four symmetric swings (cosine and
    smoothstep shapes; with ``D`` free at the periods 0.75, 0.6, 0.9 and 0.5 s)."""
    lim = LIMITS[preset]
    out: list[tuple[str, float, Array, Array]] = []
    for frac, shape in ((0.75, "cosine"), (0.6, "smoothstep"), (0.9, "cosine"), (0.5, "smoothstep")):
        T_g = step_length / speed if step_length is not None else frac
        D_g = step_length if step_length is not None else speed * T_g
        D_g = min(max(D_g, lim["D_min"]), lim["D_max"])
        label = f"symmetric {shape} swing (T = {T_g:.2f} s, D = {D_g:.2f} m)"
        if all(g[0] != label for g in out):
            out.append((label, T_g, *_guess_swing(T_g, D_g, L, shape)))
    return out


def initial_clearance_weights() -> Array:
    """The swing-clearance weights every solve starts from: 1 over the last 40 % of the step. A
    solve only ever adds points to them (:func:`_clearance_weights`, after an early heel strike)."""
    W = np.zeros(_points())
    W[_times() >= 0.6] = 1.0
    return W


def _guess_from_gait(gait: Gait, T: float) -> tuple[Array, Array]:
    tr = gait.trajectory
    s_old = tr["t"] / tr["t"][-1]
    s = _times()
    scale = tr["t"][-1] / T
    X = np.vstack([np.interp(s, s_old, tr["q1"]), np.interp(s, s_old, tr["q2"]),
                   np.interp(s, s_old, tr["dq1"]) * scale, np.interp(s, s_old, tr["dq2"]) * scale])
    return X, np.interp(s, s_old, tr["u"])


# --------------------------------------------------------------------------------------------------

def _alpha(tr: Transcription, z: Array) -> Array:
    """The Bezier coefficients of an HZD-consistent solution (empty otherwise)."""
    return np.asarray(z[tr.index["A"]:], dtype=float)


def _unpack(tr: Transcription, z: Array) -> tuple[float, Array, Array]:
    npt = tr.index["npt"]
    T = float(z[0])
    X = z[1:1 + 4 * npt].reshape(npt, 4).T
    U = z[tr.index["U"]:tr.index["U"] + npt]
    return T, X, U


def _pack(tr: Transcription, T: float, X: Array, U: Array, p: Array) -> Array:
    npt = tr.index["npt"]
    z = np.zeros(tr.n_z)
    z[0] = T
    z[1:1 + 4 * npt] = X.T.ravel()
    z[tr.index["U"]:tr.index["U"] + npt] = U
    S = slice(tr.index["S"], tr.index["A"])
    if tr.objective in ("scot", "min-abs-coupling"):
        z[S] = np.abs(U * X[2]) if tr.objective == "scot" else 0.1
    elif tr.objective == "max-abs-coupling":
        z[S] = 0.0
    elif tr.objective == "min-peak-torque":
        z[S] = max(float(np.max(np.abs(U))), 1.0)
    if tr.hzd:
        z[tr.index["A"]:] = alpha_guess(X, tr.hzd)
    return z


def dense_solution(T: float, X: Array, U: Array, per_element: int = 20) -> tuple[Array, Array, Array]:
    """The solution's polynomials sampled ``per_element`` times per element: ``(t, X (N, 4), u (N,))``."""
    tau = np.linspace(0.0, 1.0, per_element + 1)[:-1]
    Bm = _basis(tau)
    ts, xs, us = [], [], []
    for k in range(ELEMENTS):
        idx = [k * DEGREE + j for j in range(DEGREE + 1)]
        ts.append((k + tau) * T / ELEMENTS)
        xs.append(Bm @ X[:, idx].T)
        us.append(Bm @ U[idx])
    ts.append(np.array([T]))
    xs.append(X[:, -1][None, :])
    us.append(np.array([U[-1]]))
    return np.concatenate(ts), np.vstack(xs), np.concatenate(us)


def check_solution(tr: Transcription, T: float, X: Array, U: Array, p: Array, v: float,
                   D_fixed: float | None, W: Array) -> tuple[float, dict[str, float], list[str]]:
    """Recompute, in NumPy, the collocation defects (HZD-consistent: of (q2, dq2), the rows imposed) and every
    named constraint at the solution.

    Returns ``(max_defect, violations, active)``: ``violations[name]`` is the largest violation
    (0 when satisfied), ``active`` the constraints within 1e-6 of a bound.
    """
    lim = LIMITS[tr.preset]
    mod = _np_model
    npt = tr.index["npt"]
    h = T / ELEMENTS
    ddq = np.array([mod.forward_dynamics(X[:2, i], X[2:, i], np.array([U[i]]), p) for i in range(npt)]).T
    defect = 0.0
    for k in range(ELEMENTS):
        idx = [k * DEGREE + j for j in range(DEGREE + 1)]
        for r in range(1, DEGREE + 1):
            xp = X[:, idx] @ C_MAT[:, r]
            f = np.concatenate([X[2:, idx[r]], ddq[:, idx[r]]])
            defect = max(defect, float(np.max(np.abs((xp / h - f)[[1, 3] if tr.hzd else slice(None)]))))
    terms = [_terms(mod, X[:, i], U[i], p, ddq[:, i]) for i in range(npt)]
    viol: dict[str, float] = {}
    near: set[str] = set()

    def upper(name: str, value: float, bound: float, scale: float = 1.0) -> None:
        """Record ``value <= bound``."""
        viol[name] = max(viol.get(name, 0.0), max(0.0, (value - bound) / scale))
        if value > bound - 1e-6 * max(1.0, abs(bound)):
            near.add(name)

    for i in range(npt):
        tm = terms[i]
        upper("q-bounds", abs(X[0, i]), lim["q_max"])
        upper("q-bounds", abs(X[1, i]), lim["q_max"])
        upper("dq2-positive", -X[3, i], -MARGINS["dq2"])
        if tr.objective != "min-peak-torque":
            upper("torque", abs(U[i]), lim["torque"])
        upper("friction", abs(float(tm["Ft"])) - lim["friction"] * float(tm["Fn"]), 0.0)
        upper("normal-force", -float(tm["Fn"]), -lim["fn_min"])
        if i >= _window_start(lim):
            upper("swing-speed", abs(float(tm["vx_sw"])), lim["swing_speed"])
        if i < npt - 1 and W[i] > 0:
            upper("swing-clearance", -float(tm["h_sw"]), 0.0)
    for k in range(ELEMENTS):
        idx = [k * DEGREE + j for j in range(DEGREE + 1)]
        for r in range(DEGREE + 1):
            upper("torque-slew", abs(float(U[idx] @ C_MAT[:, r])) / h, lim["slew"], lim["slew"])
    gamma = float(p[_np_model.PARAMETERS.index("gamma")])
    end = terms[-1]
    D = float(end["x_sw"]) / math.cos(gamma)
    upper("heel-strike", abs(float(end["h_sw"])), 0.0)
    upper("descending", float(end["vy_sw"]) + float(end["vx_sw"]) * math.tan(gamma), -MARGINS["descent"])
    q_plus, dq_plus, impulse, foot_vel = mod.impact_map(X[:2, -1], X[2:, -1], p)
    upper("impact-impulse", -float(impulse[1]), -MARGINS["impulse"])
    upper("trailing-foot-lifts", -float(foot_vel[1]), 0.0)
    upper("periodicity", float(np.max(np.abs(X[:, 0] - np.concatenate([q_plus, dq_plus])))), 0.0)
    upper("step-length", D, lim["D_max"])
    upper("step-length", -D, -lim["D_min"])
    upper("step-period", T, lim["T_max"])
    upper("step-period", -T, -lim["T_min"])
    upper("speed", abs(D - v * T), 0.0)
    if D_fixed is not None:
        upper("fixed-step-length", abs(D - D_fixed), 0.0)
    equalities = {"heel-strike", "periodicity", "speed", "fixed-step-length"}
    active = sorted(n for n in near if n not in equalities)
    return defect, viol, active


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
    T, X, U = _unpack(tr, z)
    defect, viol, active = check_solution(tr, T, X, U, p, speed, D_fixed, W)
    if tr.hzd:  # the accelerations at the points, as check_solution computes them
        ddq = np.array([_np_model.forward_dynamics(X[:2, i], X[2:, i], np.array([U[i]]), p) for i in range(X.shape[1])])
        viol.update(hzd_violations(X, ddq.T, _alpha(tr, z)))
    return CheckedSolve(z, T, X, U, str(stats.get("return_status", "unknown")), bool(stats.get("success", False)),
                        int(stats.get("iter_count", 0)), elapsed, float(sol["f"]), defect, viol, active)


def _early_strike(T: float, X: Array, U: Array, p: Array) -> float | None:
    """The earliest normalised time at which the swing foot, ahead of the stance foot, comes down to
    the ground before ``T`` on the dense solution (the simulator's guard would fire there), or None."""
    from .hybrid import AHEAD_MARGIN

    t, Xd, _ = dense_solution(T, X, U, per_element=10)
    feet = [_np_model.swing_foot(x[:2], x[2:], p) for x in Xd]
    h = np.array([height[0] for _pos, _vel, height in feet])
    xs = np.array([pos[0] for pos, _vel, _height in feet])
    for i in range(1, len(t) - 1):
        if h[i - 1] > 0 and h[i] <= 0 and xs[i] > AHEAD_MARGIN and t[i] < T * (1 - 1e-3):
            return float(t[i] / T)
    return None


def _clearance_weights(X: Array, p: Array) -> Array:
    """1 at the points after the swing foot, ahead of the stance foot, first rises above the ground."""
    from .hybrid import AHEAD_MARGIN

    W = np.zeros(_points())
    above = False
    for i in range(_points() - 1):
        pos, _vel, height = _np_model.swing_foot(X[:2, i], X[2:, i], p)
        if pos[0] > AHEAD_MARGIN and height[0] > 0:
            above = True
        W[i] = 1.0 if above else 0.0
    return W


def optimize_gait(*, speed: float, step_length: float | None = None, objective: str = "scot",
                  params: Mapping[str, float] | None = None, warm_start: Gait | OptimizeResult | None = None,
                  preset: str = "spec", name: str | None = None, max_attempts: int = 4,
                  screen: bool = False, progress: Progress | None = None, hzd: bool = False) -> OptimizeResult:
    """Optimise one step of the two-link biped at ``speed`` (and ``step_length`` if given).

    Tries the warm start first (if any), then heuristic guesses, until one converges to a point
    that passes the NumPy re-check of every constraint (violations below 1e-6) and walks without an
    early heel strike. A failed or infeasible solve is returned with ``success=False``, the reason
    and the attempts made; it never carries a gait.

    ``screen=True`` (grid studies) first solves the feasibility problem ``min-peak-torque`` at the
    same speed and step length (one fast solve). If it finds no gait at any torque, or its smallest
    peak torque exceeds the preset's limit, the point is reported infeasible with that evidence
    (status ``screened-infeasible``; the peak-torque problem is non-convex, so this is evidence from a
    local optimum, said so in the message) without the slower attempts of the full objective;
    otherwise its solution is the first initial guess of the full solve.

    ``progress`` (:data:`Progress`) follows the attempts and IPOPT's iterations (the solver is then
    built with an iteration callback, a separate cached build).

    ``hzd=True`` solves for the virtual constraint too (:mod:`.hzd_nlp`, degree :data:`HZD_DEGREE`):
    the gait carries the solved constraint instead of one fitted afterwards, so that the HZD
    controller walks the optimiser's trajectory (the built-in gaits are solved this way).
    """
    check_request(speed, step_length, preset)
    if objective not in OBJECTIVES:
        raise InfeasibleRequest(f"unknown objective {objective!r} (known: {', '.join(OBJECTIVES)})")
    model = load_model("two-link")
    try:
        p = model.parameters(params)
    except ModelError as exc:
        raise InfeasibleRequest(str(exc)) from None
    tr = transcription(objective, preset, step_length is not None, watch=progress is not None,
                       hzd=HZD_DEGREE if hzd else 0)
    L = float(p[0])
    guesses: list[tuple[str, float, Array, Array]] = []
    if isinstance(warm_start, OptimizeResult):
        warm_start = warm_start.gait
    if screen and objective != "min-peak-torque":
        screened = optimize_gait(speed=speed, step_length=step_length, objective="min-peak-torque", params=params,
                                 warm_start=warm_start, preset=preset, max_attempts=2, hzd=hzd)
        limit = LIMITS[preset]["torque"]
        peak = (float(np.max(np.abs(screened.gait.extra["collocation"]["U"])))
                if screened.success and screened.gait is not None else math.inf)
        if peak > limit * (1 + 1e-6):
            where = f"{speed:g} m/s" + (f" and {step_length:g} m" if step_length is not None else "")
            why = (f"the smallest peak torque found is {peak:.2f} N m, above the {limit:g} N m limit"
                   if math.isfinite(peak) else "no gait was found even without a torque limit")
            return OptimizeResult.failed(
                "screened-infeasible", f"no gait at {where} under the {preset!r} constraints: {why} (feasibility "
                "screen; a local optimum, so evidence, not proof)", screened.iterations, screened.solve_time_s,
                speed, step_length, objective, preset,
                [{"screen": "min-peak-torque", "peak_torque": peak if math.isfinite(peak) else None},
                 *screened.attempts], active=screened.active)
        assert screened.gait is not None
        T_s = screened.gait.figures["step_period"]
        guesses.append(("feasibility screen (min-peak-torque)", T_s, *_guess_from_gait(screened.gait, T_s)))
    if warm_start is not None:
        T_w = (step_length or warm_start.figures["step_length"]) / speed
        T_w = min(max(T_w, LIMITS[preset]["T_min"]), LIMITS[preset]["T_max"])
        guesses.append(("warm start from " + warm_start.name, T_w, *_guess_from_gait(warm_start, T_w)))
    for guess in swing_guesses(speed, step_length, preset, L):
        if all(g[0] != guess[0] for g in guesses):
            guesses.append(guess)
    if warm_start is None:  # the nearest shipped gait, rescaled, as a last resort
        from .gait import builtin_gaits, load_gait

        for ref_name in [n for n in builtin_gaits() if n.startswith("scot-")][:1]:
            ref = load_gait(ref_name)
            T_r = (step_length or ref.figures["step_length"]) / speed
            T_r = min(max(T_r, LIMITS[preset]["T_min"]), LIMITS[preset]["T_max"])
            guesses.append((f"built-in gait {ref_name}, rescaled", T_r, *_guess_from_gait(ref, T_r)))
    attempts: list[dict[str, Any]] = []
    total_time = 0.0
    total_iter = 0
    best: tuple[str, Array, dict[str, Any]] | None = None
    for k, (label, T0, X0, U0) in enumerate(guesses[:max_attempts]):
        W = initial_clearance_weights()
        z0 = _pack(tr, T0, X0, U0, p)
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
            early = _early_strike(r.T, r.X, r.U, p) if r.worst < 1e-6 else None
            if early is not None:
                attempt["early_heel_strike_at"] = early
            attempts.append(attempt)
            if early is not None:  # enforce clearance from where the foot first rises ahead, and re-solve
                W = np.maximum(W, _clearance_weights(r.X, p))
                z0 = r.z
                continue
            break
        if r.success and r.worst < 1e-6 and early is None:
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
    T, X, U = _unpack(tr, z)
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
    objective_info = {"name": objective, "regularizer": REGULARIZER if "coupling" in objective else 0.0,
                      "torque_rate_weight": RATE_WEIGHT,
                      **({"constraint_smoothing": HZD_SMOOTHING} if tr.hzd else {}),
                      "coupling": "signed" if objective in ("max-coupling", "min-coupling") else
                      ("absolute" if objective in ("min-abs-coupling", "max-abs-coupling") else None),
                      "optimiser_value": info["objective"],
                      "note": "the optimiser's value uses the slacks and the Radau quadrature; the figures are "
                              "recomputed from the solution's polynomials"}
    constraints = {"preset": preset, **LIMITS[preset], "margins": MARGINS, "speed": speed,
                   "step_length": step_length}
    gait_name = name or f"{objective}-{speed:g}" + (f"-{step_length:g}" if step_length is not None else "")
    if preset != "spec" and preset not in gait_name:  # a relaxed preset is named wherever its results appear
        gait_name += f"-{preset}"
    vc = hzd_constraint(X, _alpha(tr, z)) if tr.hzd else None
    gait = gait_from_trajectory(gait_name, "two-link", dict(zip(model.parameter_names, map(float, p))), t, Xd, ud,
                                objective=objective_info, constraints=constraints, solver=solver_report,
                                extra={"collocation": {"T": T, "X": X.T.tolist(), "U": U.tolist()}}, constraint=vc)
    f = gait.figures
    return OptimizeResult(True, info["status"], "solved", gait, total_iter, total_time, info["defect"], info["viol"],
                          info["active"], speed, f["step_length"], f["step_period"], f["scot"], f["j_coup"], label,
                          objective, preset, attempts)
