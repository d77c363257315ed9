"""Closed-loop walking of the two-link biped under HZD control: the simulation entry points.

``walk(gait, steps, ...)`` walks a gait (docs/conventions.md; docs/methods.md#feedback-control and
#simulation-and-failure) on the compiled path (:mod:`explorer.walker`): single-support flow
``M ddq + C dq + G = B u`` with the plant's parameters, the HZD law on the controller's parameters,
heel strike at the guard ``h(x) = step_height`` (swing foot ahead by :data:`.hybrid.AHEAD_MARGIN`),
the extended-coordinates impact and the leg swap, which puts the new stance foot at the origin
again. Per step: length along the ground (``x_swing / cos gamma``), duration, velocity ``D / T``,
``scot = int |u dq1| dt / (M_tot g D)`` and ``j_coup = int s w B3 dt`` (signed), both integrated
inside the compiled step as extra state components. A walk ends at ``steps`` steps or at the first
failure, whose reason is
reported: see :data:`explorer.walker.STATUS`.

``walk_many`` runs many trials (start states or terrains) in one compiled, parallel loop;
``poincare_map`` and ``limit_cycle`` give the closed-loop fixed point on the post-impact section.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from .gait import Gait
from .generated import two_link_walker as lay  # the layouts of the walker's records (REC_*, NODE_*, OUT_*, X_*)
from .jsonio import json_number as _num  # NaN and infinities as null
from .kernel.mechanics import B_SLOPE, B_VALUE, constraint_kernel, outputs_kernel
from .limits import walk_steps_problem
from .problem import (
    SimulationError,
    WalkerProblem,
    WalkOptions,
    controller_settings,
    no_loose_settings,
    resolve_problem,
)
from .walker import NODES_FULL, OK, STATUS, many_kernel, walk_kernel

__all__ = ["WalkerProblem", "WalkOptions", "controller_settings", "StepRecord", "Trajectory", "Walk", "ManyWalks",
           "LimitCycle", "walk", "walk_many",
           "poincare_map", "limit_cycle", "terrain_heights", "SimulationError", "check_walk_steps"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class StepRecord:
    """One completed step: ``x_start`` post-impact state it began from, ``x_minus`` pre-impact,
    ``x_plus`` post-impact (relabelled, the start of the next step)."""

    index: int
    length: float  # m, along the ground
    duration: float  # s
    velocity: float  # m/s, length / duration
    scot: float  # int |u dq1| dt / (M_tot g D)
    j_coup: float  # int s w B3 dt (signed)
    foothold_height: float  # m, of this step's foothold relative to its stance foot
    x_start: Array
    x_minus: Array
    x_plus: Array

    def to_json(self) -> dict[str, Any]:
        return {"index": self.index, "length": self.length, "duration": self.duration, "velocity": self.velocity,
                "scot": self.scot, "j_coup": self.j_coup, "foothold_height": self.foothold_height,
                "x_start": self.x_start.tolist(), "x_minus": self.x_minus.tolist(), "x_plus": self.x_plus.tolist()}


@dataclass(frozen=True)
class Trajectory:
    """Dense samples of a walk (``N`` samples; ``samples_per_step`` per step, both ends included).

    ``t`` is the time since the walk began; ``q, dq`` are in each step's own stance frame (the
    coordinates of docs/conventions.md); ``coupling = s w B3``; ``step`` the step index; ``stance_foot``, ``hip`` and
    ``swing_foot`` world positions ``(x, y)`` (the first stance foot at the origin, footholds accumulated).
    """

    t: Array
    q: Array
    dq: Array
    u: Array
    Fn: Array
    Ft: Array
    s: Array
    w: Array
    B3: Array
    coupling: Array
    step: NDArray[np.int64]
    stance_foot: Array
    hip: Array
    swing_foot: Array

    def to_json(self) -> dict[str, Any]:
        return {k: getattr(self, k).tolist() for k in ("t", "q", "dq", "u", "Fn", "Ft", "s", "w", "B3", "coupling",
                                                       "step", "stance_foot", "hip", "swing_foot")}


@dataclass(frozen=True)
class Walk:
    """A walk: its completed steps, whether it fell and why (``reason`` is empty when it did not)."""

    steps: list[StepRecord]
    fell: bool
    reason: str
    trajectory: Trajectory | None

    @property
    def steps_completed(self) -> int:
        return len(self.steps)

    @property
    def mean_step_velocity(self) -> float:
        return float(np.mean([s.velocity for s in self.steps])) if self.steps else float("nan")

    @property
    def mean_scot(self) -> float:
        return float(np.mean([s.scot for s in self.steps])) if self.steps else float("nan")

    def to_json(self, dense: bool = False) -> dict[str, Any]:
        """Plain JSON types; NaN figures (no step completed) become ``null``."""
        out: dict[str, Any] = {"steps_completed": self.steps_completed, "fell": self.fell, "reason": self.reason,
                               "mean_step_velocity": _num(self.mean_step_velocity), "mean_scot": _num(self.mean_scot),
                               "steps": [s.to_json() for s in self.steps]}
        if dense and self.trajectory is not None:
            out["trajectory"] = self.trajectory.to_json()
        return out


@dataclass(frozen=True)
class ManyWalks:
    """Per-trial outcomes of :func:`walk_many` (arrays of length ``trials``)."""

    steps_completed: NDArray[np.int64]
    fell: NDArray[np.bool_]
    status: NDArray[np.int64]
    reason: list[str]
    mean_step_velocity: Array
    mean_scot: Array


@dataclass(frozen=True)
class LimitCycle:
    """The closed-loop fixed point ``P(x*) = x*`` on the post-impact section.

    ``jacobian`` is the finite-difference ``dP/dx`` at ``x*`` (docs/methods.md#stability: each coordinate perturbed by
    ``-fd_step`` in turn), ``multipliers`` its eigenvalues by decreasing modulus (one is ~0: a
    configuration perturbation leaves the section), ``distance_to_optimised`` ``max |x* - x+_opt|``.
    """

    ok: bool
    message: str
    fixed_point: Array
    jacobian: Array
    multipliers: NDArray[np.complex128]
    residual: float
    distance_to_optimised: float
    step_period: float
    step_length: float


# ----------------------------------------------------------------------------------------------------------------
# input checking


def _state(x0: Any, what: str = "x0") -> Array:
    arr = np.asarray(x0, dtype=float).reshape(-1)
    if arr.shape != (lay.NX,):
        raise SimulationError(f"{what} needs 4 values [q1, q2, dq1, dq2], got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise SimulationError(f"{what} must be finite numbers, got {arr.tolist()}")
    return arr


def _steps(steps: int) -> int:
    if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 0:
        raise SimulationError(f"steps must be a whole number >= 0, got {steps!r}")
    return int(steps)


def check_walk_steps(steps: int, dense: bool = False) -> int:
    """``steps`` if :func:`walk` can keep that many steps in memory (:mod:`explorer.limits`), else
    :class:`SimulationError` with the reason (the memory the walk would need and the limit)."""
    n = _steps(steps)
    problem = walk_steps_problem(n, dense)
    if problem is not None:
        raise SimulationError(problem)
    return n


def terrain_heights(steps: int, sigma: float, seed: int | None) -> Array:
    """Per-step foothold heights (m) drawn from ``N(0, sigma)`` with ``numpy.random.default_rng(seed)``."""
    if not (math.isfinite(sigma) and sigma >= 0):
        raise SimulationError(f"terrain_sigma must be a finite number of metres >= 0, got {sigma!r}")
    if sigma == 0:
        return np.zeros(steps)
    return np.random.default_rng(seed).normal(0.0, sigma, steps)


def _terrain(steps: int, terrain: Sequence[float] | None, sigma: float, seed: int | None) -> Array:
    if terrain is not None:
        if sigma:
            raise SimulationError("give either terrain (per-step heights) or terrain_sigma, not both")
        h = np.asarray(terrain, dtype=float).reshape(-1)
        if len(h) < steps:
            raise SimulationError(f"terrain has {len(h)} heights for {steps} steps (one per step needed)")
        if not np.all(np.isfinite(h[:steps])):
            raise SimulationError("terrain heights must be finite numbers (m)")
        return np.ascontiguousarray(h[:steps])
    return terrain_heights(steps, sigma, seed)


# ----------------------------------------------------------------------------------------------------------------
# walking


def walk(gait: Gait, steps: int, *, x0: Array | None = None, terrain: Sequence[float] | None = None,
         terrain_sigma: float = 0.0, seed: int | None = None, dense: bool = False, samples_per_step: int = 60,
         options: WalkOptions | None = None, problem: WalkerProblem | None = None, **settings: object) -> Walk:
    """Walk ``gait`` for up to ``steps`` steps from ``x0`` (default ``gait.on_manifold_start``).

    The settings are a :class:`WalkOptions` (``options``: plant and controller parameters, gains, torque limit,
    tolerances; default ``WalkOptions()``) or a :class:`WalkerProblem` built once for many walks (``problem``);
    a setting given as a keyword (``Kp=...``) is a :class:`TypeError` that says so. ``terrain`` gives
    the height (m) of each next foothold relative to the current one, or ``terrain_sigma`` (m) draws
    them from ``N(0, sigma)`` seeded by ``seed``. ``dense`` adds the sampled :class:`Trajectory`.
    Raises :class:`SimulationError` for bad input, and for more steps than :func:`check_walk_steps` allows; a
    fall is a result (``fell``, ``reason``).
    """
    no_loose_settings("walk", settings)
    n = check_walk_steps(steps, dense)
    su = resolve_problem(gait, options, problem)
    x = _state(gait.on_manifold_start if x0 is None else x0)
    heights = _terrain(n, terrain, terrain_sigma, seed)
    if dense and (isinstance(samples_per_step, bool) or not isinstance(samples_per_step, int)
                  or samples_per_step < 2):
        raise SimulationError(f"samples_per_step must be an integer >= 2, got {samples_per_step!r}")
    rec = np.zeros((max(n, 1), len(lay.REC_COLUMNS)))
    cap = max(n + 1, 1) * 400 if dense else 1
    while True:
        nodes = np.zeros((cap, len(lay.NODE_COLUMNS)))
        res = walk_kernel(x, n, heights if n else np.zeros(1), su.kernel, rec, True, nodes, dense)
        if res.status != NODES_FULL:
            break
        cap *= 4
    status, done, nn = res.status, res.steps, res.nodes
    weight = su.weight
    records = _step_records(rec[:done], heights[:done], weight)
    traj = _trajectory(nodes[:nn], rec[:done], su, samples_per_step) if dense else None
    return Walk(records, status != OK, STATUS[int(status)], traj)


def _step_records(rec: Array, heights: Array, weight: float) -> list[StepRecord]:
    """One :class:`StepRecord` per row of the kernel's records, the figures computed column-wise (the same floats as
    row by row, in a third of the time: building the records was 5-6 us of a walk's step)."""
    length, duration = rec[:, lay.REC_LENGTH], rec[:, lay.REC_DURATION]
    states = (rec[:, c:c + lay.NX].copy() for c in (lay.REC_X_START, lay.REC_X_MINUS, lay.REC_X_PLUS))
    columns = zip(range(len(rec)), length.tolist(), duration.tolist(), (length / duration).tolist(),
                  (rec[:, lay.REC_WORK] / (weight * length)).tolist(), rec[:, lay.REC_J_COUP].tolist(),
                  heights.tolist(), *(list(x) for x in states))
    return [StepRecord(*c) for c in columns]


