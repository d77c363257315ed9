"""The gait NLP by direct collocation (docs/methods.md#gait-optimisation), built with CasADi for IPOPT.

One step of single support from just after an impact (``t = 0``) to just before the next
(``t = T``), periodic through the impact map: ``x(0) = Delta(x(T))``. The dynamics
``M(q) ddq + C dq + G = B u`` hold at every collocation point of :mod:`.collocation`; the
constraints are the rows of :data:`.constraints.TABLE`, the objective one of
:data:`.objectives.OBJECTIVE_REGISTRY`. The symbolic dynamics are the generated CasADi module
(``explorer/generated/two_link_casadi.py``): the same expressions as the NumPy code that re-checks
a solution (:func:`check_solution`).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

import explorer.generated.two_link as _np_model
import explorer.generated.two_link_casadi as _ca_model

from ..iterations import IterationCallback
from .assembly import BuiltNLP, ConstraintRows, ipopt_options
from .collocation import C_MAT, DEGREE, ELEMENTS, QUAD, element_points, points
from .constraints import TABLE, Context, add_rows, recheck, terms, variable_bounds
from .hzd import alpha_guess, constraint_roughness
from .objectives import Objective, Slack, objective
from .presets import LIMITS

__all__ = ["Transcription", "transcription", "pack", "unpack", "alpha", "check_solution", "nlp_violations"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Transcription(BuiltNLP):
    """The two-link's NLP of one problem structure (objective, preset, fixed or free step length), built once.

    Decision vector ``z = [T, X (31 x 4 at element boundaries and 90 collocation points), U, slacks]``;
    parameters ``P = [model parameters (7), v, D, clearance weights (91)]``.
    """

    fixed_length: bool = False
    iterations: IterationCallback | None = None  # the iteration callback, where the solver was built with one

    @property
    def spec(self) -> Objective:
        return objective(self.objective)


def _slack_shape(obj: Objective, npt: int) -> tuple[int, int]:
    return {Slack.NONE: (1, 0), Slack.POWER: (1, npt), Slack.ABS_COUPLING: (1, npt), Slack.SPLIT: (2, npt),
            Slack.PEAK: (1, 1)}[obj.slack]


def _slack_rows(obj: Objective, S: Any, U: Any, tm: Mapping[str, Any], i: int) -> list[tuple[str, Any, float, float]]:
    """The rows that tie an objective's slack variables to the solution at point ``i``."""
    if obj.slack in (Slack.POWER, Slack.ABS_COUPLING):
        c = tm["power"] if obj.slack is Slack.POWER else tm["coupling"]
        return [("slack", S[0, i] - c, 0.0, ca.inf), ("slack", S[0, i] + c, 0.0, ca.inf)]
    if obj.slack is Slack.SPLIT:
        return [("slack", S[0, i] - S[1, i] - tm["coupling"], 0.0, 0.0),
                ("complementarity", S[0, i] * S[1, i], -ca.inf, 0.0)]
    if obj.slack is Slack.PEAK:
        return [("slack", S[0, 0] - U[0, i], 0.0, ca.inf), ("slack", S[0, 0] + U[0, i], 0.0, ca.inf)]
    return []


