"""What is shown of an n-DOF biped's walk (``three-link``, ``five-link``): its samples over several steps with,
per sample, the landmark points of the model (generated ``points``: stance foot, knees, hip, torso top, swing
foot, placed on the walk's footholds), the controlled and uncontrolled velocities ``w``, ``s`` (generated
``velocities``), the coupling terms and the torques.

For n - m = 1 the uncontrolled velocity's equation (docs/methods.md) has, per actuated direction ``p``, the
coupling term ``s w_p B3^p`` (``B3[0, p, 0]`` of the generated ``coupling_coefficients``), and the coupling is
their sum ``c = sum_p s w_p B3^p``.

Two sources, the same record:
- :func:`gait_step_trajectory`: the optimiser's own step (its nodes), repeated; no compilation;
- :func:`walked_trajectory`: the closed-loop walk of :mod:`explorer.model_walk` (compiled with numba), its
  dense nodes; the torques follow from the equations of motion, ``B u = M ddq + C dq + G``, at each node.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .model import ModelError, load_model

__all__ = ["ModelTrajectory", "N_DOF_MODELS", "gait_step_trajectory", "walked_trajectory", "sample_quantities",
           "quantities_at"]

Array = NDArray[np.float64]

N_DOF_MODELS = ("three-link", "five-link")  # the n-DOF models the app walks


@dataclass(frozen=True)
class ModelTrajectory:
    """Samples ``t`` (s, from the first step's start, increasing) of an n-DOF walk: ``step`` (from 0), ``q``, ``dq``
    (K, n), ``u`` (K, m, N m), ``points`` (K, P, 2) m: world positions, rows in the order of ``point_names``),
    ``w`` (K, m) and ``s`` (K, n - m) in sqrt(kg) m/s, ``terms`` (K, m): ``s w_p B3^p`` and ``coupling`` (K,) their
    sum, in sqrt(kg) m/s^2; ``source`` says what was walked, ``reason`` why a walk stopped (empty when it did not)."""

    model: str
    gait_name: str
    source: str
    t: Array
    step: NDArray[np.int64]
    q: Array
    dq: Array
    u: Array
    points: Array
    point_names: tuple[str, ...]
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    w: Array
    s: Array
    terms: Array
    coupling: Array
    steps_completed: int
    reason: str = ""

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    @property
    def fell(self) -> bool:
        return bool(self.reason)

    @property
    def segments(self) -> tuple[tuple[int, int], ...]:
        """The links as pairs of rows of ``points`` (see :func:`_segments`)."""
        return _segments(self.point_names)

    def sample_at(self, time: float) -> int:
        """The sample at or before ``time`` (clamped to the walk)."""
        k = int(np.searchsorted(self.t, time, side="right")) - 1
        return min(max(k, 0), len(self.t) - 1)

    def summary(self) -> str:
        status = f"fell in step {self.steps_completed + 1}: {self.reason}" if self.fell else "walking"
        return f"{self.model} {self.gait_name}: {self.steps_completed} steps, {self.duration:.2f} s, {status}"


def _segments(names: tuple[str, ...]) -> tuple[tuple[int, int], ...]:
    """Links between landmark points: stance leg (foot, knee, hip), torso (hip, torso top), swing leg (hip, knee,
    foot); through the knees where the model has them."""
    ix = {name: i for i, name in enumerate(names)}
    stance = ("stance foot", "stance knee", "hip") if "stance knee" in ix else ("stance foot", "hip")
    swing = ("hip", "swing knee", "swing foot") if "swing knee" in ix else ("hip", "swing foot")
    chains = [stance, swing] + ([("hip", "torso top")] if "torso top" in ix else [])
    return tuple((ix[a], ix[b]) for chain in chains for a, b in zip(chain, chain[1:]))


def sample_quantities(model: str, p: Array, q: Array, dq: Array) -> tuple[Array, Array, Array, Array]:
    """Per sample (rows of ``q``, ``dq``): landmark points (stance foot at the origin), ``w``, ``s`` and the coupling
    terms ``s w_p B3^p`` (n - m = 1)."""
    mod = load_model(model).module
    n, m = int(mod.N), int(mod.M_INPUTS)
    if n - m != 1:
        raise ModelError(f"the coupling terms s w_p B3^p are defined here for one uncontrolled direction; "
                         f"{model} has {n - m}")
    K = q.shape[0]
    pts = np.empty((K, len(mod.POINTS), 2))
    w, s, terms = np.empty((K, m)), np.empty((K, 1)), np.empty((K, m))
    for k in range(K):
        pts[k] = mod.points(q[k], p)
        wk, sk = mod.velocities(q[k], dq[k], p)
        B3 = np.asarray(mod.coupling_coefficients(q[k], p)[2])
        w[k], s[k] = wk, sk
        terms[k] = float(sk[0]) * np.asarray(wk) * B3[0, :, 0]
    return pts, w, s, terms


def _build(gait: Any, source: str, t: Array, step: NDArray[np.int64], q: Array, dq: Array, u: Array,
           feet: Array, done: int, reason: str) -> ModelTrajectory:
    mod = load_model(gait.model).module
    p = load_model(gait.model).parameters(dict(gait.parameters))
    pts, w, s, terms = sample_quantities(gait.model, p, q, dq)
    pts = pts + feet[step][:, None, :]
    return ModelTrajectory(gait.model, gait.name, source, t, step, q, dq, u, pts, tuple(mod.POINTS),
                           tuple(mod.COORDINATES), tuple(mod.INPUTS), w, s, terms, terms.sum(axis=1), done, reason)


def gait_step_trajectory(gait: Any, steps: int = 4) -> ModelTrajectory:
    """The optimiser's own step of ``gait`` (a :class:`explorer.model_gait.ModelGait`) repeated ``steps`` times,
    each on the footprint its predecessor's swing foot left (level ground)."""
    if steps < 1:
        raise ModelError(f"steps must be at least 1, got {steps}")
    K = len(gait.t)
    T = float(gait.t[-1])
    length = float(gait.figures.get("step_length", 0.0))
    t = np.concatenate([gait.t + i * T for i in range(steps)])
    step = np.repeat(np.arange(steps, dtype=np.int64), K)
    feet = np.column_stack([length * np.arange(steps), np.zeros(steps)])
    return _build(gait, "the optimiser's own step, repeated", t, step, np.tile(gait.q, (steps, 1)),
                  np.tile(gait.dq, (steps, 1)), np.tile(gait.u, (steps, 1)), feet, steps, "")