def _block(row: Array, start: int) -> Array:
    """The state of ``NX`` columns from ``start`` in a record row."""
    return row[start:start + lay.NX].copy()


_Z_NODE = [lay.NODE_COLUMNS.index(c) for c in ("y", "q2", "dy", "dq2")]
_DZ_NODE = [lay.NODE_COLUMNS.index(c) for c in ("dy", "q2_dot", "ddy", "ddq2")]  # the derivatives of _Z_NODE


def _hermite_samples(tn: Array, X: Array, F: Array, ts: Array) -> Array:
    i = np.clip(np.searchsorted(tn, ts, side="right") - 1, 0, max(len(tn) - 2, 0))
    if len(tn) < 2:
        return np.repeat(X[:1], len(ts), axis=0)
    h = (tn[i + 1] - tn[i])[:, None]
    th = np.where(h > 0, (ts[:, None] - tn[i][:, None]) / np.where(h > 0, h, 1.0), 0.0)
    h00 = (1 + 2 * th) * (1 - th) ** 2
    h10 = th * (1 - th) ** 2
    h01 = th**2 * (3 - 2 * th)
    h11 = th**2 * (th - 1)
    return h00 * X[i] + h10 * h * F[i] + h01 * X[i + 1] + h11 * h * F[i + 1]


