"""The three-link and five-link bipeds in the app (views and wiring only; the numbers come from
:mod:`explorer.model_trajectory`): the model's built-in gaits, its biped drawn from the model's landmark points
as segments, and its plots (the coupling with one curve per term ``s w_p B3^p`` and their sum, ``s``, ``w_p``,
the torques).

The closed-loop walk (:mod:`explorer.model_walk`) is compiled with numba the first time; :class:`ModelWarmup`
does it in the background, first in a separate process (so that the server's threads keep the interpreter)
and then loads it here from numba's cache, as :mod:`.warmup` does for the two-link walker. Until then the
optimiser's own step is shown repeated, and the page says so. The warm-up starts when a page first chooses
one of these models (the two-link app's start is unchanged).
"""

from __future__ import annotations

import multiprocessing as mp
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..model import load_model
from ..model_gait import ModelGait, builtin_model_gaits, load_model_gait
from ..model_trajectory import N_DOF_MODELS, ModelTrajectory, gait_step_trajectory, walked_trajectory
from ..model_walk import ModelWalkOptions
from .plots import (
    COLORS,
    COMPARE_COLOR,
    PADDING,
    RANGE_CSS,
    Y_AXIS_PX,
    _cursor,
    end_note,
    envelope,
    nudged,
    range_series,
    resampled,
)
from .scene import GROUND_SHADES, LANE, place_ground, to_scene

__all__ = ["APP_MODELS", "ModelWarmup", "WARMUP", "ModelStage", "model_plot_specs", "model_plot_data", "walk_model",
           "model_time_grid", "footholds", "coordinate_key",
           "coordinate_descriptions"]

APP_MODELS = ("two-link", *N_DOF_MODELS)
STEPS = 6  # steps walked (or the optimiser's step repeated)
SEGMENT_COLORS = {"stance": (40, 90, 200), "swing": (120, 160, 230), "torso": (90, 90, 90)}
FALLEN_COLORS = dict.fromkeys(SEGMENT_COLORS, (210, 30, 30))  # a biped at the end of a walk that fell
B_SEGMENT_COLORS = {"stance": (230, 110, 10), "swing": (250, 170, 90), "torso": (150, 100, 60)}  # the compared
_CTX = mp.get_context("spawn")


def _compile_models() -> None:
    """One step of each n-DOF model's first built-in gait, closed loop: compiles the walker into numba's cache."""
    for model in N_DOF_MODELS:
        walked_trajectory(load_model_gait(builtin_model_gaits(model)[0], model), 1)


class ModelWarmup:
    """The n-DOF closed-loop walker, prepared in the background once per server (see the module docstring)."""

    def __init__(self) -> None:
        self.ready = threading.Event()
        self.error = ""
        self._t0 = time.monotonic()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._listeners: list[Callable[[], None]] = []

    def start(self) -> None:
        with self._lock:
            if self._thread is None:
                self._t0 = time.monotonic()
                self._thread = threading.Thread(target=self._run, name="model-walker-warmup", daemon=True)
                self._thread.start()

    def _run(self) -> None:
        try:
            child = _CTX.Process(target=_compile_models, name="model-walker-compile", daemon=True)
            child.start()
            child.join()
            _compile_models()  # from the cache the child filled (or compiled here, if it could not)
        except Exception as exc:  # the page keeps showing the optimiser's step, and says why
            self.error = f"{type(exc).__name__}: {exc}"
        self.ready.set()
        with self._lock:
            listeners = list(self._listeners)
        for callback in listeners:
            try:
                callback()
            except Exception:  # a page gone meanwhile
                pass

    def add_listener(self, callback: Callable[[], None]) -> None:
        with self._lock:
            self._listeners.append(callback)

    def remove_listener(self, callback: Callable[[], None]) -> None:
        with self._lock:
            if callback in self._listeners:
                self._listeners.remove(callback)

    def preparing(self) -> str | None:
        """``None`` once the closed-loop walker is in use; before, that it is being prepared."""
        if self.ready.is_set() and not self.error:
            return None
        if self.error:
            return f"the n-DOF closed-loop walker is not available ({self.error}); the optimiser's own step is shown"
        return (f"the three-link and five-link closed-loop walker is compiling in the background (first use only: "
                f"a few minutes on a busy machine; {time.monotonic() - self._t0:.0f} s so far); until then the "
                "optimiser's own step is shown repeated")


