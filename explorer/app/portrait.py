"""The phase portrait ``(q2, dq2)`` of the walk on show, with the closed-loop limit cycle under the same
settings (:func:`.views.limit_cycle_curve`, found in a background thread: seconds) and a dot at the
cursor, drawn as an inline SVG (uPlot's aligned mode cannot draw a closed curve).

:func:`portrait_svg` is pure (arrays in, text out); :class:`PhasePortrait` owns one client's element."""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .views import Settings, ShownWalk, limit_cycle_curve

__all__ = ["portrait_svg", "PhasePortrait", "CyclePortrait", "W", "H"]

Array = NDArray[np.float64]
W, H = 460, 300  # px
_M = (56, 14, 18, 42)  # margins: left, right, top, bottom


def _ticks(lo: float, hi: float) -> list[float]:
    """Round values from ``lo`` to ``hi`` for an axis: whole multiples of a step of 1, 2 or 5 times a power of ten,
    four to six of them; zero is ``0.0`` (a tick of ``-0.0`` read "-0")."""
    step = float(10 ** np.floor(np.log10(max(hi - lo, 1e-12) / 4)))
    for mult in (1, 2, 5, 10):
        if (hi - lo) / (step * mult) <= 6:
            step *= mult
            break
    first, last = math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9)
    return [round(k * step, 12) + 0.0 for k in range(first, last + 1)]  # + 0.0: -0.0 becomes 0.0


def _label(t: float) -> str:
    """A tick's text: ``0`` for zero, never ``-0``."""
    return f"{t + 0.0:g}"


def portrait_svg(q2: Array, dq2: Array, cycle: tuple[Array, Array] | None, k: int, *, note: str = "",
                 axes: tuple[str, str] = ("q2 (rad)", "dq2 (rad/s)"), title: str = "Phase portrait (q2, dq2)",
                 legend: str = "", extra: Sequence[tuple[Array, Array, str, bool]] = (),
                 steps: NDArray[Any] | None = None) -> str:
    """SVG of the walk's ``(q2, dq2)`` (blue), the limit cycle (grey, dashed) and the cursor's sample ``k``;
    ``extra`` curves ``(x, y, colour, dashed)`` (a compared walk and its cycle) under them, ``legend`` in place of
    the default one; with ``steps`` (each sample's step) the walk is drawn one step at a time."""
    xs = [np.asarray(q2, dtype=float)] + ([np.asarray(cycle[0], dtype=float)] if cycle is not None else [])
    ys = [np.asarray(dq2, dtype=float)] + ([np.asarray(cycle[1], dtype=float)] if cycle is not None else [])
    xs += [np.asarray(e[0], dtype=float) for e in extra]
    ys += [np.asarray(e[1], dtype=float) for e in extra]
    x_all, y_all = np.concatenate(xs), np.concatenate(ys)
    x0, x1 = float(x_all.min()), float(x_all.max())
    y0, y1 = float(y_all.min()), float(y_all.max())
    pad_x, pad_y = 0.05 * max(x1 - x0, 1e-6), 0.08 * max(y1 - y0, 1e-6)
    x0, x1, y0, y1 = x0 - pad_x, x1 + pad_x, y0 - pad_y, y1 + pad_y
    left, right, top, bottom = _M

    def px(x: Any) -> Any:
        return left + (np.asarray(x) - x0) / (x1 - x0) * (W - left - right)

    def py(y: Any) -> Any:
        return top + (y1 - np.asarray(y)) / (y1 - y0) * (H - top - bottom)

    def path(x: Array, y: Array) -> str:
        return " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(px(x), py(y)))

    parts = [f'<svg class="ce-portrait" viewBox="0 0 {W} {H}" width="100%" xmlns="http://www.w3.org/2000/svg" '
             'font-family="sans-serif" font-size="11">',
             f'<rect x="{left}" y="{top}" width="{W - left - right}" height="{H - top - bottom}" fill="none" '
             'stroke="#999"/>']
    for t in _ticks(x0, x1):
        parts.append(f'<text x="{float(px(t)):.1f}" y="{H - bottom + 14}" text-anchor="middle">{_label(t)}</text>')
    for t in _ticks(y0, y1):
        parts.append(f'<text x="{left - 4}" y="{float(py(t)) + 4:.1f}" text-anchor="end">{_label(t)}</text>')
        parts.append(f'<line x1="{left}" x2="{W - right}" y1="{float(py(t)):.1f}" y2="{float(py(t)):.1f}" '
                     'stroke="#eee"/>')
    parts.append(f'<text x="{(left + W - right) / 2}" y="{H - 6}" text-anchor="middle">{axes[0]}</text>')
    parts.append(f'<text transform="translate(12 {(top + H - bottom) / 2}) rotate(-90)" '
                 f'text-anchor="middle">{axes[1]}</text>')
    for ex, ey, colour, dashed in extra:
        dash = ' stroke-dasharray="6 4"' if dashed else ""
        parts.append(f'<polyline points="{path(ex, ey)}" fill="none" stroke="{colour}" '
                     f'stroke-width="{2.2 if dashed else 1.3}"{dash}/>')
    if cycle is not None:
        parts.append(f'<polyline points="{path(*cycle)}" fill="none" stroke="#555" stroke-width="2.5" '
                     'stroke-dasharray="6 4"><title>limit cycle</title></polyline>')
    pieces = [np.arange(len(q2))] if steps is None else [np.flatnonzero(steps == v) for v in np.unique(steps)]
    for idx in pieces:  # one line per step: an impact's jump is not drawn as a line
        parts.append(f'<polyline points="{path(q2[idx], dq2[idx])}" fill="none" stroke="#1f77b4" '
                     'stroke-width="1.3"><title>the walk</title></polyline>')
    k = min(max(k, 0), len(q2) - 1)
    parts.append(f'<circle cx="{float(px(q2[k])):.1f}" cy="{float(py(dq2[k])):.1f}" r="4" fill="#d62728"/>')
    parts.append("</svg>")
    legend = legend or ("<span style='color:#1f77b4'>━</span> the walk &nbsp; <span style='color:#555'>╍</span> "
                        "limit cycle (flat ground) &nbsp; <span style='color:#d62728'>●</span> cursor")
    return (f"<div style='font-size:0.85em'><b>{title}</b><br>{legend}"
            f"{'<br><i>' + note + '</i>' if note else ''}{''.join(parts)}</div>")


