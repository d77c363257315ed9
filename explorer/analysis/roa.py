"""Reduced region of attraction at a phase of the nominal step, by brute force or the fast path
(docs/methods.md#region-of-attraction).

Starts on the zero-dynamics manifold: ``x0 = (q1d(q2), q2, q1d'(q2) dq2, dq2)`` with ``q2 = q2*(p) + dq2_off``
and ``dq2 = dq2*(p) + ddq2_off``, where ``(q2*(p), dq2*(p))`` is the closed-loop limit cycle (not the
optimiser's trajectory) at the time fraction ``p`` of its step (0 % just after impact, 100 % the pre-impact
state: on the guard, so its first step is the impact itself, in both methods). ``dq2_off`` takes
``intervals + 1`` even values in ``[-range, range]``; per value an adjustable-step search in ``ddq2_off``
(steps 0.01, 0.02, 0.04, ... rad/s away from 0 until a start falls out, then bisection to :data:`TOLERANCE`)
finds the lower and upper boundary. The reported boundary is the last start found inside (the bracket's inner
end); a column whose ``ddq2_off = 0`` start is not in the region is empty
(``null``). The search assumes each column is an interval around 0 (it reports the connected part).

In the region means: the walk never falls and converges to the nominal fixed point. After the first step
(post-impact distance ``d1 = max(|q2 - q2*|, |dq2 - dq2*|)``) the walk goes on for
``ceil(log(1e-4 / d1) / log|lambda|) + 20`` further steps (``lambda`` the slowest Floquet multiplier of
:func:`explorer.simulate.limit_cycle`), and must end within 1e-4 of the fixed point.

Methods (the same search, the same starts and the same budget; only the step-to-step oracle differs):

- ``brute``: every start walked by the compiled closed-loop walker (:func:`explorer.walker.walk_kernel`),
  all the pending starts of a search round in one numba-parallel batch;
- ``fast``: the closed-form restricted Poincare map of the hybrid zero dynamics
  (:mod:`explorer.analysis.zero_dynamics`): exact for these starts (on the manifold, flat ground, plant =
  controller model, no torque limit), with the walker's failure conditions checked on a fine ``q2`` grid.
  It does not apply off the manifold, with model mismatch or a torque limit, or on uneven terrain.

``tightest_lower`` / ``tightest_upper``: the boundary value of smallest ``|ddq2_off|`` on the lower / upper
boundary over the ``dq2_off`` grid, signed; ``tightest_bound`` is the tighter of the two, signed (negative:
deceleration binds). ``area`` is the trapezoidal integral of ``upper - lower`` over ``dq2_off`` (rad * rad/s,
empty columns counting zero).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numba
import numpy as np
from numpy.typing import NDArray

from ..gait import Gait
from ..generated.two_link_walker import (
    NODE_COLUMNS,
    NODE_F,
    NODE_T,
    NODE_X,
    NREC,
    NX,
    REC_X_PLUS,
    X_DQ1,
    X_DQ2,
    X_Q1,
    X_Q2,
)
from ..generated.two_link_walker import N as NQ
from ..jsonio import json_number as num  # NaN and infinities as null
from ..kernel.bezier import bezier_coefficients, bezier_piece
from ..kernel.hermite import hermite
from ..kernel.mechanics import closed_loop, ground_reaction
from ..simulate import LimitCycle, SimulationError, WalkerProblem, limit_cycle, walk
from ..walker import OK, walk_kernel
from .columns import BoundaryColumns
from .constants import METHODS, PHASES
from .fast_roa import FastTables, columns, fast_tables, inside_batch, search_columns
from .zero_dynamics import STEP_OK, ZeroDynamics, ZeroDynamicsError, zero_dynamics

__all__ = ["PHASES", "TOLERANCE", "CONVERGED", "RoAResult", "RoAContext", "roa_context", "region_of_attraction",
           "plot_roa", "METHODS", "convergence_budget", "RoAProgress", "PROGRESS_PERIOD_S"]

Array = NDArray[np.float64]

TOLERANCE = 1e-4  # rad/s, bisection
CONVERGED = 1e-4  # post-impact (q2, dq2) distance to the fixed point
FIRST_STEP = 0.01  # rad/s, the first grow step
UPPER_CAP = 5.0  # rad/s: the upper search stops here (reported in ``capped``)
DENSE_FN = 6  # brute force: extra normal-force checks inside every accepted integration step
DENSE_FN_NEGATIVE = 100  # brute-force status: Fn < 0 between accepted steps (the walker alone misses it)
PROGRESS_PERIOD_S = 0.25  # a progress callback hears from the search at most this often

RoAProgress = Callable[[float, str], None]
"""``progress(fraction, text)`` of :func:`region_of_attraction`: the fraction of the search done and what is
being done. The fraction is the starts evaluated over the most the search can still take whatever the
oracle answers (so it never goes back, and is at most the true fraction), 0 during the set-up."""


@numba.njit(cache=True)
def convergence_budget(d1: float, lam: float) -> int:
    """Steps after the first: ``ceil(log(1e-4 / d1) / log|lam|) + 20`` (20 when ``d1 <= 1e-4``)."""
    if d1 <= CONVERGED or not (0.0 < lam < 1.0):
        return 20
    return int(math.ceil(math.log(CONVERGED / d1) / math.log(lam))) + 20


@numba.njit(cache=True)
def _fn_between(nodes: Array, nn: int, p: Array, pc: Array, ctl: Array, coef: Array,
                xi: Array) -> float:
    """The smallest normal force at ``DENSE_FN`` interior points of every accepted integration step
    (cubic Hermite states from the recorded nodes, closed-loop accelerations there)."""
    fmin = np.inf
    for k in range(nn - 1):
        h = nodes[k + 1, NODE_T] - nodes[k, NODE_T]
        if h <= 0.0:
            continue
        for m in range(1, DENSE_FN + 1):
            hermite(nodes[k, NODE_X:NODE_X + NX], nodes[k, NODE_F:NODE_F + NX], nodes[k + 1, NODE_X:NODE_X + NX],
                    nodes[k + 1, NODE_F:NODE_F + NX], h, m / (DENSE_FN + 1.0), xi)
            a0, a1, _u, _m12, _m22, _det, _c = closed_loop(xi, bezier_piece(xi[X_Q2], ctl), p, pc, ctl, coef)
            _Ft, Fn = ground_reaction(np.sin(xi[X_Q1]), np.cos(xi[X_Q1]), np.sin(xi[X_Q2]), np.cos(xi[X_Q2]),
                                      xi[X_DQ1], xi[X_DQ2], a0, a1, p)
            fmin = min(fmin, Fn)
    return fmin


@numba.njit(cache=True, parallel=True)
def _brute_kernel(x0s: Array, xstar: Array, lam: float, problem: Any) -> tuple[Any, Any, Any]:
    """Per start: ``(inside, status, steps walked)`` with the budget rule of the module docstring, under
    ``problem`` (:data:`explorer.walker.KernelProblem`).

    Steps are walked one at a time by the walker's kernel with its dense nodes recorded, and the normal
    force is also checked between accepted integration steps (:func:`_fn_between`): the walker itself checks
    ``Fn >= 0`` at accepted steps only and misses brief violations near mid-stance (status
    :data:`DENSE_FN_NEGATIVE` here)."""
    p, pc, ctl = problem.p, problem.pc, problem.ctl
    n = x0s.shape[0]
    inside = np.zeros(n, dtype=np.bool_)
    status = np.zeros(n, dtype=np.int64)
    steps = np.zeros(n, dtype=np.int64)
    # plain int64 and bool, not literals: the walk is then the one compiled for the other callers (a literal 1 and True
    # compiled walk_kernel and its step once more)
    one: int = np.int64(1)  # type: ignore[assignment]
    on: bool = np.bool_(True)  # type: ignore[assignment]
    for i in numba.prange(n):
        rec = np.empty((1, NREC))
        nodes = np.empty((4000, len(NODE_COLUMNS)))
        h1 = np.zeros(1)
        coef = bezier_coefficients(problem.alpha)
        xi = np.empty(NX)
        x = x0s[i].copy()
        more = -1
        k = 0
        st = OK
        while more < 0 or k < 1 + more:
            r = walk_kernel(x, one, h1, problem, rec, on, nodes, on)
            st = r.status
            if st != OK:
                break
            if _fn_between(nodes, r.nodes, p, pc, ctl, coef, xi) < 0.0:
                st = DENSE_FN_NEGATIVE
                break
            k += 1
            x = rec[0, REC_X_PLUS:REC_X_PLUS + NX].copy()
            if more < 0:
                more = convergence_budget(max(abs(x[X_Q2] - xstar[X_Q2]), abs(x[X_DQ2] - xstar[X_DQ2])), lam)
        status[i] = st
        steps[i] = k
        if st == OK:
            inside[i] = max(abs(x[X_Q2] - xstar[X_Q2]), abs(x[X_DQ2] - xstar[X_DQ2])) < CONVERGED
    return inside, status, steps


@dataclass
class RoAContext:
    """What every RoA of one gait shares: the limit cycle, its trajectory, and (lazily) the zero dynamics."""

    gait: Gait
    cycle: LimitCycle
    t: Array  # dense samples of the limit-cycle step (time since impact)
    q2: Array
    dq2: Array
    lam: float  # |slowest Floquet multiplier|
    _zd: ZeroDynamics | None = field(default=None, repr=False)
    _fast: FastTables | None = field(default=None, repr=False)

    @property
    def zd(self) -> ZeroDynamics:
        if self._zd is None:
            self._zd = zero_dynamics(self.gait)
        return self._zd

    @property
    def fast(self) -> FastTables:
        """The fast oracle's tables (built with the zero dynamics on first use)."""
        if self._fast is None:
            self._fast = fast_tables(self.zd)
        return self._fast

    def nominal(self, phase: float) -> tuple[float, float]:
        """``(q2*, dq2*)`` at ``phase`` percent of the limit-cycle step (time fraction)."""
        tp = phase / 100.0 * self.t[-1]
        return float(np.interp(tp, self.t, self.q2)), float(np.interp(tp, self.t, self.dq2))


