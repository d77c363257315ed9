"""Live plots (viser's uPlot): the coupling ``s w B3``, ``s``, ``w``, ``B3``, the hip torque, the
ground forces, the running coupling integral, and per step ``J_coup`` and SCOT. Each time plot
carries a cursor (a marker at the animation's sample). A compared gait is overlaid (series "B"),
resampled on the first walk's time grid; a walk that ended (or fell) before the other has no values after its
end (a gap, never its last value held), and a line over the plots says when and why it ended (:func:`end_note`).

:func:`plot_data` is pure (arrays in, arrays out); :class:`Plots` owns the handles of one client."""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .views import ShownWalk

__all__ = ["Plots", "PlotSpec", "PLOTS", "plot_data", "step_data", "time_grid", "cursor_index", "STEP_AXES", "plot_csv",
           "PADDING", "resampled", "end_note", "envelope", "RANGE_CSS", "range_series"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PlotSpec:
    """One time plot: its title, the quantities drawn (:meth:`ShownWalk.series`), their legend labels, and the y
    axis's label with its unit."""

    key: str
    title: str
    fields: tuple[str, ...]
    labels: tuple[str, ...]
    unit: str


# Units: s and w are velocities in the M-orthonormal frame, sqrt(kg) m/s (|dq|_M = sqrt(dq^T M dq) has the
# unit of sqrt(kinetic energy)); B3 is a connection coefficient, 1/(sqrt(kg) m), so that s w B3 is ds/dt's unit
# sqrt(kg) m/s^2 and its integral over a step is a velocity change, sqrt(kg) m/s.
V = "√kg·m/s"
PLOTS = (
    PlotSpec("coupling", "coupling s w B3", ("coupling",), ("s w B3",), "s w B3 (√kg·m/s²)"),
    PlotSpec("s", "s: uncontrolled velocity", ("s",), ("s",), f"s ({V})"),
    PlotSpec("w", "w: controlled velocity", ("w",), ("w",), f"w ({V})"),
    PlotSpec("B3", "B3(q): the coupling coefficient", ("B3",), ("B3",), "B3 (1/(√kg·m))"),
    PlotSpec("u", "hip torque u", ("u",), ("u",), "u (N m)"),
    PlotSpec("forces", "ground force", ("Fn", "Ft"), ("Fn", "Ft"), "force (N)"),
    PlotSpec("integral", "integral of s w B3 over the step", ("coupling_integral",), ("∫ s w B3 dt",),
             f"∫ s w B3 dt ({V})"),
)
Y_AXIS_PX = 72  # room for the y axis's values ("-0.0050" with its minus sign)
PADDING = (14, 24, 0, 0)  # px (top, right, bottom, left): room above the top value (viser's default 0 cut it)
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")
COMPARE_COLOR = "#ff7f0e"


def _cursor(n: int, k: int) -> Array:
    """The cursor: a spike to 1 at sample ``k`` on its own fixed [0, 1] scale, drawn as a vertical line.
    (uPlot takes gaps as null, which a float array cannot carry: NaN would spoil its autoscaling.)"""
    out = np.zeros(n)
    if 0 <= k < n:
        out[k] = 1.0
    return out


def time_grid(view: ShownWalk, other: ShownWalk | None = None) -> Array:
    """The plots' time axis: the first walk's samples, then the compared walk's beyond the first's end (a
    longer compared walk is not cut)."""
    t = view.trajectory.t
    if other is None or other.duration <= view.duration:
        return t
    ot = other.trajectory.t
    return np.concatenate([t, ot[ot > view.duration]])


def cursor_index(view: ShownWalk, time: float, other: ShownWalk | None = None) -> int:
    """The sample of :func:`time_grid` at or before ``time`` (the animation's clock)."""
    grid, n = time_grid(view, other), len(view.trajectory.t)
    k = int(np.searchsorted(view.trajectory.t, time, side="right")) - 1
    if time > view.duration and len(grid) > n:
        k = n - 1 + int(np.searchsorted(grid[n:], time, side="right"))
    return min(max(k, 0), len(grid) - 1)


def resampled(grid: Array, t: Array, y: Array) -> Array:
    """``y`` (sampled at ``t``) on ``grid``: interpolated within ``[t[0], t[-1]]``, NaN outside it (uPlot leaves
    a gap there: a walk that ended has no values after its end, rather than its last value held)."""
    out = np.interp(grid, t, y) if len(t) else np.full(len(grid), np.nan)
    if len(t):
        out[(grid < t[0]) | (grid > t[-1])] = np.nan
    return out


def envelope(cols: Sequence[Array]) -> tuple[Array, Array]:
    """The lowest and highest of ``cols`` at each sample, NaN (a gap) ignored; a sample where every column is in
    a gap takes its nearest sample's values (zeros when all are gaps). Drawn as two invisible series (the only
    ones that set the plot's value scale, :func:`range_series`) in a plot whose curves can have gaps.

    Why: uPlot ranges an automatic scale over each series' visible samples starting from the first visible one
    that is not null, and NaN is not null (viser sends float arrays, which cannot carry null): a zoom whose
    first visible sample of a curve was in its gap (past a walk's end) made the scale NaN and blanked the plot.
    The envelope has no gap, so the scale follows what is visible, zoomed or not."""
    stack = np.vstack([np.asarray(c, dtype=float) for c in cols])
    ok = np.isfinite(stack).any(axis=0)
    if not ok.any():
        z = np.zeros(stack.shape[1])
        return z, z.copy()
    with np.errstate(all="ignore"):
        lo, hi = np.nanmin(np.where(ok, stack, 0.0), axis=0), np.nanmax(np.where(ok, stack, 0.0), axis=0)
    if not ok.all():
        idx = np.arange(len(ok))
        near = np.where(ok, idx, idx[ok][np.abs(idx[ok][:, None] - idx[None, :]).argmin(axis=0)])
        lo, hi = lo[near], hi[near]  # each gap-only sample takes its nearest sample's values
    return lo, hi


RANGE_CSS = "<style>.u-legend .ce-range{display:none}</style>"  # the envelope's legend entries are not shown


def range_series(scale: str = "y") -> list[dict[str, Any]]:
    """The two invisible series of an :func:`envelope` (no line, no hover point, no legend entry: RANGE_CSS)."""
    return [{"label": f"range {side}", "class": "ce-range", "stroke": "rgba(0,0,0,0)", "width": 0,
             "points": {"show": False}, "scale": scale} for side in ("low", "high")]


def end_note(walks: Sequence[tuple[str, float, bool, str]], end: float) -> str:
    """A line over the plots when a walk of ``walks`` (``(label, duration, fell, reason)``) ended before the
    plots' time axis does (at ``end``): when, and why (its fall's reason, or its steps done); empty otherwise."""
    notes = [f"{label} ended at {duration:.2f} s ({reason if fell else 'its steps done'}): its curves stop there"
             for label, duration, fell, reason in walks if duration < end]
    return f"*{'; '.join(notes)}.*" if notes else ""


def plot_data(spec: PlotSpec, view: ShownWalk, cursor: int, other: ShownWalk | None = None, *,
              nudge: bool = False) -> tuple[Array, ...]:
    """``(t, series..., [B series..., range low, range high], cursor)`` for one plot on :func:`time_grid`; the
    cursor marks sample ``cursor`` of that grid. A walk that ended (or fell) before the grid's end has NaN after
    its end (a gap); with a compared walk the plot's value scale is set by the curves' :func:`envelope`.
    ``nudge``: the last time moved by :data:`NUDGE` (see :func:`nudged`)."""
    grid = time_grid(view, other)
    t = nudged(grid) if nudge else grid
    vt = view.trajectory.t
    ys = [resampled(grid, vt, view.series(f)) if len(t) > len(vt) else view.series(f) for f in spec.fields]
    extra = [resampled(grid, other.trajectory.t, other.series(f)) for f in spec.fields] if other is not None else []
    bounds = envelope([*ys, *extra]) if other is not None else ()  # a compared walk: its curves can have gaps
    return (t, *ys, *extra, *bounds, _cursor(len(t), cursor))


def titles_note(view: ShownWalk, other: ShownWalk | None) -> str:
    """:func:`end_note` of the two-link's walks on show (nothing without a comparison)."""
    if other is None:
        return ""
    return end_note([(f"A ({w.gait_name})" if i == 0 else f"B ({w.gait_name})", w.duration, w.fell, w.reason)
                     for i, w in enumerate((view, other))], max(view.duration, other.duration))


NUDGE = 1e-9  # relative: how far every other update of a plot moves its last time (far below a pixel)


def nudged(t: Array) -> Array:
    """``t`` with its last value moved by :data:`NUDGE` (relative). :class:`Plots` sends every other update
    of a time plot nudged, so that its x extent changes with every update.

    Why: viser's plot (uplot-react) applies new data with ``setData(data, false)`` then ``redraw()``, and
    ``redraw()`` cancels the axes' recalculation that a resize in the same render had asked for. A plot
    is created 0 px wide and resized when the page has laid it out; when a cursor update lands in that
    same render (likely while the page loads) its axes kept the 0 px result: no tick values and no grid,
    for good, since nothing else makes them recalculate while the scales stay the same. A changed x extent
    does: viser sets the x scale after the redraw, and uPlot recalculates the axes of a changed scale."""
    if len(t) < 2:
        return t
    out = np.array(t, dtype=float)
    out[-1] += NUDGE * max(abs(float(out[-1])), 1.0)
    return out


def step_data(view: ShownWalk, other: ShownWalk | None = None) -> tuple[Array, ...]:
    """Per step: ``(step number from 1, J_coup, SCOT[, B's J_coup, B's SCOT], the J_coup and the SCOT curves'
    envelopes (low, high each: they set the two scales, see :func:`envelope`))``, NaN (a gap) after a walk's last
    completed step (never its last value repeated); zeros when no walk shown completed a step (nothing to draw,
    and uPlot needs a value to scale its axes)."""
    n = max(view.steps_completed, other.steps_completed if other else 0, 2)
    idx = np.arange(1, n + 1, dtype=float)
    walks = [view, *([other] if other is not None else [])]
    fill = np.nan if any(len(v.walk.steps) for v in walks) else 0.0

    def pad(a: Array) -> Array:
        out = np.full(n, fill)
        out[:len(a)] = a
        return out

    def figures(v: ShownWalk) -> list[Array]:
        steps = v.walk.steps
        return [pad(np.array([r.j_coup for r in steps])), pad(np.array([r.scot for r in steps]))]

    cols = [col for v in walks for col in figures(v)]
    return tuple([idx, *cols, *envelope(cols[0::2]), *envelope(cols[1::2])])


def _series(labels: Sequence[str], compare: bool, x_label: str, cursor: bool = True,
            scales: Sequence[str] | None = None) -> tuple[dict[str, Any], ...]:
    out: list[dict[str, Any]] = [{"label": x_label}]

    def scale(i: int) -> dict[str, Any]:
        return {"scale": scales[i]} if scales else {}

    ranged = {"auto": False} if compare or scales else {}  # the envelope sets the scale (see envelope)
    out += [{"label": lab, "stroke": COLORS[i % len(COLORS)], "width": 1.5, **scale(i), **ranged}
            for i, lab in enumerate(labels)]
    if compare:
        out += [{"label": f"B: {lab}", "stroke": COMPARE_COLOR if i == 0 else "#8c564b", "width": 1.5,
                 "dash": [6, 3], **scale(i), **ranged} for i, lab in enumerate(labels)]
    if scales:
        out += [r for k in dict.fromkeys(scales) for r in range_series(k)]
    elif compare:
        out += range_series()
    if cursor:
        out.append({"label": "now", "scale": "cursor", "stroke": "rgba(0,0,0,0.55)", "width": 1,
                    "points": {"show": False}})
    return tuple(out)


def time_axes(spec: PlotSpec) -> tuple[dict[str, Any], ...]:
    """x axis ``t (s)``; y axis with the plot's label and unit, wide enough for signed values."""
    return ({"label": "t (s)"}, {"label": spec.unit, "size": Y_AXIS_PX})


STEP_AXES = ({"label": "step (from 1)", "incrs": (1, 2, 5, 10)},
             {"label": "J_coup (√kg·m/s)", "scale": "jc", "size": Y_AXIS_PX, "stroke": COLORS[0]},
             {"label": "SCOT (dimensionless)", "scale": "scot", "side": 1, "size": Y_AXIS_PX, "stroke": COLORS[1],
              "grid": {"show": False}})


class Plots:
    """The uPlot handles of one client, created in the GUI container ``container`` (the right panel's
    *Plots* tab). A walk alone and a walk with a comparison need different series, so each has its own
    set of handles, made once (the second when first needed) and shown or hidden: switching never
    removes a handle, since removing one whose creation the client has not been sent yet would leave
    the client updates for a component it never saw."""

    def __init__(self, gui: Any, view: ShownWalk, container: Any = None) -> None:
        self._gui = gui
        self._container = container
        with container if container is not None else contextlib.nullcontext():
            self.note = gui.add_markdown("")  # a compared walk's end (end_note); not in the titles: see update
            gui.add_html(RANGE_CSS)
        self._sets: dict[bool, dict[str, Any]] = {False: self._build(view, None)}
        self._compare = False
        self._nudge = False  # every other update of the time plots is nudged (see nudged)
        self.revision = 0

    @property
    def _handles(self) -> dict[str, Any]:
        """The handles on show."""
        return self._sets[self._compare]

    def _build(self, view: ShownWalk, other: ShownWalk | None) -> dict[str, Any]:
        compare = other is not None
        handles: dict[str, Any] = {}
        scales = {"x": {"time": False}, "cursor": {"auto": False, "range": [0.0, 1.0]}}
        with self._container if self._container is not None else contextlib.nullcontext():
            for spec in PLOTS:
                handles[spec.key] = self._gui.add_uplot(
                    plot_data(spec, view, 0, other), _series(spec.labels, compare, "t (s)"), title=spec.title,
                    scales=scales, axes=time_axes(spec), padding=PADDING, aspect=2.2)
            handles["steps"] = self._gui.add_uplot(
                step_data(view, other),
                _series(("J_coup", "SCOT"), compare, "step", cursor=False, scales=("jc", "scot")),
                title="per step: J_coup (left axis) and SCOT (right axis)",
                scales={"x": {"time": False}, "jc": {"auto": True}, "scot": {"auto": True}}, axes=STEP_AXES,
                padding=(PADDING[0], 8, 0, 0), aspect=2.2)
        return handles

    def update(self, view: ShownWalk, cursor: int, other: ShownWalk | None = None) -> None:
        """New walk data; a comparison switched on or off shows the other set of handles."""
        self.revision += 1
        compare = other is not None
        if compare not in self._sets:
            self._sets[compare] = self._build(view, other)
        handles = self._sets[compare]
        note = titles_note(view, other)  # a markdown line: a plot's new title would make the page rebuild the plot
        if self.note.content != note:
            self.note.content = note
        self._time_data(handles, view, cursor, other)
        handles["steps"].data = step_data(view, other)
        if compare != self._compare:
            for h in handles.values():
                h.visible = True
            for h in self._sets[self._compare].values():
                h.visible = False
            self._compare = compare

    def move_cursor(self, view: ShownWalk, cursor: int, other: ShownWalk | None = None) -> None:
        self._time_data(self._handles, view, cursor, other)

    def _time_data(self, handles: dict[str, Any], view: ShownWalk, cursor: int, other: ShownWalk | None) -> None:
        self._nudge = not self._nudge
        for spec in PLOTS:
            handles[spec.key].data = plot_data(spec, view, cursor, other, nudge=self._nudge)

    def data(self, key: str) -> tuple[Array, ...]:
        return tuple(self._handles[key].data)


CSV_COLUMNS = ("t", "step", "phase", "q1", "q2", "u", "Fn", "Ft", "s", "w", "B3", "coupling", "coupling_integral")
CSV_UNITS = ("s", "", "", "rad", "rad", "N m", "N", "N", "√kg·m/s", "√kg·m/s", "1/(√kg·m)", "√kg·m/s²", "√kg·m/s")


def plot_csv(views: Sequence[ShownWalk]) -> bytes:
    """The plots' data as CSV (UTF-8): one row per sample of each walk on show (the ``gait`` column tells
    them apart), steps counted from 1, units in a second header line."""
    import csv
    import io

    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    out.writerow(("gait", *CSV_COLUMNS))
    out.writerow(("", *CSV_UNITS))
    for view in views:
        tr = view.trajectory
        cols = {"t": tr.t, "step": tr.step + 1, "phase": view.phase, "q1": tr.q[:, 0], "q2": tr.q[:, 1], "u": tr.u,
                "Fn": tr.Fn, "Ft": tr.Ft, "s": tr.s, "w": tr.w, "B3": tr.B3, "coupling": tr.coupling,
                "coupling_integral": view.coupling_integral}
        for k in range(len(tr.t)):
            out.writerow((view.gait_name, *(f"{cols[c][k]:.10g}" for c in CSV_COLUMNS)))
    return buf.getvalue().encode("utf-8")
