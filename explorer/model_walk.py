"""Closed-loop walking of the n-DOF bipeds (``three-link``, ``five-link``) on the compiled walker
(:mod:`explorer.kernel.multi_step`): a walk, the Poincare map, its fixed point (Newton) and Floquet multipliers.

A gait is a gait file's record (``explorer.model_gait.ModelGait``) or a gait designed from the model
(``explorer.model_hzd.DesignedGait``), both with ``name, model, parameters, phase, theta_start, theta_end, alpha,
figures, x_plus, x_minus`` (see docs/methods.md#walking-the-three-link-and-five-link-bipeds for the phase variable,
the outputs and the controller).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .kernel import status as ks
from .kernel.bezier import bezier_coefficients, short_coefficients
from .kernel.model_kernels import GENERATED, MODEL_CODES
from .kernel.multi_step import NODE_X, REC_X, SWING_SCUFF, Workspace, node_width, rec_width
from .kernel.multi_step import walk as _walk_kernel
from .model import ModelError, load_model
from .model_gait import ModelGait
from .model_hzd import DesignedGait
from .problem import controller_settings
from .walk_settings import WalkSettings, step_time_limit

__all__ = ["ModelWalkError", "GaitLike", "ModelWalkOptions", "ModelWalkProblem", "ModelWalk", "ModelLimitCycle",
           "STATUS", "MODELS", "walk", "poincare_map", "limit_cycle", "leg_length"]

Array = NDArray[np.float64]

MODELS = tuple(MODEL_CODES)
AHEAD_MARGIN = 1e-3  # m: the swing foot must be this far ahead of the stance foot at heel strike

STATUS = {
    ks.OK: "",
    ks.FELL_BACK: "fell backwards: the phase variable's rate reached 0 before heel strike",
    ks.NO_IMPACT: "no heel strike within 3 nominal step durations",
    ks.UNDERFLOW: "integration failed (step size underflow)",
    ks.HIP_LOW: "fell: the hip dropped below half the leg length",
    ks.Q2_RANGE: "fell: the phase variable passed the horizontal (|theta| > pi/2)",
    ks.FN_NEGATIVE: "the normal force on the stance foot went negative (the foot would leave the ground)",
    ks.INVALID_IMPACT: "invalid impact (the vertical impulse or the trailing foot's post-impact velocity has the "
                    "wrong sign)",
    ks.NONFINITE: "the state became non-finite (NaN or infinity)",
    ks.NODES_FULL: "internal: the dense-output buffer is full (walk fewer steps with record=True)",
    SWING_SCUFF: "the swing foot went more than 0.1 mm below the ground before the step's end (behind the stance "
                 "foot)",
}


class ModelWalkError(ModelError):
    """A walk of an n-DOF biped that cannot be set up (and what to change)."""


GaitLike = ModelGait | DesignedGait
"""The gaits the n-DOF walker reads: a gait file's record or a gait designed from a model (both with ``name, model,
parameters, phase, theta_start, theta_end, alpha, figures, x_plus``)."""


def leg_length(model: str, p: Array) -> float:
    """The leg's length (m) of ``model`` with the parameter vector ``p``."""
    names = GENERATED[model].PARAMETERS
    if model == "three-link":
        return float(p[names.index("L")])
    return float(p[names.index("lf")] + p[names.index("lt")])


@dataclass(frozen=True)
class ModelWalkOptions(WalkSettings):
    """How an n-DOF gait is walked: the fields of :class:`explorer.walk_settings.WalkSettings` (``plant`` and
    ``controller`` override the simulated model's and the controller's parameters, both default to the gait's; the
    output gains; the torque limit, N m on every input, ``None``: none), the integration tolerances at this walker's
    defaults and whether the controller is on."""

    rtol: float = 1e-8
    atol: float = 1e-10
    control: bool = True