def roa_context(gait: Gait, cycle: LimitCycle | None = None, samples: int = 2001) -> RoAContext:
    """The limit cycle (by :func:`limit_cycle` unless given) and ``samples`` states along its step.

    Phases on the ``samples - 1`` grid of time fractions (every 0.05 %) are exact Hermite samples of the
    walker's dense output; others are interpolated linearly between them."""
    lc = limit_cycle(gait) if cycle is None else cycle
    if not lc.ok:
        raise SimulationError(f"gait {gait.name}: {lc.message}")
    w = walk(gait, 1, x0=lc.fixed_point, dense=True, samples_per_step=samples)
    tr = w.trajectory
    assert tr is not None and not w.fell
    lam = float(np.max(np.abs(lc.multipliers)))
    return RoAContext(gait, lc, tr.t.copy(), tr.q[:, X_Q2].copy(), tr.dq[:, X_DQ2 - NQ].copy(), lam)  # x = [q, dq]


@dataclass(frozen=True)
class RoAResult(BoundaryColumns):
    OFFSETS: ClassVar[str] = "dq2_offsets"
    gait: str
    phase: float
    method: str
    dq2_offsets: Array
    lower: Array  # nan: empty column
    upper: Array
    capped: list[bool]  # the upper search reached UPPER_CAP (the true boundary is beyond)
    nominal_q2: float
    nominal_dq2: float
    evaluations: int
    seconds: float

    def to_json(self) -> dict[str, Any]:
        return {"gait": self.gait, "phase": self.phase, "method": self.method,
                "dq2_offsets": self.dq2_offsets.tolist(), "lower": [num(v) for v in self.lower],
                "upper": [num(v) for v in self.upper], "tightest_bound": num(self.tightest_bound),
                "tightest_lower": num(self.tightest_lower), "tightest_upper": num(self.tightest_upper),
                "area": self.area, "capped": any(self.capped), "nominal": {"q2": self.nominal_q2,
                                                                             "dq2": self.nominal_dq2},
                "tolerance": TOLERANCE, "evaluations": self.evaluations, "seconds": self.seconds}