@lru_cache(maxsize=16)
def transcription(objective_name: str, preset: str = "spec", fixed_length: bool = False,
                  symbolic: str = "SX", watch: bool = False, hzd: int = 0,
                  expect_infeasible: bool = False) -> Transcription:
    """Build (once per structure) the collocation NLP and its IPOPT solver.

    ``symbolic="SX"`` (default) builds scalar expression graphs, which CasADi evaluates fastest;
    ``"MX"`` builds the same NLP on matrix expressions (the benchmark's baseline). ``watch=True``
    gives the solver an iteration callback (:attr:`Transcription.iterations`), for progress reports.
    ``hzd=M > 0`` adds the virtual constraint of degree ``M`` to the NLP (:mod:`.hzd`).
    ``expect_infeasible=True`` turns on IPOPT's ``expect_infeasible_problem`` heuristic (it enters the
    restoration phase early when the constraint violation stalls), for problems that are often
    infeasible: the grid's per-point screen. A solve that converges without the heuristic firing
    takes the same iterates."""
    obj = objective(objective_name)
    t0 = time.perf_counter()
    lim = LIMITS[preset]
    npt = points()
    n_par = len(_ca_model.PARAMETERS)
    sym: Any = {"SX": ca.SX, "MX": ca.MX}[symbolic]
    P = sym.sym("P", n_par + 2 + npt)
    p, v, D_fixed, W = P[:n_par], P[n_par], P[n_par + 1], P[n_par + 2:]
    T = sym.sym("T")
    X = sym.sym("X", 4, npt)
    U = sym.sym("U", 1, npt)
    S = sym.sym("S", *_slack_shape(obj, npt))
    A = sym.sym("A", hzd + 1 if hzd else 0)

    rows = ConstraintRows()
    add = rows.add

    # accelerations and terms at every point
    xs, us, ps = sym.sym("x", 4), sym.sym("u"), sym.sym("p", n_par)
    qdd = ca.Function("qdd", [xs, us, ps], [_ca_model.forward_dynamics(xs[0:2], xs[2:4], us, ps)])
    acc = [qdd(X[:, i], U[0, i], p) for i in range(npt)]  # accelerations, built once per point
    terms_at = [terms(_ca_model, X[:, i], U[0, i], p, acc[i]) for i in range(npt)]
    ctx = Context(False, X, U[0, :], T, terms_at, p, v, D_fixed if fixed_length else None, W, lim, _ca_model, obj,
                  acc, A if hzd else None)
    table = [c for c in TABLE if c.holds(obj, hzd > 0) and c.variable is None]
    h = ctx.h

    # 1. dynamics (collocation equations) and the element constraints (torque slew), element by element
    slack_integrand = obj.slack in (Slack.POWER, Slack.ABS_COUPLING, Slack.SPLIT)
    integral: dict[str, Any] = {"power_slack": 0, "u2": 0, "coupling": 0, "du2": 0}
    for k in range(ELEMENTS):
        idx = element_points(k)  # element start (shared) + 3 Radau points
        for r in range(1, DEGREE + 1):
            xp = sum(C_MAT[j, r] * X[:, idx[j]] for j in range(DEGREE + 1))
            xi = X[:, idx[r]]
            ddq = acc[idx[r]]
            f = ca.vertcat(xi[2], xi[3], ddq[0], ddq[1])
            add("dynamics", (xp - h * f)[[1, 3]] if hzd else xp - h * f, 0.0, 0.0)  # HZD: (q2, dq2) only
            sl = (S[0, idx[r]] + S[1, idx[r]] if obj.slack is Slack.SPLIT else S[0, idx[r]]) if slack_integrand else 0
            integral["power_slack"] = integral["power_slack"] + h * QUAD[r] * sl
            integral["u2"] = integral["u2"] + h * QUAD[r] * U[0, idx[r]] ** 2
            integral["coupling"] = integral["coupling"] + h * QUAD[r] * terms_at[idx[r]]["coupling"]
        for r in range(1, DEGREE + 1):
            integral["du2"] = integral["du2"] + QUAD[r] * ctx.du(k, r) ** 2 / h  # int (du/dt)^2 dt
        add_rows(add, ctx, table, "element", k)

    # 2. path constraints and the objective's slack rows at every point
    for i in range(npt):
        add_rows(add, ctx, table, "point", i)
        for row in _slack_rows(obj, S, U, terms_at[i], i):
            add(*row)

    # 3. heel strike, impact and periodicity (HZD-consistent: the phase span)
    add_rows(add, ctx, table, "end", -1)

    # 4. objective
    weight = _ca_model.ground_reaction(X[0:2, 0], ca.DM.zeros(2), ca.DM.zeros(2), p)[1]  # M_tot g
    D = ctx.step_length()
    reg = obj.regularizer * integral["u2"]
    smooth = obj.rate_weight * integral["du2"] + (constraint_roughness(A) if hzd else 0)
    cost = {"scot": lambda: integral["power_slack"] / (weight * D), "torque2": lambda: integral["u2"],
            "max-coupling": lambda: -integral["coupling"] + reg, "min-coupling": lambda: integral["coupling"] + reg,
            "min-abs-coupling": lambda: integral["power_slack"] + reg,
            "max-abs-coupling": lambda: -integral["power_slack"] + reg,
            "min-peak-torque": lambda: S[0, 0],
            "min-impact-loss": lambda: (_ca_model.energy(X[0:2, -1], X[2:4, -1], p)[0] - _ca_model.energy(
                X[0:2, 0], X[2:4, 0], p)[0]) / (weight * D)}[obj.name]
    J = smooth + cost()

    z = ca.vertcat(T, ca.vec(X), ca.vec(U), ca.vec(S), A)
    g, lbg_full, ubg_full, g_names = rows.assemble()
    nlp = {"x": z, "p": P, "f": J, "g": g}
    opts = ipopt_options(3000)
    iterations = IterationCallback("iterations_" + obj.name.replace("-", "_"), int(z.numel()), len(g_names)) \
        if watch else None
    if iterations is not None:
        opts["iteration_callback"] = iterations
    if expect_infeasible:
        opts["ipopt.expect_infeasible_problem"] = "yes"
    solver = ca.nlpsol("gait_" + obj.name.replace("-", "_") + ("_hzd" if hzd else ""), "ipopt", nlp, opts)
    n_z = int(z.numel())
    index = {"T": 0, "X": 1, "U": 1 + 4 * npt, "S": 1 + 5 * npt, "A": n_z - int(A.numel()), "npt": npt}
    lbz, ubz, z_names = _variable_bounds(obj, lim, n_z, index)
    return Transcription(objective=obj.name, preset=preset, hzd=hzd, solver=solver, n_z=n_z, lbz=lbz, ubz=ubz,
                         lbg=lbg_full, ubg=ubg_full, index=index, g_names=g_names, z_names=tuple(z_names),
                         build_time_s=time.perf_counter() - t0, fixed_length=fixed_length, iterations=iterations)