def walked_trajectory(gait: Any, steps: int = 8, options: Any = None, terrain: Any = None) -> ModelTrajectory:
    """The closed-loop walk of ``gait`` over ``steps`` steps (:func:`explorer.model_walk.walk`, its recorded
    nodes; compiled with numba the first time) on the step heights ``terrain`` (m, one per step; default level).
    A walk that fails keeps the samples up to the failure and its reason."""
    from .kernel.multi_step import NODE_STEP, NODE_T, NODE_X, REC_DURATION, REC_FOOT_X, REC_FOOT_Y
    from .model_walk import walk

    res = walk(gait, int(steps), options=options, terrain=terrain, record=True)
    nodes = res.nodes
    assert nodes is not None
    n = res.n if res.records.size else gait.n
    step = nodes[:, NODE_STEP].astype(np.int64)
    starts = np.concatenate([[0.0], np.cumsum(res.records[:, REC_DURATION])])
    t = nodes[:, NODE_T] + starts[np.minimum(step, len(starts) - 1)]
    keep = np.concatenate([[True], np.diff(t) > 0])  # a node repeated at an event
    nodes, step, t = nodes[keep], step[keep], t[keep]
    q, dq = nodes[:, NODE_X:NODE_X + n], nodes[:, NODE_X + n:NODE_X + 2 * n]
    ddq = nodes[:, NODE_X + 3 * n:NODE_X + 4 * n]
    feet = np.zeros((int(step.max()) + 1 if len(step) else 1, 2))
    rec = res.records
    for i in range(min(len(rec), len(feet) - 1)):
        feet[i + 1] = feet[i] + (rec[i, REC_FOOT_X], rec[i, REC_FOOT_Y])
    nm = load_model(gait.model)
    mod, p = nm.module, nm.parameters(dict(gait.parameters))
    u = np.empty((len(t), gait.m))
    for k in range(len(t)):
        rhs = (mod.mass_matrix(q[k], p) @ ddq[k] + mod.coriolis_matrix(q[k], dq[k], p) @ dq[k]
               + mod.gravity_vector(q[k], p))
        u[k] = np.linalg.lstsq(np.asarray(mod.input_matrix(q[k], p)), np.ravel(rhs), rcond=None)[0]
    return _build(gait, "the closed-loop walk (explorer.model_walk)", t, step, q, dq, u, feet,
                  res.steps_completed, res.reason)


def quantities_at(traj: ModelTrajectory, parameters: dict[str, float], k: int) -> dict[str, Array]:
    """The derivation panel's quantities at sample ``k`` of ``traj`` (the generated model's functions at its
    state, the gait's ``parameters``): ``M, Y, Yp, w, s, B3, B5, ds/dt``, as for the two-link model."""
    nm = load_model(traj.model)
    mod, p = nm.module, nm.parameters(dict(parameters))
    q, dq = np.asarray(traj.q[k], dtype=float), np.asarray(traj.dq[k], dtype=float)
    Y, Yp = mod.frame(q, p)
    B = mod.coupling_coefficients(q, p)
    _, ds_dt, _ = mod.rates(q, dq, np.asarray(traj.u[k], dtype=float), p)
    return {"M": np.asarray(mod.mass_matrix(q, p), dtype=float), "Y": np.asarray(Y, dtype=float),
            "Yp": np.asarray(Yp, dtype=float), "w": traj.w[k].copy(), "s": traj.s[k].copy(),
            "B3": np.ravel(B[2]), "B5": np.ravel(B[4]), "ds/dt": np.ravel(ds_dt)}