Oracle = Callable[[NDArray[Any], Array], NDArray[np.bool_]]  # (column index, ddq2_off) -> inside
SearchProgress = Callable[[int, int, str], None]  # (starts evaluated, the most there can be in all, text)


def _bisections(width: float) -> int:
    """Bisection rounds that bring a bracket of ``width`` to within :data:`TOLERANCE`."""
    return math.ceil(math.log2(width / TOLERANCE)) if width > TOLERANCE else 0


def _at_most(a: float, b: float, h: float, d: int, cap: float, capped: bool) -> int:
    """The most oracle calls one (column, direction) search of :func:`_search` can still make, whatever the
    oracle answers: the bisection of a bracket ``[a, b]``, or (``b`` nan) the next grow step from ``a`` by
    ``d * h`` and then the longer of bisecting the bracket it may close and growing on (to ``cap``)."""
    if capped:
        return 0
    if not math.isnan(b):
        return _bisections(abs(b - a))
    cand = a + d * h
    if d < 0 and cand <= cap:  # the cap is outside: bisection of [cap, a] from this round on
        return _bisections(abs(cap - a))
    if d > 0 and cand >= cap:  # the cap itself is tried: inside ends the search, outside brackets [a, cap]
        return 1 + _bisections(cap - a)
    return 1 + max(_bisections(abs(cand - a)), _at_most(cand, b, 2.0 * h, d, cap, False))


