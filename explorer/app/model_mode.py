"""The *Model* choice of one client (Walk tab): two-link (the app as it was) or an n-DOF biped (three-link,
five-link), whose gait is walked and drawn by :class:`.models.ModelStage` in place of the two-link biped and
plots, with:

- the model's gaits (its built-in ones and those optimised in this tab) and one to compare with (a second biped
  in the next lane, its coupling beside the first's, its walk and limit cycle in the phase portrait);
- the plant's parameters (Model tab, :class:`.model_params.ModelParams`) and the gains: a model mismatch, the
  controller keeping the gait's model; the status says when a walk falls, in which step and why;
- the terrain (the Model tab's *Terrain sigma* and *Terrain seed*, shared with the two-link biped): the same
  seeded step heights as the two-link's (:func:`explorer.simulate.terrain_heights`), for both gaits compared,
  drawn as one step of ground per foothold; a fall says how high its step's landing point was;
- the phase portrait ``(theta, dtheta)`` with the limit cycles and their Floquet multipliers
  (:class:`.model_portrait.ModelPortrait`);
- the optimise and RoA jobs of the Optimise / RoA tab for the model (:mod:`.model_workers`);
- the derivation panel, which follows the choice;
- the camera's framing of each model and its lanes (:meth:`ModelMode.aim`, the two-link's too).

:class:`.ui.ClientUI` calls :meth:`ModelMode.frame` and :meth:`ModelMode.show` from its animation while an n-DOF
model is chosen (:attr:`ModelMode.active`)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..gait import GaitError
from ..model import ModelError
from ..model_gait import ModelGait, builtin_model_gaits, load_model_gait, model_gait_from_json
from ..model_trajectory import ModelTrajectory, quantities_at
from ..model_walk import ModelWalkOptions
from ..simulate import terrain_heights
from . import model_workers, workers
from .jobs import JobOutcome
from .model_params import ModelParams, in_range, mismatch_text
from .model_portrait import ModelPortrait
from .models import APP_MODELS, WARMUP, ModelStage, ModelWarmup, walk_model
from .scene import aim_camera, camera_shape, two_link_span

__all__ = ["ModelMode", "NO_COMPARE"]

TWO_LINK = APP_MODELS[0]
NO_COMPARE = "(none)"


class ModelMode:
    """See the module docstring; ``ui`` is the :class:`.ui.ClientUI` (its handles are shown or hidden here)."""

    def __init__(self, ui: Any, gui: Any, warmup: ModelWarmup = WARMUP) -> None:
        self.ui = ui
        self.warmup = warmup
        self.choice = gui.add_dropdown("Model", APP_MODELS, initial_value=TWO_LINK,
                                       hint="the biped walked: two-link (the paper's), three-link (with a torso) or "
                                            "five-link (torso, knees); each with its own built-in gaits")
        self.gait = gui.add_dropdown("Model's gait", ("-",), initial_value="-", visible=False,
                                     hint="the chosen model's gaits: built in (optimised for it: SCOT, max- and "
                                          "min-coupling) and those optimised in the Optimise / RoA tab")
        self.compare = gui.add_dropdown("Compare with (model)", (NO_COMPARE,), initial_value=NO_COMPARE,
                                        visible=False, hint="a second gait of the model: a second biped (orange), "
                                                            "its coupling and its phase portrait beside the first")
        self.model: str | None = None  # the n-DOF model chosen, None for the two-link app
        self.traj: ModelTrajectory | None = None
        self.other: ModelTrajectory | None = None  # the compared walk
        self.stage: ModelStage | None = None
        self.portrait: ModelPortrait | None = None
        self.params: ModelParams | None = None
        self._added: dict[str, dict[str, ModelGait]] = {}  # per model: the gaits optimised in this tab
        self._last_cursor = 0.0
        self._parameters: dict[str, float] = {}  # the walked gait's model parameters (the controller's)
        self._switching = False  # select() is setting the gait lists (their value changes are not choices)
        self._framed: tuple[Any, ...] | None = None  # the model and lanes the camera was last aimed at (see aim)
        self._framed_full: tuple[Any, ...] | None = None  # and the gaits then (the two-link's)
        self._framed_shape = 0.0  # and the view's width over height then
        self._aimed: tuple[np.ndarray, np.ndarray] | None = None  # the camera's (position, look_at) aim last set
        self._acked = False  # the page has reported its camera there since

    def make_params(self, gui: Any) -> None:
        """The plant parameters' sliders, in the current GUI container (the Model tab)."""
        self.params = ModelParams(gui, self._plant_changed)

    def wire(self, scene: Any, container: Any) -> None:
        """Make the views (after the two-link ones) and listen to the choices."""
        self.stage = ModelStage(self.ui.client.gui, scene, container)
        with container:
            self.portrait = ModelPortrait(self.ui.client.gui, self.ui._gone)
        self.choice.on_update(lambda ev: self.select(str(ev.target.value)))
        self.gait.on_update(lambda ev: self._gait_chosen(str(ev.target.value)))
        self.compare.on_update(lambda ev: self._gait_chosen(str(ev.target.value)))
        for handle in (self.ui.Kp, self.ui.Kd, self.ui.steps, self.ui.sigma, self.ui.seed):
            handle.on_update(lambda ev: self._plant_changed() if in_range(ev.target) else None)
        self.warmup.add_listener(self._ready)

    @property
    def active(self) -> bool:
        return self.model is not None and self.traj is not None

    def _two_link_handles(self) -> list[Any]:
        ui = self.ui
        return [ui.gait, ui.compare, ui.download_csv, ui.portrait.html, ui.arrows, ui.mismatch,
                ui.opt_length, *ui.params.values(), *ui.plots._handles.values(), ui.plots.note]

    def names(self, model: str) -> list[str]:
        return [*builtin_model_gaits(model), *self._added.get(model, {})]

    def model_gait(self, name: str, model: str | None = None) -> ModelGait:
        model = model or self.model
        assert model is not None
        return self._added.get(model, {}).get(name) or load_model_gait(name, model)

    def handles(self) -> dict[str, Any]:
        """The settings of the model chosen by the link's keys (see :class:`.view_state.ViewState`)."""
        out = {"model": self.choice}
        if self.model is not None and self.params is not None:
            out.update({"model.gait": self.gait, "model.compare": self.compare, **self.params.handles(self.model)})
        return out

    def select(self, model: str) -> None:
        """Show ``model``: the two-link app, or an n-DOF model's SCOT gait walking."""
        ui = self.ui
        assert self.stage is not None and self.portrait is not None
        if model not in APP_MODELS:
            ui.message(f"unknown model {model!r}; choose one of {', '.join(APP_MODELS)}", error=True)
            return
        with ui._gui_lock, ui.client.atomic():
            if model == TWO_LINK:
                self.model = self.traj = self.other = None
                self.stage.hide()
                self.portrait.html.visible = False
                self.gait.visible = self.compare.visible = False
                for h in self._two_link_handles():
                    h.visible = True
                ui.scene.world.visible = True
            else:
                names = self.names(model)
                self.model, self.traj, self.other = model, None, None
                self._set_lists(names, next((n for n in names if n.startswith("scot")), names[0]), NO_COMPARE)
                self.gait.visible = self.compare.visible = True
                for h in self._two_link_handles():
                    h.visible = False
                ui.scene.world.visible = False
            if self.params is not None:
                self.params.show(self.model)
            ui.show_roa_for(model)
            ui.reading.walked = model
            if ui.reading.model.value != model:
                ui.reading.model.value = model  # the derivation panel follows
        if model == TWO_LINK:
            ui.session.resimulate()
            ui._show_notice()
        else:
            self.walk()

    def _set_lists(self, names: list[str], gait: str, compare: str) -> None:
        self._switching = True
        try:
            self.gait.options = tuple(names)
            self.compare.options = (NO_COMPARE, *names)
            self.gait.value = gait
            self.compare.value = compare if compare in self.compare.options else NO_COMPARE
        finally:
            self._switching = False

    def tour(self, extremes: bool) -> None:
        """A tour step on this model: its max-coupling gait compared with its min-coupling one (``extremes``), else
        its SCOT gait alone."""
        names = self.names(str(self.model))

        def first(prefix: str) -> str:
            return next((n for n in names if n.startswith(prefix)), names[0])

        gait, compare = (first("max-coupling"), first("min-coupling")) if extremes else (first("scot"), NO_COMPARE)
        if (self.gait.value, self.compare.value) != (gait, compare):
            with self.ui._gui_lock:
                self._set_lists(names, gait, compare)
            self.walk()

    def _gait_chosen(self, name: str) -> None:
        if self.model is not None and not self._switching:
            self.walk()

    def _plant_changed(self) -> None:
        if self.model is not None and not self._switching:
            self.walk()

    def _ready(self) -> None:
        if self.model is not None and not self.ui._gone():
            self.walk()

    def options(self) -> ModelWalkOptions:
        """How the walk is walked: the plant's parameters from the sliders, the tab's gains."""
        assert self.model is not None
        plant = self.params.plant(self.model) if self.params is not None else None
        return ModelWalkOptions(plant=plant, Kp=float(self.ui.Kp.value), Kd=float(self.ui.Kd.value))

    def terrain(self, steps: int) -> np.ndarray | None:
        """The step heights (m) of the Model tab's terrain for ``steps`` steps (``None``: level ground)."""
        sigma_cm = float(self.ui.sigma.value)
        if not (math.isfinite(sigma_cm) and sigma_cm > 0):
            return None
        return terrain_heights(steps, sigma_cm / 100.0, int(self.ui.seed.value))

    def walk(self) -> None:
        """Walk the chosen gait (and the compared one) of the chosen model under the plant's parameters and show
        it; a walk that falls is shown up to its fall, with the reason; a refused setting is reported."""
        ui, model = self.ui, self.model
        if model is None or self.stage is None:
            return
        name, compare = str(self.gait.value), str(self.compare.value)
        try:
            gait = self.model_gait(name, model)
            if self.params is not None:
                self.params.set_gait(model, gait.parameters)
            options = self.options()
            steps = int(self.ui.steps.value)
            terrain = self.terrain(steps)
            traj = walk_model(model, gait, self.warmup, options, steps, terrain)
            other, other_gait = None, None
            if compare != NO_COMPARE:
                other_gait = self.model_gait(compare, model)
                other = walk_model(model, other_gait, self.warmup, options, steps, terrain)
        except (ModelError, GaitError, ValueError) as exc:  # ModelWalkError is a ModelError
            ui.message(f"cannot walk {model} {name}: {exc}", error=True)
            return
        if self.model != model:  # the choice changed meanwhile
            return
        self._parameters = dict(options.plant or gait.parameters)
        with ui._gui_lock, ui.client.atomic():
            ui.session.clock.t = 0.0
            self.stage.show(traj, 0, other)
            self.traj, self.other = traj, other  # after the views: a reader of traj finds them made
            ui.time.max = max(round(max(traj.duration, other.duration if other else 0.0), 2), 0.01)
            ui.time.value = 0.0
            ui.phase.content = self.phase_text(traj, 0)  # now, not at the next frame: a stopped clock has none
            ui.status.content = self.status_text(traj, other, gait, options, terrain, other_gait)
            ui.error.content = ""
            self._portrait(gait, options, compare)
        self.aim()
        ui._show_notice()
        ui._store()

    def aim(self) -> None:
        """Frame the bipeds on show when the model or the number of lanes changed since the camera was last aimed,
        or the shape of the page's 3D view (its width over height, to 0.01: aimed once only, a 1366 x 768 page's
        0.57 wide view showed the biped at the scale of a view about as wide as tall, so the shape a page reports
        first need not be its last), or for the two-link biped the gaits on show: an n-DOF model's as tall and as
        long as its points stand (:meth:`.models.ModelStage.height`, :meth:`.models.ModelStage.span`), the
        two-link's as its leg with its Y, Yp arrows and as far as its feet reach (:meth:`.scene.BipedScene.aim`),
        in their lanes; only once the page's camera may be aimed (:meth:`.ui.ClientUI._camera_known`: the
        animation calls this every frame). The user may orbit and zoom from there: a camera the user has moved is
        kept when only the view's shape or the gait changed (resizing the window reset an orbited view)."""
        ui, stage = self.ui, self.stage
        self._acknowledged()
        if self.active and stage is not None and stage.traj is not None and stage.model is not None:
            key: tuple[Any, ...] = (stage.model, len(stage.lanes))
            if self._due(key, key) and ui._camera_known():
                with ui._gui_lock:
                    aim_camera(ui.client.camera, stage.height(), stage.lanes, span=stage.span())
                self._aimed_at(key, key)
            return
        if self.model is not None:  # an n-DOF model chosen, its walk not shown yet
            return
        views = ui.session.views()
        key = (TWO_LINK, len(views))
        full = (*key, *(v.gait_name for v in views))
        if views and self._due(key, full) and ui._camera_known():
            with ui._gui_lock:
                ui.scene.aim(ui.client.camera, len(views), views[0].leg_length, span=two_link_span(views))
            self._aimed_at(key, full)

    def _due(self, key: tuple[Any, ...], full: tuple[Any, ...]) -> bool:
        """Whether the camera is to be aimed for the bipeds ``full`` (``key``: their model and lanes) in the view's
        shape now: ``key`` changed, or ``full`` or the shape did and the camera is where it was last aimed (the
        user has not orbited or zoomed since)."""
        shape = self._shape()
        if key != self._framed:
            return True
        if (full, shape) == (self._framed_full, self._framed_shape):
            return False
        if self._user_moved():
            self._framed_full, self._framed_shape = full, shape  # the user's camera stays
            return False
        return True

    def _aimed_at(self, key: tuple[Any, ...], full: tuple[Any, ...]) -> None:
        cam = self.ui.client.camera
        self._framed, self._framed_full, self._framed_shape = key, full, self._shape()
        self._aimed = (np.array(cam.position, dtype=float), np.array(cam.look_at, dtype=float))
        self._acked = False

    def _at_aim(self) -> bool:
        """Whether the page's camera is where it was last aimed."""
        if self._aimed is None:
            return True
        position, look_at = self._aimed
        cam = self.ui.client.camera
        tol = 1e-3 * max(1.0, float(np.linalg.norm(position - look_at)))
        return bool(np.allclose(cam.position, position, atol=tol) and np.allclose(cam.look_at, look_at, atol=tol))

    def _acknowledged(self) -> None:
        """The page has reported the camera at the aim last set (a report sent before the page had it is not the
        user's move)."""
        if not self._acked and self._aimed is not None and self._at_aim():
            self._acked = True

    def _user_moved(self) -> bool:
        """Whether the user has orbited, panned or zoomed since the page reported the camera at the aim last set."""
        return self._acked and not self._at_aim()

    def _shape(self) -> float:
        """The page's 3D view's width over height, to 0.01."""
        return round(camera_shape(self.ui.client.camera)[1], 2)

    def status_text(self, traj: ModelTrajectory, other: ModelTrajectory | None, gait: ModelGait,
                    options: ModelWalkOptions, terrain: np.ndarray | None = None,
                    other_gait: ModelGait | None = None) -> str:
        """The status: each walk (walking, or in which step it fell and why, with that step's landing height on
        rough ground) and its gait's figures, what was walked, the ground, the plant against the controller's
        model."""
        rough = terrain is not None and "closed-loop" in traj.source

        def figures(g: ModelGait | None, label: str) -> str:
            f = g.figures if g is not None else {}
            if not all(k in f for k in ("speed", "scot", "j_coup")):
                return ""
            return (f"  \n{label}its optimised step: {f['speed']:.2f} m/s, SCOT {f['scot']:.4f}, J_coup "
                    f"{f['j_coup']:.4f} √kg·m/s")

        def line(tr: ModelTrajectory, label: str) -> str:
            if tr.fell:
                where = ""
                if rough and terrain is not None and tr.steps_completed < len(terrain):
                    h = 100.0 * float(terrain[tr.steps_completed])
                    where = f"; this step's landing point {abs(h):.2f} cm {'above' if h >= 0 else 'below'} its " \
                            "stance foot"
                return (f"**{label}{tr.model} {tr.gait_name}: FELL in step {tr.steps_completed + 1}**: {tr.reason} "
                        f"({tr.steps_completed} steps completed{where})")
            return f"**{label}{tr.summary()}**"

        if terrain is None:
            ground = "ground: level (Model tab: Terrain sigma for rough ground)"
        elif rough:
            ground = (f"ground: rough, step heights from N(0, {float(self.ui.sigma.value):g} cm), seed "
                      f"{int(self.ui.seed.value)}" + (" (the same for both walks)" if other is not None else ""))
        else:
            ground = "ground: level until the walker is compiled (then the rough ground of the Model tab)"

        units = self.params.units[gait.model] if self.params is not None else {}
        changed = mismatch_text(options.plant or {}, gait.parameters, units)
        lines = [line(traj, "") + figures(gait, ""),
                 f"source: {traj.source}; gains Kp {options.Kp:g}, Kd {options.Kd:g}", ground,
                 f"model mismatch: the plant's {changed}; the controller keeps the gait's model" if changed
                 else "plant = the gait's model (no mismatch)"]
        if other is not None:
            lines.append(line(other, "B: ") + figures(other_gait, "B: "))
        return "  \n".join(lines)

    def _portrait(self, gait: ModelGait, options: ModelWalkOptions, compare: str) -> None:
        portrait, traj = self.portrait, self.stage.traj if self.stage is not None else None
        if portrait is None or traj is None:
            return
        portrait.html.visible = True
        if self.warmup.preparing() is not None:  # the cycles need the compiled walker
            portrait.html.content = "<i>The phase portrait and the limit cycle follow once the walker is compiled.</i>"
            return
        key = (tuple(sorted((options.plant or {}).items())), options.Kp, options.Kd)
        walks = [(traj, gait, options, (gait.model, gait.name, *key))]
        if self.stage is not None and self.stage.other is not None:
            b = self.model_gait(compare)
            walks.append((self.stage.other, b, options, (b.model, b.name, *key)))
        portrait.update(walks, 0)

    def notice(self) -> str | None:
        return self.warmup.preparing() if self.model is not None else None

    def show(self, *, cursor: bool) -> None:
        """Pose the n-DOF bipeds at the clock (and, with ``cursor``, move the plots' cursor and the phase line)."""
        traj, stage, ui = self.traj, self.stage, self.ui
        if traj is None or stage is None:
            return
        clock = ui.session.clock
        k = traj.sample_at(clock.t)
        with ui._gui_lock, ui.client.atomic():
            stage.pose(clock.t, follow=bool(ui.follow.value))
            if cursor:
                stage.update_plots(clock.t)
                ui.time.value = round(clock.t, 2)
                ui.phase.content = self.phase_text(traj, k)
                ui.reading.show_values(self.quantities(k), float(traj.t[k]))
                if self.portrait is not None:
                    self.portrait.move_cursor(k)

    def phase_text(self, traj: ModelTrajectory, k: int) -> str:
        """``step 2, t = 1.20 s``; in the step a walk falls in, that it falls there; at its end, where and why."""
        step = int(traj.step[k]) + 1
        if traj.fell and k == len(traj.t) - 1:
            return f"**FELL in step {step}** ({traj.reason}); the animation stopped: press Play to watch again"
        fell = " (the walk falls in this step)" if traj.fell and step > traj.steps_completed else ""
        return f"step {step}, t = {float(traj.t[k]):.2f} s{fell}"

    def quantities(self, k: int) -> dict[str, Any] | None:
        """The derivation panel's values at sample ``k`` of the walk on show (None when they cannot be had)."""
        if self.traj is None or self.model is None:
            return None
        try:
            return quantities_at(self.traj, self._parameters, k)
        except (ModelError, ValueError):
            return None

    def frame(self, dt: float, now: float, cursor_period: float) -> int:
        """One animation frame: advance the clock over the n-DOF walks (looping; a walk on show that fell stops
        the clock at its end, as the two-link's does) and pose them; the plots' cursor moves every
        ``cursor_period`` seconds. Returns the frames drawn (0 or 1)."""
        clock, traj, other = self.ui.session.clock, self.traj, self.other
        if traj is None or not clock.playing:
            return 0
        duration = max(traj.duration, other.duration if other is not None else 0.0)
        if (traj.fell or (other is not None and other.fell)) and clock.t + dt * clock.speed >= duration:
            clock.t, clock.playing = duration, False
            self.ui.play.label = "Play"
            self.show(cursor=True)
            return 1
        cursor = now - self._last_cursor > cursor_period
        if cursor:
            self._last_cursor = now
        clock.advance(dt, duration)
        self.show(cursor=cursor)
        return 1

    # -- jobs (the Optimise / RoA tab) -----------------------------------------------------------------
    def start_optimise(self, *, speed: float, objective: str) -> bool:
        """Optimise a gait of the model in a worker process, for the plant on the sliders (the model's parameters
        in use); the result joins the model's gait list, a failed solve is reported and never stored."""
        from ..optimize.ndof_driver import check_ndof_request
        from ..optimize.presets import InfeasibleRequest

        model = self.model
        assert model is not None
        try:
            check_ndof_request(model, float(speed), objective, "spec")
        except InfeasibleRequest as exc:
            self.ui.message(f"cannot optimise {model}: {exc}", error=True)
            return False
        args = {"model": model, "speed": float(speed), "objective": objective, "params": self._parameters}
        return bool(self.ui.session.start_job("optimise", model_workers.optimise_model, args, self._optimised,
                                              verdict=workers.optimise_verdict))

    def _optimised(self, outcome: JobOutcome) -> None:
        ui = self.ui
        if outcome.status != "done":
            ui.message(f"optimisation {outcome.status}: {outcome.message}", error=outcome.status == "failed")
            return
        res = outcome.result
        try:
            gait = model_gait_from_json(res["gait"], source="optimised gait")
        except GaitError as exc:
            ui.message(f"the optimiser returned an unusable gait: {exc}", error=True)
            return
        self._added.setdefault(gait.model, {})[gait.name] = gait
        ui.message(f"optimised gait {gait.model} {gait.name} added ({res.get('iterations')} iterations, "
                   f"{res.get('solve_time_s', float('nan')):.1f} s)")
        if self.model == gait.model:
            with ui._gui_lock:
                self._set_lists(self.names(gait.model), gait.name, str(self.compare.value))
            self.walk()

    def start_roa(self, *, phase: float, offsets: int) -> bool:
        """Estimate the reduced RoA of the walked gait, under the walk's settings, in a worker process."""
        assert self.model is not None
        gait, options = self.model_gait(str(self.gait.value)), self.options()
        args = {"gait": gait.to_json(), "phase": float(phase), "offsets": int(offsets),
                "plant": dict(options.plant or {}), "Kp": options.Kp, "Kd": options.Kd,
                "terrain_sigma_cm": float(self.ui.sigma.value)}
        return bool(self.ui.session.start_job("RoA", model_workers.roa_model, args, self.ui.session.roa_done))

    def close(self) -> None:
        self.warmup.remove_listener(self._ready)
