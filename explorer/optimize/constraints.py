"""The constraints of the gait NLP (Table II and the gait's definition), one table serving both
the CasADi NLP and the NumPy re-check of a solution.

Each :class:`Constraint` is written once, as rows ``lo <= value <= hi`` over a :class:`Context` that
holds either the NLP's symbols (:func:`explorer.optimize.nlp.transcription` adds the rows
to the NLP) or a solution's numbers (:func:`recheck` evaluates the same rows and reports, per name,
the largest violation and whether it is active). Bounds on decision variables (:class:`VariableBound`) set
the NLP's variable bounds and are re-checked the same way.

Path constraints hold at every collocation point and at the first element's start; strict
inequalities use the margins of :data:`explorer.optimize.presets.MARGINS`:

- ``q-bounds``: ``-pi/3 <= q1, q2 <= pi/3``; ``dq2-positive``: ``dq2 >= 1e-3 rad/s``;
- ``torque``: ``|u| <= 15 N m``; ``torque-slew``: ``|du/dt| <= 15 N m / 0.01 s``;
- ``friction``: ``|Ft| <= 0.6 Fn``; ``normal-force``: ``Fn >= 20 N``;
- ``swing-speed``: ``|dx_sw| <= 0.10 m/s`` over the last 10 % of the step (the last 3 elements);
- ``swing-clearance``: swing-foot height ``>= 0`` where the clearance weight is 1 (once the foot
  is ahead of the stance foot; :func:`explorer.optimize.driver.optimize_gait` finds these points
  iteratively), so that the simulator's guard is not reached before ``T``;
- ``step-length``: ``0.30 <= D <= 0.95 m``; ``step-period``: ``0.50 <= T <= 1.20 s``;
  ``speed``: ``D = v T``; ``fixed-step-length``: ``D`` given (grid studies);
- ``heel-strike``: the swing foot on the ground at ``T``, ``descending``: its normal velocity
  ``<= -1e-3 m/s`` (or ``<= -descent_min`` where the limits have a larger ``descent_min``: the n-DOF option of
  :func:`explorer.optimize.ndof_driver.optimize_model_gait`); ``impact-impulse``: vertical impulse ``>= 1e-3 N s``;
  ``trailing-foot-lifts``: the old stance foot's vertical velocity after impact ``>= 0``; ``periodicity``:
  ``x(0) = Delta(x(T))``.

HZD-consistent (:mod:`.hzd`; the rows marked ``hzd``, imposed and re-checked where the context carries the
Bezier coefficients ``A``): ``virtual-constraint`` ``y = 0``, ``ddy = 0`` at every point and ``dy = 0``
between the ends; ``impact-invariance`` ``dy = 0`` at ``t = 0`` and ``T``; ``phase-span``
``q2(T) - q2(0) >= 1e-3 rad``.

A violation is reported in the row's unit divided by its ``scale`` (the slew relative to its limit);
a row is active within ``1e-6 max(1, |bound|)`` of a bound (the slew: 1e-6 of its limit).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .collocation import C_MAT, DEGREE, ELEMENTS, MIDPOINTS, element_points, window_start
from .hzd import PHASE_MARGIN, outputs
from .objectives import Objective
from .presets import MARGINS

__all__ = ["Row", "Context", "Constraint", "VariableBound", "TABLE", "terms", "recheck", "check_rows", "violation",
           "ACTIVE_TOL", "slew_rows", "friction_rows", "normal_force_rows", "swing_speed_rows", "heel_strike_rows",
           "impulse_rows", "trailing_foot_rows", "periodicity_rows", "add_rows", "variable_bounds", "INF",
           "END_CONSTRAINTS"]

INF = float("inf")
ACTIVE_TOL = 1e-6  # a row within ACTIVE_TOL max(1, |bound|) of a bound is active


def terms(mod: Any, x: Any, u: Any, p: Any, ddq: Any) -> dict[str, Any]:
    """The quantities the constraints and objectives use at one point (``mod``: either generated
    module, CasADi or NumPy)."""
    q, dq = x[0:2], x[2:4]
    pos, vel, height = mod.swing_foot(q, dq, p)
    F = mod.ground_reaction(q, dq, ddq, p)
    w, s = mod.velocities(q, dq, p)
    B3 = mod.coupling_coefficients(q, p)[2]
    return {"x_sw": pos[0], "vx_sw": vel[0], "vy_sw": vel[1], "h_sw": height[0], "Ft": F[0], "Fn": F[1],
            "coupling": s[0] * w[0] * B3[0][0, 0], "power": u * dq[0]}


@dataclass(frozen=True)
class Row:
    """``lo <= value <= hi`` (``value`` a scalar or a vector, every entry bounded alike).
    ``scale`` divides the violation; ``tol`` (default ``ACTIVE_TOL max(1, |bound|)``) is how near a
    bound the row counts as active."""

    value: Any
    lo: float
    hi: float
    scale: Any = 1.0
    tol: Any = None


@dataclass(frozen=True)
class Context:
    """What the rows are written over: the NLP's symbols or a solution's numbers (``numeric``).

    ``X`` (4 x points), ``U`` (points), ``T``, ``h = T / ELEMENTS``, ``terms`` (:func:`terms` at each
    point), ``p`` the model parameters, ``v`` the speed, ``D_fixed`` the fixed step length (``None``:
    free), ``W`` the clearance weights, ``lim`` the preset's limits, ``mod`` the generated model
    module (CasADi or NumPy); HZD-consistent, ``acc`` the accelerations at the points and ``A`` the
    virtual constraint's Bezier coefficients (``None``: not HZD-consistent, the ``hzd`` rows left out); ``between``
    the n-DOF NLP's decision variables halfway between the points (its ``W``, a column per midpoint; ``None`` in a
    re-check, where the rows there take the closed loop's torques and accelerations)."""

    numeric: bool
    X: Any
    U: Any
    T: Any
    terms: Sequence[Mapping[str, Any]]
    p: Any
    v: Any
    D_fixed: Any
    W: Any
    lim: Mapping[str, float]
    mod: Any
    objective: Objective
    acc: Sequence[Any] = ()
    A: Any = None
    between: Any = None
    cache: dict[Any, Any] = field(default_factory=dict, compare=False, repr=False)

    @property
    def h(self) -> Any:
        return self._once("h", lambda: self.T / ELEMENTS)

    @property
    def npt(self) -> int:
        return len(self.terms)

    def cos(self, x: Any) -> Any:
        return np.cos(x) if self.numeric else ca.cos(x)

    def tan(self, x: Any) -> Any:
        return np.tan(x) if self.numeric else ca.tan(x)

    def vertcat(self, *xs: Any) -> Any:
        return np.concatenate([np.ravel(x) for x in xs]) if self.numeric else ca.vertcat(*xs)

    def _once(self, key: Any, make: Callable[[], Any]) -> Any:
        """``make()``, built once per context (one node of the NLP's graph, shared by every row using it)."""
        if key not in self.cache:
            self.cache[key] = make()
        return self.cache[key]

    def slope(self) -> Any:
        """The ground's slope ``gamma`` (a parameter of the model), ``None`` for a model on level ground."""
        names = self.mod.PARAMETERS
        return self.p[names.index("gamma")] if "gamma" in names else None

    def step_length(self) -> Any:
        """``D``: the swing foot's position at ``T`` along the slope (level ground: its ``x``)."""
        gamma = self.slope()
        if gamma is None:
            return self.terms[-1]["x_sw"]
        return self._once("D", lambda: self.terms[-1]["x_sw"] / self.cos(gamma))

    def impact(self) -> Any:
        """The impact map at ``T``: ``(q+, dq+, impulse, trailing-foot velocity)`` (``X`` of any ``2n`` rows)."""
        n = self.X.shape[0] // 2
        return self._once("impact", lambda: self.mod.impact_map(self.X[0:n, -1], self.X[n:2 * n, -1], self.p))

    def du(self, k: int, r: int) -> Any:
        """``h du/dt`` at the point ``r`` (0..3) of element ``k``."""
        idx = element_points(k)
        return self._once(("du", k, r), lambda: sum(C_MAT[j, r] * self.U[idx[j]] for j in range(DEGREE + 1)))

    def hzd_outputs(self, i: int) -> Any:
        """``(y, dy, ddy)`` of the virtual constraint at point ``i`` (:func:`.hzd.outputs`)."""
        return self._once(("hzd", i), lambda: outputs(self.X, self.acc[i], self.A, i, self.npt))


