"""The controls of one client: GUI handles from ``add_*``, callbacks that call :class:`.session.Session`.

Layout: the main panel has tabs *Walk* (gait, comparison, play/pause/speed/scrub, phase, status),
*Model* (Table I parameters, gains, terrain, hip-mass mismatch), *Optimise / RoA* (background
jobs with progress and cancel, the RoA figure: :mod:`.jobs_tab`), *Files* (code and gait downloads, gait upload) and
*Tour* (five steps that set the page up for what they explain, and the glossary, see :mod:`.tour`);
a panel docked on the right holds the live plots and the derivation.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable
from typing import Any

from ..model import load_model
from .derivation import LANGS, code_archive, derivation_cached
from .jobs_tab import JobsTab
from .link import values_from_path
from .model_mode import NO_COMPARE, ModelMode
from .model_params import in_range
from .panel import DerivationPanel
from .plots import Plots, cursor_index, plot_csv
from .portrait import PhasePortrait
from .scene import BipedScene
from .session import Listener, Session
from .tour import Tour, TourStep, hint
from .typed_values import tidy_max
from .view_state import ViewState
from .views import TABLE_I
from .warmup import Readiness

__all__ = ["ClientUI", "SLIDER_RANGES", "NO_COMPARE"]

# UI ranges of the sliders (the model validates the values itself): (min, max, step)
SLIDER_RANGES = {"L": (0.5, 1.5, 0.01), "Lc": (0.1, 1.0, 0.01), "m": (0.5, 10.0, 0.1), "mH": (1.0, 30.0, 0.1),
                 "I": (0.0, 0.2, 0.005), "g": (1.0, 20.0, 0.01)}
CURSOR_PERIOD_S = 0.5  # how often the plots' cursor follows a playing animation
FRAME_PERIOD_S = 1 / 30
SCENE_DEFER_S = 0.1  # the scene's update follows a new walk's plots by this much (see ClientUI.walks_changed)
# The page's notices (viser's own "Software WebGL rendering detected", which stays until closed, and the notes
# of this page) at the bottom left of the 3D view rather than its top left, where they covered the biped's hip and
# the Y, Yp arrows of the tour's second step.
# viser's notice (orange) keeps its title only: its advice on browser settings filled a third of a 1366 px page's
# 3D view.
NOTICE_CSS = ("<style>.mantine-Notifications-root{top:auto !important;bottom:1em !important}"
              ".mantine-Notification-root[style*=orange] .mantine-Notification-description{display:none}</style>")
NOTICE_PERIOD_S = 1.0  # how often the page's line on what the server is preparing is refreshed
AIM_SETTLE_S = 2.0  # the camera is aimed at a new lane only once the page has been up this long (see _camera_known)


class ClientUI(ViewState, JobsTab, Listener):
    """One client's GUI and animation loop (a thread, stopped by :meth:`close`)."""

    def __init__(self, client: Any, *, gait: str | None = None, animate: bool = True,
                 readiness: Readiness | None = None, page: tuple[str, str] = ("", "")) -> None:
        self.client = client
        self._host = page[0] or "localhost"  # the address the page was opened at (for the link to this view)
        self.readiness = readiness
        self.session = Session(self, gait=gait, preparing=readiness.preparing if readiness is not None else None)
        self._stop = threading.Event()
        self._last_notice = 0.0
        self.frames = 0
        self._last_cursor = 0.0
        self._gui_lock = threading.RLock()
        self._animated = animate
        self._scene_due: float | None = None
        self._upload_transfer: str | None = None  # the page's upload in flight (see upload_started)
        self._tour_lock = threading.RLock()
        self._born = time.perf_counter()
        gui = client.gui
        client.gui.configure_theme(control_width="large", show_share_button=False)
        gui.main_panel.dock_left()  # docked, not floating over the biped
        gui.main_panel.set_width(400)
        self.scene = BipedScene(client.scene)
        tabs = gui.add_tab_group()
        with tabs.add_tab("Walk"):
            self.status = gui.add_markdown("starting...")
            self.notice = gui.add_markdown("")
            self.error = gui.add_markdown("")
            gui.add_html(NOTICE_CSS)
            self.models = ModelMode(self, gui)  # the Model choice (two-link, three-link, five-link)
            names = self.session.catalog.names()
            self.gait = gui.add_dropdown("Gait", tuple(names), initial_value=self.session.gait_name,
                                         hint=hint("SCOT", "J_coup"))
            self.compare = gui.add_dropdown("Compare with", (NO_COMPARE, *names), initial_value=NO_COMPARE,
                                            hint=hint("J_coup", "B3"))
            self.play = gui.add_button("Pause")
            self.speed = gui.add_slider("Playback (× real time)", min=0.1, max=3.0, step=0.1, initial_value=1.0,
                                        hint="the animation's speed: 1 is real time, 0.5 half as fast (the walking "
                                             "speed itself is the gait's, in m/s in the line above)")
            self.time = gui.add_slider("Time (s)", min=0.0, max=1.0, step=0.01, initial_value=0.0, hint=hint("phase"))
            self.phase = gui.add_markdown("phase: -")
            self.follow = gui.add_checkbox("Camera follows", initial_value=True,
                                           hint="the ground slides under the camera so that the biped stays in "
                                                "view; orbit and zoom with the mouse all the same")
            self.arrows = gui.add_checkbox("Show Y, Yp at the hip", initial_value=False, hint=hint("w", "s"))
            self.steps = gui.add_slider("Steps", min=1, max=30, step=1, initial_value=self.session.settings.steps,
                                        hint="how many steps are walked (the walk stops earlier if the biped falls)")
            self.reset = gui.add_button("Reset to defaults", hint="every setting of this tab back to its start")
            self.share = gui.add_text("Link to this view", initial_value="",
                                      hint="copy it: opened, it shows this view (gait, comparison, speed, model "
                                           "settings, tour step)")
        with tabs.add_tab("Model"):
            mod = load_model("two-link").module
            defaults = dict(zip(mod.PARAMETERS, mod.DEFAULTS))
            self.params: dict[str, Any] = {}
            for name in TABLE_I:
                lo, hi, step = SLIDER_RANGES[name]
                unit = mod.UNITS[mod.PARAMETERS.index(name)]
                self.params[name] = gui.add_slider(f"{name} ({unit})", min=lo, max=hi, step=step,
                                                   initial_value=float(defaults[name]),
                                                   hint=mod.DESCRIPTIONS[mod.PARAMETERS.index(name)])
            self.Kp = gui.add_slider("Kp (1/s²)", min=10.0, max=2000.0, step=10.0, initial_value=500.0,
                                     hint="the controller's stiffness (1/s²): how hard the joints are pulled back "
                                          "onto the gait's virtual constraints. On flat ground, without mismatch, "
                                          "a walk that starts on them stays there (the built-in gaits' impacts "
                                          "keep it on them) and the gains change nothing: rough ground or a mass "
                                          "mismatch shows them at work")
            self.Kd = gui.add_slider("Kd (1/s)", min=1.0, max=100.0, step=1.0, initial_value=10.0,
                                     hint="the controller's damping (1/s) of the joints' error from the gait's "
                                          "virtual constraints (see Kp: no error, no effect)")
            self.sigma = gui.add_slider("Terrain sigma (cm)", min=0.0, max=2.0, step=0.02, initial_value=0.0,
                                        hint="rough ground for every model: before each step the next foothold is "
                                             "raised or lowered by a draw from N(0, sigma); 0 is level ground. "
                                             "See the RoA (Optimise / RoA tab) for how much a gait takes")
            self.seed = gui.add_number("Terrain seed", initial_value=0, min=0, max=2**31 - 1, step=1,
                                       hint="which random ground: the same seed gives the same step heights (for "
                                            "both gaits compared, and in a link to this view)")
            self.mismatch = gui.add_slider("Plant hip mass mismatch (%)", min=-30.0, max=30.0, step=1.0,
                                           initial_value=0.0)
            self.models.make_params(gui)  # the three-link's and five-link's plant parameters
        with tabs.add_tab("Optimise / RoA"):
            self._make_jobs_tab(gui)
        with tabs.add_tab("Files"):
            self.downloads = {lang: gui.add_button(f"Download {lang} code") for lang in LANGS}
            self.download_gait = gui.add_button("Download current gait file")
            self.upload_gait = gui.add_upload_button("Upload a gait file (.json)", mime_type="application/json")
        with tabs.add_tab("Tour"):
            self.tour = Tour(gui, self._tour_step)
        panel = gui.add_panel()
        self.plots_tab = panel.add_tab("Plots")
        with self.plots_tab:
            self.download_csv = gui.add_button("Download the plots' data (CSV)",
                                               hint="every sample of the walks on show, with units")
        view = self.session.resimulate()
        assert view is not None
        self.plots = Plots(gui, view, self.plots_tab)  # made inside the tab, now and when rebuilt
        with self.plots_tab:
            self.portrait = PhasePortrait(gui, self._gone)
        with panel.add_tab("Derivation"):
            ready = readiness is None or readiness.derivation.is_set() or derivation_cached("two-link")
            self.reading = DerivationPanel(gui, readiness, self._gone)
            self.derivation = self.reading.html
        panel.dock_right()
        panel.set_width(520)
        self.models.wire(client.scene, self.plots_tab)
        self._wire()
        self.walks_changed(self.session)
        self._update_scene()
        self._show_notice()
        self._defaults = self._values()
        self._share()
        self._start_restore(values_from_path(page[1]))
        if readiness is not None:
            readiness.add_listener(self._ready)
            if readiness.derivation.is_set() and not ready:  # it became ready meanwhile
                self._ready("derivation")
        if animate:
            self._thread = threading.Thread(target=self._animate, name=f"animate-{client.client_id}", daemon=True)
            self._thread.start()

    # -- the server's preparation ------------------------------------------------------------------
    def _ready(self, what: str) -> None:
        """The server finished preparing ``what`` (``"walker"``, ``"derivation"`` for the two-link model's
        panel, ``"derivation:<model>"`` for another model's)."""
        if self._gone():
            return
        if what.startswith("derivation"):
            self.reading.ready(what.partition(":")[2] or "two-link")
        elif what == "walker":
            self.session.resimulate()  # the closed-loop walk replaces the gait's own step
            self._show_notice()

    def _show_notice(self) -> None:
        note = self.session.preparing() if self.session.preparing is not None else None
        if self.models.model is not None:
            note = self.models.notice()
        self._last_notice = time.perf_counter()
        text = f"**Preparing:** {note}" if note else ""
        if self.notice.content != text:
            self.notice.content = text
        self.tour.note(note)

    # -- callbacks -----------------------------------------------------------------------------
    def _param_setter(self, name: str) -> Callable[[float], Any]:
        return lambda value: self.session.set_param(name, value)

    def _param_getter(self, name: str) -> Callable[[], float]:
        """The value of model parameter ``name`` in use: the slider's, else the gait's, else the default."""
        mod = load_model("two-link").module
        default = float(mod.DEFAULTS[mod.PARAMETERS.index(name)])
        return lambda: float(self.session.settings.params.get(name, self.session.gait.parameters.get(name, default)))

    def _wire(self) -> None:
        s = self.session
        for name, handle in self.params.items():
            self._numeric(handle, self._param_setter(name), self._param_getter(name))
        self._numeric(self.Kp, lambda v: s.set_setting(Kp=v), lambda: s.settings.Kp)
        self._numeric(self.Kd, lambda v: s.set_setting(Kd=v), lambda: s.settings.Kd)
        self._numeric(self.sigma, lambda v: s.set_setting(terrain_sigma_cm=v), lambda: s.settings.terrain_sigma_cm)
        self._numeric(self.seed, lambda v: s.set_setting(seed=int(v)), lambda: float(s.settings.seed), cast=round)
        self._numeric(self.mismatch, lambda v: s.set_setting(mismatch_pct=v), lambda: s.settings.mismatch_pct)
        self._numeric(self.steps, lambda v: s.set_setting(steps=int(v)), lambda: float(s.settings.steps), cast=round)
        self.gait.on_update(lambda ev: s.select_gait(str(ev.target.value)))
        self.compare.on_update(
            lambda ev: s.set_compare(None if ev.target.value == NO_COMPARE else str(ev.target.value)))
        self.speed.on_update(lambda ev: setattr(s.clock, "speed", float(ev.target.value)) if in_range(ev.target)
                             else None)
        self.play.on_click(lambda _ev: self._toggle_play())
        self.time.on_update(self._scrub)
        self._wire_jobs_tab()
        for handle in (self.steps, *self.params.values(), self.Kp, self.Kd, self.sigma, self.seed, self.mismatch):
            self._watch_bounds(handle, clamp_raw=False)  # _numeric brings a value beyond the range in, and says so
        self._watch_bounds(self.time, then=self._scrub_to)
        for handle in (self.speed, self.opt_length, self.roa_phase, self.roa_offsets,
                       *(h for sliders in self.models.params.sliders.values() for h in sliders.values())):
            self._watch_bounds(handle)
        for lang, button in self.downloads.items():
            button.on_click(lambda ev, lg=lang: self._download(ev, f"two-link-{lg}.zip", code_archive("two-link", lg)))
        self.download_gait.on_click(lambda ev: self._download(ev, *s.gait_file()))
        self.download_csv.on_click(lambda ev: self._download(ev, f"{s.gait_name}-plots.csv", plot_csv(s.views())))
        self.upload_gait.on_upload(self._uploaded)
        self.reset.on_click(lambda _ev: self._apply(self._defaults))
        self.arrows.on_update(lambda _ev: self._show(cursor=False))
        for handle in (self.speed, self.arrows):
            handle.on_update(lambda _ev: self._share())

    def _tour_step(self, step: TourStep) -> None:
        """Set the page up for a step of the tour (through the controls, as a user would). One step at a time:
        *Back* clicked twice quickly ran two steps at once, and the earlier one's settings could land last."""
        with self._tour_lock:
            self._set_up(step)

    def _set_up(self, step: TourStep) -> None:
        if self.speed.value != step.speed:
            self.speed.value = step.speed
        if self.models.choice.value != step.model:
            self.models.choice.value = step.model
        if step.model != "two-link":
            for box, number in ((self.seed, step.seed), (self.sigma, step.sigma_cm)):  # the n-DOF walk's too
                if box.value != number:
                    box.value = number
            self.models.tour(step.compare == "extremes")
        else:
            catalog = self.session.catalog
            gait, compare = catalog.names()[0], NO_COMPARE
            if step.compare == "extremes":
                gait = catalog.by_objective("max-coupling") or gait
                compare = catalog.by_objective("min-coupling") or NO_COMPARE
            for handle, value in ((self.compare, compare), (self.gait, gait), (self.seed, step.seed),
                                  (self.sigma, step.sigma_cm), (self.arrows, step.arrows)):
                if handle.value != value:
                    handle.value = value
        if not self.session.clock.playing:
            self._toggle_play()

    def upload_started(self, transfer: str) -> None:
        """The page began an upload (its id, heard by the server, see :meth:`.server.ExplorerServer`)."""
        self._upload_transfer = transfer

    def _uploaded(self, ev: Any) -> None:
        """A file arrived: a gait file is added; a refused one is explained, and viser's page notice
        "File uploaded successfully." (it says the bytes arrived) is taken down, so that it does not stand
        beside the refusal."""
        transfer, self._upload_transfer = self._upload_transfer, None
        if self.session.upload(ev.target.value.name, ev.target.value.content) is None and transfer is not None:
            from viser._messages import RemoveNotificationMessage

            with contextlib.suppress(AttributeError):
                self.client._websock_connection.queue_message(RemoveNotificationMessage(f"upload-{transfer}"))

    @staticmethod
    def _download(ev: Any, filename: str, content: bytes) -> None:
        """The browser saves the file at once (one click; viser's default shows a second button to click)."""
        if ev.client is not None:
            ev.client.send_file_download(filename, content, save_immediately=True)

    def _toggle_play(self) -> None:
        clock = self.session.clock
        clock.playing = not clock.playing
        self.play.label = "Pause" if clock.playing else "Play"
        if clock.playing:
            self.session.stopped_at_fall = False

    def _scrub(self, ev: Any) -> None:
        if ev.client is None:  # the animation moved the slider
            return
        self.session.clock.playing = False
        self.play.label = "Play"
        if in_range(self.time):  # a time typed beyond the walk is brought in first (see _watch_bounds)
            self._scrub_to(float(ev.target.value))

    def _scrub_to(self, t: float) -> None:
        self.session.clock.t = t
        self._show(cursor=True)

    # -- Listener ------------------------------------------------------------------------------
    def walks_changed(self, session: Session) -> None:
        """A new walk: the plots and the status leave at once, in a message window of their own (the
        page applies a window of GUI updates as it arrives, and draws it without a 3D frame); the
        scene follows :data:`SCENE_DEFER_S` later from the animation thread, so that the plots do not
        wait for the 3D frame that the scene's update asks for (see :mod:`.scene`)."""
        view = session.view
        if view is None or not hasattr(self, "plots"):
            return
        if self._gone():
            return
        with self._gui_lock:
            with self.client.atomic():
                self.plots.update(view, cursor_index(view, session.clock.t, session.compare_view),
                                  session.compare_view)
                if not self.models.active:  # an n-DOF model's walk holds the time slider
                    self.time.max = tidy_max(max(v.duration for v in session.views()))
                lines = [f"**{view.summary()}**", f"source: {view.source}"]
                if session.compare_view is not None:
                    lines.append(f"**B:** {session.compare_view.summary()}")
                lines.append(f"walk #{self.plots.revision}")
                if not self.models.active:  # an n-DOF model's walk holds the status line
                    self.status.content = "  \n".join(lines)
                    self.error.content = ""
            self.client.flush()
            self._scene_due = time.perf_counter() + SCENE_DEFER_S
        if not self._animated:
            self._update_scene()

    def _update_scene(self) -> None:
        """Rebuild the scene for the walks on show (nodes are kept where they can be) and pose it."""
        with self._gui_lock, self.client.atomic():
            self._scene_due = None
            views = self.session.views()
            self.scene.build(views)
            if views:
                s = self.session
                self.portrait.update(views[0], views[0].gait, s.settings, s.samples()[0],
                                     walker_ready=s.preparing is None or s.preparing() is None)
        if hasattr(self, "_defaults"):
            self._store()  # with the scene's update, not in the plots' window (see walks_changed)
            self._show(cursor=False)

    def message(self, text: str, *, error: bool = False) -> None:
        if self._gone():
            return
        self.error.content = f"**{'Error' if error else 'Note'}:** {text}"
        self.client.add_notification("Error" if error else "Note", text, color="red" if error else "blue",
                                     auto_close_seconds=8.0)

    def gaits_changed(self, names: list[str], selected: str) -> None:
        if self._gone():
            return
        self.gait.options = tuple(names)
        self.compare.options = (NO_COMPARE, *names)
        self.gait.value = selected

    # -- animation -----------------------------------------------------------------------------
    def _show(self, *, cursor: bool) -> None:
        if self.models.active:
            self.models.show(cursor=cursor)
            return
        s = self.session
        views = s.views()
        if not views:
            return
        samples = s.samples()
        if self._stop.is_set():
            return
        with self._gui_lock, self.client.atomic():
            self.scene.show(views, samples)
            if self.follow.value:
                self.scene.follow(views, samples)
            frame = s.frame(samples[0]) if self.arrows.value else None
            if frame is not None:
                self.scene.show_frame(views[0], samples[0], *frame)
            else:
                self.scene.hide_frame()
            if cursor:
                self.plots.move_cursor(views[0], cursor_index(views[0], s.clock.t, s.compare_view), s.compare_view)
                self.phase.content = phase_text(views[0], samples[0], s.stopped_at_fall)
                self.time.value = round(s.clock.t, 2)
                self.reading.show_values(s.quantities(samples[0]), float(views[0].trajectory.t[samples[0]]))
                self.portrait.move_cursor(samples[0])

    def _animate(self) -> None:
        last = next_frame = time.perf_counter()
        while True:
            next_frame = max(next_frame + FRAME_PERIOD_S, time.perf_counter())  # on a fixed clock: 30 frames/s
            if self._stop.wait(max(0.0, next_frame - time.perf_counter())):
                return
            now = time.perf_counter()
            dt, last = now - last, now
            if not self._connected():  # the tab is gone: move no scene node for it (close() follows)
                return
            try:
                with self._in_flight():
                    self._frame(now, dt)
            except Exception:  # the client went away mid-frame
                if self._stop.is_set() or not self._connected():
                    return
                raise

    def _in_flight(self) -> Any:
        """A frame begun while the tab was connected finishes quietly if the tab closes meanwhile (viser would
        warn of each message queued on the closed connection; the next frame is not begun)."""
        try:
            return self.client._websock_connection.get_message_buffer().sanctioned_dead_writes()
        except AttributeError:
            return contextlib.nullcontext()

    def _frame(self, now: float, dt: float) -> None:
        """One animation frame: the deferred scene update, the notice, the clock, the poses, the cursor."""
        scene_due = self._scene_due
        if scene_due is not None and now >= scene_due:
            self._update_scene()
        if self.notice.content and now - self._last_notice > NOTICE_PERIOD_S:
            self._show_notice()
        self.models.aim()  # a new model or lane is framed (once the page's camera may be aimed)
        if not self.session.clock.playing:
            return
        if self.models.active:  # an n-DOF model's walk (see .model_mode)
            self.frames += self.models.frame(dt, now, CURSOR_PERIOD_S)
            return
        self.session.tick(dt)
        stopped = self.session.stopped_at_fall and not self.session.clock.playing
        due = stopped or now - self._last_cursor > CURSOR_PERIOD_S
        if due:
            self._last_cursor = now
        self._show(cursor=due)
        if stopped:
            self.play.label = "Play"
        self.frames += 1

    def _camera_known(self) -> bool:
        """Whether the camera may be aimed: the page has reported its camera and has been up for
        :data:`AIM_SETTLE_S` (a page opened at a link with a comparison, aimed in its first second, showed
        an empty 3D view: the page was still setting its camera up; left alone, the server's initial camera
        shows both lanes)."""
        try:
            reported = bool(self.client.camera._state.update_timestamp)
        except AttributeError:
            reported = True
        return reported and time.perf_counter() - self._born > AIM_SETTLE_S

    def _gone(self) -> bool:
        """The tab closed (or is closing): nothing more is sent to it."""
        return self._stop.is_set() or not self._connected()

    def _connected(self) -> bool:
        """Whether the client's connection still takes messages (viser closes its buffer when the tab goes,
        before the server hears of the disconnect)."""
        try:
            return not self.client._websock_connection.get_message_buffer().done
        except AttributeError:  # another viser: assume connected
            return True

    def close(self) -> None:
        """The tab closed: stop the animation (waiting for a frame in flight: nothing is sent to a closed
        connection afterwards), stop listening, cancel the session's job."""
        self._stop.set()
        self.models.close()
        if self.readiness is not None:
            self.readiness.remove_listener(self._ready)
        thread = getattr(self, "_thread", None)
        if thread is not None and thread is not threading.current_thread():
            thread.join(2.0)
        with self._gui_lock:
            pass  # a GUI update in flight (a job's report, a new walk) has finished
        self.session.close()


def phase_text(view: Any, k: int, stopped_at_fall: bool) -> str:
    """The phase line: ``phase: 40 % of step 2``; in the step a walk fell in, that it fell there (the
    phase of a failed step can leave [0, 100] %: it is clamped)."""
    step = int(view.trajectory.step[k]) + 1
    pct = min(max(100.0 * float(view.phase[k]), 0.0), 100.0)
    if view.fell and step > view.steps_completed:
        if stopped_at_fall or k == len(view.trajectory.t) - 1:
            return f"**FELL in step {step}** ({view.reason}); the animation stopped: press Play to watch again"
        return f"phase: {pct:.0f} % of step {step}, the step it falls in"
    return f"phase: {pct:.0f} % of step {step}"