def _trajectory(nodes: Array, rec: Array, su: WalkerProblem, samples: int) -> Trajectory:
    """Resample the accepted-step nodes at ``samples`` even times per step: cubic Hermite in the coordinates the
    walker integrates, ``(y, q2, dy, dq2)`` with ``y = q1 - b(q2)``, then ``q1 = y + b(q2)``, so that a trajectory
    on the zero-dynamics manifold stays on it between the nodes (in ``q1`` itself the interpolation error of the
    constraint's high-order terms showed, 7e-8 rad)."""
    ts_all, X_all, k_all, foot_all = [], [], [], []
    foot = np.zeros(2)
    steps = nodes[:, lay.NODE_STEP].astype(np.int64)
    t0 = 0.0
    for k in range(int(steps.max()) + 1 if len(steps) else 0):
        sel = nodes[steps == k]
        tn = sel[:, lay.NODE_T]
        T = float(rec[k, lay.REC_DURATION]) if k < len(rec) else float(tn[-1])
        ts = np.linspace(0.0, T, samples)
        y, q2, dy, dq2 = _hermite_samples(tn, sel[:, _Z_NODE], sel[:, _DZ_NODE], ts).T  # the order of _Z_NODE
        bc = constraint_kernel(np.ascontiguousarray(q2), su.ctl, su.alpha)
        X = np.empty((samples, lay.NX))
        X[:, lay.X_Q1], X[:, lay.X_Q2] = y + bc[:, B_VALUE], q2
        X[:, lay.X_DQ1], X[:, lay.X_DQ2] = dy + bc[:, B_SLOPE] * dq2, dq2
        if k < len(rec):  # the exact end points
            X[0], X[-1] = _block(rec[k], lay.REC_X_START), _block(rec[k], lay.REC_X_MINUS)
        ts_all.append(t0 + ts)
        X_all.append(X)
        k_all.append(np.full(samples, k))
        foot_all.append(np.repeat(foot[None, :], samples, axis=0))
        t0 += T
        if k < len(rec):
            foot = foot + rec[k, lay.REC_FOOT_X:lay.REC_FOOT_X + 2]
    if not ts_all:
        empty = np.zeros(0)
        e2 = np.zeros((0, 2))
        return Trajectory(empty, e2, e2, empty, empty, empty, empty, empty, empty, empty, np.zeros(0, np.int64), e2,
                          e2, e2)
    X = np.concatenate(X_all)
    out = outputs_kernel(np.ascontiguousarray(X), su.p, su.pc, su.ctl, su.alpha)
    stance = np.concatenate(foot_all)
    hip = stance + out[:, lay.OUT_HIP_X:lay.OUT_HIP_X + 2]
    swing = stance + out[:, lay.OUT_SWING_FOOT_X:lay.OUT_SWING_FOOT_X + 2]
    s, w, B3 = out[:, lay.OUT_S], out[:, lay.OUT_W], out[:, lay.OUT_B3]
    return Trajectory(np.concatenate(ts_all), X[:, :lay.N].copy(), X[:, lay.N:].copy(), out[:, lay.OUT_U].copy(),
                      out[:, lay.OUT_FN].copy(), out[:, lay.OUT_FT].copy(), s.copy(), w.copy(), B3.copy(), s * w * B3,
                      np.concatenate(k_all), stance, hip, swing)