@dataclass(frozen=True)
class ModelWalkProblem:
    """A walk's set-up, checked and built once (the arrays the compiled walker takes)."""

    gait: Any
    model: str
    n: int  # coordinates
    m: int  # inputs (actuated coordinates)
    p: Array
    pc: Array
    same: bool
    ctl: Array
    cvec: Array
    act: Any  # int64 array: the actuated coordinates
    alpha: Array
    coef: Array
    t_max: float
    rtol: float
    atol: float
    hip_min: float
    hip_row: int
    scuff: bool
    margin: float = AHEAD_MARGIN
    #: the exact output dynamics (controller on, its model the plant's, no torque limit): the accelerations from the
    #: unactuated row alone (:func:`explorer.kernel.decoupling.exact_accelerations`); False: the general closed loop
    exact: bool = False

    @staticmethod
    def build(gait: GaitLike, options: ModelWalkOptions | None = None) -> ModelWalkProblem:
        o = ModelWalkOptions() if options is None else options
        if gait.model not in MODEL_CODES:
            raise ModelWalkError(f"the n-DOF walker handles {', '.join(MODELS)}; this gait is for {gait.model!r} "
                                 "(two-link gaits walk with explorer.simulate)")
        gen = GENERATED[gait.model]
        nm = load_model(gait.model)
        try:
            p = nm.parameters({**dict(gait.parameters), **dict(o.plant or {})})
            pc = nm.parameters({**dict(gait.parameters), **dict(o.controller or {})})
        except ModelError as exc:
            raise ModelWalkError(f"plant/controller parameters: {exc}") from None
        n = gen.N
        act = np.asarray(gen.ACTUATED, dtype=np.int64)
        m = act.shape[0]
        cvec = np.asarray(gait.phase, dtype=np.float64)
        if cvec.shape != (n,) or not np.all(np.isfinite(cvec)):
            raise ModelWalkError(f"the gait's phase must be {n} finite numbers (theta = phase . q), got {cvec!r}")
        alpha = np.asarray(gait.alpha, dtype=np.float64)
        if alpha.ndim != 2 or alpha.shape[0] != m or alpha.shape[1] < 2 or not np.all(np.isfinite(alpha)):
            raise ModelWalkError(f"the gait's alpha must be {m} rows (one per input) of at least 2 finite Bezier "
                                 f"coefficients, got shape {alpha.shape}")
        ts, te = float(gait.theta_start), float(gait.theta_end)
        if not (math.isfinite(ts) and math.isfinite(te) and te != ts):
            raise ModelWalkError(f"theta_start and theta_end must be finite and different, got {ts}, {te}")
        o.check(ModelWalkError)
        t_max = step_time_limit(gait.name, gait.figures, ModelWalkError)
        ctl = controller_settings(ts, te, float(o.Kp), float(o.Kd), o.torque_limit, on=bool(o.control))
        coef = short_coefficients(np.stack([bezier_coefficients(row) for row in alpha]))
        hip_row = 2 * list(nm.module.POINTS).index("hip") + 1
        same = bool(np.array_equal(p, pc))
        return ModelWalkProblem(gait, gait.model, int(n), int(m), p, pc, same, ctl, cvec, act, alpha, coef, t_max,
                                float(o.rtol), float(o.atol), 0.5 * leg_length(gait.model, p), hip_row,
                                gait.model == "five-link", exact=bool(o.control and same and o.torque_limit is None))


@dataclass(frozen=True)
class ModelWalk:
    """A walk's outcome: the status (0 walking on) and its reason, the steps completed, one record row per step
    (``REC_*`` of :mod:`explorer.kernel.multi_step`), the last state (pre-impact or failing), the evaluations of the
    right-hand side and, with ``record``, the nodes (``NODE_*``)."""

    model: str
    status: int
    reason: str
    steps_completed: int
    records: Array
    x_final: Array
    nfev: int
    t_fail: float
    nodes: Array | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        return self.status == ks.OK

    @property
    def n(self) -> int:
        return (self.records.shape[1] - REC_X) // 6

    def block(self, which: str) -> Array:
        """The states ``start``, ``minus`` or ``plus`` of every completed step (rows)."""
        k = {"start": 0, "minus": 1, "plus": 2}[which]
        n = self.n
        return self.records[:, REC_X + 2 * n * k: REC_X + 2 * n * (k + 1)]

    def node_states(self) -> Array:
        """The recorded nodes' states ``[q, dq]`` (rows)."""
        if self.nodes is None:
            raise ModelWalkError("this walk recorded no nodes: walk with record=True")
        return self.nodes[:, NODE_X:NODE_X + 2 * self.n]


def _terrain(steps: int, terrain: Sequence[float] | Array | None) -> Array:
    if terrain is None:
        return np.zeros(steps)
    h = np.asarray(terrain, dtype=np.float64).ravel()
    if h.shape[0] < steps or not np.all(np.isfinite(h)):
        raise ModelWalkError(f"terrain must give a finite step height (m) for each of the {steps} steps, got "
                             f"{h.shape[0]} values")
    return h[:steps]