def _search(oracle: Oracle, ncol: int, lo_cap: Array,
            progress: SearchProgress | None = None) -> tuple[Array, Array, list[bool], int]:
    """Grow-then-bisect in ``ddq2_off`` for every column and both directions at once (one oracle batch
    per round). ``lo_cap[j]`` is ``-dq2*``: a start with ``dq2 <= 0`` is outside. ``progress`` is called
    after every round (the first: the ``ddq2_off = 0`` starts) with the starts evaluated so far, that
    plus :func:`_at_most` summed over the searches, and a line saying how far the boundaries are."""
    cols = np.arange(ncol)
    ok0 = oracle(cols, np.zeros(ncol))
    evals = ncol
    # state per (column, direction): inner a, outer b (nan: not found yet), step h
    keys = [(int(j), d) for j in cols if ok0[j] for d in (-1, 1)]
    a = {k: 0.0 for k in keys}
    b = {k: math.nan for k in keys}
    h = {k: FIRST_STEP for k in keys}
    capped = {k: False for k in keys}
    rounds = 1

    def report() -> None:
        assert progress is not None
        left = [_at_most(a[k], b[k], h[k], k[1], lo_cap[k[0]] if k[1] < 0 else UPPER_CAP, capped[k]) for k in keys]
        bracketed = sum(1 for k in keys if capped[k] or not math.isnan(b[k]))
        found = sum(1 for n in left if n == 0)
        progress(evals, evals + sum(left),
                 f"round {rounds}: {bracketed} of {len(keys)} boundaries bracketed, {found} found to {TOLERANCE:g} "
                 f"rad/s ({ncol} offsets); {evals} starts so far, at most {sum(left)} to go")

    if progress is not None:
        report()
    while True:
        batch: list[tuple[tuple[int, int], float]] = []
        for k in keys:
            j, d = k
            if math.isnan(b[k]):
                if capped[k]:
                    continue
                cand = a[k] + d * h[k]
                cap = lo_cap[j] if d < 0 else UPPER_CAP
                if (d < 0 and cand <= cap) or (d > 0 and cand >= cap):
                    if d < 0:  # dq2 <= 0 at the start falls at once: the cap is outside
                        b[k] = cap
                        if abs(b[k] - a[k]) <= TOLERANCE:
                            continue
                        cand = 0.5 * (a[k] + b[k])
                    else:
                        cand = cap
                batch.append((k, cand))
            elif abs(b[k] - a[k]) > TOLERANCE:
                batch.append((k, 0.5 * (a[k] + b[k])))
        if not batch:
            break
        res = oracle(np.array([k[0] for k, _ in batch]), np.array([c for _, c in batch]))
        evals += len(batch)
        rounds += 1
        for (k, cand), inside in zip(batch, res):
            if math.isnan(b[k]):
                if inside:
                    a[k] = cand
                    h[k] *= 2.0
                    if k[1] > 0 and cand >= UPPER_CAP:
                        capped[k] = True
                else:
                    b[k] = cand
            elif inside:
                a[k] = cand
            else:
                b[k] = cand
        if progress is not None:
            report()
    lower = np.full(ncol, np.nan)
    upper = np.full(ncol, np.nan)
    cap_flags = [False] * ncol
    for (j, d), v in a.items():
        if d < 0:
            lower[j] = v
        else:
            upper[j] = v
            cap_flags[j] = capped[(j, d)]
    return lower, upper, cap_flags, evals


def _starts(ctx: RoAContext, q2: Array, dq2: Array) -> Array:
    vc = ctx.gait.constraint
    X = np.empty((len(q2), NX))
    for i, (a, v) in enumerate(zip(q2, dq2)):
        b, s, _ = vc.evaluate(float(a))
        X[i, X_Q1], X[i, X_Q2], X[i, X_DQ1], X[i, X_DQ2] = b, a, s * v, v
    return X