@dataclass(frozen=True)
class VariableBound:
    """A bound on decision variables: ``lo(lim) <= variable <= hi(lim)`` for the ``block`` ``"T"``, ``"U"``
    (every point; the rows ``components`` of an ``m x points`` ``U``, none: a one-row ``U``) or rows
    ``components`` of ``"X"`` (every point). ``lo`` and ``hi`` give one bound for every component or one per
    component (a sequence); ``scaled``: the violation in units of the bound (``max(|lo|, |hi|)``). The NLP
    takes it as variable bounds."""

    block: str
    components: tuple[int, ...]
    lo: Callable[[Mapping[str, float]], float | Sequence[float]]
    hi: Callable[[Mapping[str, float]], float | Sequence[float]]
    scaled: bool = False

    def each(self, lim: Mapping[str, float]) -> list[tuple[int | None, float, float]]:
        """``(component, lo, hi)`` of every component (``None``: the whole one-row block)."""
        comps: Sequence[int | None] = self.components or (None,)

        def per(b: float | Sequence[float]) -> list[float]:
            return [float(x) for x in b] if isinstance(b, Sequence) else [float(b)] * len(comps)

        return list(zip(comps, per(self.lo(lim)), per(self.hi(lim))))


@dataclass(frozen=True)
class Constraint:
    """One named constraint. Its rows are ``rows(ctx, i)`` at point ``i`` (``stage = "point"``),
    element ``i`` (``"element"``), halfway between consecutive points (``"midpoint"``, ``i`` the midpoint's column:
    element ``i // len(MIDPOINTS)``) or once (``"end"``, ``i = -1``); a bound on decision variables
    (``variable``) has the rows of its bounds. ``unit`` is the rows' unit, ``bound`` says the
    constraint in words, ``limits`` names the preset limits (and margins) it uses; ``applies``:
    whether it holds for an objective; ``hzd``: a row of the HZD-consistent NLP only (:meth:`holds`)."""

    name: str
    stage: str
    unit: str
    bound: str
    limits: tuple[str, ...] = ()
    rows_at: Callable[[Context, int], list[Row]] | None = None
    equality: bool = False
    variable: VariableBound | None = None
    applies: Callable[[Objective], bool] = lambda o: True
    hzd: bool = False

    def holds(self, obj: Objective, hzd: bool) -> bool:
        """Whether the constraint is part of the problem of ``obj``, HZD-consistent or not (``hzd``)."""
        return self.applies(obj) and (hzd or not self.hzd)

    def indices(self, npt: int) -> range:
        return {"point": range(npt), "element": range(ELEMENTS), "end": range(-1, 0),
                "midpoint": range(ELEMENTS * len(MIDPOINTS))}[self.stage]

    def rows(self, ctx: Context, i: int) -> list[Row]:
        if self.variable is None:
            assert self.rows_at is not None
            return self.rows_at(ctx, i)
        b = self.variable
        out = []
        for c, lo, hi in b.each(ctx.lim):
            block = ctx.X if b.block == "X" else ctx.U
            value = ctx.T if b.block == "T" else block[i] if c is None else block[c, i]
            out.append(Row(value, lo, hi, max(abs(lo), abs(hi)) if b.scaled else 1.0))
        return out


