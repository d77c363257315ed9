"""What the app shows of one walk (no viser here): the explorer's :class:`explorer.simulate.Walk`
with its dense :class:`explorer.simulate.Trajectory`, drawn as they are, and only what the page
derives from them (:class:`ShownWalk`): the phase ``tau = (q2 - q2_start) / (q2_end - q2_start)`` of
each sample, the running integral of the coupling ``s w B3`` over each step, the footholds.

:func:`closed_loop` walks a gait (:func:`explorer.simulate.walk`) under the :class:`Settings` of a
session. Until the compiled walker is ready (:mod:`.warmup`) a session shows :func:`gait_step`, the
gait's own optimised step repeated, as a :class:`Walk` of the same kind, its samples' quantities from
the generated model code (no compilation).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..gait import Gait
from ..generated.two_link_walker import P_L
from ..model import load_model
from ..walk_settings import WalkSettings

if TYPE_CHECKING:  # explorer.simulate imports numba (seconds): imported where a walk is made
    from ..simulate import Trajectory, Walk

__all__ = ["Settings", "ShownWalk", "shown", "closed_loop", "gait_step", "TABLE_I", "plant_and_controller",
           "phase_at", "step_integral", "sample_at", "frame_at", "quantities_at", "limit_cycle_curve", "DERIVED"]

Array = NDArray[np.float64]

TABLE_I = ("L", "Lc", "m", "mH", "I", "g")  # the model parameters the app offers as sliders (Table I)


@dataclass(frozen=True)
class Settings:
    """A session's choices for the walk: model parameters (Table I, the controller's nominal model),
    gains, terrain noise (``terrain_sigma_cm``, in cm as in docs/methods.md#uneven-terrain) and seed, the
    plant's hip-mass mismatch (``mismatch_pct``: plant ``mH = (1 + pct/100) mH``) and the number of steps."""

    params: dict[str, float] = field(default_factory=dict)
    Kp: float = WalkSettings.Kp  # the walkers' default gains
    Kd: float = WalkSettings.Kd
    terrain_sigma_cm: float = 0.0
    seed: int = 0
    mismatch_pct: float = 0.0
    steps: int = 8

    def with_param(self, name: str, value: float) -> Settings:
        return replace(self, params={**self.params, name: float(value)})


@dataclass(frozen=True)
class ShownWalk:
    """A walk on show: ``walk`` (its ``trajectory`` is the dense one) and what the page derives from it,
    per sample ``phase`` and ``coupling_integral`` (over the current step), per step ``footholds`` (where
    the step's stance foot stands); ``source`` says what was walked, ``leg_length`` is the plant's."""

    gait: Gait
    walk: Walk
    source: str
    leg_length: float
    phase: Array
    coupling_integral: Array
    footholds: Array

    @property
    def trajectory(self) -> Trajectory:
        tr = self.walk.trajectory
        assert tr is not None  # checked by shown()
        return tr

    @property
    def gait_name(self) -> str:
        return self.gait.name

    @property
    def duration(self) -> float:
        t = self.trajectory.t
        return float(t[-1]) if len(t) else 0.0

    @property
    def steps_completed(self) -> int:
        return self.walk.steps_completed

    @property
    def fell(self) -> bool:
        return self.walk.fell

    @property
    def reason(self) -> str:
        return self.walk.reason

    def series(self, name: str) -> Array:
        """A per-sample quantity by name: ``phase``, ``coupling_integral``, or a :class:`Trajectory` field."""
        if name in DERIVED:
            return np.asarray(getattr(self, name), dtype=float)
        return np.asarray(getattr(self.trajectory, name), dtype=float)

    def summary(self) -> str:
        """One line: steps, mean step velocity, SCOT and J_coup, and the fall with its reason."""
        steps = self.walk.steps
        n = len(steps)
        vel = f"{self.walk.mean_step_velocity:.3f} m/s" if n else "-"
        scot = f"{self.walk.mean_scot:.4f}" if n else "-"
        jc = f"{np.mean([r.j_coup for r in steps]):.4f} √kg·m/s" if n else "-"
        text = f"{self.gait.name}: {n} step(s), mean velocity {vel}, SCOT {scot}, J_coup {jc}"
        if self.fell:
            text += f" | FELL: {self.reason}"
        return text


DERIVED = ("phase", "coupling_integral")  # the per-sample quantities the page derives (see ShownWalk)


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


def step_integral(t: Array, c: Array, step: NDArray[np.int64]) -> Array:
    """Running trapezoidal integral of ``c`` over ``t``, restarting at each step."""
    out = np.zeros(len(t))
    for k in range(1, len(t)):
        if step[k] == step[k - 1]:
            out[k] = out[k - 1] + 0.5 * (c[k] + c[k - 1]) * (t[k] - t[k - 1])
    return out


def phase_at(gait: Gait, q2: Array) -> Array:
    return (np.asarray(q2, dtype=float) - gait.q2_start) / (gait.q2_end - gait.q2_start)


def shown(gait: Gait, walk: Walk, *, leg_length: float, source: str) -> ShownWalk:
    """``walk`` (with its dense trajectory) and what the page derives from it."""
    tr = walk.trajectory
    if tr is None or len(tr.t) < 2:
        raise ValueError("the walk has no dense trajectory to show")
    step = np.asarray(tr.step, dtype=np.int64)
    stance = np.asarray(tr.stance_foot, dtype=float)
    first = [int(np.argmax(step == k)) for k in np.unique(step)]
    return ShownWalk(gait, walk, source, float(leg_length), phase_at(gait, tr.q[:, 1]),
                     step_integral(tr.t, tr.coupling, step), stance[first] if first else stance[:1])


CLOSED_LOOP = "closed-loop simulation (HZD controller)"
PASSIVE = ("closed-loop simulation (HZD controller) of the passive limit cycle: its virtual constraint fitted "
           "to the unpowered walk down the slope, so the hip torque stays near zero")


def closed_loop(gait: Gait, settings: Settings, *, samples_per_step: int = 40) -> ShownWalk:
    """The closed-loop walk of ``gait`` under ``settings`` (plant with the mismatch, controller nominal,
    seeded terrain). Raises ``ModelError`` for invalid parameters."""
    from .. import simulate  # imported on first use: numba's import alone takes seconds

    plant, controller = plant_and_controller(gait, settings)
    options = simulate.WalkOptions(plant=plant, controller=controller, Kp=settings.Kp, Kd=settings.Kd, rtol=1e-8,
                                   atol=1e-10)
    walk = simulate.walk(gait, settings.steps, terrain_sigma=settings.terrain_sigma_cm / 100.0, seed=settings.seed,
                         dense=True, samples_per_step=samples_per_step, options=options)
    source = PASSIVE if gait.objective.get("name") == "passive" else CLOSED_LOOP
    return shown(gait, walk, leg_length=plant["L"], source=source)


def gait_step(gait: Gait, settings: Settings, *, reason: str) -> ShownWalk:
    """The gait's own optimised step repeated ``settings.steps`` times, not simulated (``reason`` says why),
    as a :class:`Walk`: per sample the generated model's ``velocities``, ``coupling_coefficients``,
    ``forward_dynamics``, ``ground_reaction`` and ``points`` at the gait's parameters; per step the gait's
    figures."""
    from ..simulate import StepRecord, Trajectory, Walk

    tr, fig = gait.trajectory, gait.figures
    model = load_model(gait.model)
    mod, p = model.module, model.parameters(gait.parameters)
    q = np.column_stack([tr["q1"], tr["q2"]])
    dq = np.column_stack([tr["dq1"], tr["dq2"]])
    u = np.asarray(tr["u"], dtype=float)
    m = len(u)
    out = np.empty((m, 5))  # s, w, B3, Ft, Fn
    for k in range(m):
        w, s = mod.velocities(q[k], dq[k], p)
        B3 = mod.coupling_coefficients(q[k], p)[2]
        F = mod.ground_reaction(q[k], dq[k], mod.forward_dynamics(q[k], dq[k], u[k:k + 1], p), p)
        out[k] = float(s[0]), float(w[0]), float(np.ravel(B3)[0]), float(F[0]), float(F[1])
    P = np.array([mod.points(qk, p) for qk in q])  # (m, 3, 2): stance foot, hip, swing foot
    n = max(1, settings.steps)
    T, D = float(tr["t"][-1] - tr["t"][0]), float(fig["step_length"])
    gamma = float(gait.parameters.get("gamma", 0.0))
    foot = np.repeat(np.array([[i * D * np.cos(gamma), -i * D * np.sin(gamma)] for i in range(n)]), m, axis=0)
    s, w, B3 = (np.tile(out[:, i], n) for i in range(3))
    trajectory = Trajectory(np.concatenate([tr["t"] - tr["t"][0] + i * T for i in range(n)]), np.tile(q, (n, 1)),
                            np.tile(dq, (n, 1)), np.tile(u, n), np.tile(out[:, 4], n), np.tile(out[:, 3], n), s, w, B3,
                            s * w * B3, np.repeat(np.arange(n), m).astype(np.int64), foot,
                            foot + np.tile(P[:, 1], (n, 1)), foot + np.tile(P[:, 2], (n, 1)))
    steps = [StepRecord(i, D, T, float(fig["speed"]), float(fig["scot"]), float(fig["j_coup"]), 0.0, gait.x_plus,
                        gait.x_minus, gait.x_plus) for i in range(n)]
    return shown(gait, Walk(steps, False, "", trajectory), leg_length=float(p[P_L]),
                 source=f"the gait's own step repeated, not simulated: {reason}")


def sample_at(view: ShownWalk, time: float) -> int:
    """Index of the last sample at or before ``time`` (clamped to the walk)."""
    t = view.trajectory.t
    k = int(np.searchsorted(t, time, side="right")) - 1
    return min(max(k, 0), len(t) - 1)


def frame_at(gait: Gait, settings: Settings, q: Array) -> tuple[Array, Array]:
    """The M-orthonormal frame ``(Y, Yp)`` at configuration ``q`` under the plant's parameters (the
    generated model's ``frame``): ``Y`` spans the input's directions, ``Yp`` the uncontrolled one, so
    that ``dq = w Y + s Yp``."""
    plant, _ = plant_and_controller(gait, settings)
    model = load_model(gait.model)
    Y, Yp = model.module.frame(np.asarray(q, dtype=float), model.parameters(plant))
    return np.asarray(Y, dtype=float), np.asarray(Yp, dtype=float)


def quantities_at(gait: Gait, settings: Settings, view: ShownWalk, k: int) -> dict[str, Array]:
    """The derivation panel's quantities at sample ``k`` of ``view`` (the plant's parameters, the
    generated model's functions at the trajectory's state): ``M, Y, Yp, w, s, B3, B5, ds/dt``."""
    plant, _ = plant_and_controller(gait, settings)
    model = load_model(gait.model)
    mod, p = model.module, model.parameters(plant)
    tr = view.trajectory
    q, dq = np.asarray(tr.q[k], dtype=float), np.asarray(tr.dq[k], dtype=float)
    Y, Yp = mod.frame(q, p)
    w, s = mod.velocities(q, dq, p)
    B = mod.coupling_coefficients(q, p)
    _, ds_dt, _ = mod.rates(q, dq, np.atleast_1d(tr.u[k]), p)
    return {"M": np.asarray(mod.mass_matrix(q, p), dtype=float), "Y": np.asarray(Y, dtype=float),
            "Yp": np.asarray(Yp, dtype=float), "w": np.ravel(w), "s": np.ravel(s), "B3": np.ravel(B[2]),
            "B5": np.ravel(B[4]), "ds/dt": np.ravel(ds_dt)}


def limit_cycle_curve(gait: Gait, settings: Settings, samples: int = 80) -> tuple[Array, Array] | None:
    """``(q2, dq2)`` along one step of the closed-loop limit cycle under ``settings`` (flat ground; the
    fixed point by Newton on the Poincare map, :func:`explorer.simulate.limit_cycle`), or ``None`` where
    there is none."""
    from .. import simulate

    plant, controller = plant_and_controller(gait, settings)
    problem = simulate.WalkerProblem.build(gait, simulate.WalkOptions(plant=plant, controller=controller,
                                                                      Kp=settings.Kp, Kd=settings.Kd))
    cycle = simulate.limit_cycle(gait, problem=problem)
    if not cycle.ok:
        return None
    r = simulate.walk(gait, 1, x0=cycle.fixed_point, dense=True, samples_per_step=samples, problem=problem)
    if r.fell or r.trajectory is None:
        return None
    return np.asarray(r.trajectory.q, dtype=float)[:, 1], np.asarray(r.trajectory.dq, dtype=float)[:, 1]