WARMUP = ModelWarmup()


def walk_model(model: str, gait: str | ModelGait, warmup: ModelWarmup = WARMUP,
               options: ModelWalkOptions | None = None, steps: int = STEPS,
               terrain: np.ndarray | None = None) -> ModelTrajectory:
    """The walk to show of ``gait`` (a built-in gait's name or a gait): closed loop under ``options`` (the plant's
    parameters, the gains) on the step heights ``terrain`` (m, one per step; default level) when the walker is
    ready (a walk that fails is shown up to its fall), else the optimiser's own step repeated on level ground (the
    warm-up is started; a plant setting is checked now all the same); ``steps`` steps."""
    g = load_model_gait(gait, model) if isinstance(gait, str) else gait
    if warmup.preparing() is None:
        return walked_trajectory(g, steps, options=options, terrain=terrain)
    if options is not None and options.plant:
        load_model(model).parameters(dict(options.plant))  # a bad value is refused now too
    warmup.start()
    return gait_step_trajectory(g, steps)


def footholds(traj: ModelTrajectory) -> np.ndarray:
    """Where each step's stance foot stands (rows ``(x, y)``, m), and where the last step's swing foot landed when
    the walk did not fall in it."""
    foot = traj.points[:, traj.point_names.index("stance foot")]
    first = [int(np.argmax(traj.step == k)) for k in np.unique(traj.step)]
    feet = foot[first] if first else foot[:1]
    if not traj.fell and len(traj.t):
        feet = np.vstack([feet, traj.points[-1, traj.point_names.index("swing foot")]])
    return np.asarray(feet, dtype=float)


def model_plot_specs(traj: ModelTrajectory) -> list[tuple[str, str, list[str], str]]:
    """``(key, title, legend labels, y axis label with unit)`` of each plot of ``traj``'s model."""
    free = [c for c in traj.coordinates if c not in _actuated_names(traj)]
    act = _actuated_names(traj)
    V = "√kg·m/s"
    return [
        ("coupling", f"coupling c = Σ_p s w_p B3^p ({traj.model}, one curve per term)",
         [f"s w_{a} B3^{a}" for a in act] + ["c (sum)"], "coupling (√kg·m/s²)"),
        ("s", f"s: uncontrolled velocity (along {', '.join(free)})", ["s"], f"s ({V})"),
        ("w", "w_p: controlled velocities", [f"w_{a}" for a in act], f"w ({V})"),
        ("u", "torques u_i", list(traj.inputs), "u (N m)"),
    ]


def coordinate_descriptions(model: str) -> dict[str, str]:
    """What each coordinate of ``model`` is (``{"ks": "stance knee angle", ...}``), from its generated module's
    header line ``Coordinates q: ks (stance knee angle, rad, actuated), ...``; ``""`` where it says nothing."""
    mod = load_model(model).module
    header = next((line for line in (mod.__doc__ or "").splitlines() if line.startswith("Coordinates q: ")), "")
    return {c: _described(header, c) for c in mod.COORDINATES}


def _described(header: str, name: str) -> str:
    """The description of coordinate ``name`` in ``... name (description, unit[, actuated]), ...``: the text in
    its balanced parentheses, without the unit and the flag."""
    start = max(header.find(f" {name} ("), header.find(f": {name} ("))
    if start < 0:
        return ""
    i = header.index("(", start) + 1
    depth, j = 1, i
    while j < len(header) and depth:
        depth += {"(": 1, ")": -1}.get(header[j], 0)
        j += 1
    parts = header[i:j - 1].split(", ")
    if parts[-1] == "actuated":
        parts.pop()
    return ", ".join(parts[:-1])