# --------------------------------------------------------------------------------------------------
# The rows, each written once

def slew_rows(du: Any, hs: Any) -> list[Row]:
    """``|du| <= hs``, ``du`` a torque's change over an element's length at one of its points (``du/dtau``) and
    ``hs`` the element's length times the slew limit: two rows in units of ``hs``."""
    return [Row(du - hs, -INF, 0.0, hs, ACTIVE_TOL * hs), Row(du + hs, 0.0, INF, hs, ACTIVE_TOL * hs)]


def _slew(ctx: Context, k: int) -> list[Row]:
    return [row for r in range(DEGREE + 1) for row in slew_rows(ctx.du(k, r), ctx.h * ctx.lim["slew"])]


def friction_rows(ctx: Context, i: int) -> list[Row]:
    tm, mu = ctx.terms[i], ctx.lim["friction"]
    return [Row(tm["Ft"] - mu * tm["Fn"], -INF, 0.0), Row(tm["Ft"] + mu * tm["Fn"], 0.0, INF)]


def normal_force_rows(ctx: Context, i: int) -> list[Row]:
    return [Row(ctx.terms[i]["Fn"], ctx.lim["fn_min"], INF)]


def swing_speed_rows(ctx: Context, i: int) -> list[Row]:
    if i < window_start(ctx.lim):
        return []
    return [Row(ctx.terms[i]["vx_sw"], -ctx.lim["swing_speed"], ctx.lim["swing_speed"])]


