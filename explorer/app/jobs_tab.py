"""The *Optimise / RoA* tab of a :class:`.ui.ClientUI`: its controls, the background jobs they start (with
progress and cancel, see :mod:`.jobs`) and the RoA figure a job returns. A mixin of the client's UI, whose
session and model choice it uses."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .jobs import JobOutcome, starting_text
from .session import OBJECTIVES
from .tour import hint
from .typed_values import TypedValues

__all__ = ["JobsTab", "SPEED_RANGE"]

SPEED_RANGE = (0.3, 1.5)  # m/s: the speeds the Optimise button is offered


def _unit(label: str) -> str:
    """The unit of an axis label ``"dq2_off (rad)" -> "rad"``."""
    return label.rpartition("(")[2].rstrip(")") if "(" in label else "1"


class JobsTab(TypedValues):
    """The Optimise / RoA tab (see the module docstring); :meth:`_make_jobs_tab` makes it in the current tab."""

    plots_tab: Any
    download_csv: Any
    _gui_lock: Any

    def _make_jobs_tab(self, gui: Any) -> None:
        lo, hi = SPEED_RANGE
        # the page's box takes any number: the server says when one is out of range (the page's own clamp
        # changed a typed 3 to 1.5 without a word)
        self.opt_speed = gui.add_number("Speed (m/s)", initial_value=0.5, step=0.01,
                                        hint=f"the walking speed the optimised gait must have, {lo:g} to {hi:g} m/s")
        self.opt_length = gui.add_number("Step length (m, 0 = free)", initial_value=0.0, min=0.0, max=0.95,
                                         step=0.01)
        self.opt_objective = gui.add_dropdown("Objective", OBJECTIVES, initial_value="scot",
                                              hint=hint("SCOT", "J_coup"))
        self.optimise = gui.add_button("Optimise")
        self.roa_phase = gui.add_slider("RoA phase (%)", min=0, max=100, step=20, initial_value=40,
                                        hint=hint("phase"))
        self.roa_offsets = gui.add_slider("RoA offsets", min=1, max=21, step=2, initial_value=5)
        self.estimate = gui.add_button("Estimate RoA", hint=hint("RoA"))
        self.progress = gui.add_progress_bar(0.0, animated=True, visible=False)
        self.job_text = gui.add_markdown("no job running")
        self.cancel = gui.add_button("Cancel job", disabled=True)
        self.roa_text = gui.add_markdown("")
        self.roa_plot: Any = None
        self.roa_model = ""  # the model of the RoA on show: its figure and text are hidden under another model

    def _wire_jobs_tab(self) -> None:
        self.opt_speed.on_update(self._speed_typed)
        self.optimise.on_click(lambda _ev: self._job_started(self._start_optimise(), "optimise"))
        self.estimate.on_click(lambda _ev: self._job_started(self._start_roa(), "RoA"))
        self.cancel.on_click(lambda _ev: self.session.cancel_job())

    def _speed_typed(self, ev: Any) -> None:
        """A speed outside :data:`SPEED_RANGE` is brought into it, and the page says so."""
        raw = float(ev.target.value)
        lo, hi = SPEED_RANGE
        if lo <= raw <= hi:
            return
        value = min(max(raw, lo), hi) if math.isfinite(raw) else 0.5

        def bring_in() -> None:  # once the typing has stopped (the 0 of a typed 0.7 is followed by the next key)
            self.message(f"Speed (m/s): {raw:g} m/s is outside the optimiser's {lo:g} to {hi:g} m/s; using {value:g} "
                         "m/s", error=True)
            self.opt_speed.value = value

        self._settled(self.opt_speed, raw, bring_in) if ev.client is not None else bring_in()

    def _start_optimise(self) -> bool:
        """The Optimise button: for the model chosen (an n-DOF model's step length is the optimiser's)."""
        speed, objective = float(self.opt_speed.value), str(self.opt_objective.value)
        if self.models.active:
            return self.models.start_optimise(speed=speed, objective=objective)
        return self.session.start_optimise(speed=speed, step_length=float(self.opt_length.value) or None,
                                           objective=objective)

    def _start_roa(self) -> bool:
        phase, offsets = float(self.roa_phase.value) / 100.0, int(self.roa_offsets.value)
        if self.models.active:
            return self.models.start_roa(phase=phase, offsets=offsets)
        return self.session.start_roa(phase=phase, offsets=offsets)

    def _job_started(self, started: bool, name: str) -> None:
        if started:
            self.progress.visible = True
            self.progress.value = 0.0
            self.cancel.disabled = False
            self.optimise.disabled = self.estimate.disabled = True
            self.job_text.content = f"{name}: {starting_text(0.0)}"

    # -- the session's reports (Listener) ----------------------------------------------------------
    def job_progress(self, name: str, fraction: float, text: str) -> None:
        if self._gone():
            return
        self.progress.value = round(100.0 * max(0.0, min(1.0, fraction)), 1)
        self.job_text.content = f"{name}: {text}"

    def job_done(self, outcome: JobOutcome) -> None:
        if self._gone():
            return
        self.progress.visible = False
        self.cancel.disabled = True
        self.optimise.disabled = self.estimate.disabled = False
        text = f"{outcome.name}: {outcome.status} after {outcome.seconds:.1f} s"
        if outcome.status == "failed" and outcome.message:
            text = f"**{text}**: {outcome.message}"
        self.job_text.content = text

    def show_roa_for(self, model: str) -> None:
        """The RoA figure and its text only under the model they were estimated for (a model switch hides them;
        switching back shows them again)."""
        shown = model == self.roa_model
        self.roa_text.visible = shown
        if self.roa_plot is not None:
            self.roa_plot.visible = shown

    def roa_result(self, result: dict[str, Any]) -> None:
        def arr(key: str) -> np.ndarray:
            return np.array([0.0 if v is None else v for v in result[key]], dtype=float)  # None: no RoA there

        x, lo, hi = arr("dq2_off"), arr("lower"), arr("upper")
        if len(x) < 2:  # uPlot needs two x values: a single offset is drawn as a short flat segment
            x, lo, hi = np.array([x[0] - 1e-4, x[0] + 1e-4]), np.repeat(lo, 2), np.repeat(hi, 2)
        data = (x, lo, hi)
        xl, yl = result.get("x_label", "dq2_off (rad)"), result.get("y_label", "ddq2_off (rad/s)")
        series = ({"label": xl}, {"label": f"lower {yl.split()[0]}", "stroke": "#d62728", "width": 2},
                  {"label": f"upper {yl.split()[0]}", "stroke": "#1f77b4", "width": 2})
        title = f"RoA of {result['gait']} at phase {result['phase']:.0%} (rad/s)"
        with self._gui_lock:
            if self.roa_plot is None:  # in the right panel's Plots tab, under the CSV button (made once)
                with self.plots_tab:
                    self.roa_plot = self.client.gui.add_uplot(
                        data, series, title=title, scales={"x": {"time": False}},
                        bands=({"series": (2, 1), "fill": "rgba(31,119,180,0.15)"},),
                        axes=({"label": xl}, {"label": yl, "size": 72}),
                        padding=(14, 24, 0, 0), aspect=1.6, order=self.download_csv.order + 0.01)
            else:
                self.roa_plot.data, self.roa_plot.title, self.roa_plot.series = data, title, series
                self.roa_plot.axes = ({"label": xl}, {"label": yl, "size": 72})
            self.roa_model = str(result.get("model", "two-link"))
            self.show_roa_for(self.models.model or "two-link")  # the model on show now (the job may have outlived it)
            self.roa_text.content = (f"**tightest bound** {result['tightest_lower']:+.4f} rad/s (lower), "
                                     f"{result['tightest_upper']:+.4f} rad/s (upper); area {result['area']:.3g} "
                                     f"{_unit(xl)}·{_unit(yl)}  \n"
                                     f"{result['message']}  \n*The band figure is in the Plots panel, on the right.*")