def walk_many(gait: Gait, steps: int, *, x0s: Array | None = None, terrains: Array | None = None,
              trials: int | None = None, terrain_sigma: float = 0.0, seeds: Sequence[int] | None = None,
              options: WalkOptions | None = None, problem: WalkerProblem | None = None,
              **settings: object) -> ManyWalks:
    """Many walks of up to ``steps`` steps in one compiled loop (numba ``prange`` over trials), with the settings
    of :func:`walk` (``options`` or ``problem``).

    Trials are the rows of ``x0s`` (start states, ``(n, 4)``; default the gait's on-manifold start) and
    of ``terrains`` (per-step foothold heights, ``(n, steps)``), or, with ``terrain_sigma`` (m) and
    ``seeds``, trial ``i`` walks ``terrain_heights(steps, terrain_sigma, seeds[i])``, the terrain
    ``walk(..., terrain_sigma=terrain_sigma, seed=seeds[i])`` walks. A single start or terrain is
    broadcast to the others; ``trials`` sets the count when neither gives it.
    """
    no_loose_settings("walk_many", settings)
    n = _steps(steps)
    su = resolve_problem(gait, options, problem)
    if terrains is not None and seeds is not None:
        raise SimulationError("give terrains or seeds (with terrain_sigma), not both")
    H: Array | None = None
    if terrains is not None:
        H = np.atleast_2d(np.asarray(terrains, dtype=float))
        if H.shape[1] < n or not np.all(np.isfinite(H[:, :n])):
            raise SimulationError(f"terrains must be finite heights (m), shape (trials, >= {n}), got {H.shape}")
        H = H[:, :n]
    elif seeds is not None:
        H = np.array([terrain_heights(n, terrain_sigma, int(s)) for s in seeds]).reshape(len(seeds), n)
    X: Array | None = None
    if x0s is not None:
        X = np.atleast_2d(np.asarray(x0s, dtype=float))
        for i, row in enumerate(X):
            _state(row, f"x0s[{i}]")
    count = trials if trials is not None else max(len(X) if X is not None else 1, len(H) if H is not None else 1)
    if X is None:
        X = np.repeat(gait.on_manifold_start[None, :], count, axis=0)
    if H is None:
        H = np.zeros((count, n))
    if len(X) == 1:
        X = np.repeat(X, count, axis=0)
    if len(H) == 1:
        H = np.repeat(H, count, axis=0)
    if len(X) != count or len(H) != count:
        raise SimulationError(f"x0s ({len(X)}), terrains/seeds ({len(H)}) and trials ({count}) disagree")
    if n == 0:
        H = np.zeros((count, 1))
        status = np.zeros(count, np.int64)
        done = np.zeros(count, np.int64)
        mv = np.full(count, np.nan)
        ms = np.full(count, np.nan)
    else:
        # trials end at very different steps (falls): hand them to the threads one at a time, not in two fixed
        # halves, or one thread idles while the other walks the longest trials
        previous = numba.set_parallel_chunksize(1)
        try:
            status, done, mv, ms = many_kernel(np.ascontiguousarray(X), np.ascontiguousarray(H), su.kernel)
        finally:
            numba.set_parallel_chunksize(previous)
    return ManyWalks(done, status != OK, status, [STATUS[int(s)] for s in status], mv, ms)


