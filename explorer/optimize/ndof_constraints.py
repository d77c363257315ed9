"""The constraint table of the n-DOF gait NLP (``three-link``, ``five-link``): every constraint written once, as
the two-link's :class:`.constraints.Constraint` rows over a :class:`.constraints.Context` whose ``X`` is ``2n x
points``, ``U`` ``m x points``, ``acc`` the accelerations at the points and ``A`` (HZD-consistent) the ``m x (M+1)``
Bezier coefficients. :func:`.ndof_nlp.ndof_transcription` adds the rows to the NLP (and sets the variable bounds
from the rows with a ``variable``), :func:`.ndof_nlp.recheck_ndof` evaluates the same rows at a solution in NumPy.

- ``dynamics``: the Radau collocation equations ``dx/dtau - h f = 0`` at each element's points (HZD-consistent, of
  the unactuated pair only), re-checked in ``rad/s, rad/s^2`` (divided by ``h``);
- ``phase-rate`` (``phase-rate-between``): ``dtheta/dt >= 1e-3 rad/s`` at every point (halfway between them);
- ``friction``, ``normal-force``, ``swing-speed``, ``swing-clearance`` (within the model's windows),
  ``mid-step-clearance``, ``torque-slew`` (per input): as the two-link's; the end rows ``heel-strike``,
  ``descending``, ``impact-impulse``, ``trailing-foot-lifts``, ``periodicity``, ``step-length``, ``step-period``,
  ``speed``: the two-link's own (:data:`.constraints.END_CONSTRAINTS`, on level ground);
- variable bounds: ``step-period`` (``T``), ``q-bounds`` (each coordinate's range), ``torque`` (each input's, its
  violation in units of the limit: IPOPT relaxes a bound by 1e-8 of its size, 1.5e-6 N m at 150 N m);
- HZD-consistent (``hzd`` rows): ``virtual-constraint`` ``y = ddy = 0`` at every point and ``dy = 0`` between the
  ends, ``impact-invariance`` ``dy = 0`` at ``t = 0`` and ``T``, ``phase-span`` ``theta(T) - theta(0) >= 1e-3 rad``,
  ``phase-coordinate`` ``gamma = dq_u/dtheta >= spec.gamma_min`` on the virtual constraints at :data:`GAMMA_TAUS`
  (models with ``gamma_min > 0``: the five-link, :func:`phase_gamma`);
- HZD-consistent, halfway between consecutive points (stage ``midpoint``, models with ``between_tol > 0``: the
  five-link): ``equations-of-motion-between`` (implicit form), ``virtual-constraint-between`` ``ddy = 0``,
  ``dynamics-between`` ``|d(dq_u)/dt - ddq_u| <= between_tol`` on the polynomials and (``fn_between``)
  ``normal-force-between`` ``Fn >= fn_min``, over the NLP's torques (and accelerations) there or, re-checked, the
  closed loop's (:func:`midpoint_state`).

The limits are the context's ``lim``: the preset's, or narrowed (:meth:`.ndof_nlp.NTranscription.bounds`), the
NLP and the re-check reading them from the same rows.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from .collocation import C_MAT, DEGREE, ELEMENTS, MIDPOINTS, basis, basis_derivative, element_points, times
from .constraints import (
    END_CONSTRAINTS,
    INF,
    Constraint,
    Context,
    Row,
    VariableBound,
    friction_rows,
    normal_force_rows,
    slew_rows,
    swing_speed_rows,
)
from .hzd import PHASE_MARGIN, bezier
from .ndof_models import ModelSpec, model_spec
from .presets import MARGINS

__all__ = ["ndof_table", "hzd_outputs", "outputs", "collocation_residual", "phase_gamma", "GAMMA_TAUS",
           "equations_of_motion", "eom_function", "closed_loop", "midpoint_state"]


def _spec(ctx: Context) -> ModelSpec:
    return model_spec(ctx.mod.MODEL)


_MID_BASIS, _MID_DBASIS = basis(MIDPOINTS), basis_derivative(MIDPOINTS)


# ---------------------------------------------------------------------------------------------- HZD
def outputs(spec: ModelSpec, q: Any, dq: Any, ddq: Any, A: Any, tau: Any, span: Any) -> list[tuple[Any, Any, Any]]:
    """``(y, dy, ddy)`` of each virtual constraint at the state ``(q, dq)``, acceleration ``ddq`` and phase ``tau``."""
    c = [(k, ck) for k, ck in enumerate(spec.phase) if ck]
    dth = sum(ck * dq[k] for k, ck in c)
    ddth = sum(ck * ddq[k] for k, ck in c)
    out = []
    for j, a in enumerate(spec.actuated):
        b, d1, d2 = bezier([A[j, r] for r in range(A.shape[1])], tau)
        s1, s2 = d1 / span, d2 / span**2
        out.append((q[a] - b, dq[a] - s1 * dth, ddq[a] - s2 * dth**2 - s1 * ddth))
    return out


def _theta(spec: ModelSpec, X: Any, col: int) -> Any:
    return sum(ck * X[k, col] for k, ck in enumerate(spec.phase) if ck)


def hzd_outputs(spec: ModelSpec, X: Any, ddq: Any, A: Any, i: int, npt: int) -> list[tuple[Any, Any, Any]]:
    """``(y, dy, ddy)`` of each virtual constraint at point ``i`` (symbolic or numeric)."""
    n = spec.n
    th0, th1 = _theta(spec, X, 0), _theta(spec, X, npt - 1)
    span = th1 - th0
    tau = 0 if i == 0 else (1 if i == npt - 1 else (_theta(spec, X, i) - th0) / span)
    return outputs(spec, X[0:n, i], X[n:2 * n, i], ddq, A, tau, span)


def _hzd_at(ctx: Context, i: int) -> list[tuple[Any, Any, Any]]:
    return ctx._once(("ndof-hzd", i), lambda: hzd_outputs(_spec(ctx), ctx.X, ctx.acc[i], ctx.A, i, ctx.npt))


def _virtual_constraint(ctx: Context, i: int) -> list[Row]:
    inner = 0 < i < ctx.npt - 1
    return [Row(v, 0.0, 0.0) for y, dy, ddy in _hzd_at(ctx, i) for v in ((y, dy, ddy) if inner else (y, ddy))]


def _impact_invariance(ctx: Context, i: int) -> list[Row]:
    return [] if 0 < i < ctx.npt - 1 else [Row(dy, 0.0, 0.0) for _y, dy, _ddy in _hzd_at(ctx, i)]


def _phase_span(ctx: Context, _i: int) -> list[Row]:
    spec = _spec(ctx)
    return [Row(_theta(spec, ctx.X, ctx.npt - 1) - _theta(spec, ctx.X, 0), PHASE_MARGIN, INF)]


GAMMA_TAUS = np.linspace(0.0, 1.0, 41)
"""The phases at which the ``phase-coordinate`` rows bound ``gamma`` (:func:`phase_gamma`)."""


def phase_gamma(spec: ModelSpec, A: Any, span: Any) -> list[Any]:
    """``gamma = dq_u/dtheta`` on the virtual constraints at :data:`GAMMA_TAUS` (symbolic or numeric; none if
    ``spec.gamma_min`` is 0): ``theta = c . q`` with ``q_a = h_a(tau)`` gives ``c_u dq_u = (1 - sum_a c_a h_a'(tau) /
    span) dtheta``. Where ``gamma`` vanishes ``(y, theta)`` are no coordinates of the configuration: the decoupling
    matrix is singular and the zero dynamics are not defined, so a gait near there is not the closed loop's."""
    if spec.gamma_min <= 0:
        return []
    cu = spec.phase[spec.unactuated]
    out = []
    for tau in GAMMA_TAUS:
        slope = sum(spec.phase[a] * bezier([A[j, r] for r in range(A.shape[1])], float(tau))[1]
                    for j, a in enumerate(spec.actuated) if spec.phase[a])
        out.append((1 - slope / span) / cu)
    return out


