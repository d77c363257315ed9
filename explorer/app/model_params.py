"""The *Model* tab's plant parameters of the three-link and five-link bipeds: one folder of sliders per model
(masses, lengths, inertias, gravity; shown while that model is chosen), starting at the walked gait's own model.
Moved, they change the *plant* only: the controller keeps the gait's model (its virtual constraints and its
feedback linearisation), so the walk shows what a model mismatch does (:class:`explorer.model_walk.ModelWalkOptions`
``plant``). The gains ``Kp``, ``Kd`` are the tab's (shared with the two-link biped)."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

from ..model import load_model
from ..model_trajectory import N_DOF_MODELS

__all__ = ["ModelParams", "slider_range", "mismatch_text", "in_range"]


def in_range(handle: Any) -> bool:
    """Whether a slider's or bounded number box's value lies in its range (a value typed beyond it stays in the
    handle until the client's UI brings it in, once the typing has stopped)."""
    value = float(handle.value)
    lo = -math.inf if handle.min is None else float(handle.min)
    hi = math.inf if handle.max is None else float(handle.max)
    return math.isfinite(value) and lo <= value <= hi


def slider_range(default: float) -> tuple[float, float, float]:
    """``(min, max, step)`` of a parameter's slider: half to twice its default, in about 150 steps."""
    step = 10.0 ** math.floor(math.log10(default / 150.0))
    lo = math.floor(0.5 * default / step) * step
    hi = math.ceil(2.0 * default / step) * step
    return round(lo, 10), round(hi, 10), step


def mismatch_text(plant: Mapping[str, float], controller: Mapping[str, float], units: Mapping[str, str]) -> str:
    """The plant's parameters that differ from the controller's model, ``mT 10 -> 15 kg (+50 %)``; ``""`` if none."""
    out = []
    for name, value in plant.items():
        ref = float(controller.get(name, value))
        if not math.isclose(value, ref, rel_tol=1e-9, abs_tol=1e-12):
            pct = f" ({100 * (value / ref - 1):+.0f} %)" if ref else ""
            out.append(f"{name} {ref:g} → {value:g} {units.get(name, '')}{pct}")
    return ", ".join(out)


class ModelParams:
    """The sliders of each n-DOF model (made in the current GUI container); ``changed()`` is called when one moves."""

    def __init__(self, gui: Any, changed: Callable[[], None]) -> None:
        self._changed = changed
        self.folders: dict[str, Any] = {}
        self.sliders: dict[str, dict[str, Any]] = {}
        self.units: dict[str, dict[str, str]] = {}
        self._setting = False
        for model in N_DOF_MODELS:
            mod = load_model(model).module
            self.units[model] = dict(zip(mod.PARAMETERS, mod.UNITS))
            with gui.add_folder(f"{model}: plant parameters", visible=False) as folder:
                self.folders[model] = folder
                gui.add_markdown("the simulated biped's; the controller keeps the gait's model. "
                                 + "; ".join(f"**{n}** {d}" for n, d in zip(mod.PARAMETERS, mod.DESCRIPTIONS)))
                handles = {}
                for name, default, unit, text in zip(mod.PARAMETERS, mod.DEFAULTS, mod.UNITS, mod.DESCRIPTIONS):
                    lo, hi, step = slider_range(float(default))
                    handles[name] = gui.add_slider(f"{name} ({unit})", min=lo, max=hi, step=step,
                                                   initial_value=float(default), hint=text)
                    handles[name].on_update(lambda ev: self._moved(ev.target))
                self.sliders[model] = handles
                reset = gui.add_button("Plant = the gait's model",
                                       hint="every slider back to the walked gait's own parameters")
                reset.on_click(lambda _ev, m=model: self._reset(m))
        self._gait_params: dict[str, dict[str, float]] = {}

    def _moved(self, handle: Any) -> None:
        if not self._setting and in_range(handle):  # a value typed beyond the range is brought in first
            self._changed()

    def show(self, model: str | None) -> None:
        for name, folder in self.folders.items():
            folder.visible = name == model

    def set_gait(self, model: str, parameters: Mapping[str, float]) -> None:
        """The walked gait's model: the sliders start there the first time (later gaits keep the plant set)."""
        first = model not in self._gait_params
        self._gait_params[model] = {k: float(v) for k, v in parameters.items()}
        if first:
            self._set(model, self._gait_params[model])

    def _set(self, model: str, values: Mapping[str, float]) -> None:
        self._setting = True
        try:
            for name, handle in self.sliders[model].items():
                if name in values:
                    handle.value = float(min(max(values[name], handle.min), handle.max))
        finally:
            self._setting = False

    def _reset(self, model: str) -> None:
        if model in self._gait_params:
            self._set(model, self._gait_params[model])
            self._changed()

    def plant(self, model: str) -> dict[str, float]:
        return {name: float(h.value) for name, h in self.sliders[model].items()}

    def handles(self, model: str) -> dict[str, Any]:
        """The sliders of ``model`` by the link's keys (``mparam.NAME``)."""
        return {f"mparam.{name}": h for name, h in self.sliders[model].items()}
