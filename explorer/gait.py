"""Gait files: one versioned JSON format for a walking gait, and the built-in gaits.

A gait file holds everything needed to walk, analyse and explain a gait:

- ``format`` (``"coupling-explorer-gait"``) and ``version`` (:data:`VERSION`);
- ``name``, ``model`` (a model name of :mod:`explorer.model`) and ``parameters`` (every model
  parameter, by name; the controller's nominal model);
- ``objective``: ``{"name", "regularizer", "coupling": "signed" | "absolute" | null}``;
- ``constraints``: the preset used (``"spec"`` or a named relaxed preset) and its limits;
- ``solver``: the optimiser's report (status, success, iterations, solve time, largest recomputed
  collocation defect, constraint violations, active constraints);
- ``trajectory``: the collocation solution, ``t`` and ``q1, q2, dq1, dq2, u`` sampled on it
  (``t = 0`` just after impact, ``t = T`` just before the next);
- ``virtual_constraint``: the fitted Bezier ``alpha``, the phase range ``q2_start, q2_end`` and the
  fit error;
- ``figures``: ``step_length, step_period, speed, scot, j_coup`` (and ``j_coup_abs``).

Loading validates the whole file and names the first thing wrong (:class:`GaitError`); nothing
is unpickled or evaluated. The file must be a regular file of at most :data:`MAX_FILE_BYTES` bytes
of strict JSON (:mod:`explorer.jsonio`); the trajectory has :data:`MIN_SAMPLES` to
:data:`MAX_SAMPLES` samples, ``t`` starts at 0 and increases, the figures' ``step_period`` is the
trajectory's duration and ``step_length``, ``step_period`` and ``speed`` are positive; the Bezier
``alpha`` has at most ``MAX_DEGREE + 1`` coefficients (:data:`explorer.hzd.MAX_DEGREE`), and
every number lies within :data:`BOUNDS` (angles in rad, rates in rad/s, torques in N m). Writing
is atomic (a temporary file, then a rename).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .files import InputFileError, atomic_write_text, read_regular_file
from .hzd import MAX_DEGREE, Bezier, VirtualConstraint
from .jsonio import JSONInputError, loads_strict
from .model import MODEL_NAMES, ModelError, NumericModel, load_model

__all__ = ["FORMAT", "VERSION", "Gait", "GaitHeader", "GaitError", "builtin_gaits", "load_gait", "save_gait",
           "gait_from_json", "BUILTIN_DIR", "gait_from_trajectory", "gait_figures", "parse_gait_text",
           "read_gait_header", "gait_file_json"]

FORMAT = "coupling-explorer-gait"
VERSION = 1
TRAJECTORY_KEYS = ("t", "q1", "q2", "dq1", "dq2", "u")
FIGURE_KEYS = ("step_length", "step_period", "speed", "scot", "j_coup")
BUILTIN_DIR = "gaits"  # package data directory of explorer holding the built-in gait files
MAX_FILE_BYTES = 20_000_000
MIN_SAMPLES = 5  # of the trajectory: more than the 4 coefficients of the lowest-degree constraint (the optimiser
# writes hundreds)
MAX_SAMPLES = 200_000
# the largest magnitude accepted for each number of a gait file (angles rad, rates rad/s, torque N m)
BOUNDS = {"t": 100.0, "q1": 2 * math.pi, "q2": 2 * math.pi, "dq1": 1e3, "dq2": 1e3, "u": 1e4, "alpha": 100.0,
          "figures": 1e6}
PERIOD_RTOL = 1e-6  # figures.step_period against the trajectory's duration

Array = NDArray[np.float64]


class GaitError(ValueError):
    """A gait file that cannot be used, with the first reason found."""


@dataclass(frozen=True)
class GaitHeader:
    """What both gait formats say first (:func:`read_gait_header`): the gait's name, its model and the model's
    parameters, and how it was made (the objective, the constraints and the solver's report)."""

    name: str
    model: str
    parameters: dict[str, float]
    objective: dict[str, Any]
    constraints: dict[str, Any]
    solver: dict[str, Any]

    def header_json(self, fmt: str, version: int) -> dict[str, Any]:
        """The file's first keys: its format and version, then the header's fields."""
        return {"format": fmt, "version": version, "name": self.name, "model": self.model,
                "parameters": {k: float(v) for k, v in self.parameters.items()}, "objective": dict(self.objective),
                "constraints": dict(self.constraints), "solver": dict(self.solver)}


@dataclass(frozen=True, kw_only=True)
class GaitFit:
    """What both gait formats say last (keyword fields, after each format's trajectory and virtual constraints):
    the largest error of the virtual constraints' fit to the optimised trajectory (rad), the gait's figures, free
    notes and extra data written by a study."""

    fit_error: float
    figures: dict[str, float]
    notes: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def tail_json(self) -> dict[str, Any]:
        """The file's last keys: the figures, the notes and (where there are any) the extra data."""
        return {"figures": {k: float(v) for k, v in self.figures.items()}, "notes": self.notes,
                **({"extra": self.extra} if self.extra else {})}


def read_gait_tail(data: Mapping[str, Any], source: str) -> tuple[str, dict[str, Any]]:
    """``(notes, extra)`` of a gait file of either format, validated (both optional)."""
    notes = data.get("notes", "")
    if not isinstance(notes, str):
        raise GaitError(f"{source}.notes: expected a string")
    extra = data.get("extra", {})
    if not isinstance(extra, dict):
        raise GaitError(f"{source}.extra: expected an object")
    return notes, dict(extra)


@dataclass(frozen=True)
class Gait(GaitHeader, GaitFit):
    """A walking gait of the two-link biped: the optimised trajectory and the HZD virtual constraint fitted to it."""

    trajectory: dict[str, Array]
    alpha: tuple[float, ...]
    q2_start: float
    q2_end: float

    @property
    def constraint(self) -> VirtualConstraint:
        return VirtualConstraint(Bezier(tuple(self.alpha)), self.q2_start, self.q2_end)

    @property
    def numeric_model(self) -> NumericModel:
        return load_model(self.model)

    @property
    def p(self) -> Array:
        """The nominal parameter vector (the controller's model)."""
        return self.numeric_model.parameters(self.parameters)

    @property
    def x_plus(self) -> Array:
        """The optimised post-impact state ``[q1, q2, dq1, dq2]`` (``t = 0``)."""
        tr = self.trajectory
        return np.array([tr["q1"][0], tr["q2"][0], tr["dq1"][0], tr["dq2"][0]])

    @property
    def x_minus(self) -> Array:
        """The optimised pre-impact state (``t = T``)."""
        tr = self.trajectory
        return np.array([tr["q1"][-1], tr["q2"][-1], tr["dq1"][-1], tr["dq2"][-1]])

    @property
    def on_manifold_start(self) -> Array:
        """The post-impact state on the zero-dynamics manifold with the optimised ``dq2``:
        ``[q1d(q2+), q2+, q1d'(q2+) dq2+, dq2+]``, the natural start of a closed-loop walk."""
        q2, dq2 = float(self.trajectory["q2"][0]), float(self.trajectory["dq2"][0])
        q1d, s, _ = self.constraint.evaluate(q2)
        return np.array([q1d, q2, s * dq2, dq2])

    def to_json(self) -> dict[str, Any]:
        return {
            **self.header_json(FORMAT, VERSION),
            "trajectory": {k: [float(v) for v in self.trajectory[k]] for k in TRAJECTORY_KEYS},
            "virtual_constraint": {"alpha": list(map(float, self.alpha)), "q2_start": self.q2_start,
                                   "q2_end": self.q2_end, "fit_error": self.fit_error},
            **self.tail_json(),
        }


def _need(obj: Mapping[str, Any], key: str, kind: type | tuple[type, ...], where: str) -> Any:
    if key not in obj:
        raise GaitError(f"{where}: missing key {key!r}")
    value = obj[key]
    if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
        names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise GaitError(f"{where}.{key}: expected {names}, got {type(value).__name__}")
    return value


def _finite(value: Any, where: str, bound: float | None = None) -> float:
    """``value`` as a float; a number, finite, and with ``bound`` at most that in magnitude."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise GaitError(f"{where}: expected a finite number, got {_short(value)}")
    try:
        x = float(value)
    except OverflowError:  # an integer beyond the float range
        raise GaitError(f"{where}: the number {_short(value)} is too large") from None
    if not math.isfinite(x):
        raise GaitError(f"{where}: expected a finite number, got {_short(value)}")
    if bound is not None and abs(x) > bound:
        raise GaitError(f"{where}: {x:g} is outside the accepted range [-{bound:g}, {bound:g}]")
    return x


def _short(value: Any) -> str:
    if isinstance(value, list | dict):
        return f"a JSON {'array' if isinstance(value, list) else 'object'}"
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**40:
        return f"an integer of {len(str(abs(value)))} digits"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _list(container: Mapping[str, Any], key: str, where: str, lo: int, hi: int, what: str) -> list[Any]:
    values = _need(container, key, list, where)
    if not lo <= len(values) <= hi:
        raise GaitError(f"{where}.{key}: {len(values):,} {what}, expected {lo} to {hi:,}")
    return values


def read_gait_header(data: Mapping[str, Any], source: str, known: Sequence[str], unknown: Callable[[str], str]
                     ) -> tuple[str, str, dict[str, float], dict[str, Any], dict[str, Any], dict[str, Any]]:
    """The fields both gait formats share, validated: ``(name, model, parameters, objective, constraints, solver)``;
    a model outside ``known`` is refused with ``unknown(model)`` and the known names, a failed solve is refused."""
    name = _need(data, "name", str, source)
    model_name = _need(data, "model", str, source)
    if model_name not in known:
        raise GaitError(f"{source}.model: {unknown(model_name)} (known: {', '.join(known)})")
    model = load_model(model_name)
    raw_params = _need(data, "parameters", dict, source)
    params = {str(k): _finite(v, f"{source}.parameters.{k}") for k, v in raw_params.items()}
    try:
        model.parameters(params)
    except ModelError as exc:
        raise GaitError(f"{source}.parameters: {exc}") from None
    missing = [k for k in model.parameter_names if k not in params]
    if missing:
        raise GaitError(f"{source}.parameters: missing {', '.join(missing)}")
    objective = _need(data, "objective", dict, source)
    constraints = _need(data, "constraints", dict, source)
    solver = _need(data, "solver", dict, source)
    if solver.get("success") is not True:
        raise GaitError(f"{source}.solver: the solve did not succeed (status {solver.get('status')!r}); "
                        "a failed solve is not a gait")
    return name, model_name, params, objective, constraints, solver


def gait_from_json(data: Any, *, source: str = "gait") -> Gait:
    """Validate a parsed gait file and build the :class:`Gait`; raises :class:`GaitError`."""
    if not isinstance(data, dict):
        raise GaitError(f"{source}: a gait file is a JSON object, got {type(data).__name__}")
    if data.get("format") != FORMAT:
        raise GaitError(f"{source}: not a gait file (format should be {FORMAT!r}, got {data.get('format')!r})")
    version = data.get("version")
    if version != VERSION:
        raise GaitError(f"{source}: gait file version {version!r} is not supported (this version reads {VERSION})")
    name, model_name, params, objective, constraints, solver = read_gait_header(
        data, source, MODEL_NAMES, lambda m: f"unknown model {m!r}")
    tr_raw = _need(data, "trajectory", dict, source)
    trajectory: dict[str, Array] = {}
    length = None
    for key in TRAJECTORY_KEYS:
        values = _list(tr_raw, key, f"{source}.trajectory", MIN_SAMPLES, MAX_SAMPLES, "samples")
        arr = np.array([_finite(v, f"{source}.trajectory.{key}[{i}]", BOUNDS[key]) for i, v in enumerate(values)])
        if length is None:
            length = len(arr)
        elif len(arr) != length:
            raise GaitError(f"{source}.trajectory.{key}: {len(arr)} samples, expected {length} (as t)")
        trajectory[key] = arr
    t = trajectory["t"]
    if t[0] != 0.0:
        raise GaitError(f"{source}.trajectory.t: starts at {t[0]:g}, expected 0 (just after the impact)")
    if not np.all(np.diff(t) > 0):
        raise GaitError(f"{source}.trajectory.t: times must increase strictly")
    vc = _need(data, "virtual_constraint", dict, source)
    alpha_raw = _list(vc, "alpha", f"{source}.virtual_constraint", 4, MAX_DEGREE + 1,
                      f"Bezier coefficients (degree 3 to {MAX_DEGREE})")
    alpha = tuple(_finite(v, f"{source}.virtual_constraint.alpha[{i}]", BOUNDS["alpha"])
                  for i, v in enumerate(alpha_raw))
    q2s = _finite(_need(vc, "q2_start", (int, float), f"{source}.virtual_constraint"),
                  f"{source}.virtual_constraint.q2_start", BOUNDS["q2"])
    q2e = _finite(_need(vc, "q2_end", (int, float), f"{source}.virtual_constraint"),
                  f"{source}.virtual_constraint.q2_end", BOUNDS["q2"])
    if not q2e > q2s:
        raise GaitError(f"{source}.virtual_constraint: q2_end ({q2e}) must exceed q2_start ({q2s})")
    fit = _finite(vc.get("fit_error", float("nan")) if "fit_error" in vc else 0.0,
                  f"{source}.virtual_constraint.fit_error")
    fig_raw = _need(data, "figures", dict, source)
    figures = {}
    for key in FIGURE_KEYS:
        figures[key] = _finite(_need(fig_raw, key, (int, float), f"{source}.figures"), f"{source}.figures.{key}",
                               BOUNDS["figures"])
    for key in ("step_length", "step_period", "speed"):
        if not figures[key] > 0:
            raise GaitError(f"{source}.figures.{key}: {figures[key]:g} must be positive")
    if not figures["scot"] >= 0:
        raise GaitError(f"{source}.figures.scot: {figures['scot']:g} must be >= 0")
    duration = float(t[-1] - t[0])
    if abs(figures["step_period"] - duration) > PERIOD_RTOL * duration:
        raise GaitError(f"{source}.figures.step_period: {figures['step_period']:g} s, but the trajectory lasts "
                        f"{duration:g} s")
    for key, value in fig_raw.items():
        if key not in figures and isinstance(value, int | float) and not isinstance(value, bool):
            figures[key] = _finite(value, f"{source}.figures.{key}", BOUNDS["figures"])
    notes, extra = read_gait_tail(data, source)
    return Gait(name, model_name, params, dict(objective), dict(constraints), dict(solver), trajectory, alpha,
                q2s, q2e, fit_error=fit, figures=figures, notes=notes, extra=extra)


def _read_text(path: Path) -> str:
    try:
        data = read_regular_file(path, MAX_FILE_BYTES, what="gait file")
    except InputFileError as exc:
        raise GaitError(str(exc)) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise GaitError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None


def gait_file_json(text: str | bytes, source: str) -> Any:
    """The text of a gait file of either format parsed as strict JSON (:func:`explorer.jsonio.loads_strict`); what
    is not raises :class:`GaitError` naming ``source``."""
    try:
        return loads_strict(text, source=source)
    except JSONInputError as exc:
        raise GaitError(str(exc)) from None


def parse_gait_text(text: str | bytes, *, source: str = "gait") -> Gait:
    """Parse and validate the text of a gait file (e.g. an upload): strict JSON, then :func:`gait_from_json`."""
    return gait_from_json(gait_file_json(text, source), source=source)


def builtin_gaits() -> list[str]:
    """Names of the gaits shipped with the package (``explorer/gaits/*.json``), the SCOT-optimal
    gait first (the reference of every comparison), then by name."""
    root = resources.files("explorer") / BUILTIN_DIR
    if not root.is_dir():
        return []
    return sorted((p.name[:-5] for p in root.iterdir() if p.name.endswith(".json")),
                  key=lambda n: (not n.startswith("scot-"), n))


def builtin_path(name: str) -> Path:
    return Path(str(resources.files("explorer") / BUILTIN_DIR / f"{name}.json"))


def load_gait(name_or_path: str | os.PathLike[str]) -> Gait:
    """A built-in gait by name, or a gait file by path; raises :class:`GaitError` naming the problem."""
    text_name = os.fspath(name_or_path)
    if text_name in builtin_gaits():
        path = builtin_path(text_name)
    else:
        path = Path(text_name)
        if not path.exists() and not path.is_symlink():
            known = ", ".join(builtin_gaits()) or "none shipped yet"
            raise GaitError(f"no gait file {text_name!r} and no built-in gait of that name (built-in: {known})")
    return parse_gait_text(_read_text(path), source=path.name)


def gait_text(gait: Gait) -> str:
    return json.dumps(gait.to_json(), indent=1, sort_keys=False) + "\n"


def save_gait(gait: Gait, path: str | os.PathLike[str]) -> None:
    """Write a gait file atomically. A gait whose solve failed cannot be saved."""
    if gait.solver.get("success") is not True:
        raise GaitError("a failed solve is not a gait and is not saved")
    gait_from_json(json.loads(gait_text(gait)), source=str(path))  # never write what cannot be read back
    atomic_write_text(path, gait_text(gait))


def gait_figures(model: NumericModel, p: Array, t: Array, X: Array, u: Array) -> dict[str, float]:
    """Step length (along the ground), period, speed, SCOT and the coupling integrals of one step,
    recomputed from the samples ``X[k] = [q, dq]`` and inputs ``u[k]`` by the trapezoidal rule.

    ``scot = integral sum_i |u_i (B^T dq)_i| dt / (M_tot g D)`` (two-link: ``|u dq1|``),
    ``j_coup = integral s w B3 dt`` (signed, the published definition) and ``j_coup_abs = integral |s w B3| dt``.
    """
    mod = model.module
    n = model.n
    t = np.asarray(t, dtype=float)
    X = np.asarray(X, dtype=float)
    u = np.asarray(u, dtype=float).reshape(len(t), -1)
    names = model.parameter_names
    g = float(p[names.index("g")])
    gamma = float(p[names.index("gamma")]) if "gamma" in names else 0.0
    weight = float(mod.ground_reaction(X[0, :n], np.zeros(n), np.zeros(n), p)[1])  # M_tot g at rest
    pos, _vel, _h = mod.swing_foot(X[-1, :n], X[-1, n:], p)
    D = float(pos[0] / np.cos(gamma))
    T = float(t[-1] - t[0])
    # each input's power u_i (B^T dq)_i: B^T dq is the velocity the input works on, whichever coordinates are
    # actuated (two-link: B = [1, 0]^T, so |u dq1|); SCOT sums the absolute values over the inputs
    v_in = np.stack([mod.input_matrix(X[k, :n], p).reshape(n, -1).T @ X[k, n:] for k in range(len(t))])
    power = np.sum(np.abs(u * v_in), axis=1)
    coupling = np.empty(len(t))
    for k in range(len(t)):
        w, s = mod.velocities(X[k, :n], X[k, n:], p)
        B3 = mod.coupling_coefficients(X[k, :n], p)[2]
        coupling[k] = float(np.einsum("r,p,rpb->b", s, w, B3).sum())
    return {"step_length": D, "step_period": T, "speed": D / T if T > 0 else float("nan"),  # plain floats
            "scot": float(np.trapezoid(power, t)) / (weight * D) if D > 0 else float("nan"),
            "j_coup": float(np.trapezoid(coupling, t)), "j_coup_abs": float(np.trapezoid(np.abs(coupling), t)),
            "torque2": float(np.trapezoid(np.sum(u**2, axis=1), t)), "total_weight": weight, "g": g}


def gait_from_trajectory(name: str, model_name: str, parameters: Mapping[str, float], t: Array, X: Array, u: Array,
                         *, objective: Mapping[str, Any], constraints: Mapping[str, Any], solver: Mapping[str, Any],
                         notes: str = "", extra: Mapping[str, Any] | None = None,
                         constraint: VirtualConstraint | None = None) -> Gait:
    """A :class:`Gait` from one step's samples: fits the impact-invariant virtual constraint (or
    takes ``constraint``, solved with the trajectory, and measures its error on the samples) and
    recomputes the figures (:func:`gait_figures`)."""
    from .hzd import fit_virtual_constraint

    model = load_model(model_name)
    p = model.parameters(dict(parameters))
    X = np.asarray(X, dtype=float)
    if constraint is None:
        vc, fit_error = fit_virtual_constraint(model, p, X[:, 0], X[:, 1], X[-1])
    else:
        vc = constraint
        fit_error = float(max(abs(q1 - vc.evaluate(float(q2))[0]) for q1, q2 in zip(X[:, 0], X[:, 1])))
    figures = gait_figures(model, p, t, X, u)
    figures.pop("total_weight")
    figures.pop("g")
    trajectory = {"t": np.asarray(t, dtype=float), "q1": X[:, 0], "q2": X[:, 1], "dq1": X[:, 2], "dq2": X[:, 3],
                  "u": np.asarray(u, dtype=float).reshape(len(t), -1)[:, 0]}
    return Gait(name, model_name, {k: float(v) for k, v in zip(model.parameter_names, p)}, dict(objective),
                dict(constraints), dict(solver), trajectory, vc.bezier.alpha, vc.q2_start, vc.q2_end,
                fit_error=fit_error, figures=figures, notes=notes, extra=dict(extra or {}))
