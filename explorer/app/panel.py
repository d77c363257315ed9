"""The right panel's *Derivation* tab of one client: the model chosen from the shipped ones, its equations
(:mod:`.derivation`, built in the server's preparing process, see :mod:`.warmup`; a model not built yet
says so and is built in the background) and, for the model that walks (two-link), the value of each
quantity at the animation's instant (:func:`.views.quantities_at`)."""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

from .derivation import MODELS, derivation_cached, derivation_html
from .warmup import Readiness

__all__ = ["DerivationPanel", "values_markdown", "DERIVING", "NOT_BUILT"]

DERIVING = "<p><i>Deriving the model's equations (SymPy, a few seconds, once per server)...</i></p>"
NOT_BUILT = ("<p><i>The derivation of {model} is not built yet: it is being built in the background (SymPy, "
             "from seconds to a few minutes for the larger models, once per server); it appears here when "
             "ready.</i></p>")
WALKING_MODEL = "two-link"
_QUANTITIES = ("M", "Y", "Yp", "w", "s", "B3", "B5", "ds/dt")


def _fmt(a: np.ndarray) -> str:
    a = np.asarray(a, dtype=float)
    if a.size == 1:
        return f"{float(a.ravel()[0]):+.4g}"
    rows = a.reshape(a.shape[0], -1)
    return "[" + "; ".join(", ".join(f"{v:+.4g}" for v in row) for row in rows) + "]"


def values_markdown(values: dict[str, np.ndarray], t: float) -> str:
    """The quantities' values as a markdown table (matrices row by row, rows separated by ``;``)."""
    lines = [f"**At the cursor, t = {t:.2f} s** (the walk's plant):", "", "| quantity | value |", "|---|---|"]
    lines += [f"| {name} | `{_fmt(values[name])}` |" for name in _QUANTITIES if name in values]
    return "\n".join(lines)


class DerivationPanel:
    """The tab's controls, made in the current GUI container."""

    def __init__(self, gui: Any, readiness: Readiness | None, gone: Any) -> None:
        self.readiness = readiness
        self._gone = gone
        self._building: set[str] = set()
        self._lock = threading.Lock()
        self.model = gui.add_dropdown("Model", MODELS, initial_value=WALKING_MODEL,
                                      hint="the shipped models; the app walks the two-link one")
        self.values = gui.add_markdown("")
        ready = readiness is None or readiness.derivation.is_set() or derivation_cached(WALKING_MODEL)
        self.html = gui.add_html(self._text(WALKING_MODEL) if ready else DERIVING)
        self.model.on_update(lambda _ev: self.show())

    @staticmethod
    def _text(model: str) -> str:
        try:
            return derivation_html(model)
        except Exception as exc:  # reported in the panel, the rest of the page works
            return f"<p>The derivation could not be built: {type(exc).__name__}: {exc}</p>"

    def show(self) -> None:
        """The chosen model's equations, or that they are being built (and build them if nobody is)."""
        model = str(self.model.value)
        if model != WALKING_MODEL:
            self.values.content = ("*Live values are shown for the two-link model, the one the app walks.*")
        if derivation_cached(model):
            self.html.content = self._text(model)
            return
        self.html.content = NOT_BUILT.format(model=model)
        if self.readiness is not None and self.readiness.building(model):
            return  # the preparing process sends it; ready() shows it
        with self._lock:
            if model in self._building:
                return
            self._building.add(model)
        threading.Thread(target=self._build, args=(model,), name=f"derive-{model}", daemon=True).start()

    def _build(self, model: str) -> None:
        self._text(model)  # under the SymPy lock, off the clients' threads
        with self._lock:
            self._building.discard(model)
        self.ready(model)

    def ready(self, model: str) -> None:
        """``model``'s equations are built: shown if it is the one chosen."""
        if not self._gone() and str(self.model.value) == model:
            self.html.content = self._text(model)

    def show_values(self, values: dict[str, np.ndarray] | None, t: float) -> None:
        if str(self.model.value) != WALKING_MODEL or values is None:
            return
        text = values_markdown(values, t)
        if self.values.content != text:
            self.values.content = text