def coordinate_key(model: str) -> str:
    """The line over an n-DOF model's plots that names the coordinates their legends abbreviate (``ks`` is the
    stance knee angle...), which are actuated, and what the coupling's terms are."""
    mod = load_model(model).module
    names = coordinate_descriptions(model)
    act = {c for c, a in zip(mod.COORDINATES, mod.ACTUATED) if a}
    listed = "; ".join(f"**{c}** {text or '(no description)'}{'' if c in act else ' (unactuated)'}"
                       for c, text in names.items())
    free = ", ".join(c for c in names if c not in act)
    return (f"*{model}'s coordinates:* {listed}. In the legends, *s w_p B3^p* is the coupling's term of actuated "
            f"coordinate *p*, *w_p* its controlled velocity, and *s* the uncontrolled velocity (along {free}).")


def _actuated_names(traj: ModelTrajectory) -> list[str]:
    from ..model import load_model

    mod = load_model(traj.model).module
    return [c for c, a in zip(mod.COORDINATES, mod.ACTUATED) if a]


def model_time_grid(traj: ModelTrajectory, other: ModelTrajectory | None = None) -> np.ndarray:
    """The plots' time axis: the walk's samples, then the compared walk's beyond its end."""
    if other is None or other.duration <= traj.duration:
        return traj.t
    return np.concatenate([traj.t, other.t[other.t > traj.duration]])


def model_plot_data(key: str, traj: ModelTrajectory, time: float, nudge: bool = False,
                    other: ModelTrajectory | None = None) -> tuple[np.ndarray, ...]:
    """``(t, series..., range low, range high, cursor)`` of plot ``key`` on :func:`model_time_grid`, the cursor at
    ``time``; the plot ``"compare"`` has the two walks' coupling sums (a walk that ended has NaN after its end: a
    gap, not its last value held); the curves' :func:`.plots.envelope` sets the value scale."""
    grid = model_time_grid(traj, other)
    if key == "compare":
        cols = [resampled(grid, tr.t, tr.coupling) for tr in (traj, other or traj)]
    else:
        cols = {"coupling": [*traj.terms.T, traj.coupling], "s": [*traj.s.T], "w": [*traj.w.T],
                "u": [*traj.u.T]}[key]
        cols = [resampled(grid, traj.t, c) for c in cols] if len(grid) > len(traj.t) else cols
    k = min(max(int(np.searchsorted(grid, time, side="right")) - 1, 0), len(grid) - 1)
    return (nudged(grid) if nudge else grid, *cols, *envelope(cols), _cursor(len(grid), k))