def _clearance(ctx: Context, i: int) -> list[Row]:
    if i >= ctx.npt - 1 or (ctx.numeric and not ctx.W[i] > 0):  # the NLP keeps its rows of weight 0
        return []
    return [Row(ctx.W[i] * ctx.terms[i]["h_sw"], 0.0, INF)]


def heel_strike_rows(ctx: Context, _i: int) -> list[Row]:
    return [Row(ctx.terms[-1]["h_sw"], 0.0, 0.0)]


def _descending(ctx: Context, _i: int) -> list[Row]:
    end, gamma = ctx.terms[-1], ctx.slope()
    normal = end["vy_sw"] if gamma is None else end["vy_sw"] + end["vx_sw"] * ctx.tan(gamma)
    return [Row(normal, -INF, -max(MARGINS["descent"], ctx.lim.get("descent_min", 0.0)))]


def impulse_rows(ctx: Context, _i: int) -> list[Row]:
    return [Row(ctx.impact()[2][1], MARGINS["impulse"], INF)]


def trailing_foot_rows(ctx: Context, _i: int) -> list[Row]:
    return [Row(ctx.impact()[3][1], 0.0, INF)]


def periodicity_rows(ctx: Context, _i: int) -> list[Row]:
    q_plus, dq_plus, _impulse, _foot = ctx.impact()
    return [Row(ctx.X[:, 0] - ctx.vertcat(q_plus, dq_plus), 0.0, 0.0)]


def _phase_span(ctx: Context, _i: int) -> list[Row]:
    return [Row(ctx.X[1, -1] - ctx.X[1, 0], PHASE_MARGIN, INF)]


def _phase_reversed(ctx: Context) -> bool:
    """A solution whose phase does not advance (its ``tau`` undefined): the virtual-constraint rows fail outright."""
    return bool(ctx.numeric and not ctx.X[1, -1] - ctx.X[1, 0] > 0)


def _virtual_constraint(ctx: Context, i: int) -> list[Row]:
    if _phase_reversed(ctx):
        return [Row(INF, 0.0, 0.0)]
    y, dy, ddy = ctx.hzd_outputs(i)
    return [Row(y, 0.0, 0.0)] + ([] if i in (0, ctx.npt - 1) else [Row(dy, 0.0, 0.0)]) + [Row(ddy, 0.0, 0.0)]


def _impact_invariance(ctx: Context, i: int) -> list[Row]:
    if i not in (0, ctx.npt - 1):
        return []
    return [Row(INF, 0.0, 0.0)] if _phase_reversed(ctx) else [Row(ctx.hzd_outputs(i)[1], 0.0, 0.0)]


