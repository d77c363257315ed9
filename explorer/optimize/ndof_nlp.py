"""The gait NLP of the n-DOF models with one degree of underactuation (``three-link``, ``five-link``), by
the two-link's collocation scheme (:mod:`.collocation`: 30 elements, degree-3 Lagrange polynomials,
Radau IIA points), built with CasADi for IPOPT (docs/methods.md#gait-optimisation-of-the-n-dof-models).

Decision vector ``z = [T, X (2n x points), U (m x points), S (slacks: m x points for SCOT, 1 x points for
min-abs-coupling), Q, W, A (m x (M+1))]``,
parameters ``P = [model parameters, v]``. The constraints are the rows of
:func:`.ndof_constraints.ndof_table` (the two-link's :class:`.constraints.Constraint` type, written over a
:class:`.constraints.Context` whose ``X`` is ``2n x points`` and ``U`` ``m x points``): the collocation
equations, the path and end constraints, the HZD-consistent rows and, as variable bounds, the period, joint and
torque ranges; the NLP adds each stage's rows (elements, points, the end; the HZD-consistent ones last), the same
rows re-check a solution in NumPy (:func:`recheck_ndof`), and under narrowed limits (a fixed step length) re-bound
the NLP (:meth:`NTranscription.bounds`) and re-check it (``recheck_ndof(limits=)``). Besides the table: the
equations of motion of the implicit form at the points and the slacks' rows.

HZD-consistent (``hzd = M > 0``, the default of the built-in gaits): the Bezier coefficients ``A`` of
every actuated coordinate in the normalised phase ``tau = (theta - theta(0)) / (theta(T) - theta(0))``,
``theta = phase . q``, are decision variables; ``y = q_a - h_d(tau)``, ``dy`` and ``ddy`` vanish at every
point (``dy`` at ``t = 0`` and ``T``: impact invariance), the collocation equations hold for the
unactuated pair only, and the phase advances (``dtheta >= 1e-3 rad/s`` at every point and, on the rate's
polynomial, halfway between consecutive points: ``phase-rate-between``). Between the points the re-check also
recomputes the unactuated dynamics (:func:`defects_between`); for a model with ``between_tol > 0`` (the five-link)
the NLP bounds that residual itself: the table's ``midpoint`` rows (``dynamics-between`` and the rows with it,
:func:`.ndof_constraints.midpoint_state`), over the midpoint torques, and implicit accelerations, as decision
variables ``W`` between ``Q`` and ``A``; the re-check evaluates the same rows with the closed loop's torques there.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from .assembly import BuiltNLP, ConstraintRows, ipopt_options, numel
from .collocation import C_MAT, DEGREE, ELEMENTS, MIDPOINTS, QUAD, basis, basis_derivative, element_points, points
from .constraints import Constraint, Context, add_rows, check_rows, variable_bounds
from .hzd import constraint_roughness
from .ndof_constraints import collocation_residual, eom_function, hzd_outputs, midpoint_state, ndof_table
from .ndof_models import ModelSpec, model_spec
from .objectives import Objective, objective

__all__ = ["NDOF_OBJECTIVES", "NDOF_HZD_DEGREE", "NDOF_LINEAR_SOLVER", "NTranscription", "ndof_transcription",
           "ndof_table", "point_terms", "unpack_ndof", "recheck_ndof", "defects_between", "normal_force_between",
           "hzd_outputs", "slack_rows", "objective_value", "recompute_objective"]

Array = NDArray[np.float64]

NDOF_OBJECTIVES = ("scot", "torque2", "max-coupling", "min-coupling", "min-abs-coupling")
NDOF_HZD_DEGREE = 6  # Bezier degree of each h_d,i
NDOF_LINEAR_SOLVER = (("ipopt.mumps_permuting_scaling", 0), ("ipopt.mumps_scaling", 0))
"""MUMPS without its scalings of the KKT matrix, the n-DOF NLPs' default (``options`` of :func:`ndof_transcription`
override it; IPOPT's own defaults are 7 and 77): the five-link's factorisations cost about half as much. Over four
starts of its HZD SCOT solve (``benchmarks/optimize.py --models-only --starts 3``) the iterations moved between 47
and 101 with it and ``cse`` as between 59 and 115 without, the objective within 1e-9 (docs/performance.md)."""


def point_terms(mod: Any, spec: ModelSpec, x: Any, u: Any, p: Any, ddq: Any, coupling: bool) -> dict[str, Any]:
    """The quantities the rows and objectives use at one point (``mod``: either generated module).

    ``coupling = s * sum_p w_p B3[0][p, 0]`` (the one unactuated direction ``r = b = 0``);
    ``power_j = u_j dq_a,j``."""
    n = spec.n
    q, dq = x[0:n], x[n:2 * n]
    pos, vel, height = mod.swing_foot(q, dq, p)
    F = mod.ground_reaction(q, dq, ddq, p)
    out = {"x_sw": pos[0], "vx_sw": vel[0], "vy_sw": vel[1], "h_sw": height[0], "Ft": F[0], "Fn": F[1],
           "dtheta": sum(c * dq[i] for i, c in enumerate(spec.phase) if c),
           "power": [u[j] * dq[a] for j, a in enumerate(spec.actuated)]}
    if coupling:
        w, s = mod.velocities(q, dq, p)
        B3 = mod.coupling_coefficients(q, p)[2][0]
        out["coupling"] = s[0] * sum(w[j] * B3[j, 0] for j in range(spec.m))
    return out


def slack_rows(name: str, m: int) -> int:
    """Rows of the slack block ``S`` (one column per point): ``m`` for ``scot`` (``sigma_j >= +-u_j dq_a,j``), one
    for ``min-abs-coupling`` (``sigma >= +-c``), none otherwise."""
    return {"scot": m, "min-abs-coupling": 1}.get(name, 0)


def objective_value(name: str, T: Any, U: Any, A: Any, terms_at: list[dict[str, Any]], slack: list[Any] | None,
                    weight: Any, m: int) -> Any:
    """The NLP's objective (symbolic or numeric): the objective's integral by the Radau quadrature of the points,
    plus the torque-rate term, the constraints' roughness (HZD-consistent) and, for the coupling objectives,
    ``REGULARIZER * int |u|^2 dt``. ``slack[i]``: the sum of the slacks at point ``i`` (the NLP's ``S`` column,
    or in NumPy the values they take at an optimum: ``sum_j |u_j dq_a,j|``, ``|c|``)."""
    obj = objective(name)
    h = T / ELEMENTS
    integral: dict[str, Any] = {"slack": 0, "u2": 0, "coupling": 0, "du2": 0}
    for k in range(ELEMENTS):
        idx = element_points(k)
        for r in range(1, DEGREE + 1):
            w, i = h * QUAD[r], idx[r]
            if slack is not None:
                integral["slack"] += w * slack[i]
            integral["u2"] += w * sum(U[j, i] ** 2 for j in range(m))
            if obj.coupling is not None:
                integral["coupling"] += w * terms_at[i]["coupling"]
            du = [sum(C_MAT[jj, r] * U[j, idx[jj]] for jj in range(DEGREE + 1)) for j in range(m)]
            integral["du2"] += QUAD[r] * sum(d**2 for d in du) / h
    reg = obj.regularizer * integral["u2"]
    smooth = obj.rate_weight * integral["du2"]
    if A.shape[1]:
        smooth += sum(constraint_roughness(A[j, :].T) for j in range(m))
    cost = {"scot": lambda: integral["slack"] / (weight * terms_at[-1]["x_sw"]), "torque2": lambda: integral["u2"],
            "max-coupling": lambda: -integral["coupling"] + reg, "min-coupling": lambda: integral["coupling"] + reg,
            "min-abs-coupling": lambda: integral["slack"] + reg}[name]()
    return smooth + cost


def recompute_objective(spec: ModelSpec, name: str, T: float, X: Array, U: Array, A: Array, p: Array) -> float:
    """:func:`objective_value` of a solution in NumPy, the slacks replaced by the absolute values they bound
    (IPOPT's objective at an optimum, where every slack is tight)."""
    n, mod = spec.n, spec.numpy
    ddq = [mod.forward_dynamics(X[:n, i], X[n:, i], U[:, i], p) for i in range(X.shape[1])]
    terms_at = [point_terms(mod, spec, X[:, i], U[:, i], p, ddq[i], True) for i in range(X.shape[1])]
    slack = ([sum(abs(pw) for pw in t["power"]) for t in terms_at] if name == "scot"
             else [abs(t["coupling"]) for t in terms_at] if name == "min-abs-coupling" else None)
    zeros = np.zeros(n)
    weight = float(mod.ground_reaction(X[:n, 0], zeros, zeros, p)[1])
    return float(objective_value(name, T, U, A, terms_at, slack, weight, spec.m))


# ---------------------------------------------------------------------------------------------- the NLP
@dataclass(frozen=True)
class NTranscription(BuiltNLP):
    """The NLP of one (model, objective, preset, HZD degree), built once."""

    model: str
    ctx: Context  # the table's rows written over the NLP's symbols
    table_rows: tuple[tuple[Constraint, int, int, int], ...]  # (constraint, index, its rows' elements of g)

    @property
    def spec(self) -> ModelSpec:
        return model_spec(self.model)

    def bounds(self, limits: Mapping[str, float] | None = None) -> tuple[Array, Array, Array, Array]:
        """``(lbz, ubz, lbg, ubg)`` under ``limits`` (``None``: the preset's; e.g. its step-length and period
        range narrowed, :func:`.ndof_driver.optimize_model_gait`): the table's rows re-bounded by the rows
        themselves, written over the NLP's symbols with these limits, and the variable bounds of the table at
        them. :class:`ValueError` where the limits would change the rows the NLP has."""
        if limits is None:
            return self.lbz.copy(), self.ubz.copy(), self.lbg.copy(), self.ubg.copy()
        ctx = dataclasses.replace(self.ctx, lim=limits)
        lbg, ubg = self.lbg.copy(), self.ubg.copy()
        for c, i, start, stop in self.table_rows:
            rows = c.rows(ctx, i)
            if sum(numel(row.value) for row in rows) != stop - start:
                raise ValueError(f"limits {dict(limits)} change the rows of {c.name!r}: build a transcription for them")
            for row in rows:
                end = start + numel(row.value)
                lbg[start:end], ubg[start:end] = row.lo, row.hi
                start = end
        lbz, ubz, _names = _variable_bounds(self.spec, self.ctx.objective, self.hzd, limits, self.index, self.n_z)
        return lbz, ubz, lbg, ubg


def _check_objective(name: str) -> Objective:
    if name not in NDOF_OBJECTIVES:
        raise ValueError(f"objective {name!r} is not available for the n-DOF models (available: "
                         f"{', '.join(NDOF_OBJECTIVES)})")
    return objective(name)


@lru_cache(maxsize=16)
def ndof_transcription(model: str, objective_name: str = "scot", preset: str = "spec",
                       hzd: int = NDOF_HZD_DEGREE, implicit: bool | None = None,
                       hessian: str = "exact", options: tuple[tuple[str, Any], ...] = (),
                       cse: bool = True) -> NTranscription:
    """Build (once per structure) the collocation NLP of ``model`` and its IPOPT solver.

    ``implicit`` (``None``: the model's :attr:`.ndof_models.ModelSpec.implicit`) ``True``: the accelerations at
    the points are decision variables ``Q`` (n x points)
    and the equations of motion ``M(q) ddq + C dq + G - B u = 0`` are rows (``equations-of-motion``), so no
    symbolic ``M^-1`` enters the graph (for the five-link a 5 x 5 solve per point); ``False``: ``ddq =
    M^-1 (B u - C dq - G)`` inline, as the two-link's NLP. ``hessian``: IPOPT's ``hessian_approximation``
    (``"exact"``, CasADi's second derivatives; ``"limited-memory"``, L-BFGS; ``benchmarks/optimize.py --models``
    times both); ``options``: further IPOPT options as ``(("ipopt.name", value), ...)``, over
    :data:`NDOF_LINEAR_SOLVER` (measurements); ``cse`` (the default): the common subexpressions of ``f`` and ``g``
    shared before CasADi differentiates them (the same NLP, ``tests/test_ndof_optimize.py``: for the five-link the
    Hessian of the Lagrangian has 2.6 M instructions instead of 4.7 M, the constraint Jacobian 1.7 M instead of
    2.3 M; the iterations move with it from one start to another, so it was judged over several starts,
    docs/methods.md#gait-optimisation-of-the-n-dof-models)."""
    t0 = time.perf_counter()
    spec = model_spec(model)
    implicit = spec.implicit if implicit is None else implicit
    obj = _check_objective(objective_name)
    lim = spec.limits(preset)
    mod = spec.casadi
    n, m, npt = spec.n, spec.m, points()
    n_par = len(mod.PARAMETERS)
    P = ca.SX.sym("P", n_par + 1)
    p, v = P[:n_par], P[n_par]
    T = ca.SX.sym("T")
    X = ca.SX.sym("X", 2 * n, npt)
    U = ca.SX.sym("U", m, npt)
    ns = slack_rows(obj.name, m)
    S = ca.SX.sym("S", ns, npt if ns else 0)
    A = ca.SX.sym("A", m if hzd else 0, hzd + 1 if hzd else 0)
    Q = ca.SX.sym("Q", n if implicit else 0, npt if implicit else 0)
    between = bool(hzd) and spec.between_tol > 0
    W = ca.SX.sym("W", (m + (n if implicit else 0)) if between else 0, len(MIDPOINTS) * ELEMENTS if between else 0)
    rows = ConstraintRows()
    add = rows.add

    xs, us, ps = ca.SX.sym("x", 2 * n), ca.SX.sym("u", m), ca.SX.sym("p", n_par)
    eom = qdd = None
    if implicit:
        eom = eom_function(model)
        acc = [Q[:, i] for i in range(npt)]
        for i in range(npt):
            add("equations-of-motion", eom(X[:, i], U[:, i], Q[:, i], p), 0.0, 0.0)
    else:
        qdd = ca.Function("qdd", [xs, us, ps], [mod.forward_dynamics(xs[0:n], xs[n:], us, ps)])
        acc = [qdd(X[:, i], U[:, i], p) for i in range(npt)]
    coupling = obj.coupling is not None
    terms_at = [point_terms(mod, spec, X[:, i], U[:, i], p, acc[i], coupling) for i in range(npt)]
    ctx = Context(False, X, U, T, terms_at, p, v, None, None, lim, mod, obj, acc, A if hzd else None, W)
    table = [c for c in ndof_table(model) if c.holds(obj, hzd > 0) and c.variable is None]
    blocks: list[tuple[Constraint, int, int, int]] = []

    def add_table(stage: str, i: int, hzd_rows: bool = False) -> None:  # one stage's rows at i, each remembered
        for c in table:
            if c.stage == stage and c.hzd == hzd_rows:
                start = rows.size
                add_rows(add, ctx, (c,), stage, i)
                blocks.append((c, i, start, rows.size))

    for k in range(ELEMENTS):  # the collocation equations and the element rows
        add_table("element", k)
    for i in range(npt):
        add_table("point", i)
        bounded: list[Any] = terms_at[i]["power"] if obj.name == "scot" else [terms_at[i].get("coupling")] * ns
        for j, val in enumerate(bounded):  # sigma >= +-(what it bounds)
            add("slack", S[j, i] - val, 0.0, ca.inf)
            add("slack", S[j, i] + val, 0.0, ca.inf)
    add_table("end", -1)
    add_table("end", -1, True)
    for col in range(len(MIDPOINTS) * ELEMENTS if between else 0):  # the rows between the points
        add_table("midpoint", col, True)
    for i in range(npt if hzd else 0):  # the virtual constraints last
        add_table("point", i, True)
    weight = mod.ground_reaction(X[0:n, 0], ca.DM.zeros(n), ca.DM.zeros(n), p)[1]  # M_tot g
    slack = [ca.sum1(S[:, i]) for i in range(npt)] if ns else None
    f_total = objective_value(obj.name, T, U, A, terms_at, slack, weight, m)
    z = ca.vertcat(T, ca.vec(X), ca.vec(U), ca.vec(S), ca.vec(Q), ca.vec(W), ca.vec(A))
    g, lbg_full, ubg_full, g_names = rows.assemble()
    # cse: one graph for f and g with their common subexpressions shared (the generated functions repeat the sines
    # and cosines of each point): CasADi's Jacobian and Hessian of it have about half the instructions
    fg = ca.cse(ca.vertcat(f_total, g)) if cse else ca.vertcat(f_total, g)
    solver = ca.nlpsol(f"gait_{model}_{obj.name}".replace("-", "_"), "ipopt",
                       {"x": z, "p": P, "f": fg[0], "g": fg[1:]},
                       ipopt_options(1000, **{"ipopt.hessian_approximation": hessian, **dict(NDOF_LINEAR_SOLVER),
                                              **dict(options)}))
    n_z = int(z.numel())
    s0 = 1 + (2 * n + m) * npt
    q0 = s0 + int(S.numel())
    index = {"T": 0, "X": 1, "U": 1 + 2 * n * npt, "S": s0, "Q": q0, "W": q0 + int(Q.numel()),
             "A": n_z - int(A.numel()), "npt": npt, "W_rows": int(W.size1())}
    lbz, ubz, z_names = _variable_bounds(spec, obj, hzd, lim, index, n_z)
    return NTranscription(objective=obj.name, preset=preset, hzd=hzd, solver=solver, n_z=n_z, lbz=lbz, ubz=ubz,
                          lbg=lbg_full, ubg=ubg_full, index=index, g_names=g_names, z_names=tuple(z_names),
                          build_time_s=time.perf_counter() - t0, model=model, ctx=ctx, table_rows=tuple(blocks))


def _variable_bounds(spec: ModelSpec, obj: Objective, hzd: int, lim: Mapping[str, float], index: Mapping[str, int],
                     n_z: int) -> tuple[Array, Array, list[str]]:
    """Bounds of ``z`` and the constraint each bound is: the variable bounds of the table (the period, the joint
    ranges, the torques), the slacks >= 0, the Bezier coefficients within +-10 and the torques between the points
    (the decision variables ``W``) within the torque bounds."""
    lbz, ubz, names = variable_bounds(ndof_table(spec.name), lim, index, n_z, {"X": 2 * spec.n, "U": spec.m},
                                      lambda c: c.holds(obj, hzd > 0))
    lbz[index["S"]:index["Q"]] = 0.0
    if hzd:
        lbz[index["A"]:], ubz[index["A"]:] = -10.0, 10.0
    rows_w = index["W_rows"]
    for col in range((index["A"] - index["W"]) // rows_w if rows_w else 0):
        for j, uname in enumerate(spec.inputs):
            kz = index["W"] + rows_w * col + j
            lbz[kz], ubz[kz], names[kz] = -lim[f"torque_{uname}"], lim[f"torque_{uname}"], "torque-between"
    return lbz, ubz, names


def unpack_ndof(tr: NTranscription, z: Array) -> tuple[float, Array, Array, Array]:
    """``(T, X (2n x points), U (m x points), A (m x (M+1)))`` from a decision vector (CasADi's column-major vec)."""
    spec, npt, ix = tr.spec, tr.index["npt"], tr.index
    z = np.asarray(z, dtype=float).ravel()
    X = z[ix["X"]:ix["U"]].reshape(npt, 2 * spec.n).T
    U = z[ix["U"]:ix["S"]].reshape(npt, spec.m).T
    A = z[ix["A"]:].reshape(tr.hzd + 1, spec.m).T if tr.hzd else np.zeros((spec.m, 0))
    return float(z[0]), X, U, A


def _numeric(spec: ModelSpec, T: float, X: Array, U: Array, A: Array, p: Array) -> Context:
    """A solution's numbers as the context of the rows between the points (:func:`.ndof_constraints.midpoint_state`)."""
    return Context(True, X, U, T, [{}] * X.shape[1], p, 0.0, None, None, {}, spec.numpy, objective("scot"), (), A)


def defects_between(spec: ModelSpec, T: float, X: Array, U: Array, A: Array, p: Array) -> float:
    """The largest residual of the unactuated coordinate's equation of motion halfway between consecutive points
    (:data:`.collocation.MIDPOINTS`): ``d(dq_u)/dt`` of the polynomials minus the acceleration the closed loop has
    at the interpolated state (HZD-consistent: the torques that keep the virtual constraints,
    :func:`.ndof_constraints.closed_loop`, the value of the ``dynamics-between`` rows; otherwise the interpolated
    torques), in rad/s^2. The walker integrates the dynamics themselves, so a gait with a large residual there is
    not the closed loop's orbit."""
    n, iu = spec.n, spec.unactuated
    cols = range(ELEMENTS * len(MIDPOINTS))
    if A.size:
        ctx = _numeric(spec, T, X, U, A, p)
        return max(abs(float(dxm[n + iu] - am[iu])) for _x, dxm, _u, am, _t, _s in (midpoint_state(ctx, c)
                                                                                     for c in cols))
    h = T / ELEMENTS
    B, dB = basis(MIDPOINTS), basis_derivative(MIDPOINTS)
    worst = 0.0
    for k in range(ELEMENTS):
        idx = element_points(k)
        xm, um, dxm = X[:, idx] @ B.T, U[:, idx] @ B.T, X[:, idx] @ dB.T / h
        for r in range(len(MIDPOINTS)):
            ddq = spec.numpy.forward_dynamics(xm[:n, r], xm[n:, r], um[:, r], p)
            worst = max(worst, abs(float(dxm[n + iu, r] - ddq[iu])))
    return worst


def normal_force_between(spec: ModelSpec, T: float, X: Array, A: Array, p: Array) -> float:
    """The smallest normal force on the stance foot halfway between consecutive points (:data:`.collocation.MIDPOINTS`)
    on the interpolated state, with the accelerations the closed loop has there (:func:`.ndof_constraints.closed_loop`),
    in N: what the ``normal-force-between`` rows bound (HZD-consistent gaits; ``inf`` without virtual constraints)."""
    if not A.size:
        return float("inf")
    n = spec.n
    ctx = _numeric(spec, T, X, np.zeros((spec.m, X.shape[1])), A, p)
    return min(float(spec.numpy.ground_reaction(xm[:n], xm[n:], am, p)[1])
               for xm, _dx, _u, am, _t, _s in (midpoint_state(ctx, c) for c in range(ELEMENTS * len(MIDPOINTS))))


def recheck_ndof(spec: ModelSpec, preset: str, obj_name: str, T: float, X: Array, U: Array, A: Array, p: Array,
                 v: float, *, limits: Mapping[str, float] | None = None) -> tuple[float, float, dict[str, float],
                                                                                   list[str]]:
    """A solution re-checked in NumPy by the rows of :func:`.ndof_constraints.ndof_table` (against ``limits``,
    e.g. the narrowed ones the gait was solved under, instead of the preset's where given; the ``hzd`` rows where
    ``A`` is not empty): ``(max imposed collocation defect, max defect of all 2n rows (HZD-consistent, the NLP
    imposes the unactuated pair's only, so the two differ), violations per constraint name but the collocation
    defects, active)``."""
    lim = spec.limits(preset) if limits is None else limits
    obj = objective(obj_name)
    n, npt = spec.n, X.shape[1]
    ddq = [spec.numpy.forward_dynamics(X[:n, i], X[n:, i], U[:, i], p) for i in range(npt)]
    terms_at = [point_terms(spec.numpy, spec, X[:, i], U[:, i], p, ddq[i], False) for i in range(npt)]
    ctx = Context(True, X, U, T, terms_at, p, v, None, None, lim, spec.numpy, obj, ddq, A if A.size else None)
    viol, near = check_rows(ctx, [c for c in ndof_table(spec.name) if c.holds(obj, A.size > 0)])
    every = max(float(np.max(np.abs(collocation_residual(ctx, k, r)))) / ctx.h
                for k in range(ELEMENTS) for r in range(1, DEGREE + 1))
    return viol.pop("dynamics"), every, viol, sorted(near)