def _phase_coordinate(ctx: Context, _i: int) -> list[Row]:
    spec = _spec(ctx)
    span = _theta(spec, ctx.X, ctx.npt - 1) - _theta(spec, ctx.X, 0)
    return [Row(g, spec.gamma_min, INF) for g in phase_gamma(spec, ctx.A, span)]


# ---------------------------------------------------------------------------------------------- between the points
def equations_of_motion(mod: Any, q: Any, dq: Any, u: Any, ddq: Any, p: Any) -> Any:
    """``M(q) ddq + C(q, dq) dq + G(q) - B(q) u`` (either generated module): zero on the equations of motion."""
    return (mod.mass_matrix(q, p) @ ddq + mod.coriolis_matrix(q, dq, p) @ dq + mod.gravity_vector(q, p)
            - mod.input_matrix(q, p) @ u)


@lru_cache(maxsize=8)
def eom_function(model: str) -> Any:
    """:func:`equations_of_motion` of ``model`` as one CasADi function ``eom(x, u, ddq, p)`` (SX), called at the
    points and between them by the implicit NLP."""
    import casadi as ca

    spec = model_spec(model)
    n, mod = spec.n, spec.casadi
    xs, us, qs, ps = (ca.SX.sym("x", 2 * n), ca.SX.sym("u", spec.m), ca.SX.sym("ddq", n),
                      ca.SX.sym("p", len(mod.PARAMETERS)))
    return ca.Function("eom", [xs, us, qs, ps], [equations_of_motion(mod, xs[0:n], xs[n:], us, qs, ps)])


