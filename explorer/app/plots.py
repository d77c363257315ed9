"""Live plots (viser's uPlot): the coupling ``s w B3``, ``s``, ``w``, ``B3``, the hip torque, the
ground forces, the running coupling integral, and per step ``J_coup`` and SCOT. Each time plot
carries a cursor (a marker at the animation's sample). A compared gait is overlaid (series "B"),
resampled on the first walk's time grid.

:func:`plot_data` is pure (arrays in, arrays out); :class:`Plots` owns the handles of one client."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .views import WalkView

__all__ = ["Plots", "PlotSpec", "PLOTS", "plot_data", "step_data"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PlotSpec:
    key: str
    title: str
    fields: tuple[str, ...]
    labels: tuple[str, ...]


PLOTS = (
    PlotSpec("coupling", "coupling s w B3 (1/s^2)", ("coupling",), ("s w B3",)),
    PlotSpec("s", "s: uncontrolled velocity", ("s",), ("s",)),
    PlotSpec("w", "w: controlled velocity", ("w",), ("w",)),
    PlotSpec("B3", "B3(q)", ("B3",), ("B3",)),
    PlotSpec("u", "hip torque u (N m)", ("u",), ("u",)),
    PlotSpec("forces", "ground force (N)", ("Fn", "Ft"), ("Fn", "Ft")),
    PlotSpec("integral", "integral of s w B3 over the step", ("coupling_integral",), ("int s w B3 dt",)),
)
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")
COMPARE_COLOR = "#ff7f0e"


def _cursor(n: int, k: int) -> Array:
    """The cursor: a spike to 1 at sample ``k`` on its own fixed [0, 1] scale, drawn as a vertical line.
    (uPlot takes gaps as null, which a float array cannot carry: NaN would spoil its autoscaling.)"""
    out = np.zeros(n)
    if 0 <= k < n:
        out[k] = 1.0
    return out


def plot_data(spec: PlotSpec, view: WalkView, cursor: int, other: WalkView | None = None) -> tuple[Array, ...]:
    """``(t, series..., [B series...], cursor)`` for one plot; the cursor marks sample ``cursor``."""
    t = view.t
    ys = [np.asarray(getattr(view, f), dtype=float) for f in spec.fields]
    extra = []
    if other is not None:
        for f in spec.fields:
            yb = np.interp(t, other.t, np.asarray(getattr(other, f), dtype=float))
            extra.append(yb)  # held at B's last value after B's walk ends
    return (t, *ys, *extra, _cursor(len(t), cursor))


def step_data(view: WalkView, other: WalkView | None = None) -> tuple[Array, ...]:
    """Per step: ``(index, J_coup, SCOT[, B's J_coup, B's SCOT])`` (the shorter walk's last value repeated
    to the longer walk's length; zeros for a walk with no completed step)."""
    n = max(view.steps_completed, other.steps_completed if other else 0, 2)
    idx = np.arange(n, dtype=float)

    def pad(a: Array) -> Array:
        out = np.full(n, float(a[-1]) if len(a) else 0.0)
        out[:len(a)] = a
        return out

    cols = [idx, pad(view.step_j_coup), pad(view.step_scot)]
    if other is not None:
        cols += [pad(other.step_j_coup), pad(other.step_scot)]
    return tuple(cols)


def _series(labels: Sequence[str], compare: bool, x_label: str, cursor: bool = True) -> tuple[dict[str, Any], ...]:
    out: list[dict[str, Any]] = [{"label": x_label}]
    out += [{"label": lab, "stroke": COLORS[i % len(COLORS)], "width": 1.5} for i, lab in enumerate(labels)]
    if compare:
        out += [{"label": f"B: {lab}", "stroke": COMPARE_COLOR, "width": 1.5, "dash": [6, 3]} for lab in labels]
    if cursor:
        out.append({"label": "now", "scale": "cursor", "stroke": "rgba(0,0,0,0.55)", "width": 1,
                    "points": {"show": False}})
    return tuple(out)


class Plots:
    """The uPlot handles of one client (created in the current GUI container)."""

    def __init__(self, gui: Any, view: WalkView) -> None:
        self._gui = gui
        self._handles: dict[str, Any] = {}
        self._compare = False
        self.revision = 0
        self._build(view, None)

    def _build(self, view: WalkView, other: WalkView | None) -> None:
        for h in self._handles.values():
            h.remove()
        self._compare = other is not None
        scales = {"x": {"time": False}, "cursor": {"auto": False, "range": [0.0, 1.0]}}
        for spec in PLOTS:
            self._handles[spec.key] = self._gui.add_uplot(
                plot_data(spec, view, 0, other), _series(spec.labels, self._compare, "t (s)"), title=spec.title,
                scales=scales, aspect=2.2)
        self._handles["steps"] = self._gui.add_uplot(
            step_data(view, other),
            _series(("J_coup", "SCOT"), self._compare, "step", cursor=False), title="per step: J_coup and SCOT",
            scales=scales, aspect=2.2)

    def update(self, view: WalkView, cursor: int, other: WalkView | None = None) -> None:
        """New walk data (rebuilds the handles only when the comparison is switched on or off)."""
        self.revision += 1
        if (other is not None) != self._compare:
            self._build(view, other)
            return
        for spec in PLOTS:
            self._handles[spec.key].data = plot_data(spec, view, cursor, other)
        self._handles["steps"].data = step_data(view, other)

    def move_cursor(self, view: WalkView, cursor: int, other: WalkView | None = None) -> None:
        for spec in PLOTS:
            self._handles[spec.key].data = plot_data(spec, view, cursor, other)

    def data(self, key: str) -> tuple[Array, ...]:
        return tuple(self._handles[key].data)
