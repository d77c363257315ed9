"""The *Model* choice of one client (Walk tab): two-link (the app as it was) or an n-DOF biped (three-link,
five-link), whose built-in gait is walked and drawn by :class:`.models.ModelStage` in place of the two-link
biped and plots; the derivation panel follows the choice. :class:`.ui.ClientUI` calls :meth:`ModelMode.frame`
and :meth:`ModelMode.show` from its animation while an n-DOF model is chosen (:attr:`ModelMode.active`)."""

from __future__ import annotations

from typing import Any

from ..gait import GaitError
from ..model import ModelError
from ..model_gait import builtin_model_gaits, load_model_gait
from ..model_trajectory import ModelTrajectory, quantities_at
from .models import APP_MODELS, WARMUP, ModelStage, ModelWarmup, walk_model

__all__ = ["ModelMode"]

TWO_LINK = APP_MODELS[0]


class ModelMode:
    """See the module docstring; ``ui`` is the :class:`.ui.ClientUI` (its handles are shown or hidden here)."""

    def __init__(self, ui: Any, gui: Any, warmup: ModelWarmup = WARMUP) -> None:
        self.ui = ui
        self.warmup = warmup
        self.choice = gui.add_dropdown("Model", APP_MODELS, initial_value=TWO_LINK,
                                       hint="the biped walked: two-link (the paper's), three-link (with a torso) or "
                                            "five-link (torso, knees); each with its own built-in gaits")
        self.gait = gui.add_dropdown("Model's gait", ("-",), initial_value="-", visible=False,
                                     hint="the chosen model's built-in gaits (optimised for it)")
        self.model: str | None = None  # the n-DOF model chosen, None for the two-link app
        self.traj: ModelTrajectory | None = None
        self.stage: ModelStage | None = None
        self._last_cursor = 0.0
        self._parameters: dict[str, float] = {}  # the walked gait's model parameters
        self._switching = False  # select() is setting the gait list (its value changes are not choices)

    def wire(self, scene: Any, container: Any) -> None:
        """Make the views (after the two-link ones) and listen to the choices."""
        self.stage = ModelStage(self.ui.client.gui, scene, container)
        self.choice.on_update(lambda ev: self.select(str(ev.target.value)))
        self.gait.on_update(lambda ev: self._gait_chosen(str(ev.target.value)))
        self.warmup.add_listener(self._ready)

    @property
    def active(self) -> bool:
        return self.model is not None and self.traj is not None

    def _two_link_handles(self) -> list[Any]:
        ui = self.ui
        return [ui.gait, ui.compare, ui.download_csv, ui.portrait.html, *ui.plots._handles.values()]

    def select(self, model: str) -> None:
        """Show ``model``: the two-link app, or an n-DOF model's first built-in gait walking."""
        ui = self.ui
        assert self.stage is not None
        if model not in APP_MODELS:
            ui.message(f"unknown model {model!r}; choose one of {', '.join(APP_MODELS)}", error=True)
            return
        with ui._gui_lock, ui.client.atomic():
            if model == TWO_LINK:
                self.model = self.traj = None
                self.stage.hide()
                self.gait.visible = False
                for h in self._two_link_handles():
                    h.visible = True
                ui.scene.world.visible = True
            else:
                names = builtin_model_gaits(model)
                self.model, self.traj, self._switching = model, None, True
                try:
                    self.gait.options = tuple(names)
                    scot = [n for n in names if n.startswith("scot")]
                    self.gait.value = scot[0] if scot else names[0]
                finally:
                    self._switching = False
                self.gait.visible = True
                for h in self._two_link_handles():
                    h.visible = False
                ui.scene.world.visible = False
            ui.reading.walked = model
            if ui.reading.model.value != model:
                ui.reading.model.value = model  # the derivation panel follows
        if model == TWO_LINK:
            ui.session.resimulate()
            ui._show_notice()
        else:
            self.walk()

    def _gait_chosen(self, name: str) -> None:
        if self.model is not None and not self._switching and name in self.gait.options:
            self.walk()

    def _ready(self) -> None:
        if self.model is not None and not self.ui._gone():
            self.walk()

    def walk(self) -> None:
        """Walk the chosen gait of the chosen model and show it (a failure is reported, the last walk stays)."""
        ui, model = self.ui, self.model
        if model is None or self.stage is None:
            return
        try:
            traj = walk_model(model, str(self.gait.value), self.warmup)
            self._parameters = dict(load_model_gait(str(self.gait.value), model).parameters)
        except (ModelError, GaitError, ValueError) as exc:  # ModelWalkError is a ModelError
            ui.message(f"cannot walk {model} {self.gait.value}: {exc}", error=True)
            return
        if self.model != model:  # the choice changed meanwhile
            return
        with ui._gui_lock, ui.client.atomic():
            ui.session.clock.t = 0.0
            self.stage.show(traj, 0)
            self.traj = traj  # after the views: a reader of traj finds them made
            ui.time.max = max(round(traj.duration, 2), 0.01)
            ui.status.content = f"**{traj.summary()}**  \nsource: {traj.source}"
            ui.error.content = ""
        ui._show_notice()

    def notice(self) -> str | None:
        return self.warmup.preparing() if self.model is not None else None

    def show(self, *, cursor: bool) -> None:
        """Pose the n-DOF biped at the clock (and, with ``cursor``, move the plots' cursor and the phase line)."""
        traj, stage, ui = self.traj, self.stage, self.ui
        if traj is None or stage is None:
            return
        clock = ui.session.clock
        k = traj.sample_at(clock.t)
        with ui._gui_lock, ui.client.atomic():
            stage.pose(k, follow=bool(ui.follow.value))
            if cursor:
                stage.update_plots(k)
                ui.time.value = round(clock.t, 2)
                ui.phase.content = f"step {int(traj.step[k]) + 1}, t = {float(traj.t[k]):.2f} s"
                ui.reading.show_values(self.quantities(k), float(traj.t[k]))

    def quantities(self, k: int) -> dict[str, Any] | None:
        """The derivation panel's values at sample ``k`` of the walk on show (None when they cannot be had)."""
        if self.traj is None or self.model is None:
            return None
        try:
            return quantities_at(self.traj, self._parameters, k)
        except (ModelError, ValueError):
            return None

    def frame(self, dt: float, now: float, cursor_period: float) -> int:
        """One animation frame: advance the clock over the n-DOF walk (looping) and pose it; the plots' cursor
        moves every ``cursor_period`` seconds. Returns the frames drawn (0 or 1)."""
        clock = self.ui.session.clock
        if self.traj is None or not clock.playing:
            return 0
        cursor = now - self._last_cursor > cursor_period
        if cursor:
            self._last_cursor = now
        clock.advance(dt, self.traj.duration)
        self.show(cursor=cursor)
        return 1

    def close(self) -> None:
        self.warmup.remove_listener(self._ready)
