"""The hybrid zero dynamics of an n-DOF gait (``three-link``, ``five-link``: one degree of underactuation), tabulated
from the generated walker kernels: the two-link's closed-form restricted Poincare map
(:mod:`explorer.analysis.zero_dynamics`) stated for the general model.

On the zero-dynamics manifold ``Z`` of the gait's virtual constraints (``y = q_a - h(tau(theta)) = 0``,
``dy = 0``) the configuration is a function of the phase ``theta = c . q``: ``q = Phi(theta)`` (the actuated
coordinates ``h(tau(theta))``, the unactuated one ``q_u`` from ``c . q = theta``) and ``dq = Phi'(theta) dtheta``.
The unactuated coordinate is an absolute angle (the three-link's stance-leg angle, the five-link's stance-shin
angle), the others are relative angles, so ``M`` does not depend on ``q_u`` (checked when the tables are built)
and the momentum conjugate to it

    sigma = (M dq)_u = I(theta) dtheta,     I(theta) = (M(Phi) Phi')_u

obeys ``dsigma/dt = -G_u(Phi(theta))`` (the unactuated row carries no input). So ``zeta = sigma^2 / 2`` is an
energy in ``theta``: ``d zeta / d theta = -G_u I``, ``zeta(theta) = e + W(theta)`` with ``W`` its quadrature on a
uniform grid and ``e`` fixed by the start. On ``Z``

- ``ddtheta = A(theta) + B(theta) dtheta^2`` (the unactuated row of ``M ddq + C dq + G = B u`` with
  ``ddq = Phi' ddtheta + Phi'' dtheta^2``), so the normal force is ``Fn = F0 + F1 dtheta^2``, linear in ``zeta``;
- the swing foot's height, the hip's height and ``|theta|`` are functions of ``theta`` alone (the walker's
  geometric failure conditions, and for the five-link the swing foot below the ground behind the stance foot);
- the step time is ``int I / sqrt(2 zeta) dtheta``;
- heel strike is where the swing foot's height on ``Z`` crosses the ground going down, at least 1 mm ahead
  (``theta_minus``); the impact (linear in the velocity) maps ``Z`` onto itself there when the constraints are
  impact invariant: ``dtheta+ = delta dtheta-``, ``zeta+ = lam zeta-`` with ``lam = (I(theta+) delta /
  I(theta-))^2``, the zero-dynamics multiplier; the restricted map ``zeta+ -> lam (zeta+ + W(theta-) -
  W(theta+))`` is affine with the fixed point ``zeta* = lam dW / (1 - lam)``.

The quantities the kernels give (``single_support_into``: the upper triangle of ``M`` and ``r = -C dq - G``;
``ground_reaction_into``, ``swing_foot_into``, ``points_into``) are evaluated on the whole grid at once: the
generated straight-line kernels are plain arithmetic on their arguments, so NumPy rows in place of numbers
evaluate every grid point in one call.

Where the tables do not describe the walk (:class:`ModelZeroDynamicsError`): a constraint that is not impact
invariant, an impact that reverses the phase rate, ``I`` changing sign, no heel strike on ``Z``. The fast path
assumes what the walker's defaults give: the plant is the controller's model, no torque limit, level ground,
starts on ``Z``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

from ..hzd import Bezier, VirtualConstraint
from ..kernel.model_kernels import GENERATED
from ..kernel.multi_step import SCUFF_DEPTH
from ..model import ModelError, load_model
from ..model_walk import AHEAD_MARGIN, GaitLike, leg_length
from .zero_dynamics import _phi

__all__ = ["ModelZeroDynamicsError", "ModelZeroDynamics", "model_zero_dynamics", "GRID_SPACING", "ON_GUARD"]

Array = NDArray[np.float64]

GRID_SPACING = 2e-4  # rad: the theta grid's nominal spacing
MARGIN = 0.05  # rad: the grid extends this far beyond the step's phase range on both sides
ON_GUARD = 1e-12  # rad: a start this close to the guard point is on it (its step is the impact itself)


class ModelZeroDynamicsError(ModelError):
    """The zero-dynamics tables do not describe this gait's walk (and why)."""