def _step_length(ctx: Context, _i: int) -> list[Row]:
    return [Row(ctx.step_length(), ctx.lim["D_min"], ctx.lim["D_max"])]


def _speed(ctx: Context, _i: int) -> list[Row]:
    return [Row(ctx.step_length() - ctx.v * ctx.T, 0.0, 0.0)]


def _fixed_length(ctx: Context, _i: int) -> list[Row]:
    return [] if ctx.D_fixed is None else [Row(ctx.step_length() - ctx.D_fixed, 0.0, 0.0)]


END_CONSTRAINTS: tuple[Constraint, ...] = (
    Constraint("heel-strike", "end", "m", "the swing foot on the ground at T", (), heel_strike_rows, True),
    Constraint("descending", "end", "m/s", "the swing foot's velocity normal to the ground at T <= -(the descent "
               "margin)", ("margins.descent",), _descending),
    Constraint("impact-impulse", "end", "N s", "the vertical impact impulse >= the impulse margin",
               ("margins.impulse",), impulse_rows),
    Constraint("trailing-foot-lifts", "end", "m/s", "the old stance foot's vertical velocity after impact >= 0",
               (), trailing_foot_rows),
    Constraint("periodicity", "end", "rad, rad/s", "x(0) = Delta(x(T))", (), periodicity_rows, True),
    Constraint("step-length", "end", "m", "D_min <= D <= D_max", ("D_min", "D_max"), _step_length),
    Constraint("step-period", "end", "s", "T_min <= T <= T_max", ("T_min", "T_max"),
               variable=VariableBound("T", (), lambda lim: lim["T_min"], lambda lim: lim["T_max"])),
    Constraint("speed", "end", "m", "D = v T", (), _speed, True),
)
"""The end rows of every gait NLP (the two-link's :data:`TABLE` and the n-DOF models'
:func:`.ndof_constraints.ndof_table`), in their order: the touch-down, the impact map and the step's length,
period and speed (``D`` along the slope, :meth:`Context.step_length`; on level ground the swing foot's ``x``)."""

TABLE: tuple[Constraint, ...] = (
    Constraint("q-bounds", "point", "rad", "-q_max <= q1, q2 <= q_max", ("q_max",),
               variable=VariableBound("X", (0, 1), lambda lim: -lim["q_max"], lambda lim: lim["q_max"])),
    Constraint("dq2-positive", "point", "rad/s", "dq2 >= the dq2 margin", ("margins.dq2",),
               variable=VariableBound("X", (3,), lambda lim: MARGINS["dq2"], lambda lim: INF)),
    Constraint("torque", "point", "N m", "|u| <= torque", ("torque",),
               variable=VariableBound("U", (), lambda lim: -lim["torque"], lambda lim: lim["torque"]),
               applies=lambda o: o.torque_limited),
    Constraint("friction", "point", "N", "|Ft| <= friction Fn", ("friction",), friction_rows),
    Constraint("normal-force", "point", "N", "Fn >= fn_min", ("fn_min",), normal_force_rows),
    Constraint("swing-speed", "point", "m/s", "|dx_sw| <= swing_speed over the last swing_window of the step",
               ("swing_speed", "swing_window"), swing_speed_rows),
    Constraint("swing-clearance", "point", "m", "swing-foot height >= 0 where the foot is ahead", (), _clearance),
    Constraint("torque-slew", "element", "1 (of the slew limit)", "|du/dt| <= slew", ("slew",), _slew),
    *END_CONSTRAINTS,
    Constraint("fixed-step-length", "end", "m", "D = the given step length", (), _fixed_length, True),
    Constraint("phase-span", "end", "rad", "q2(T) - q2(0) >= the phase margin", (), _phase_span, hzd=True),
    Constraint("virtual-constraint", "point", "rad, rad/s, rad/s^2",
               "y = ddy = 0 at every point, dy = 0 between the ends", (), _virtual_constraint, True, hzd=True),
    Constraint("impact-invariance", "point", "rad/s", "dy = 0 at t = 0 and T", (), _impact_invariance, True, hzd=True),
)
"""Every constraint, in the order the re-check reports them."""


