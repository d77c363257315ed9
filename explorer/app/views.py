"""What the app shows of one walk: plain arrays for the 3D scene and the plots (no viser here).

:func:`walk_view` runs the closed-loop walk (:func:`explorer.simulate.walk`) of a gait under the
:class:`Settings` of a session and packs the dense trajectory into a :class:`WalkView`:

- time ``t`` and, per sample, the step index, the phase ``tau = (q2 - q2_start) / (q2_end - q2_start)``,
  the hip torque ``u``, the ground forces ``Fn, Ft``, the velocities ``s, w``, ``B3``, the coupling
  ``c = s w B3`` and its running integral over the current step;
- world positions (``x`` forward, ``y`` up) of the stance foot, the hip and the swing foot;
- per step: the foothold (where the step's stance foot stands), ``J_coup = integral s w B3 dt`` and
  the SCOT; whether the walk fell, and why.

Where :mod:`explorer.simulate` is not available, :func:`nominal_view` shows the gait's own
(optimised) step repeated, and says so in :attr:`WalkView.source`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..gait import Gait
from ..model import load_model

__all__ = ["Settings", "WalkView", "walk_view", "nominal_view", "TABLE_I", "plant_and_controller", "phase_at",
           "sample_at", "frame_at", "quantities_at", "limit_cycle_curve"]

Array = NDArray[np.float64]

TABLE_I = ("L", "Lc", "m", "mH", "I", "g")  # the model parameters the app offers as sliders (Table I)


@dataclass(frozen=True)
class Settings:
    """A session's choices for the walk: model parameters (Table I, the controller's nominal model),
    gains, terrain noise (``terrain_sigma_cm``, in cm as in docs/methods.md#uneven-terrain) and seed, the
    plant's hip-mass mismatch (``mismatch_pct``: plant ``mH = (1 + pct/100) mH``) and the number of steps."""

    params: dict[str, float] = field(default_factory=dict)
    Kp: float = 500.0
    Kd: float = 10.0
    terrain_sigma_cm: float = 0.0
    seed: int = 0
    mismatch_pct: float = 0.0
    steps: int = 8

    def with_param(self, name: str, value: float) -> Settings:
        return replace(self, params={**self.params, name: float(value)})


@dataclass(frozen=True)
class WalkView:
    """Arrays of one walk for the scene and the plots (see the module docstring)."""

    gait_name: str
    source: str
    t: Array
    step: NDArray[np.int64]
    tau: Array
    q: Array
    u: Array
    Fn: Array
    Ft: Array
    s: Array
    w: Array
    B3: Array
    coupling: Array
    coupling_integral: Array
    stance: Array
    hip: Array
    swing: Array
    footholds: Array
    step_j_coup: Array
    step_scot: Array
    step_velocity: Array
    fell: bool
    reason: str
    leg_length: float
    dq: Array | None = None  # per sample (q1', q2'), where known

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    @property
    def steps_completed(self) -> int:
        return len(self.step_j_coup)

    def summary(self) -> str:
        """One line: steps, mean step velocity, SCOT and J_coup, and the fall with its reason."""
        n = self.steps_completed
        vel = f"{np.mean(self.step_velocity):.3f} m/s" if n else "-"
        scot = f"{np.mean(self.step_scot):.4f}" if n else "-"
        jc = f"{np.mean(self.step_j_coup):.4f}" if n else "-"
        text = f"{self.gait_name}: {n} step(s), mean velocity {vel}, SCOT {scot}, J_coup {jc}"
        if self.fell:
            text += f" | FELL: {self.reason}"
        return text


def plant_and_controller(gait: Gait, settings: Settings) -> tuple[dict[str, float], dict[str, float]]:
    """The plant's and the controller's parameters: the gait's, overridden by the sliders; the plant's
    hip mass scaled by the mismatch. Raises ``ModelError`` for an invalid value."""
    model = load_model(gait.model)
    controller = {**gait.parameters, **settings.params}
    model.parameters(controller)  # validates
    plant = dict(controller)
    plant["mH"] = controller["mH"] * (1.0 + settings.mismatch_pct / 100.0)
    model.parameters(plant)
    return plant, controller


def _quantities(gait: Gait, p: Array, q: Array, dq: Array, u: Array) -> dict[str, Array]:
    """``s, w, B3, coupling, Fn, Ft`` along samples (generated model functions)."""
    mod = load_model(gait.model).module
    n = len(q)
    out = {k: np.empty(n) for k in ("s", "w", "B3", "coupling", "Fn", "Ft")}
    for k in range(n):
        w, s = mod.velocities(q[k], dq[k], p)
        B3 = mod.coupling_coefficients(q[k], p)[2]
        ddq = mod.forward_dynamics(q[k], dq[k], np.atleast_1d(u[k]), p)
        F = mod.ground_reaction(q[k], dq[k], ddq, p)
        out["s"][k], out["w"][k], out["B3"][k] = float(s[0]), float(w[0]), float(np.ravel(B3)[0])
        out["coupling"][k] = out["s"][k] * out["w"][k] * out["B3"][k]
        out["Ft"][k], out["Fn"][k] = float(F[0]), float(F[1])
    return out


def _step_integral(t: Array, c: Array, step: NDArray[np.int64]) -> Array:
    """Running trapezoidal integral of ``c`` over ``t``, restarting at each step."""
    out = np.zeros(len(t))
    for k in range(1, len(t)):
        if step[k] == step[k - 1]:
            out[k] = out[k - 1] + 0.5 * (c[k] + c[k - 1]) * (t[k] - t[k - 1])
    return out


def phase_at(gait: Gait, q2: Array) -> Array:
    return (np.asarray(q2, dtype=float) - gait.q2_start) / (gait.q2_end - gait.q2_start)


def nominal_view(gait: Gait, settings: Settings, *, reason: str = "") -> WalkView:
    """The gait's optimised step repeated ``settings.steps`` times (no simulation), for when the
    closed-loop simulation is not available; ``reason`` says why."""
    tr = gait.trajectory
    model = load_model(gait.model)
    p = model.parameters(gait.parameters)
    q1 = np.column_stack([tr["q1"], tr["q2"]])
    dq1 = np.column_stack([tr["dq1"], tr["dq2"]])
    base = _quantities(gait, p, q1, dq1, tr["u"])
    T = float(tr["t"][-1] - tr["t"][0])
    D = gait.figures["step_length"]
    steps = max(1, settings.steps)
    reps = np.arange(steps)
    m = len(tr["t"])
    t = np.concatenate([tr["t"] - tr["t"][0] + i * T for i in reps])
    step = np.repeat(reps, m).astype(np.int64)
    P = np.array([model.module.points(q, p) for q in q1])  # (m, 3, 2)
    gamma = float(gait.parameters.get("gamma", 0.0))
    foot = np.array([[i * D * np.cos(gamma), -i * D * np.sin(gamma)] for i in reps])
    stance = np.repeat(foot, m, axis=0)
    hip = stance + np.tile(P[:, 1], (steps, 1))
    swing = stance + np.tile(P[:, 2], (steps, 1))
    tile = {k: np.tile(v, steps) for k, v in base.items()}
    fig = gait.figures
    return WalkView(gait.name, "the gait's own step repeated, not simulated: " + (reason or "no simulation"), t, step,
                    np.tile(phase_at(gait, tr["q2"]), steps), np.tile(q1, (steps, 1)), np.tile(tr["u"], steps),
                    tile["Fn"], tile["Ft"], tile["s"], tile["w"], tile["B3"], tile["coupling"],
                    _step_integral(t, tile["coupling"], step), stance, hip, swing, foot,
                    np.full(steps, fig["j_coup"]), np.full(steps, fig["scot"]), np.full(steps, fig["speed"]),
                    False, "", float(p[0]), np.tile(dq1, (steps, 1)))


def _walk_module() -> Any:
    try:
        from .. import simulate
    except ImportError:
        return None
    return simulate


def walk_view(gait: Gait, settings: Settings, *, samples_per_step: int = 40) -> WalkView:
    """The closed-loop walk of ``gait`` under ``settings`` (plant with the mismatch, controller nominal,
    seeded terrain), packed for display. Raises ``ModelError`` for invalid parameters."""
    plant, controller = plant_and_controller(gait, settings)
    sim = _walk_module()
    if sim is None:
        return nominal_view(gait, settings, reason="the closed-loop simulation (explorer.simulate) is not merged yet")
    walk = sim.walk(gait, settings.steps, plant=plant, controller=controller, Kp=settings.Kp, Kd=settings.Kd,
                    terrain_sigma=settings.terrain_sigma_cm / 100.0, seed=settings.seed, dense=True,
                    samples_per_step=samples_per_step, rtol=1e-8, atol=1e-10)
    return view_of_walk(gait, walk, leg_length=plant["L"])


def view_of_walk(gait: Gait, walk: Any, *, leg_length: float) -> WalkView:
    """Pack a :class:`explorer.simulate.Walk` (dense trajectory) as a :class:`WalkView`."""
    tr = walk.trajectory
    steps = list(walk.steps)
    if tr is None or len(tr.t) < 2:
        raise ValueError("the walk has no dense trajectory to show")
    t = np.asarray(tr.t, dtype=float)
    step = np.asarray(tr.step, dtype=np.int64)
    coupling = np.asarray(tr.coupling, dtype=float)
    stance = np.asarray(tr.stance_foot, dtype=float)
    first = [int(np.argmax(step == k)) for k in np.unique(step)]
    footholds = stance[first] if first else stance[:1]
    q = np.asarray(tr.q, dtype=float)
    source = "closed-loop simulation (HZD controller)"
    if gait.objective.get("name") == "passive":
        source = ("closed-loop simulation (HZD controller) of the passive limit cycle: its virtual constraint fitted "
                  "to the unpowered walk down the slope, so the hip torque stays near zero")
    return WalkView(gait.name, source, t, step, phase_at(gait, q[:, 1]), q,
                    np.asarray(tr.u, dtype=float).reshape(len(t), -1)[:, 0], np.asarray(tr.Fn, dtype=float),
                    np.asarray(tr.Ft, dtype=float), np.asarray(tr.s, dtype=float), np.asarray(tr.w, dtype=float),
                    np.asarray(tr.B3, dtype=float), coupling, _step_integral(t, coupling, step), stance,
                    np.asarray(tr.hip, dtype=float), np.asarray(tr.swing_foot, dtype=float), footholds,
                    np.array([r.j_coup for r in steps], dtype=float), np.array([r.scot for r in steps], dtype=float),
                    np.array([r.velocity for r in steps], dtype=float), bool(walk.fell), str(walk.reason or ""),
                    float(leg_length), np.asarray(tr.dq, dtype=float))


def sample_at(view: WalkView, time: float) -> int:
    """Index of the last sample at or before ``time`` (clamped to the walk)."""
    k = int(np.searchsorted(view.t, time, side="right")) - 1
    return min(max(k, 0), len(view.t) - 1)


def frame_at(gait: Gait, settings: Settings, q: Array) -> tuple[Array, Array]:
    """The M-orthonormal frame ``(Y, Yp)`` at configuration ``q`` under the plant's parameters (the
    generated model's ``frame``): ``Y`` spans the input's directions, ``Yp`` the uncontrolled one, so
    that ``dq = w Y + s Yp``."""
    plant, _ = plant_and_controller(gait, settings)
    model = load_model(gait.model)
    Y, Yp = model.module.frame(np.asarray(q, dtype=float), model.parameters(plant))
    return np.asarray(Y, dtype=float), np.asarray(Yp, dtype=float)


def quantities_at(gait: Gait, settings: Settings, view: WalkView, k: int) -> dict[str, Array]:
    """The derivation panel's quantities at sample ``k`` of ``view`` (the plant's parameters, the
    generated model's functions): ``M, Y, Yp, w, s, B3, B5, ds/dt``; ``dq = w Y + s Yp``."""
    plant, _ = plant_and_controller(gait, settings)
    model = load_model(gait.model)
    mod, p = model.module, model.parameters(plant)
    q = np.asarray(view.q[k], dtype=float)
    Y, Yp = mod.frame(q, p)
    w, s = np.atleast_1d(view.w[k]), np.atleast_1d(view.s[k])
    dq = np.asarray(Y, dtype=float) @ w + np.asarray(Yp, dtype=float) @ s
    B = mod.coupling_coefficients(q, p)
    _, ds_dt, _ = mod.rates(q, dq, np.atleast_1d(view.u[k]), p)
    return {"M": np.asarray(mod.mass_matrix(q, p), dtype=float), "Y": np.asarray(Y, dtype=float),
            "Yp": np.asarray(Yp, dtype=float), "w": w, "s": s, "B3": np.ravel(B[2]), "B5": np.ravel(B[4]),
            "ds/dt": np.ravel(ds_dt)}


def limit_cycle_curve(gait: Gait, settings: Settings, samples: int = 80) -> tuple[Array, Array] | None:
    """``(q2, dq2)`` along one step of the closed-loop limit cycle under ``settings`` (flat ground; the
    fixed point by Newton on the Poincare map, :func:`explorer.simulate.limit_cycle`), or ``None`` where
    there is none (or no simulation)."""
    sim = _walk_module()
    if sim is None:
        return None
    plant, controller = plant_and_controller(gait, settings)
    options = {"plant": plant, "controller": controller, "Kp": settings.Kp, "Kd": settings.Kd}
    cycle = sim.limit_cycle(gait, **options)
    if not cycle.ok:
        return None
    r = sim.walk(gait, 1, x0=cycle.fixed_point, dense=True, samples_per_step=samples, **options)
    if r.fell or r.trajectory is None:
        return None
    return np.asarray(r.trajectory.q, dtype=float)[:, 1], np.asarray(r.trajectory.dq, dtype=float)[:, 1]
