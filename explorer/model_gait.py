"""Gait files of the n-DOF models with one degree of underactuation (``three-link``, ``five-link``).

A :class:`ModelGait` holds one optimised step of single support and its virtual constraints:

- ``format`` (``"coupling-explorer-model-gait"``) and ``version`` (:data:`VERSION`);
- ``name``, ``model`` (one of :data:`MODEL_GAIT_MODELS`) and ``parameters`` (every model parameter);
- ``objective``, ``constraints`` and ``solver`` (the optimiser's records; ``solver.success`` is true:
  a failed solve is never a gait);
- ``trajectory``: the optimiser's nodes ``t`` (K), ``q`` (K x n), ``dq`` (K x n), ``u`` (K x m), in the
  model's coordinate and input order, ``t = 0`` just after an impact and ``t = T`` just before the next;
- ``virtual_constraints``: the phase ``theta(q) = phase . q`` (length n), its range ``theta_start``,
  ``theta_end``, the Bezier coefficients ``alpha`` (m x (M + 1), one row per actuated coordinate:
  ``q_a,i = h_d,i(tau)``, ``tau = (theta - theta_start) / (theta_end - theta_start)``) and the fit error;
- ``figures``: at least ``speed``, ``step_length``, ``step_period`` (the trajectory's duration),
  ``scot``, ``j_coup``, ``torque2``, ``peak_torque``.

Loading validates the whole file and names the first thing wrong (:class:`explorer.gait.GaitError`);
nothing is unpickled or evaluated. Writing is atomic and refuses what could not be read back.
Built-in gaits live in ``explorer/gaits/<model>/<name>.json`` (:func:`builtin_model_gaits`).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .files import InputFileError, atomic_write_text, read_regular_file
from .gait import (  # one reading of both gait formats
    GaitError,
    GaitFit,
    GaitHeader,
    _finite,
    _need,
    gait_file_json,
    read_gait_header,
    read_gait_tail,
)
from .hzd import MAX_DEGREE
from .model import load_model

__all__ = ["FORMAT", "VERSION", "MODEL_GAIT_MODELS", "REQUIRED_FIGURES", "ModelGait", "model_gait_from_json",
           "parse_model_gait_text", "load_model_gait", "save_model_gait", "model_gait_text", "builtin_model_gaits",
           "builtin_model_gait_path", "GaitError"]

FORMAT = "coupling-explorer-model-gait"
VERSION = 1
MODEL_GAIT_MODELS = ("three-link", "five-link")
REQUIRED_FIGURES = ("speed", "step_length", "step_period", "scot", "j_coup", "torque2", "peak_torque")
MAX_FILE_BYTES = 20_000_000
MIN_SAMPLES = 5
MAX_SAMPLES = 200_000
BOUNDS = {"t": 100.0, "q": 2 * math.pi, "dq": 1e3, "u": 1e4, "alpha": 100.0, "phase": 10.0, "figures": 1e6}
PERIOD_RTOL = 1e-6

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ModelGait(GaitHeader, GaitFit):
    """One optimised step of an n-DOF model and its virtual constraints (see the module's docstring)."""

    t: Array
    q: Array
    dq: Array
    u: Array
    phase: tuple[float, ...]
    theta_start: float
    theta_end: float
    alpha: Array

    @property
    def n(self) -> int:
        return int(self.q.shape[1])

    @property
    def m(self) -> int:
        return int(self.u.shape[1])

    @property
    def x_plus(self) -> Array:
        """The post-impact state ``[q, dq]`` at ``t = 0``."""
        return np.concatenate([self.q[0], self.dq[0]])

    @property
    def x_minus(self) -> Array:
        """The pre-impact state ``[q, dq]`` at ``t = T``."""
        return np.concatenate([self.q[-1], self.dq[-1]])

    @property
    def p(self) -> Array:
        """The parameter vector in the model's order."""
        return load_model(self.model).parameters(self.parameters)

    def to_json(self) -> dict[str, Any]:
        return {
            **self.header_json(FORMAT, VERSION),
            "trajectory": {"t": [float(v) for v in self.t], "q": np.asarray(self.q, float).tolist(),
                           "dq": np.asarray(self.dq, float).tolist(), "u": np.asarray(self.u, float).tolist()},
            "virtual_constraints": {"phase": [float(c) for c in self.phase], "theta_start": float(self.theta_start),
                                    "theta_end": float(self.theta_end),
                                    "alpha": np.asarray(self.alpha, float).tolist(),
                                    "fit_error": float(self.fit_error)},
            **self.tail_json(),
        }


def _matrix(raw: Any, where: str, rows: tuple[int, int], cols: int, bound: float) -> Array:
    """A list of ``rows[0]..rows[1]`` lists of ``cols`` finite numbers within ``bound``."""
    if not isinstance(raw, list):
        raise GaitError(f"{where}: expected an array, got {type(raw).__name__}")
    if not rows[0] <= len(raw) <= rows[1]:
        raise GaitError(f"{where}: {len(raw):,} rows, expected {rows[0]} to {rows[1]:,}")
    out = np.empty((len(raw), cols))
    for i, row in enumerate(raw):
        if not isinstance(row, list) or len(row) != cols:
            got = f"{len(row)} values" if isinstance(row, list) else type(row).__name__
            raise GaitError(f"{where}[{i}]: expected a list of {cols} numbers, got {got}")
        for j, v in enumerate(row):
            out[i, j] = _finite(v, f"{where}[{i}][{j}]", bound)
    return out


def model_gait_from_json(data: Any, *, source: str = "gait") -> ModelGait:
    """Validate a parsed model-gait file and build the :class:`ModelGait`; raises :class:`GaitError`."""
    if not isinstance(data, dict):
        raise GaitError(f"{source}: a gait file is a JSON object, got {type(data).__name__}")
    if data.get("format") != FORMAT:
        raise GaitError(f"{source}: not an n-DOF model gait file (format should be {FORMAT!r}, got "
                        f"{data.get('format')!r}; two-link gaits are read by explorer.gait.load_gait)")
    if data.get("version") != VERSION:
        raise GaitError(f"{source}: version {data.get('version')!r} is not supported (this version reads {VERSION})")
    name, model_name, params, objective, constraints, solver = read_gait_header(
        data, source, MODEL_GAIT_MODELS, lambda m: f"{m!r} has no model gait format")
    model = load_model(model_name)
    n, m = model.n, model.m
    tr = _need(data, "trajectory", dict, source)
    w = f"{source}.trajectory"
    t_raw = _need(tr, "t", list, w)
    if not MIN_SAMPLES <= len(t_raw) <= MAX_SAMPLES:
        raise GaitError(f"{w}.t: {len(t_raw):,} samples, expected {MIN_SAMPLES} to {MAX_SAMPLES:,}")
    t = np.array([_finite(v, f"{w}.t[{i}]", BOUNDS["t"]) for i, v in enumerate(t_raw)])
    K = len(t)
    q = _matrix(_need(tr, "q", list, w), f"{w}.q", (K, K), n, BOUNDS["q"])
    dq = _matrix(_need(tr, "dq", list, w), f"{w}.dq", (K, K), n, BOUNDS["dq"])
    u = _matrix(_need(tr, "u", list, w), f"{w}.u", (K, K), m, BOUNDS["u"])
    if t[0] != 0.0:
        raise GaitError(f"{w}.t: starts at {t[0]:g}, expected 0 (just after the impact)")
    if not np.all(np.diff(t) > 0):
        raise GaitError(f"{w}.t: times must increase strictly")
    vc = _need(data, "virtual_constraints", dict, source)
    w = f"{source}.virtual_constraints"
    phase_raw = _need(vc, "phase", list, w)
    if len(phase_raw) != n:
        raise GaitError(f"{w}.phase: {len(phase_raw)} coefficients, expected {n} (one per coordinate)")
    phase = tuple(_finite(v, f"{w}.phase[{i}]", BOUNDS["phase"]) for i, v in enumerate(phase_raw))
    if not any(phase):
        raise GaitError(f"{w}.phase: all zero; the phase variable must depend on q")
    th0 = _finite(_need(vc, "theta_start", (int, float), w), f"{w}.theta_start", BOUNDS["q"])
    th1 = _finite(_need(vc, "theta_end", (int, float), w), f"{w}.theta_end", BOUNDS["q"])
    if th0 == th1:
        raise GaitError(f"{w}: theta_end equals theta_start ({th0}); the phase must advance over the step")
    alpha_raw = _need(vc, "alpha", list, w)
    ncoef = len(alpha_raw[0]) if alpha_raw and isinstance(alpha_raw[0], list) else 0
    if not 4 <= ncoef <= MAX_DEGREE + 1:
        raise GaitError(f"{w}.alpha: each row needs 4 to {MAX_DEGREE + 1} Bezier coefficients (degree 3 to "
                        f"{MAX_DEGREE}), got {ncoef}")
    alpha = _matrix(alpha_raw, f"{w}.alpha", (m, m), ncoef, BOUNDS["alpha"])
    fit = _finite(_need(vc, "fit_error", (int, float), w), f"{w}.fit_error")
    fig_raw = _need(data, "figures", dict, source)
    figures: dict[str, float] = {}
    for key, value in fig_raw.items():
        if isinstance(value, int | float) and not isinstance(value, bool):
            figures[str(key)] = _finite(value, f"{source}.figures.{key}", BOUNDS["figures"])
    for key in REQUIRED_FIGURES:
        if key not in figures:
            raise GaitError(f"{source}.figures: missing {key!r}")
    for key in ("step_length", "step_period", "speed"):
        if not figures[key] > 0:
            raise GaitError(f"{source}.figures.{key}: {figures[key]:g} must be positive")
    duration = float(t[-1])
    if abs(figures["step_period"] - duration) > PERIOD_RTOL * duration:
        raise GaitError(f"{source}.figures.step_period: {figures['step_period']:g} s, but the trajectory lasts "
                        f"{duration:g} s")
    notes, extra = read_gait_tail(data, source)
    return ModelGait(name, model_name, params, dict(objective), dict(constraints), dict(solver), t, q, dq, u,
                     phase, th0, th1, alpha, fit_error=fit, figures=figures, notes=notes, extra=extra)


def parse_model_gait_text(text: str | bytes, *, source: str = "gait") -> ModelGait:
    """Strict JSON, then :func:`model_gait_from_json`."""
    return model_gait_from_json(gait_file_json(text, source), source=source)


def _root() -> Path:
    return Path(str(resources.files("explorer") / "gaits"))


def builtin_model_gaits(model: str) -> list[str]:
    """Names of the built-in gaits of ``model`` (``explorer/gaits/<model>/*.json``), sorted."""
    folder = _root() / model
    if model not in MODEL_GAIT_MODELS or not folder.is_dir():
        return []
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))