@dataclass(frozen=True)
class _Tab:
    """The zero-dynamics quantities at a set of phases ``theta`` (rows of the arrays)."""

    q: Array  # (k, n) configurations on Z
    d1: Array  # (k, n) Phi'
    I: Array  # (k,) sigma / dtheta
    kappa: Array  # (k,) -G_u
    F0: Array  # Fn = F0 + F1 dtheta^2
    F1: Array
    height: Array  # swing foot's height above the stance foot's level
    foot_x: Array  # swing foot's x relative to the stance foot
    bad: NDArray[np.bool_]  # a geometric failure there (hip low, |theta| > pi/2, five-link swing foot scuff)


def _tabulate(model: str, p: Array, cvec: Array, vcs: list[VirtualConstraint], theta: Array) -> _Tab:
    gen = GENERATED[model]
    mod: Any = load_model(model).module
    n, k = gen.N, theta.shape[0]
    act = list(gen.ACTUATED)
    u = gen.PHASE
    q, d1, d2 = np.zeros((n, k)), np.zeros((n, k)), np.zeros((n, k))
    for row, a in enumerate(act):
        q[a], d1[a], d2[a] = _phi(vcs[row], theta)
    cu = float(cvec[u])
    rest = [i for i in range(n) if i != u]
    q[u] = (theta - sum(cvec[i] * q[i] for i in rest)) / cu
    d1[u] = (1.0 - sum(cvec[i] * d1[i] for i in rest)) / cu
    d2[u] = -sum(cvec[i] * d2[i] for i in rest) / cu
    T = np.empty((2 * n, k))
    T[0::2], T[1::2] = np.sin(q), np.cos(q)
    ntri = n * (n + 1) // 2
    zero = np.zeros((n, k))

    def single_support(dq: Array) -> Array:
        out = np.zeros((ntri + n, k))
        gen.single_support_into(T, dq, p, out)
        return out

    s1, s0 = single_support(d1), single_support(zero)
    Mu = np.zeros((n, k))  # row u of M from the upper triangle (row by row)
    for j in range(n):
        a, b = min(u, j), max(u, j)
        Mu[j] = s1[a * n - a * (a - 1) // 2 + (b - a)]
    I = np.sum(Mu * d1, axis=0)
    r0, r1 = s0[ntri + u], s1[ntri + u]  # r = -C dq - G at dq = 0 and dq = Phi'
    A = r0 / I
    B = (r1 - r0 - np.sum(Mu * d2, axis=0)) / I

    def normal_force(dq: Array, ddq: Array) -> Array:
        out = np.zeros((2, k))
        gen.ground_reaction_into(T, dq, ddq, p, out)
        return out[1]

    F0 = normal_force(zero, d1 * A)
    F1 = normal_force(d1, d1 * (A + B) + d2) - F0
    foot = np.zeros((5, k))
    gen.swing_foot_into(T, d1, p, 0.0, foot)
    pts = np.zeros((2 * len(mod.POINTS), k))
    gen.points_into(T, p, pts)
    hip_y = pts[2 * list(mod.POINTS).index("hip") + 1]
    bad = (hip_y < 0.5 * leg_length(model, p)) | (np.abs(theta) > 0.5 * np.pi)
    if model == "five-link":
        bad |= (foot[4] < -SCUFF_DEPTH) & (foot[0] <= AHEAD_MARGIN)
    return _Tab(q.T.copy(), d1.T.copy(), I, r0, F0, F1, foot[4].copy(), foot[0].copy(), bad)


@dataclass(frozen=True)
class ModelZeroDynamics:
    """A gait's zero dynamics on a uniform grid of ``theta`` (module docstring)."""

    gait_name: str
    model: str
    p: Array
    cvec: Array
    vcs: tuple[VirtualConstraint, ...]
    theta: Array  # the grid (uniform; theta_start and theta_end on grid points)
    W: Array  # int -G_u I dtheta from theta[0] (trapezoidal rule)
    dW: Array  # -G_u I
    I: Array
    F0: Array
    F1: Array
    bad: NDArray[np.bool_]
    theta_minus: float  # the guard point (heel strike on Z)
    theta_plus: float  # the post-impact phase
    delta: float  # dtheta+ / dtheta-
    lam: float  # the zero-dynamics multiplier
    impact_valid: bool
    invariance_error: float  # max |y+| + max |dy+| / dtheta+ after the impact from Z at theta_minus
    speed_scale: float  # max_i |Phi'_i(theta+)|: a post-impact rate difference in the state's max norm
    t_max: float  # three nominal step periods
    zeta_star: float  # the restricted map's fixed point (post-impact; nan when lam >= 1)
    cycle_theta: Array  # the cycle's phases from theta_plus to theta_minus: the ends and the grid points between
    cycle_t: Array  # the cycle's time at them (trapezoidal rule of I / sqrt(2 zeta))

    def at(self, theta: float | Array) -> _Tab:
        """The tabulated quantities at the phases ``theta`` (one or several), evaluated exactly (not interpolated)."""
        return _tabulate(self.model, self.p, self.cvec, list(self.vcs), np.atleast_1d(np.asarray(theta, float)))

    def W_at(self, x: float) -> float:
        """``W(x)`` as the tables integrate it (trapezoidal rule of ``dW``, linear inside a cell)."""
        th = self.theta
        h = th[1] - th[0]
        i = min(max(int(math.floor((x - th[0]) / h)), 0), len(th) - 2)
        dWx = self.dW[i] + (x - th[i]) / h * (self.dW[i + 1] - self.dW[i])
        return float(self.W[i] + 0.5 * (x - th[i]) * (self.dW[i] + dWx))

    def state(self, theta: float, dtheta: float) -> Array:
        """The state ``[q, dq]`` on ``Z`` at the phase ``theta`` and its rate."""
        tab = self.at(theta)
        return np.concatenate([tab.q[0], tab.d1[0] * dtheta])

    def cycle_time(self) -> tuple[Array, Array]:
        """The limit cycle's ``(theta, t)`` from ``theta_plus`` to ``theta_minus`` (the grid points between)."""
        return self.cycle_theta, self.cycle_t

    def to_json(self) -> dict[str, Any]:
        return {"gait": self.gait_name, "model": self.model, "theta_minus": self.theta_minus,
                "theta_plus": self.theta_plus, "delta": self.delta, "multiplier": self.lam,
                "impact_valid": self.impact_valid, "invariance_error": self.invariance_error,
                "zeta_star": self.zeta_star, "grid_points": len(self.theta)}


def _constraints(gait: GaitLike) -> tuple[VirtualConstraint, ...]:
    alpha = np.asarray(gait.alpha, dtype=np.float64)
    ts, te = float(gait.theta_start), float(gait.theta_end)
    if not te > ts:
        raise ModelZeroDynamicsError(f"the zero-dynamics tables need theta_end > theta_start, got {ts} and {te}")
    return tuple(VirtualConstraint(Bezier(tuple(float(v) for v in row)), ts, te) for row in alpha)


def model_zero_dynamics(gait: GaitLike, *, spacing: float = GRID_SPACING) -> ModelZeroDynamics:
    """Tabulate the zero dynamics of the n-DOF ``gait`` (its own model's parameters, level ground)."""
    model = gait.model
    if model not in GENERATED:
        raise ModelZeroDynamicsError(f"the n-DOF zero dynamics cover {', '.join(GENERATED)}, not {model!r} (the "
                                     "two-link's are explorer.analysis.zero_dynamics)")
    nm = load_model(model)
    p = nm.parameters(dict(gait.parameters))
    cvec = np.asarray(gait.phase, dtype=np.float64)
    gen = GENERATED[model]
    if cvec.shape != (gen.N,) or cvec[gen.PHASE] == 0.0:
        raise ModelZeroDynamicsError(f"the gait's phase must be {gen.N} numbers with a non-zero weight on the "
                                     f"unactuated coordinate, got {cvec!r}")
    vcs = _constraints(gait)
    ts, te = vcs[0].q2_start, vcs[0].q2_end
    span = te - ts
    h = span / math.ceil(span / spacing)
    lo_k, hi_k = math.ceil(MARGIN / h), math.ceil(MARGIN / h)
    # the post-impact phase of a five-link may lie below theta_start by more than the margin: widen the grid there
    x_plus = np.asarray(gait.x_plus, dtype=np.float64)
    lo_k = max(lo_k, math.ceil((ts - float(cvec @ x_plus[:gen.N])) / h + MARGIN / h))
    theta = np.asarray(ts + h * np.arange(-lo_k, int(round(span / h)) + hi_k + 1), dtype=np.float64)
    tab = _tabulate(model, p, cvec, list(vcs), theta)
    qm = np.random.default_rng(0).uniform(-0.5, 0.5, gen.N)
    qs = qm.copy()
    qs[gen.PHASE] += 0.3
    if not np.allclose(nm.module.mass_matrix(qm, p), nm.module.mass_matrix(qs, p), rtol=0, atol=1e-12):
        raise ModelZeroDynamicsError(f"the mass matrix of {model} depends on its unactuated coordinate: the momentum "
                                     "conjugate to it is not I(theta) dtheta with a gravity-only rate")
    if not np.all(tab.I > 0):
        raise ModelZeroDynamicsError("sigma / dtheta = (M Phi')_u changes sign on the grid: dtheta is not a function "
                                     "of the momentum there")
    dW = tab.kappa * tab.I
    W = np.concatenate([[0.0], np.cumsum(0.5 * h * (dW[1:] + dW[:-1]))])
    H = tab.height

    def height(x: float) -> float:
        return float(_tabulate(model, p, cvec, list(vcs), np.array([x])).height[0])

    crossings = []
    for i in np.nonzero((H[:-1] > 0) & (H[1:] <= 0))[0]:
        c = brentq(height, theta[i], theta[i + 1], xtol=1e-15, rtol=1e-15) if H[i + 1] < 0 else float(theta[i + 1])
        if float(_tabulate(model, p, cvec, list(vcs), np.array([c])).foot_x[0]) > AHEAD_MARGIN:
            crossings.append(c)
    if not crossings:
        raise ModelZeroDynamicsError("the swing foot never reaches the ground ahead on the zero-dynamics manifold")
    tm = float(min(crossings, key=lambda c: abs(c - te)))
    at_m = _tabulate(model, p, cvec, list(vcs), np.array([tm]))
    qp, dqp, impulse, foot_v = nm.module.impact_map(at_m.q[0], at_m.d1[0], p)
    qp, dqp = np.asarray(qp, dtype=np.float64), np.asarray(dqp, dtype=np.float64)
    delta = float(cvec @ dqp)
    if not delta > 0:
        raise ModelZeroDynamicsError("the impact reverses the phase rate (dtheta+ <= 0)")
    tp = float(cvec @ qp)
    if not theta[0] <= tp <= theta[-1]:
        raise ModelZeroDynamicsError(f"the post-impact phase {tp:.4f} lies outside the tabulated range")
    at_p = _tabulate(model, p, cvec, list(vcs), np.array([tp]))
    inv = float(np.max(np.abs(qp - at_p.q[0])) + np.max(np.abs(dqp / delta - at_p.d1[0])))
    if inv > 1e-6:
        raise ModelZeroDynamicsError(f"the virtual constraints are not impact invariant (error {inv:.2e}): the "
                                     "fast path does not apply")
    lam = float((at_p.I[0] * delta / at_m.I[0]) ** 2)
    period = float(gait.figures["step_period"])
    empty = np.zeros(0)
    zd = ModelZeroDynamics(gait.name, model, p, cvec, vcs, theta, W, dW, tab.I, tab.F0, tab.F1, tab.bad, tm, tp,
                           delta, lam, bool(np.asarray(impulse).ravel()[1] > 0 and np.asarray(foot_v).ravel()[1] >= 0),
                           inv, float(np.max(np.abs(at_p.d1[0]))), 3.0 * period, float("nan"), empty, empty)
    Wp, Wm = zd.W_at(tp), zd.W_at(tm)
    zstar = lam * (Wm - Wp) / (1.0 - lam) if lam < 1.0 else float("nan")
    inner = (theta > tp) & (theta < tm)
    x = np.concatenate([[tp], theta[inner], [tm]])
    zeta = zstar + np.concatenate([[Wp], W[inner], [Wm]]) - Wp
    f = np.concatenate([[at_p.I[0]], tab.I[inner], [at_m.I[0]]]) / np.sqrt(2.0 * np.maximum(zeta, 1e-300))
    t = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(x) * (f[1:] + f[:-1]))])
    return ModelZeroDynamics(**{**zd.__dict__, "zeta_star": zstar, "cycle_theta": x, "cycle_t": t})