def _brute_oracle(ctx: RoAContext, q2c: Array, dq2c: Array) -> Oracle:
    su = WalkerProblem.build(ctx.gait)
    xstar = ctx.cycle.fixed_point

    def oracle(j: NDArray[np.intp], dd: Array) -> NDArray[np.bool_]:
        X = _starts(ctx, q2c[j], dq2c[j] + dd)
        ok = X[:, X_DQ2] > 0
        inside = np.zeros(len(j), dtype=bool)
        if np.any(ok):
            res, _st, _n = _brute_kernel(np.ascontiguousarray(X[ok]), xstar, ctx.lam, su.kernel)
            inside[ok] = res
        return inside

    return oracle


def _stepwise_oracle(ctx: RoAContext, q2c: Array, dq2c: Array) -> Oracle:
    """The zero dynamics step by step (every grid point of the step, then the budget on the scalar map): the
    previous fast path, kept as the reference of :func:`_fast_oracle` and the benchmark's baseline."""
    zd = ctx.zd
    xstar = ctx.cycle.fixed_point
    guards = np.array([zd.guard_for(float(a)) for a in q2c])
    inertia = np.array([zd.inertia(float(a)) for a in q2c])
    I_plus = zd.inertia(zd.q2_plus)
    z_lo, z_hi = zd.full_step_interval
    dWstep = zd.W_at(zd.q2_minus) - zd.W_at(zd.q2_plus)
    dq_dist = abs(zd.q2_plus - xstar[X_Q2])

    def one(j: int, dq2: float) -> bool:
        if dq2 <= 0 or not math.isfinite(guards[j]):
            return False
        st, zm, _t = zd.step(float(q2c[j]), 0.5 * (inertia[j] * dq2) ** 2, float(guards[j]))
        if st != STEP_OK:
            return False
        z = zd.lam * zm
        d1 = max(dq_dist, abs(math.sqrt(2 * z) / I_plus - xstar[X_DQ2]))
        for _ in range(convergence_budget(d1, ctx.lam)):
            if not (z_lo < z <= z_hi):
                return False
            z = zd.lam * (z + dWstep)
        return max(dq_dist, abs(math.sqrt(2 * z) / I_plus - xstar[X_DQ2])) < CONVERGED

    def oracle(j: NDArray[np.intp], dd: Array) -> NDArray[np.bool_]:
        return np.array([one(int(a), float(dq2c[a] + b)) for a, b in zip(j, dd)], dtype=bool)

    return oracle


def _fast_oracle(ctx: RoAContext, q2c: Array, dq2c: Array) -> Oracle:
    """Thresholds on the start's energy (:mod:`explorer.analysis.fast_roa`): O(1) a start."""
    tab = ctx.fast
    col = columns(tab, q2c, dq2c)
    xstar = ctx.cycle.fixed_point

    def oracle(j: NDArray[np.intp], dd: Array) -> NDArray[np.bool_]:
        out, mismatch = inside_batch(tab, col, xstar, ctx.lam, j, dd)
        if mismatch:
            raise ZeroDynamicsError(_MISMATCH.format(q2m=tab.zd.q2_minus))
        return out

    return oracle


_MISMATCH = ("a step reaches another guard point than the impact-invariant q2 = {q2m:.6f}: the fast path does not "
             "apply (use the brute-force method)")