def walk(gait: GaitLike, steps: int, *, options: ModelWalkOptions | None = None,
         problem: ModelWalkProblem | None = None, x0: Sequence[float] | Array | None = None,
         terrain: Sequence[float] | Array | None = None, record: bool = False, max_nodes: int = 200_000) -> ModelWalk:
    """Walk ``steps`` steps of ``gait`` from ``x0`` (default the gait's post-impact state ``x_plus``) on the step
    heights ``terrain`` (m, the landing point's height over the stance foot; default level)."""
    pr = problem if problem is not None else ModelWalkProblem.build(gait, options)
    if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 1:
        raise ModelWalkError(f"steps must be a positive integer, got {steps!r}")
    n, m = pr.n, pr.m
    x = np.asarray(gait.x_plus if x0 is None else x0, dtype=np.float64).ravel()
    if x.shape != (2 * n,) or not np.all(np.isfinite(x)):
        raise ModelWalkError(f"x0 must be {2 * n} finite numbers [q, dq], got shape {x.shape}")
    ws = Workspace(n, m, len(load_model(pr.model).module.POINTS))
    rec = np.zeros((int(steps), rec_width(n)))
    nodes = np.zeros((max_nodes if record else 1, node_width(n)))
    x_end = np.zeros(2 * n)
    st, done, nfev, nn, t_fail = _walk_kernel(
        MODEL_CODES[pr.model], x, int(steps), pr.p, pr.pc, pr.same, pr.exact, pr.ctl, pr.cvec, pr.act, pr.coef,
        _terrain(int(steps), terrain), pr.rtol, pr.atol, pr.t_max, pr.margin, pr.hip_min, pr.hip_row, pr.scuff,
        ws.K, ws.F, ws.Z, ws.T, ws.mr, ws.A, ws.D, ws.Y, ws.u, ws.X, ws.s5, ws.pts, ws.imp_a, ws.imp_W, ws.imp_out, rec,
        nodes, bool(record), x_end)
    return ModelWalk(pr.model, int(st), STATUS[int(st)], int(done), rec[:done].copy(), x_end, int(nfev),
                     float(t_fail), nodes[:nn].copy() if record else None)


def poincare_map(gait: GaitLike, x: Sequence[float] | Array, *, problem: ModelWalkProblem | None = None,
                 options: ModelWalkOptions | None = None) -> Array:
    """The post-impact state one step after the post-impact state ``x``; a failed step raises
    :class:`ModelWalkError` with its reason."""
    w = walk(gait, 1, options=options, problem=problem, x0=x)
    if not w.ok:
        raise ModelWalkError(f"the step from this state fails: {w.reason}")
    return w.block("plus")[0].copy()


@dataclass(frozen=True)
class ModelLimitCycle:
    """A period-one walking cycle: the post-impact fixed point, the Poincare map's Jacobian there and its
    eigenvalues (the Floquet multipliers, largest first), Newton's iterations and the final residual."""

    x_star: Array
    jacobian: Array
    multipliers: NDArray[np.complex128]
    iterations: int
    residual: float

    @property
    def stable(self) -> bool:
        return bool(np.max(np.abs(self.multipliers)) < 1.0)

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.multipliers)))


def _jacobian(P: Any, x: Array, h: float) -> Array:
    J = np.zeros((x.shape[0], x.shape[0]))
    for j in range(x.shape[0]):
        d = np.zeros_like(x)
        d[j] = h * max(1.0, abs(x[j]))
        J[:, j] = (P(x + d) - P(x - d)) / (2.0 * d[j])
    return J


def limit_cycle(gait: GaitLike, *, options: ModelWalkOptions | None = None, guess: Sequence[float] | None = None,
                tol: float = 1e-10, max_newton: int = 20, h: float = 1e-6) -> ModelLimitCycle:
    """The fixed point of the Poincare map (post-impact states) by Newton's method from ``guess`` (default the
    gait's ``x_plus``), with central-difference Jacobians; the Floquet multipliers are the eigenvalues of the map's
    Jacobian at the fixed point (one of them ~0: the direction along the flow). Raises :class:`ModelWalkError` when
    a step fails or Newton does not converge."""
    pr = ModelWalkProblem.build(gait, options)
    x = np.asarray(gait.x_plus if guess is None else guess, dtype=np.float64).copy()

    def P(z: Array) -> Array:
        return poincare_map(gait, z, problem=pr)

    res = float("inf")
    for it in range(1, max_newton + 1):
        r = P(x) - x
        res = float(np.max(np.abs(r)))
        if res < tol:
            J = _jacobian(P, x, h)
            return ModelLimitCycle(x, J, _sorted_eig(J), it - 1, res)
        J = _jacobian(P, x, h)
        dx = np.linalg.lstsq(J - np.eye(x.shape[0]), -r, rcond=None)[0]
        lam = 1.0
        for _ in range(8):  # damped: a full step may leave the basin where every step completes
            try:
                r_new = P(x + lam * dx) - (x + lam * dx)
            except ModelWalkError:
                lam *= 0.5
                continue
            if float(np.max(np.abs(r_new))) < res:
                break
            lam *= 0.5
        x = x + lam * dx
    raise ModelWalkError(f"no limit cycle: Newton did not converge in {max_newton} iterations (residual {res:.3g}); "
                         "start nearer the cycle (guess=) or check that the gait walks (walk(...))")


def _sorted_eig(J: Array) -> NDArray[np.complex128]:
    ev = np.asarray(np.linalg.eigvals(J), dtype=np.complex128)
    return ev[np.argsort(-np.abs(ev))]