def _key(gait_name: str, settings: Settings) -> tuple[Any, ...]:
    flat = replace(settings, terrain_sigma_cm=0.0, seed=0, steps=1)  # the cycle is on flat ground
    return (gait_name, tuple(sorted(flat.params.items())), flat.Kp, flat.Kd, flat.mismatch_pct)


class CyclePortrait:
    """A phase portrait's HTML element (made in the current GUI container) whose limit cycles are found in
    background threads, once per key, and kept; a subclass draws (``_draw``) and says which keys it shows."""

    def __init__(self, gui: Any, gone: Callable[[], bool], *, visible: bool = True) -> None:
        self.html = gui.add_html("", visible=visible)
        self._gone = gone
        self._cycles: dict[Any, Any] = {}
        self._pending: set[Any] = set()
        self._lock = threading.Lock()
        # one drawing at a time, each from the state it reads: unserialised, a walk's drawing that read "cycle not
        # known yet" could land after the cycle thread's drawing and hide the cycle until the next redraw
        self._drawing = threading.RLock()
        self._k = 0

    def _find_once(self, key: Any, find: Callable[[], Any], failed: Callable[[Exception], Any]) -> None:
        """``find()`` in a thread unless ``key``'s cycle is known or being found; ``failed(exc)`` is kept instead
        when it raises (no cycle under these settings)."""
        with self._lock:
            start = key not in self._cycles and key not in self._pending
            if start:
                self._pending.add(key)
        if start:
            threading.Thread(target=self._find, args=(key, find, failed), daemon=True).start()

    def _find(self, key: Any, find: Callable[[], Any], failed: Callable[[Exception], Any]) -> None:
        try:
            found = find()
        except Exception as exc:  # no cycle for these settings: the walk alone is drawn
            found = failed(exc)
        with self._lock:
            self._cycles[key] = found
            self._pending.discard(key)
        if self._shows(key) and not self._gone():
            self.redraw()

    def _shows(self, key: Any) -> bool:
        raise NotImplementedError

    def _draw(self) -> None:
        raise NotImplementedError

    def redraw(self) -> None:
        """Draw now (serialised with the other drawings of this element)."""
        with self._drawing:
            self._draw()

    def move_cursor(self, k: int) -> None:
        if k != self._k:
            self._k = k
            self.redraw()


class PhasePortrait(CyclePortrait):
    """One client's phase portrait (an HTML element made in the current GUI container)."""

    def __init__(self, gui: Any, gone: Callable[[], bool]) -> None:
        super().__init__(gui, gone)
        self._view: ShownWalk | None = None
        self._key: tuple[Any, ...] | None = None

    def update(self, view: ShownWalk, gait: Any, settings: Settings, k: int, *, walker_ready: bool = True) -> None:
        """A new walk: drawn now (with its limit cycle if known; else it is found in the background)."""
        key = _key(view.gait_name, settings)
        self._view, self._key, self._k = view, key, k
        if walker_ready:
            self._find_once(key, lambda: limit_cycle_curve(gait, settings), lambda _exc: None)
        self.redraw()

    def _shows(self, key: Any) -> bool:
        return bool(key == self._key)

    def _draw(self) -> None:
        view = self._view
        if view is None:
            return
        with self._lock:
            known = self._key in self._cycles
            cycle = self._cycles.get(self._key) if self._key is not None else None
        note = "" if known and cycle is not None else (
            "finding the limit cycle (Newton on the Poincare map, a few seconds)..." if not known
            else "no closed-loop limit cycle under these settings")
        tr = view.trajectory
        text = portrait_svg(tr.q[:, 1], tr.dq[:, 1], cycle, self._k, note=note, steps=tr.step)  # impacts: no line
        if self.html.content != text:
            self.html.content = text