def closed_loop(spec: ModelSpec, x: Any, A: Any, th0: float, span: float, p: Any) -> tuple[Any, Any]:
    """``(u, ddq)``, the torques that make every ``ddy = 0`` at the state ``x`` (:func:`outputs`'s ``ddy``, linear
    in the torques), solved for, and the accelerations they give: the walker's feedback there (NumPy)."""
    n, c = spec.n, np.asarray(spec.phase)
    q, dq = x[:n], x[n:]
    free = spec.numpy.forward_dynamics(q, dq, np.zeros(spec.m), p)
    Bc = np.column_stack([spec.numpy.forward_dynamics(q, dq, e, p) - free for e in np.eye(spec.m)])
    tau, dth = (float(c @ q) - th0) / span, float(c @ dq)
    L, rhs = np.zeros((spec.m, spec.m)), np.zeros(spec.m)
    for j, a in enumerate(spec.actuated):
        _b, d1, d2 = bezier(A[j], tau)
        row = -d1 / span * c
        row[a] += 1.0
        L[j], rhs[j] = row @ Bc, d2 / span**2 * dth**2 - row @ free
    u = np.linalg.solve(L, rhs)
    return u, np.asarray(free + Bc @ u, dtype=float)


def _phase_ends(spec: ModelSpec, X: Any, npt: int) -> tuple[Any, Any]:
    th0 = _theta(spec, X, 0)
    return th0, _theta(spec, X, npt - 1) - th0


def midpoint_state(ctx: Context, col: int) -> tuple[Any, Any, Any, Any, Any, Any]:
    """``(x, dx/dt, u, ddq, tau, span)`` halfway between two consecutive points (:data:`.collocation.MIDPOINTS`;
    ``col``: element ``col // len(MIDPOINTS)``): the state and its rate on the element's polynomials, the torques
    and accelerations there and the phase. Over the NLP's symbols the torques (and, implicit, the accelerations)
    are its decision variables ``ctx.between``; in a re-check the closed loop's (:func:`closed_loop`)."""
    def make() -> tuple[Any, Any, Any, Any, Any, Any]:
        spec = _spec(ctx)
        n, m = spec.n, spec.m
        k, r = divmod(col, len(MIDPOINTS))
        idx = element_points(k)
        xm: Any = sum(_MID_BASIS[r, j] * ctx.X[:, idx[j]] for j in range(DEGREE + 1))
        h = ctx._once("midpoint-h", lambda: ctx.T / ELEMENTS)  # its own node, as the NLP's graph has had it
        dxm: Any = sum(_MID_DBASIS[r, j] * ctx.X[:, idx[j]] for j in range(DEGREE + 1)) / h
        th0, span = ctx._once("midpoint-phase", lambda: _phase_ends(spec, ctx.X, ctx.npt))
        tau = (sum(ck * xm[kk] for kk, ck in enumerate(spec.phase) if ck) - th0) / span
        if ctx.numeric:
            um, am = closed_loop(spec, xm, ctx.A, th0, span, ctx.p)
        else:
            um = ctx.between[0:m, col]
            am = (ctx.between[m:m + n, col] if ctx.between.shape[0] > m
                  else ctx.mod.forward_dynamics(xm[0:n], xm[n:], um, ctx.p))
        return xm, dxm, um, am, tau, span
    return ctx._once(("midpoint", col), make)  # type: ignore[no-any-return]


def _eom_between(ctx: Context, col: int) -> list[Row]:
    """The implicit form's accelerations between the points on the equations of motion (re-check: the closed
    loop's, so to rounding)."""
    if not ctx.numeric and ctx.between.shape[0] == _spec(ctx).m:  # explicit: no accelerations there to bound
        return []
    n = _spec(ctx).n
    xm, _dxm, um, am, _tau, _span = midpoint_state(ctx, col)
    if ctx.numeric:
        return [Row(equations_of_motion(ctx.mod, xm[0:n], xm[n:], um, am, ctx.p), 0.0, 0.0)]
    return [Row(eom_function(_spec(ctx).name)(xm, um, am, ctx.p), 0.0, 0.0)]