def _variable_bounds(obj: Objective, lim: Mapping[str, float], n_z: int,
                     index: dict[str, Any]) -> tuple[Array, Array, list[str]]:
    """The decision variables' bounds and the constraint each bound is: the table's variable bounds, the
    slacks' signs, and the peak-torque problem's wide torque box (its torque bound is the objective)."""
    lbz, ubz, names = variable_bounds(TABLE, lim, index, n_z, {"X": 4, "U": 1}, lambda c: c.applies(obj))
    u = slice(index["U"], index["S"])
    free = np.array([not name for name in names[u]], dtype=bool)
    lbz[u][free], ubz[u][free] = -1e3, 1e3  # the torque without its bound (the peak-torque problem)
    if obj.slack is not Slack.NONE:
        lbz[index["S"]:index["A"]] = 0.0
    return lbz, ubz, names


def nlp_violations(tr: Transcription, z: Array, P: Array) -> dict[str, float]:
    """The NLP's own view of a point ``z`` (parameters ``P``): per constraint name, the largest amount by
    which its rows (``g`` against ``lbg, ubg``) or its variable bounds are exceeded, unscaled. A second
    code path beside :func:`check_solution`, which re-evaluates the same table in NumPy."""
    g = np.array(tr.solver.get_function("nlp_g")(z, P)).ravel()
    out: dict[str, float] = {}
    for names, val, lo, hi in ((tr.g_names, g, tr.lbg, tr.ubg), (tr.z_names, z, tr.lbz, tr.ubz)):
        excess = np.maximum(np.maximum(lo - val, val - hi), 0.0)
        for name, e in zip(names, excess):
            if name:
                out[name] = max(out.get(name, 0.0), float(e))
    return out


# --------------------------------------------------------------------------------------------------

def alpha(tr: Transcription, z: Array) -> Array:
    """The Bezier coefficients of an HZD-consistent solution (empty otherwise)."""
    return np.asarray(z[tr.index["A"]:], dtype=float)


def unpack(tr: Transcription, z: Array) -> tuple[float, Array, Array]:
    """``(T, X (4 x points), U)`` of a decision vector."""
    npt = tr.index["npt"]
    T = float(z[0])
    X = z[1:1 + 4 * npt].reshape(npt, 4).T
    U = z[tr.index["U"]:tr.index["U"] + npt]
    return T, X, U


def pack(tr: Transcription, T: float, X: Array, U: Array, p: Array) -> Array:
    """A decision vector from a trajectory at the points, with slacks (and Bezier coefficients) to match."""
    npt = tr.index["npt"]
    z = np.zeros(tr.n_z)
    z[0] = T
    z[1:1 + 4 * npt] = X.T.ravel()
    z[tr.index["U"]:tr.index["U"] + npt] = U
    S = slice(tr.index["S"], tr.index["A"])
    slack = tr.spec.slack
    if slack is Slack.POWER:
        z[S] = np.abs(U * X[2])
    elif slack is Slack.ABS_COUPLING:
        z[S] = 0.1
    elif slack is Slack.SPLIT:
        z[S] = 0.0
    elif slack is Slack.PEAK:
        z[S] = max(float(np.max(np.abs(U))), 1.0)
    if tr.hzd:
        z[tr.index["A"]:] = alpha_guess(X, tr.hzd)
    return z


def check_solution(tr: Transcription, T: float, X: Array, U: Array, p: Array, v: float,
                   D_fixed: float | None, W: Array, limits: Mapping[str, float] | None = None,
                   z: Array | None = None) -> tuple[float, dict[str, float], list[str]]:
    """Recompute, in NumPy, the collocation defects (HZD-consistent: of (q2, dq2), the rows imposed) and every
    constraint of :data:`.constraints.TABLE` at the solution (with ``limits``, against those instead of the
    preset's; with ``z`` of an HZD-consistent transcription, its virtual constraint too).

    Returns ``(max_defect, violations, active)``: ``violations[name]`` is the largest violation
    (0 when satisfied), ``active`` the constraints within 1e-6 of a bound.
    """
    lim = LIMITS[tr.preset] if limits is None else limits
    mod = _np_model
    npt = tr.index["npt"]
    h = T / ELEMENTS
    ddq = np.array([mod.forward_dynamics(X[:2, i], X[2:, i], np.array([U[i]]), p) for i in range(npt)]).T
    defect = 0.0
    for k in range(ELEMENTS):
        idx = element_points(k)
        for r in range(1, DEGREE + 1):
            xp = X[:, idx] @ C_MAT[:, r]
            f = np.concatenate([X[2:, idx[r]], ddq[:, idx[r]]])
            defect = max(defect, float(np.max(np.abs((xp / h - f)[[1, 3] if tr.hzd else slice(None)]))))
    terms_at = [terms(mod, X[:, i], U[i], p, ddq[:, i]) for i in range(npt)]
    ctx = Context(True, X, U, T, terms_at, p, v, D_fixed, W, lim, mod, tr.spec, list(ddq.T),
                  alpha(tr, z) if tr.hzd and z is not None else None)
    viol, active = recheck(ctx)
    return defect, viol, active

