"""The right panel's *Derivation* tab of one client: the model chosen from the shipped ones, its equations
(:mod:`.derivation`, built in the server's preparing process, see :mod:`.warmup`; a model not built yet
says so and is built in the background) and, for the model that walks (two-link), the value of each
quantity at the animation's instant (:func:`.views.quantities_at`) right after its formula.

The equations are cut where :mod:`.derivation` marks the end of a quantity (:data:`.derivation.MARK`):
each piece is an HTML element of its own, followed by a small one for that quantity's value, so that
the cursor's updates send the values alone, never the equations again."""

from __future__ import annotations

import re
import threading
from typing import Any

import numpy as np

from .derivation import CSS, MARK, MODELS, derivation_cached, derivation_html
from .warmup import Readiness

__all__ = ["DerivationPanel", "value_text", "segments", "DERIVING", "NOT_BUILT", "PIECES"]

DERIVING = "<p><i>Deriving the model's equations (SymPy, a few seconds, once per server)...</i></p>"
NOT_BUILT = ("<p><i>The derivation of {model} is not built yet: it is being built in the background (SymPy, "
             "from seconds to a few minutes for the larger models, once per server); it appears here when "
             "ready.</i></p>")
WALKING_MODEL = "two-link"
OTHER = "<p><i>Live values at the cursor are shown for the model the Walk tab walks (the {walked} model).</i></p>"
PIECES = 12  # the pieces made: one per marked quantity (M, Y, Yp, w, s, B1-B5, ds/dt) and the rest
VALUE_CSS = ("<style>.ce-val{font-size:0.78em;color:#0b6e2e;font-family:monospace;margin:0 0 0.5em 1.2em;"
             "overflow-wrap:anywhere}</style>")
_SPLIT = re.compile(re.escape(MARK).replace(r"\{\}", "(.*?)"))
_OPEN = "<div class='ce-der'>"


def _fmt(a: np.ndarray) -> str:
    a = np.asarray(a, dtype=float)
    if a.size == 1:
        return f"{float(a.ravel()[0]):+.4g}"
    rows = a.reshape(a.shape[0], -1)
    return "[" + "; ".join(", ".join(f"{v:+.4g}" for v in row) for row in rows) + "]"


# the units of the two-link's scalar quantities (as on the plots' axes); M, Y and Yp mix units across entries
VALUE_UNITS = {"w": "√kg·m/s", "s": "√kg·m/s", "B3": "1/(√kg·m)", "B5": "√kg·m/s²", "ds/dt": "√kg·m/s²"}


def value_text(name: str, value: np.ndarray, t: float) -> str:
    """The line under a quantity's formula: its value at the cursor (matrices row by row, rows separated
    by ``;``), with its unit where it has one (:data:`VALUE_UNITS`)."""
    unit = f" {VALUE_UNITS[name]}" if name in VALUE_UNITS else ""
    return f"<div class='ce-val'>{name} = {_fmt(value)}{unit} &nbsp;(at the cursor, t = {t:.2f} s)</div>"


def segments(text: str) -> list[tuple[str, str | None]]:
    """The panel's HTML cut at the marks: ``(piece, quantity whose formula ends the piece or None)``, each
    piece whole HTML (the style and the wrapper repeated)."""
    body = text.replace(CSS, "", 1)
    if body.startswith(_OPEN) and body.endswith("</div>"):
        body = body[len(_OPEN):-len("</div>")]
    parts = _SPLIT.split(body)  # piece, name, piece, name, ..., piece
    out: list[tuple[str, str | None]] = []
    for i in range(0, len(parts), 2):
        name = parts[i + 1] if i + 1 < len(parts) else None
        out.append((f"{CSS}{_OPEN}{parts[i]}</div>", name))
    return out


class DerivationPanel:
    """The tab's controls, made in the current GUI container: the model's dropdown, then :data:`PIECES`
    pairs of elements (a piece of the equations, the value of its quantity)."""

    def __init__(self, gui: Any, readiness: Readiness | None, gone: Any) -> None:
        self.readiness = readiness
        self._gone = gone
        self._building: set[str] = set()
        self.walked = WALKING_MODEL  # the model the page walks (see .model_mode): its values are shown
        self._lock = threading.Lock()
        self.model = gui.add_dropdown("Model", MODELS, initial_value=WALKING_MODEL,
                                      hint="the shipped models; follows the Model chosen in the Walk tab")
        self.note = gui.add_html("")
        self.pieces: list[Any] = []
        self.values: list[Any] = []
        for i in range(PIECES):
            self.pieces.append(gui.add_html(""))
            self.values.append(gui.add_html(VALUE_CSS if i == 0 else ""))
        self.names: list[str | None] = [None] * PIECES  # the quantity of each value element
        self.html = self.pieces[0]
        ready = readiness is None or readiness.derivation.is_set() or derivation_cached(WALKING_MODEL)
        self._put(self._text(WALKING_MODEL) if ready else DERIVING)
        self.model.on_update(lambda _ev: self.show())

    @staticmethod
    def _text(model: str) -> str:
        try:
            return derivation_html(model)
        except Exception as exc:  # reported in the panel, the rest of the page works
            return f"<p>The derivation could not be built: {type(exc).__name__}: {exc}</p>"

    def _put(self, text: str) -> None:
        """Show ``text`` cut into the pieces (the last piece takes what does not fit); the values are cleared."""
        cut = segments(text)
        if len(cut) > PIECES:
            cut = [*cut[:PIECES - 1], ("".join(p for p, _ in cut[PIECES - 1:]), None)]
        cut += [("", None)] * (PIECES - len(cut))
        for i, (piece, name) in enumerate(cut):
            if self.pieces[i].content != piece:
                self.pieces[i].content = piece
            self.names[i] = name
            blank = VALUE_CSS if i == 0 else ""
            if self.values[i].content != blank:
                self.values[i].content = blank

    def show(self) -> None:
        """The chosen model's equations, or that they are being built (and build them if nobody is)."""
        model = str(self.model.value)
        self.note.content = "" if model == self.walked else OTHER.format(walked=self.walked)
        if derivation_cached(model):
            self._put(self._text(model))
            return
        self._put(NOT_BUILT.format(model=model))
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
            self._put(self._text(model))

    def show_values(self, values: dict[str, np.ndarray] | None, t: float) -> None:
        """The values at the cursor, each under its quantity's formula (for the model walked, :attr:`walked`)."""
        if str(self.model.value) != self.walked or values is None:
            return
        for i, name in enumerate(self.names):
            if name is None or name not in values:
                continue
            text = (VALUE_CSS if i == 0 else "") + value_text(name, values[name], t)
            if self.values[i].content != text:
                self.values[i].content = text