def _virtual_constraint_between(ctx: Context, col: int) -> list[Row]:
    spec = _spec(ctx)
    xm, _dxm, _um, am, tau, span = midpoint_state(ctx, col)
    return [Row(ddy, 0.0, 0.0) for _y, _dy, ddy in outputs(spec, xm[0:spec.n], xm[spec.n:], am, ctx.A, tau, span)]


def _dynamics_between(ctx: Context, col: int) -> list[Row]:
    """The unactuated equation of motion on the polynomials between the points, within ``spec.between_tol``."""
    spec = _spec(ctx)
    _xm, dxm, _um, am, _tau, _span = midpoint_state(ctx, col)
    iu = spec.unactuated
    return [Row(dxm[spec.n + iu] - am[iu], -spec.between_tol, spec.between_tol)]


def _normal_force_between(ctx: Context, col: int) -> list[Row]:
    n = _spec(ctx).n
    xm, _dxm, _um, am, _tau, _span = midpoint_state(ctx, col)
    return [Row(ctx.mod.ground_reaction(xm[0:n], xm[n:], am, ctx.p)[1], ctx.lim["fn_min"], INF)]


def _between_table(spec: ModelSpec) -> tuple[Constraint, ...]:
    """The rows halfway between the points of a model with ``between_tol > 0`` (HZD-consistent): there the torques
    (and, implicit, the accelerations) that keep every ``ddy = 0`` bound the unactuated dynamics' residual on the
    polynomials (and with ``fn_between`` the normal force): the nodes alone let the closed loop's orbit leave
    the gait between them (:func:`.ndof_nlp.defects_between`, :func:`.ndof_nlp.normal_force_between`)."""
    if spec.between_tol <= 0:
        return ()
    rows: tuple[Constraint, ...] = (
        Constraint("equations-of-motion-between", "midpoint", "N m", "M ddq + C dq + G = B u halfway between the "
                   "points", (), _eom_between, True, hzd=True),
        Constraint("virtual-constraint-between", "midpoint", "rad/s^2", "ddy = 0 halfway between the points", (),
                   _virtual_constraint_between, True, hzd=True),
        Constraint("dynamics-between", "midpoint", "rad/s^2", "|d(dq_u)/dt - ddq_u| <= the model's between_tol "
                   "halfway between the points", (), _dynamics_between, hzd=True),
    )
    if spec.fn_between:
        rows += (Constraint("normal-force-between", "midpoint", "N", "Fn >= fn_min halfway between the points",
                            ("fn_min",), _normal_force_between, hzd=True),)
    return rows


# ---------------------------------------------------------------------------------------------- the rows
def collocation_residual(ctx: Context, k: int, r: int) -> Any:
    """``dx/dtau - h f`` at the Radau point ``r`` (1..3) of element ``k``: all ``2n`` rows."""
    def make() -> Any:
        n, idx = _spec(ctx).n, element_points(k)
        xp = sum(C_MAT[j, r] * ctx.X[:, idx[j]] for j in range(DEGREE + 1))
        return xp - ctx.h * ctx.vertcat(ctx.X[n:, idx[r]], ctx.acc[idx[r]])
    return ctx._once(("residual", k, r), make)


def _dynamics(ctx: Context, k: int) -> list[Row]:
    """The collocation equations of element ``k``; HZD-consistent, of the unactuated pair only (the actuated
    coordinates follow the virtual constraints, whose ``y, dy, ddy = 0`` hold at every point)."""
    spec = _spec(ctx)
    rows = [spec.unactuated, spec.n + spec.unactuated] if ctx.A is not None else slice(None)
    return [Row(collocation_residual(ctx, k, r)[rows], 0.0, 0.0, ctx.h) for r in range(1, DEGREE + 1)]


def _slew(ctx: Context, k: int) -> list[Row]:
    idx = element_points(k)
    out = []
    for j, name in enumerate(ctx.mod.INPUTS):
        for r in range(DEGREE + 1):
            du = sum(C_MAT[jj, r] * ctx.U[j, idx[jj]] for jj in range(DEGREE + 1))
            out += slew_rows(du, ctx.h * ctx.lim[f"slew_{name}"])
    return out


def _phase_rate(ctx: Context, i: int) -> list[Row]:
    return [Row(ctx.terms[i]["dtheta"], MARGINS["dq2"], INF)]