def builtin_model_gait_path(model: str, name: str) -> Path:
    return _root() / model / f"{name}.json"


def load_model_gait(name_or_path: str | os.PathLike[str], model: str | None = None) -> ModelGait:
    """A built-in gait (``"<model>/<name>"``, or ``name`` with ``model``) or a gait file by path."""
    text = os.fspath(name_or_path)
    path: Path | None = None
    if model is not None and text in builtin_model_gaits(model):
        path = builtin_model_gait_path(model, text)
    elif "/" in text and text.split("/", 1)[0] in MODEL_GAIT_MODELS and \
            text.split("/", 1)[1] in builtin_model_gaits(text.split("/", 1)[0]):
        path = builtin_model_gait_path(*text.split("/", 1))
    else:
        path = Path(text)
        if not path.exists() and not path.is_symlink():
            known = ", ".join(f"{mm}/{g}" for mm in MODEL_GAIT_MODELS for g in builtin_model_gaits(mm))
            raise GaitError(f"no gait file {text!r} and no built-in model gait of that name (built-in: "
                            f"{known or 'none shipped yet'})")
    try:
        data = read_regular_file(path, MAX_FILE_BYTES, what="gait file")
    except InputFileError as exc:
        raise GaitError(str(exc)) from None
    return parse_model_gait_text(data, source=path.name)


def model_gait_text(gait: ModelGait) -> str:
    return json.dumps(gait.to_json(), indent=1) + "\n"


def save_model_gait(gait: ModelGait, path: str | os.PathLike[str]) -> None:
    """Write atomically; a failed solve, or anything that would not read back, is refused."""
    if gait.solver.get("success") is not True:
        raise GaitError("a failed solve is not a gait and is not saved")
    text = model_gait_text(gait)
    model_gait_from_json(json.loads(text), source=os.fspath(path))
    atomic_write_text(path, text)
