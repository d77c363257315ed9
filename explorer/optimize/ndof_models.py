"""The optimised n-DOF models with one degree of underactuation (``three-link``, ``five-link``): what the
general transcription (:mod:`.ndof_nlp`) needs to know about each, and their constraint presets.

Per model (:class:`ModelSpec`): the generated NumPy and CasADi modules, the actuated coordinates (one
virtual constraint each, in the model's order) and the unactuated one, the linear phase variable
``theta = phase . q`` (docs/methods.md#gait-optimisation-of-the-n-dof-models), the swing-foot
clearance rule, and the constraint presets (a Table II analogue per model):

- ``three-link`` ``spec``: the two-link's Table II with the torque limit raised to 50 N m per hip motor
  (the three-link weighs 35 kg against the two-link's 16 kg, and the torso motor holds a 10 kg torso
  whose centre of mass is 0.5 m above the hip: 49 N m at 90 degrees of lean), slew 50 N m / 0.01 s;
  joint ranges ``|q1|, |q2| <= pi/3`` as the two-link and ``|q3| <= pi/2`` for the torso; the swing
  foot not below the ground over the first and last 40 % of the step (straight legs pass at mid-step).
- ``five-link`` ``spec``: the model of RABBIT, the five-link biped of Chevallereau, Abba, Aoustin, Plestan,
  Westervelt, Canudas-de-Wit and Grizzle, "RABBIT: a testbed for advanced control theory", IEEE Control Systems
  Magazine 23(5), 2003, whose parameters are also tabulated in Westervelt, Grizzle, Chevallereau, Choi and
  Morris, *Feedback Control of Dynamic Bipedal Robot Locomotion*, CRC Press, 2007 (the RABBIT chapter's parameter
  table). The generated model's defaults (``derivations/models/five_link.py``) are: torso 12 kg, 0.625 m, inertia
  1.33 kg m^2, centre of mass 0.24 m above the hip; thighs (femurs) 6.8 kg, 0.4 m, 0.47 kg m^2, centre of mass
  0.11 m from the hip; shins (tibias) 3.2 kg, 0.4 m, 0.20 kg m^2, centre of mass 0.24 m from the knee.
  **Checked** against two public re-implementations of the book's RABBIT model (one adapted from the book's
  companion code): both give these masses, lengths and centre-of-mass distances (the torso as 0.63 m, the 0.625 m
  of the papers rounded; the torso length enters only the drawing), one of them these three inertias. **Not
  checked** against the papers themselves (not at hand), nor whether the inertias are about the centres of mass,
  as this model takes them. **Not modelled**: the motors' rotor inertia reflected through RABBIT's 50:1 gear
  reduction (from the same re-implementation: 3.32e-4 kg m^2 per rotor, about 0.83 kg m^2 at the joint). Torque
  limits 150 N m at hips and knees: **not checked** (written from memory as the peak torque of RABBIT's geared
  motors; no source found), slew 150 N m / 0.01 s (this project's choice); knees only bend forward (``-pi/2 <= ks
  <= 0``, ``0 <= kw <= pi/2``, no hyperextension), hips within ``pi/2`` and the stance shin within ``pi/3`` of
  the vertical; the swing foot not below the ground at any point and at least ``clearance = 0.03 m`` above it from
  mid-step until the last ``swing_window`` (10 %) of the step (a foot that meets the ground ahead of the stance foot
  earlier touches down off the guard).

Both: friction coefficient 0.6, normal force >= 20 N, swing-foot speed <= 0.10 m/s along the ground over
the last 10 % of the step, step length 0.30..0.95 m, period 0.50..1.20 s (Table II's).
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from functools import cache
from types import ModuleType

import numpy as np
from numpy.typing import NDArray

from ..model import NumericModel

__all__ = ["ModelSpec", "NDOF_MODELS", "model_spec", "NDOF_LIMITS", "SPEC_SPEED_RANGES", "speed_range_text",
           "FIVE_LINK_BETWEEN_TOL", "FIVE_LINK_GAMMA_MIN"]

Array = NDArray[np.float64]

_COMMON = {"friction": 0.6, "fn_min": 20.0, "swing_speed": 0.10, "swing_window": 0.10, "D_min": 0.30,
           "D_max": 0.95, "T_min": 0.50, "T_max": 1.20}
_P3 = math.pi / 3
_P2 = math.pi / 2
# per model: preset -> limits; per-coordinate ranges "<name>_min"/"<name>_max", per-input "torque_<input>",
# "slew_<input>" (N m / s), "clearance" (m, swing-foot height from mid-step to the last swing_window; 0: none)
NDOF_LIMITS: dict[str, dict[str, dict[str, float]]] = {
    "three-link": {"spec": {**_COMMON, "q1_min": -_P3, "q1_max": _P3, "q2_min": -_P3, "q2_max": _P3,
                            "q3_min": -_P2, "q3_max": _P2, "torque_u_hip": 50.0, "torque_u_torso": 50.0,
                            "slew_u_hip": 50.0 / 0.01, "slew_u_torso": 50.0 / 0.01, "clearance": 0.0}},
    "five-link": {"spec": {**_COMMON, "ks_min": -_P2, "ks_max": 0.0, "hs_min": -_P2, "hs_max": _P2,
                           "hw_min": -_P2, "hw_max": _P2, "kw_min": 0.0, "kw_max": _P2, "th_min": -_P3,
                           "th_max": _P3, **{f"torque_u_{j}": 150.0 for j in ("ks", "hs", "hw", "kw")},
                           **{f"slew_u_{j}": 150.0 / 0.01 for j in ("ks", "hs", "hw", "kw")}, "clearance": 0.03}},
}
for _m in NDOF_LIMITS.values():  # the actuator limits lifted (feasibility studies)
    _m["relaxed-actuator-free"] = {k: (1e3 if k.startswith("torque_") else 1e5 if k.startswith("slew_") else v)
                                   for k, v in _m["spec"].items()}


FIVE_LINK_BETWEEN_TOL = 0.05
"""rad/s^2: the five-link's bound on the unactuated dynamics' residual halfway between the points inside the NLP
(``dynamics-between``; docs/methods.md#gait-optimisation-of-the-n-dof-models)."""

FIVE_LINK_GAMMA_MIN = 0.5
"""The five-link's least ``dq_u/dtheta`` along its virtual constraints (``phase-coordinate``;
docs/methods.md#gait-optimisation-of-the-n-dof-models): its phase ``theta = ks/2 + th`` contains the actuated stance
knee, so the constraints can make ``theta`` stall against the unactuated ``th`` (the SCOT gait keeps 1.0-1.2; the
coupling gaits solved without the rows crossed 0)."""

SPEC_SPEED_RANGES: dict[str, tuple[float, float, float | None]] = {
    "three-link": (0.30, 1.20, 1.30),
    "five-link": (0.30, 1.90, None),
}
"""Per model, from the ``spec`` preset's SCOT sweep in 0.1 m/s steps (``python -m explorer.optimize.ndof_range``;
docs/methods.md#gait-optimisation-of-the-n-dof-models): the lowest and the highest speed that gave a gait, and the
speed above them at which none was found (above it a request is refused before any solve; ``None``: the sweep found
gaits up to what the step-length and period bounds allow). The five-link's was swept again with the clearance from
mid-step on (``mid-step-clearance``): the same range (no gait at 0.70 m/s, where IPOPT stopped at its iteration limit
from both guesses, between speeds that solve)."""


def speed_range_text(model: str) -> str:
    """The sentence that states ``model``'s feasible speed range under ``spec``."""
    lo, hi, none = SPEC_SPEED_RANGES[model]
    above = f"none at {none:.2f} m/s" if none is not None else "the step-length and period bounds allow no more"
    return (f"under the spec preset, {model} has gaits from {lo:.2f} to {hi:.2f} m/s (mid-point {(lo + hi) / 2:.2f} "
            f"m/s; {above})")


@dataclass(frozen=True)
class ModelSpec:
    """One optimised n-DOF model. ``phase`` are the coefficients ``c`` of ``theta = c . q``; ``actuated``
    and ``unactuated`` are coordinate indices; ``clearance_windows`` the fractions of the step (as
    ``(start, end)`` of ``t / T``) over which the swing foot is not below the ground. ``hzd_from_free``: the
    five-link's HZD-consistent NLP (four outputs) is not solved from the heuristic guesses in reasonable time,
    so it starts from the free solve. ``implicit``: the form of the dynamics in the NLP
    (:func:`.ndof_nlp.ndof_transcription`); implicit for both models (the built-in gaits were solved so). With
    the five-link's ``dynamics-between`` rows, ``benchmarks/optimize.py --models`` finds its HZD-consistent SCOT
    solve faster implicit (49 iterations, 5.9 s CPU, against 63 and 12.4 s explicit; load 4-7), the reverse of
    what it found without them (62 explicit against 283 implicit).
    ``between_tol``: the bound of the NLP's rows on the unactuated dynamics' residual halfway between the points
    (``dynamics-between``, :func:`.ndof_nlp.ndof_transcription`; 0: no rows), the five-link's
    :data:`FIVE_LINK_BETWEEN_TOL`."""

    name: str
    numpy: ModuleType
    casadi: ModuleType
    phase: tuple[float, ...]
    clearance_windows: tuple[tuple[float, float], ...]
    hzd_from_free: bool = False  # HZD-consistent solves start from the solve without the virtual constraints
    implicit: bool = True  # the NLP's dynamics as rows M ddq + ... = 0 (True) or ddq = M^-1 (...) inline
    between_tol: float = 0.0  # rad/s^2: the bound of the NLP's dynamics-between rows (0: none; ndof_nlp)
    fn_between: bool = False  # normal-force-between rows: Fn >= fn_min also halfway between the points
    #: the least ``gamma = dq_u/dtheta = (1 - sum_a c_a h_a'(tau) / span) / c_u`` on the virtual constraints (the
    #: ``phase-coordinate`` rows, :func:`.ndof_constraints.phase_gamma`; 0: none): where ``gamma`` vanishes the
    #: outputs and ``theta`` are no coordinates, the decoupling matrix is singular and the zero dynamics blow up
    gamma_min: float = 0.0

    @property
    def n(self) -> int:
        return NumericModel(self.name, self.numpy).n  # as the explorer reads this generated module

    @property
    def m(self) -> int:
        return NumericModel(self.name, self.numpy).m

    @property
    def coordinates(self) -> tuple[str, ...]:
        return tuple(self.numpy.COORDINATES)

    @property
    def inputs(self) -> tuple[str, ...]:
        return tuple(self.numpy.INPUTS)

    @property
    def actuated(self) -> tuple[int, ...]:
        return tuple(i for i, a in enumerate(self.numpy.ACTUATED) if a)

    @property
    def unactuated(self) -> int:
        (u,) = (i for i, a in enumerate(self.numpy.ACTUATED) if not a)
        return u

    def limits(self, preset: str) -> dict[str, float]:
        presets = NDOF_LIMITS[self.name]
        if preset not in presets:
            raise ValueError(f"unknown constraint preset {preset!r} for {self.name} (known: {', '.join(presets)})")
        return presets[preset]

    def guess(self, T: float, D: float, s: Array) -> tuple[Array, Array]:
        """A symmetric step of period ``T`` and length ``D`` at normalised times ``s``: ``(X (2n x K), U (m x K))``,
        zero torque, velocities by differentiating the positions."""
        if self.name == "three-link":
            a = math.asin(min(0.95, D / 2.0))
            q2 = -a + 2 * a * s
            q1 = -2 * a * np.cos(np.pi * s)
            q = np.vstack([q1, q2, 0.05 - q2])  # torso 0.05 rad ahead of the vertical
        else:
            k_s = -0.15  # a slightly bent stance knee; thigh and shin of equal length: leg 2 l cos(k/2)
            leg = 2 * 0.4 * math.cos(k_s / 2)
            a = math.asin(min(0.9, D / (2 * leg)))
            phi_s = -a + 2 * a * s  # foot-to-hip angles from the vertical, stance and swing leg
            phi_w = a - 2 * a * s
            ks = np.full_like(s, k_s)
            kw = -k_s + 0.6 * np.sin(np.pi * s)  # the swing knee bends at mid-step
            torso = np.full_like(s, 0.05)
            th = phi_s - ks / 2
            b2 = phi_s + ks / 2
            b4 = phi_w - kw / 2
            q = np.vstack([ks, torso - b2, b4 - torso, kw, th])
        dq = np.gradient(q, s * T, axis=1)
        return np.vstack([q, dq]), np.zeros((self.m, len(s)))


NDOF_MODELS = ("three-link", "five-link")


@cache
def model_spec(name: str) -> ModelSpec:
    """The :class:`ModelSpec` of ``name``; ``ValueError`` naming the known models otherwise."""
    if name not in NDOF_MODELS:
        raise ValueError(f"model {name!r} has no n-DOF optimisation (known: two-link, {', '.join(NDOF_MODELS)})")
    stem = name.replace("-", "_")
    npm = importlib.import_module(f"explorer.generated.{stem}")
    cam = importlib.import_module(f"explorer.generated.{stem}_casadi")
    if name == "three-link":
        return ModelSpec(name, npm, cam, (0.0, 1.0, 0.0), ((0.0, 0.4), (0.6, 1.0)))
    return ModelSpec(name, npm, cam, (0.5, 0.0, 0.0, 0.0, 1.0), ((0.0, 1.0),), hzd_from_free=True,
                     between_tol=FIVE_LINK_BETWEEN_TOL, fn_between=True, gamma_min=FIVE_LINK_GAMMA_MIN)