def _phase_rate_between(ctx: Context, k: int) -> list[Row]:
    """The phase rate's polynomial (through the element's points) halfway between consecutive points: with the
    rate at the points, the phase increases strictly along the step, as the walker's phase variable must."""
    rate = [ctx.terms[i]["dtheta"] for i in element_points(k)]
    return [Row(sum(_MID_BASIS[r, j] * rate[j] for j in range(DEGREE + 1)), MARGINS["dq2"], INF)
            for r in range(len(MIDPOINTS))]


def _window(spec: ModelSpec, i: int, npt: int) -> bool:
    s = float(times()[i])
    return 0 < i < npt - 1 and any(a <= s <= b for a, b in spec.clearance_windows)


def _clearance(ctx: Context, i: int) -> list[Row]:
    return [Row(ctx.terms[i]["h_sw"], 0.0, INF)] if _window(_spec(ctx), i, ctx.npt) else []


def _mid_clearance(ctx: Context, i: int) -> list[Row]:
    """``h_sw >= clearance`` from mid-step until the touch-down window (the last ``swing_window`` of the step): a
    foot that reaches the ground ahead of the stance foot before that is a touch-down off the guard, which ends the
    closed-loop step there."""
    c = ctx.lim.get("clearance", 0.0)
    s = float(times()[i])
    return [Row(ctx.terms[i]["h_sw"], c, INF)] if c > 0 and 0.5 <= s <= 1.0 - ctx.lim["swing_window"] else []


@lru_cache(maxsize=8)
def ndof_table(model: str) -> tuple[Constraint, ...]:
    """Every constraint of ``model``'s NLP, in the order the NLP adds each stage's rows (the ``hzd`` ones where
    the context carries Bezier coefficients; the ``variable`` ones as variable bounds)."""
    spec = model_spec(model)
    coords, inputs = spec.coordinates, spec.inputs
    return (
        Constraint("dynamics", "element", "rad/s, rad/s^2", "dx/dt = f(x, u) at the Radau points", (), _dynamics,
                   True),
        Constraint("phase-rate-between", "element", "rad/s", "dtheta/dt >= the dq2 margin between the points",
                   ("margins.dq2",), _phase_rate_between),
        Constraint("torque-slew", "element", "1 (of the slew limit)", "|du_j/dt| <= slew_j", ("slew_*",), _slew),
        Constraint("phase-rate", "point", "rad/s", "dtheta/dt >= the dq2 margin", ("margins.dq2",), _phase_rate),
        Constraint("friction", "point", "N", "|Ft| <= friction Fn", ("friction",), friction_rows),
        Constraint("normal-force", "point", "N", "Fn >= fn_min", ("fn_min",), normal_force_rows),
        Constraint("swing-speed", "point", "m/s", "|dx_sw| <= swing_speed over the last swing_window",
                   ("swing_speed", "swing_window"), swing_speed_rows),
        Constraint("swing-clearance", "point", "m", "swing-foot height >= 0 within the model's windows", (),
                   _clearance),
        Constraint("mid-step-clearance", "point", "m", "swing-foot height >= clearance from mid-step to the last "
                   "swing_window", ("clearance",),
                   _mid_clearance),
        Constraint("virtual-constraint", "point", "rad, rad/s, rad/s^2",
                   "y = ddy = 0 at every point, dy = 0 between the ends", (), _virtual_constraint, True, hzd=True),
        Constraint("impact-invariance", "point", "rad/s", "dy = 0 at t = 0 and T", (), _impact_invariance, True,
                   hzd=True),
        Constraint("q-bounds", "point", "rad", "q_min <= q <= q_max (each coordinate)", ("*_min", "*_max"),
                   variable=VariableBound("X", tuple(range(spec.n)), lambda lim: [lim[f"{c}_min"] for c in coords],
                                          lambda lim: [lim[f"{c}_max"] for c in coords])),
        Constraint("torque", "point", "1 (of the torque limit)", "|u_j| <= torque_j", ("torque_*",),
                   variable=VariableBound("U", tuple(range(spec.m)), lambda lim: [-lim[f"torque_{u}"] for u in inputs],
                                          lambda lim: [lim[f"torque_{u}"] for u in inputs], scaled=True)),
        *END_CONSTRAINTS,
        Constraint("phase-span", "end", "rad", "theta(T) - theta(0) >= the phase margin", (), _phase_span, hzd=True),
        Constraint("phase-coordinate", "end", "1", "dq_u/dtheta >= gamma_min on the virtual constraints", (),
                   _phase_coordinate, hzd=True),
        *_between_table(spec),
    )