class ModelStage:
    """One client's n-DOF views: the biped's segments (and a compared biped's, in the next lane) under the scene
    frame ``/model`` and a set of plots per model in the GUI container ``container`` (made when first needed,
    then shown or hidden, never removed; the plot of the two walks' coupling only while one is compared)."""

    def __init__(self, gui: Any, scene: Any, container: Any) -> None:
        self._gui, self._scene, self._container = gui, scene, container
        self.frame = scene.add_frame("/model", show_axes=False, visible=False)
        self._nodes: dict[str, Any] = {}
        self._plots: dict[str, dict[str, Any]] = {}
        self.model: str | None = None
        self.traj: ModelTrajectory | None = None
        self.other: ModelTrajectory | None = None
        self._nudge = False
        self._fallen: dict[str, bool] = {}  # per biped ("", "_b"): drawn in the fallen colour
        self._grounds: dict[str, list[Any]] = {}  # per biped: its ground's boxes, then its footprints
        with container:
            self.note = gui.add_markdown("")  # a compared walk's end (.plots.end_note)
            self.key = gui.add_markdown("")  # what the legends' coordinate names are (coordinate_key)
            gui.add_html(RANGE_CSS)

    @staticmethod
    def _colors(traj: ModelTrajectory, palette: dict[str, tuple[int, int, int]]) -> np.ndarray:
        names = traj.point_names
        out = []
        for a, b in traj.segments:
            kind = "torso" if "torso top" in (names[a], names[b]) else (
                "stance" if "stance" in names[a] + names[b] else "swing")
            out.append([palette[kind]] * 2)
        return np.array(out, dtype=np.uint8)

    @staticmethod
    def _points(traj: ModelTrajectory, k: int, lane: float = 0.0) -> np.ndarray:
        P = traj.points[k]
        return np.array([[to_scene(P[a], lane), to_scene(P[b], lane)] for a, b in traj.segments], dtype=np.float32)

    def segment_points(self, k: int) -> np.ndarray:
        """The segments at sample ``k``, shape (S, 2, 3), scene coordinates."""
        assert self.traj is not None
        return self._points(self.traj, k)

    def _biped(self, suffix: str, traj: ModelTrajectory, lane: float, palette: dict[str, tuple[int, int, int]]) -> None:
        self._nodes["links" + suffix] = self._scene.add_line_segments(
            f"/model/links{suffix}", points=self._points(traj, 0, lane), colors=self._colors(traj, palette),
            thickness=6.0, thickness_units="screen")
        self._nodes["hip" + suffix] = self._scene.add_icosphere(f"/model/hip{suffix}", radius=0.05, color=(60, 60, 60),
                                                                cast_shadow=False, receive_shadow=False)

    def _ground(self, suffix: str, traj: ModelTrajectory, lane: float) -> None:
        """The ground under ``traj``'s footholds (level, or one step per foothold on rough ground) with footprints."""
        feet = footholds(traj)
        x_end = float(max(traj.points[..., 0].max(), feet[:, 0].max())) + 1.0
        self._grounds[suffix] = place_ground(self._scene, self._grounds.get(suffix, []), feet, x_end, lane,
                                             f"/model/ground{suffix}", GROUND_SHADES[1 if suffix else 0])

    def _drop_ground(self, suffix: str) -> None:
        for h in self._grounds.pop(suffix, []):
            h.remove()

    def show(self, traj: ModelTrajectory, k: int = 0, other: ModelTrajectory | None = None) -> None:
        """Show ``traj`` (and ``other`` beside it): the bipeds' segments, the ground under them, the model's plots."""
        if self.traj is None or self.traj.model != traj.model:
            for h in self._nodes.values():
                h.remove()
            self._nodes, self._fallen = {}, {}
            self._biped("", traj, 0.0, SEGMENT_COLORS)
        if "links_b" in self._nodes and (other is None or self.other is None or other.model != self.other.model):
            for key in ("links_b", "hip_b"):
                self._nodes.pop(key).remove()
            self._drop_ground("_b")
            self._fallen.pop("_b", None)
        if other is not None and "links_b" not in self._nodes:
            self._biped("_b", other, LANE, B_SEGMENT_COLORS)
        self.traj, self.other = traj, other
        self._ground("", traj, 0.0)
        if other is not None:
            self._ground("_b", other, LANE)
        self.frame.visible = True
        for model, handles in self._plots.items():
            if model != traj.model:
                for h in handles.values():
                    h.visible = False
        if traj.model not in self._plots:
            self._plots[traj.model] = self._build_plots(traj)
        for key, h in self._plots[traj.model].items():
            h.visible = key != "compare" or other is not None
        if other is not None:
            self._plots[traj.model]["compare"].title = (f"coupling c: A {traj.gait_name} (blue), "
                                                        f"B {other.gait_name} (orange)")
        note = "" if other is None else end_note(
            [(f"{ab} ({tr.gait_name})", tr.duration, tr.fell, tr.reason) for ab, tr in (("A", traj), ("B", other))],
            max(traj.duration, other.duration))
        if self.note.content != note:
            self.note.content = note
        key = coordinate_key(traj.model)
        if self.key.content != key:
            self.key.content = key
        self.model = traj.model
        time = float(traj.t[k])
        self.update_plots(time)
        self.pose(time)

    def _build_plots(self, traj: ModelTrajectory) -> dict[str, Any]:
        handles: dict[str, Any] = {}
        scales = {"x": {"time": False}, "cursor": {"auto": False, "range": [0.0, 1.0]}}
        specs = [*model_plot_specs(traj), ("compare", "coupling c of the two walks", ["c (A)", "c (B)"],
                                           "coupling (√kg·m/s²)")]
        with self._container:
            for key, title, labels, unit in specs:
                series: list[dict[str, Any]] = [{"label": "t (s)"}]
                series += [{"label": lab, "stroke": COLORS[i % len(COLORS)] if i < len(labels) - 1 or key != "coupling"
                            else "#000000", "width": 2.5 if key == "coupling" and i == len(labels) - 1 else 1.5}
                           for i, lab in enumerate(labels)]
                for ser in series[1:]:
                    ser["auto"] = False  # the envelope sets the value scale (.plots.envelope)
                if key == "compare":
                    series[2]["stroke"] = COMPARE_COLOR
                series += range_series()
                series.append({"label": "now", "scale": "cursor", "stroke": "rgba(0,0,0,0.55)", "width": 1,
                               "points": {"show": False}})
                handles[key] = self._gui.add_uplot(
                    model_plot_data(key, traj, 0.0), tuple(series), title=title, scales=scales,
                    axes=({"label": "t (s)"}, {"label": unit, "size": Y_AXIS_PX}), padding=PADDING, aspect=2.2,
                    visible=key != "compare")
        return handles

    def update_plots(self, time: float) -> None:
        """The plots of the walks on show, the cursor at ``time``."""
        if self.traj is None or self.model is None:
            return
        self._nudge = not self._nudge
        for key, h in self._plots[self.model].items():
            if key != "compare" or self.other is not None:
                h.data = model_plot_data(key, self.traj, time, nudge=self._nudge, other=self.other)

    def pose(self, time: float, follow: bool = True) -> None:
        """The bipeds at ``time`` (a walk that ended stays at its last sample)."""
        if self.traj is None:
            return
        for suffix, traj, lane in (("", self.traj, 0.0), ("_b", self.other, LANE)):
            if traj is None or "links" + suffix not in self._nodes:
                continue
            k = traj.sample_at(time)
            fallen = traj.fell and k == len(traj.t) - 1
            if self._fallen.get(suffix, False) != fallen:
                self._fallen[suffix] = fallen
                palette = FALLEN_COLORS if fallen else (B_SEGMENT_COLORS if suffix else SEGMENT_COLORS)
                self._nodes["links" + suffix].colors = self._colors(traj, palette)
            self._nodes["links" + suffix].points = self._points(traj, k, lane)
            self._nodes["hip" + suffix].position = to_scene(traj.points[k, traj.point_names.index("hip")], lane)
        if follow:  # the hip stays where the camera looks, the stance foot's ground at the scene's level
            P = self.traj.points[self.traj.sample_at(time)]
            hip, foot = P[self.traj.point_names.index("hip")], P[self.traj.point_names.index("stance foot")]
            self.frame.position = (-float(hip[0]), 0.0, -float(foot[1]))

    @property
    def lanes(self) -> list[float]:
        """The scene ``y`` of each biped on show: the walk's, then the compared one's (behind it, as the two-link's)."""
        return [0.0, LANE] if self.other is not None else [0.0]

    def height(self) -> float:
        """How tall the bipeds on show stand: the highest of their points over the stance foot (m)."""
        tops = []
        for tr in (self.traj, self.other):
            if tr is not None:
                foot = tr.points[:, tr.point_names.index("stance foot"), 1]
                tops.append(float((tr.points[..., 1] - foot[:, None]).max()))
        return max(tops, default=1.0)

    def span(self) -> tuple[float, float]:
        """How far behind and ahead of the hip the points of the bipeds on show reach along the walk (m; the scene
        keeps the hip where the camera looks)."""
        lo, hi = [0.0], [0.0]
        for tr in (self.traj, self.other):
            if tr is not None:
                dx = tr.points[..., 0] - tr.points[:, tr.point_names.index("hip"), 0][:, None]
                lo.append(float(dx.min()))
                hi.append(float(dx.max()))
        return min(lo), max(hi)

    def hide(self) -> None:
        self.frame.visible = False
        self.note.content = self.key.content = ""
        for handles in self._plots.values():
            for h in handles.values():
                h.visible = False
        self.model = None

    def plot_handles(self) -> dict[str, Any]:
        return dict(self._plots.get(self.model or "", {}))