# ----------------------------------------------------------------------------------------------------------------
# the closed-loop limit cycle


def poincare_map(gait: Gait, x: Array, options: WalkOptions | None = None, *,
                 problem: WalkerProblem | None = None) -> Array:
    """``P(x)``: the post-impact state after one step from the post-impact state ``x`` (flat ground), with the
    settings of :func:`walk` (``options`` or ``problem``). Raises :class:`SimulationError` when the step fails."""
    r = walk(gait, 1, x0=x, options=options, problem=problem)
    if r.fell:
        raise SimulationError(f"the step from {np.round(np.asarray(x), 6).tolist()} failed: {r.reason}")
    return r.steps[0].x_plus


def _jacobian(gait: Gait, x: Array, h: float, central: bool, problem: WalkerProblem) -> Array:
    J = np.empty((lay.NX, lay.NX))
    def P(z: Array) -> Array:
        return poincare_map(gait, z, problem=problem)

    P0 = None if central else P(x)
    for i in range(lay.NX):
        e = np.zeros(lay.NX)
        e[i] = h
        if central:
            J[:, i] = (P(x + e) - P(x - e)) / (2 * h)
        else:
            assert P0 is not None
            J[:, i] = (P(x - e) - P0) / -h
    return J


def limit_cycle(gait: Gait, *, guess: Array | None = None, tol: float = 1e-11, max_newton: int = 15,
                warmup_steps: int = 10, newton_step: float = 1e-6, floquet_step: float = 1e-3,
                options: WalkOptions | None = None, problem: WalkerProblem | None = None,
                **settings: object) -> LimitCycle:
    """The closed-loop limit cycle by Newton's method on the Poincare map (central-difference Jacobian,
    step ``newton_step``), after ``warmup_steps`` iterations of the map from ``guess`` (default the
    gait's on-manifold start), with the settings of :func:`walk` (``options`` or ``problem``; flat ground). The
    reported Jacobian follows docs/methods.md#stability (one-sided, ``-floquet_step``)."""
    no_loose_settings("limit_cycle", settings)
    x = _state(gait.on_manifold_start if guess is None else guess, "guess")
    nan4 = np.full(lay.NX, np.nan)
    try:
        su = resolve_problem(gait, options, problem)  # built once for every step below
        for _ in range(warmup_steps):
            x_next = poincare_map(gait, x, problem=su)
            done = np.max(np.abs(x_next - x)) < 1e-9
            x = x_next
            if done:
                break
        for _ in range(max_newton):
            F = poincare_map(gait, x, problem=su) - x
            if np.max(np.abs(F)) < tol:
                break
            J = _jacobian(gait, x, newton_step, True, su)
            x = x - np.linalg.solve(J - np.eye(lay.NX), F)
        r = walk(gait, 1, x0=x, problem=su)
        if r.fell:
            raise SimulationError(r.reason)
        residual = float(np.max(np.abs(r.steps[0].x_plus - x)))
        J = _jacobian(gait, x, floquet_step, False, su)
    except (SimulationError, np.linalg.LinAlgError) as exc:
        return LimitCycle(False, f"no closed-loop limit cycle found: {exc}. Try a start closer to the gait or "
                          "other controller gains.", nan4, np.full((lay.NX, lay.NX), np.nan),
                          nan4.astype(np.complex128), float("nan"), float("nan"), float("nan"), float("nan"))
    mult = np.linalg.eigvals(J).astype(np.complex128)
    mult = mult[np.argsort(-np.abs(mult))]
    ok = residual < 1e-8
    largest = float(np.max(np.abs(mult)))
    msg = (f"closed-loop limit cycle found; {'stable' if largest < 1 else 'unstable'} (largest |multiplier| "
           f"{largest:.4f}; one multiplier is near zero because perturbing a configuration moves the state off the "
           "post-impact section)") if ok else f"Newton did not converge (residual {residual:.2e})"
    return LimitCycle(ok, msg, x, J, mult, residual, float(np.max(np.abs(x - gait.x_plus))),
                      r.steps[0].duration, r.steps[0].length)