def violation(row: Row) -> tuple[float, bool]:
    """The row's largest violation (divided by its scale) and whether it is within its tolerance of a bound."""
    val = np.asarray(row.value, dtype=float).ravel()
    scale = float(row.scale)
    worst = 0.0
    near = False
    for bound, sign in ((row.hi, 1.0), (row.lo, -1.0)):
        if not np.isfinite(bound):
            continue
        excess = sign * (val - bound)  # > 0: violated
        worst = max(worst, float(np.max(excess)) / scale)
        tol = ACTIVE_TOL * max(1.0, abs(bound)) if row.tol is None else float(row.tol)
        near = near or bool(np.any(excess > -tol))
    return worst, near


def variable_bounds(table: Sequence[Constraint], lim: Mapping[str, float], index: Mapping[str, int], n_z: int,
                    rows: Mapping[str, int], keep: Callable[[Constraint], bool]) -> tuple[Any, Any, list[str]]:
    """The decision variables' bounds set by the constraints of ``table`` with a ``variable`` that ``keep`` accepts:
    ``(lbz, ubz, names)``, ``-inf``, ``inf`` and ``""`` elsewhere. ``index[block]`` is where a block starts in the
    decision vector (``"npt"``: the points), ``rows[block]`` its rows per point (``X`` and ``U`` are stored point
    by point, as CasADi's column-major ``vec``)."""
    lbz, ubz = np.full(n_z, -np.inf), np.full(n_z, np.inf)
    names = [""] * n_z
    for con in table:
        b = con.variable
        if b is None or not keep(con):
            continue
        for c, lo, hi in b.each(lim):
            where = [index["T"]] if b.block == "T" else [index[b.block] + rows[b.block] * i + (c or 0)
                                                         for i in range(index["npt"])]
            lbz[where], ubz[where] = lo, hi
            for k in where:
                names[k] = con.name
    return lbz, ubz, names


def add_rows(add: Callable[[str, Any, float, float], None], ctx: Context, table: Sequence[Constraint], stage: str,
             i: int) -> None:
    """The rows of the constraints of ``table`` at ``stage`` and index ``i``, added to an NLP under construction
    (``add(name, expr, lo, hi)``, e.g. :meth:`.assembly.ConstraintRows.add`; ``ctx`` over its symbols)."""
    for c in table:
        if c.stage == stage:
            for row in c.rows(ctx, i):
                add(c.name, row.value, row.lo, row.hi)


def recheck(ctx: Context) -> tuple[dict[str, float], list[str]]:
    """Every constraint of :data:`TABLE` that applies (the ``hzd`` ones where ``ctx.A`` is given), evaluated at a
    solution (``ctx.numeric``):
    ``(violations, active)``, ``violations[name]`` the largest violation (0 when satisfied) and
    ``active`` the inequality constraints within their tolerance of a bound (sorted)."""
    viol, near = check_rows(ctx, [c for c in TABLE if c.holds(ctx.objective, ctx.A is not None)])
    return viol, sorted(near)


def check_rows(ctx: Context, table: Sequence[Constraint]) -> tuple[dict[str, float], set[str]]:
    """The rows of ``table`` evaluated at a solution (``ctx.numeric``), stage by stage: ``(violations by name,
    the names of the inequality constraints within their tolerance of a bound)``."""
    viol: dict[str, float] = {}
    near: set[str] = set()
    for stage, indices in (("point", range(ctx.npt)), ("element", range(ELEMENTS)), ("end", range(-1, 0)),
                           ("midpoint", range(ELEMENTS * len(MIDPOINTS)))):
        for i in indices:
            for c in table:
                if c.stage != stage:
                    continue
                for row in c.rows(ctx, i):
                    v, n = violation(row)
                    viol[c.name] = max(viol.get(c.name, 0.0), v)
                    if n and not c.equality:
                        near.add(c.name)
    return viol, near