def region_of_attraction(gait: Gait, phase: float, *, range_: float = 0.01, intervals: int = 100,
                         method: str = "fast", context: RoAContext | None = None,
                         progress: bool | RoAProgress | None = None) -> RoAResult:
    """The reduced RoA of ``gait`` at ``phase`` percent (module docstring). ``context`` reuses the limit
    cycle (and zero dynamics) across phases.

    ``progress``: ``True`` draws a tqdm bar of the starts on stderr; a callable (:data:`RoAProgress`) is
    called with fraction 0 before each stage of the set-up (the limit cycle unless ``context`` is given,
    the zero dynamics of the fast path unless ``context`` has them), during the search at most every
    :data:`PROGRESS_PERIOD_S` with increasing fractions below 1, and last with 1. The result does not
    depend on it."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if not (isinstance(phase, int | float) and 0.0 <= phase <= 100.0):
        raise ValueError(f"phase must be a percentage in [0, 100], got {phase!r}")
    if not (math.isfinite(range_) and range_ > 0):
        raise ValueError(f"range must be a positive number of rad, got {range_!r}")
    if isinstance(intervals, bool) or not isinstance(intervals, int) or intervals < 1:
        raise ValueError(f"intervals must be a whole number >= 1, got {intervals!r}")
    if not (progress is None or isinstance(progress, bool) or callable(progress)):
        raise TypeError(f"progress must be True, False, None or a callable(fraction, text), got {progress!r}")
    report = progress if callable(progress) else None
    t0 = time.perf_counter()
    if context is None and report is not None:
        report(0.0, f"the closed-loop limit cycle of {gait.name}")
    ctx = roa_context(gait) if context is None else context
    q2n, dq2n = ctx.nominal(float(phase))
    offsets = np.linspace(-range_, range_, intervals + 1)
    q2c = q2n + offsets
    dq2c = np.full(len(offsets), dq2n)
    if method == "fast" and ctx._zd is None and report is not None:
        report(0.0, f"the hybrid zero dynamics of {gait.name}")
    watched = progress is True or report is not None
    if method == "fast" and not watched:  # the whole search compiled: no rounds to report
        lower, upper, capped, evals, mismatch = search_columns(ctx.fast, columns(ctx.fast, q2c, dq2c),
                                                               ctx.cycle.fixed_point, ctx.lam, -dq2c, FIRST_STEP,
                                                               TOLERANCE, UPPER_CAP)
        if mismatch:
            raise ZeroDynamicsError(_MISMATCH.format(q2m=ctx.zd.q2_minus))
        return RoAResult(gait.name, float(phase), method, offsets, lower, upper, capped, q2n, dq2n, evals,
                         time.perf_counter() - t0)
    oracle = (_fast_oracle if method == "fast" else _brute_oracle)(ctx, q2c, dq2c)
    bar = None
    if progress is True:
        from tqdm import tqdm

        bar = tqdm(desc=f"RoA {gait.name} {phase:g}% ({method})", unit="start", file=sys.stderr, leave=False)
    last = {"t": -math.inf, "fraction": 0.0}
    what = "fast (zero-dynamics) search" if method == "fast" else "brute-force search (compiled walker)"

    def rounds(evals: int, at_most: int, text: str) -> None:
        if bar is not None:
            bar.total = at_most
            bar.update(evals - bar.n)
        if report is None:
            return
        now, fraction = time.monotonic(), evals / at_most if at_most > 0 else 1.0
        if now - last["t"] < PROGRESS_PERIOD_S or not last["fraction"] < fraction < 1.0:
            return  # the final call (fraction 1) is made below, once the search has ended
        last.update(t=now, fraction=fraction)
        report(fraction, f"{what}, {text}")

    if report is not None:
        report(0.0, f"{what}: first the {len(offsets)} starts at the nominal speed")
    try:
        lower, upper, capped, evals = _search(oracle, len(offsets), -dq2c,
                                              rounds if bar is not None or report is not None else None)
    finally:
        if bar is not None:
            bar.close()
    seconds = time.perf_counter() - t0
    if report is not None:
        report(1.0, f"{what} done: {evals} starts in {seconds:.1f} s, boundaries to {TOLERANCE:g} rad/s")
    return RoAResult(gait.name, float(phase), method, offsets, lower, upper, capped, q2n, dq2n, evals, seconds)


def plot_roa(results: Sequence[RoAResult], path: str) -> None:
    """The region in the (``dq2_off``, ``ddq2_off``) plane, one panel per result (the paper's RoA figure)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..files import save_figure

    n = len(results)
    cols = min(n, 3)
    rows = int(math.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False)
    for ax, r in zip(axes.flat, results):
        x = r.dq2_offsets
        ax.fill_between(x, r.lower, r.upper, color="tab:blue", alpha=0.3, label="in the region")
        ax.plot(x, r.lower, color="tab:blue", lw=1.2)
        ax.plot(x, r.upper, color="tab:blue", lw=1.2)
        ax.axhline(0, color="k", lw=0.5)
        ax.axvline(0, color="k", lw=0.5)
        ax.set_title(f"{r.gait}, phase {r.phase:g} %: tightest {r.tightest_bound:+.4f} rad/s", fontsize=9)
        ax.set_xlabel("dq2_off (rad)")
        ax.set_ylabel("ddq2_off (rad/s)")
        if any(r.capped):
            ax.text(0.02, 0.95, f"upper search capped at {UPPER_CAP} rad/s", transform=ax.transAxes, fontsize=7,
                    va="top")
        if not np.any(np.isfinite(r.lower)):
            ax.text(0.5, 0.5, "empty: the nominal start itself does not converge", transform=ax.transAxes,
                    ha="center", fontsize=8)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.suptitle(f"Reduced region of attraction (method: {results[0].method if results else ''})", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
