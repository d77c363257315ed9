"""Server-side tests of the explorer app: session logic, callbacks' effects, jobs, files, plot data."""

from __future__ import annotations

import io
import json
import threading
import time
import zipfile

import numpy as np
import pytest

from explorer.app.catalog import MAX_UPLOAD_BYTES, GaitCatalog
from explorer.app.derivation import LANGS, code_archive, derivation_html
from explorer.app.jobs import JobOutcome
from explorer.app.plots import PLOTS, plot_data, step_data
from explorer.app.session import Clock, Listener, Session
from explorer.app.views import Settings, plant_and_controller, sample_at
from explorer.gait import gait_text


class Recorder(Listener):
    def __init__(self) -> None:
        self.messages: list[tuple[str, bool]] = []
        self.walks = 0
        self.gaits: list[tuple[list[str], str]] = []
        self.progress: list[tuple[str, float, str]] = []
        self.outcomes: list[JobOutcome] = []
        self.roa: list[dict] = []
        self.done = threading.Event()

    def walks_changed(self, session):
        self.walks += 1

    def message(self, text, *, error=False):
        self.messages.append((text, error))

    def gaits_changed(self, names, selected):
        self.gaits.append((names, selected))

    def job_progress(self, name, fraction, text):
        self.progress.append((name, fraction, text))

    def job_done(self, outcome):
        self.outcomes.append(outcome)
        self.done.set()

    def roa_result(self, result):
        self.roa.append(result)


@pytest.fixture(scope="module")
def passive():
    return GaitCatalog().get("passive-0.05")


@pytest.fixture
def session():
    rec = Recorder()
    s = Session(rec, gait="passive-0.05")
    s.settings = Settings(steps=4)
    s.resimulate()
    yield s, rec
    s.close()


def test_a_session_walks_the_chosen_gait_closed_loop(session):
    s, rec = session
    view = s.view
    assert view is not None and rec.walks == 1
    assert view.source.startswith("closed-loop")
    assert not view.fell and view.steps_completed == 4
    tr = view.trajectory
    n = len(tr.t)
    for key in ("coupling", "s", "w", "B3", "u", "Fn", "Ft", "coupling_integral", "phase"):
        arr = view.series(key)
        assert arr.shape == (n,) and np.all(np.isfinite(arr)), key
    np.testing.assert_allclose(tr.coupling, tr.s * tr.w * tr.B3, rtol=1e-9, atol=1e-12)
    assert np.all(np.diff(tr.t) >= 0)
    assert np.all(tr.Fn > 0)
    # the running integral over each step ends near the step's own J_coup (the walker integrates it in the step;
    # the trapezoid over 40 samples a step is 5 % off on this gait)
    ends = [int(np.flatnonzero(tr.step == k)[-1]) for k in range(view.steps_completed)]
    assert np.allclose(view.coupling_integral[ends], [r.j_coup for r in view.walk.steps], rtol=0.1, atol=1e-6)


def test_a_slider_move_resimulates_within_a_quarter_second(session):
    s, rec = session
    before = s.view.trajectory.coupling.copy()
    t0 = time.perf_counter()
    view = s.set_param("mH", 12.0)
    elapsed = time.perf_counter() - t0
    assert view is not None and rec.walks == 2
    assert s.settings.params["mH"] == 12.0
    after = view.trajectory.coupling
    assert not np.allclose(before[: len(after)], after[: len(before)])
    assert elapsed < 0.25, f"slider to new walk took {elapsed:.3f} s"


def test_an_invalid_parameter_is_reported_and_the_walk_stays(session):
    s, rec = session
    view = s.view
    assert s.set_param("Lc", 1.5) is None  # Lc > L
    assert s.view is view
    assert rec.messages and rec.messages[-1][1] and "Lc" in rec.messages[-1][0]


def test_mismatch_scales_only_the_plant_hip_mass(passive):
    plant, controller = plant_and_controller(passive, Settings(mismatch_pct=-30.0))
    assert controller["mH"] == passive.parameters["mH"]
    assert plant["mH"] == pytest.approx(0.7 * passive.parameters["mH"])


def test_a_fall_is_shown_with_its_reason(session):
    s, _ = session
    view = s.set_setting(mismatch_pct=-30.0, terrain_sigma_cm=1.0, seed=0, steps=8)
    assert view is not None and view.fell and view.reason
    assert "FELL" in view.summary() and view.reason in view.summary()


def test_terrain_changes_the_footholds_reproducibly(session):
    s, _ = session
    a = s.set_setting(terrain_sigma_cm=0.2, seed=3).footholds.copy()
    b = s.set_setting(seed=4).footholds.copy()
    c = s.set_setting(seed=3).footholds
    assert not np.allclose(a, b) and np.allclose(a, c)


def test_clock_loops_and_scrubbing_picks_the_sample(session):
    s, _ = session
    clock = Clock(t=0.0, playing=True, speed=2.0)
    assert clock.advance(0.5, 0.8) == pytest.approx(0.2)
    clock.playing = False
    assert clock.advance(0.5, 0.8) == pytest.approx(0.2)
    view = s.view
    t = view.trajectory.t
    k = sample_at(view, 0.5 * view.duration)
    assert t[k] <= 0.5 * view.duration < t[min(k + 1, len(t) - 1)] + 1e-12
    assert s.tick(0.1) == s.samples()


def test_compare_walks_two_gaits_side_by_side(session):
    s, _ = session
    s.set_compare("passive-0.05")
    assert s.compare_view is not None and len(s.views()) == 2
    data = plot_data(PLOTS[0], s.view, 3, s.compare_view)
    assert len(data) == 6 and all(len(a) == len(s.view.trajectory.t) for a in data)  # t, A, B, range lo, hi, cursor
    s.set_compare(None)
    assert s.compare_view is None


def test_plot_data_carries_a_cursor_at_the_sample(session):
    s, _ = session
    view = s.view
    for spec in PLOTS:
        data = plot_data(spec, view, 5)
        assert len(data) == 2 + len(spec.fields)
        assert data[-1][5] == 1.0 and data[-1].sum() == 1.0
        assert all(np.all(np.isfinite(a)) for a in data)  # uPlot autoscaling breaks on NaN
    steps = step_data(view)
    assert len(steps) == 7 and np.all(np.isfinite(np.concatenate(steps)))  # step, J_coup, SCOT, their envelopes
    assert steps[0][0] == 1.0 and np.all(np.diff(steps[0]) == 1.0)  # steps counted from 1, as the text does


def test_every_plot_has_axis_labels_with_units_and_room_for_signed_values():
    from explorer.app.plots import STEP_AXES, Y_AXIS_PX, time_axes

    for spec in PLOTS:
        x, y = time_axes(spec)
        assert x["label"] == "t (s)"
        assert "(" in y["label"] and y["label"].endswith(")") and y["size"] >= Y_AXIS_PX
    assert {PLOTS[i].key: PLOTS[i].unit for i in range(len(PLOTS))}["s"].startswith("s (√kg")
    from explorer.app.plots import PADDING

    assert PADDING[0] >= 10  # room above the top value (its label was cut off)
    x, jc, scot = STEP_AXES
    assert x["incrs"][0] == 1  # integer ticks on the step axis
    assert jc["scale"] != scot["scale"] and scot["side"] == 1  # J_coup and SCOT on axes of their own


def test_a_longer_compared_walk_is_not_cut_at_the_first_ones_end(session):
    from explorer.app.plots import cursor_index, time_grid

    s, _ = session
    s.set_setting(steps=2)
    short = s.view
    s.set_setting(steps=5)
    long = s.view
    grid = time_grid(short, long)
    assert grid[-1] == long.trajectory.t[-1] and np.all(np.diff(grid) >= 0)
    data = plot_data(PLOTS[0], short, 0, long)
    assert all(len(a) == len(grid) for a in data)
    beyond = grid > short.duration
    assert data[2][-1] == long.trajectory.coupling[-1] and np.ptp(data[2][beyond]) > 0.05  # B goes on walking
    assert np.all(np.isnan(data[1][beyond])) and not np.any(np.isnan(data[1][~beyond]))  # A: a gap after its end
    assert not np.any(np.isnan(data[2]))
    steps = step_data(short, long)  # per step: A's figures stop after its last step (not its last value repeated)
    assert np.all(np.isnan(steps[1][2:])) and np.all(np.isfinite(steps[1][:2])) and np.all(np.isfinite(steps[3]))
    k = cursor_index(short, 0.9 * long.duration, long)
    assert grid[k] <= 0.9 * long.duration < grid[k + 1]
    assert time_grid(long, short) is long.trajectory.t


def test_a_walk_that_ended_or_fell_before_the_other_is_named_in_the_plots_titles_and_leaves_a_gap(session):
    """Two walks of different lengths: the plots' titles say which ended, when and why (a fall's reason), and the
    shorter walk's curves stop there (uPlot draws no line through NaN) instead of running on flat."""
    from explorer.app.plots import Plots, end_note

    assert end_note([("A (x)", 2.0, False, ""), ("B (y)", 1.234, True, "fell backwards: dq2 reached 0")], 2.0) == (
        "*B (y) ended at 1.23 s (fell backwards: dq2 reached 0): its curves stop there.*")
    assert end_note([("A (x)", 1.5, False, ""), ("B (y)", 2.0, False, "")], 2.0) == (
        "*A (x) ended at 1.50 s (its steps done): its curves stop there.*")
    assert end_note([("A (x)", 2.0, False, ""), ("B (y)", 2.0, False, "")], 2.0) == ""
    s, _ = session
    fell = s.set_setting(mismatch_pct=-30.0, terrain_sigma_cm=1.0, seed=0, steps=8)  # falls (the test above)
    long = s.set_setting(mismatch_pct=0.0, terrain_sigma_cm=0.0, steps=14)
    assert fell.fell and fell.duration < long.duration

    class Handle:
        def __init__(self, data, series, title, content=""):
            self.data, self.series, self.title, self.visible, self.content = data, series, title, True, content

    class Gui:
        def add_uplot(self, data, series, title, **kw):
            return Handle(data, series, title)

        def add_markdown(self, content):
            return Handle(None, None, None, content=content)

        add_html = add_markdown

    plots = Plots(Gui(), long)
    plots.update(long, 0, fell)
    h = plots._handles["coupling"]
    assert h.title == "coupling s w B3"  # a new title would rebuild the plot on the page: the line over the plots
    assert plots.note.content == (f"*B ({fell.gait_name}) ended at {fell.duration:.2f} s ({fell.reason}): its "
                                  "curves stop there.*")
    b = h.data[2]
    grid = h.data[0]
    assert np.all(np.isnan(b[grid > fell.duration * (1 + 1e-12)])) and np.all(np.isfinite(b[grid <= fell.duration]))
    # the value scale is set by the curves' envelope, which has no gap (uPlot's scale went NaN on a zoom whose first
    # visible sample of a curve was in its gap); it is the curves' extent at every sample
    lo, hi = np.asarray(h.data[3]), np.asarray(h.data[4])
    a = np.asarray(h.data[1])
    assert np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))
    assert np.allclose(lo, np.fmin(a, b)) and np.allclose(hi, np.fmax(a, b))
    assert [x.get("auto") for x in h.series[1:3]] == [False, False] and h.series[3]["class"] == "ce-range"
    steps = plots._handles["steps"].data
    assert all(np.all(np.isfinite(c)) for c in steps[5:]) and np.isnan(steps[3]).any()  # B fell: a gap
    plots.update(long, 0, None)
    assert plots.note.content == ""


def test_gait_file_download_round_trips_and_bad_uploads_are_refused(session):
    s, rec = session
    name, content = s.gait_file()
    assert name == "passive-0.05.json"
    data = json.loads(content)
    data["name"] = "uploaded"
    assert s.upload("mine.json", json.dumps(data).encode()) == "uploaded (uploaded)"
    assert s.gait_name == "uploaded (uploaded)" and rec.gaits[-1][1] == "uploaded (uploaded)"
    assert s.upload("bad.json", b"{not json") is None
    assert "upload refused" in rec.messages[-1][0] and "not valid JSON" in rec.messages[-1][0]
    data["solver"]["success"] = False
    assert s.upload("failed.json", json.dumps(data).encode()) is None
    assert "did not succeed" in rec.messages[-1][0]
    assert s.upload("big.json", b" " * (MAX_UPLOAD_BYTES + 1)) is None
    assert "too large" in rec.messages[-1][0]
    assert s.upload("bin.json", b"\xff\xfe") is None
    assert "UTF-8" in rec.messages[-1][0]


def test_own_gaits_are_named_with_their_origin_and_do_not_clash(passive):
    """An optimised or uploaded gait carries its origin in its name (an optimised "scot-0.5" looked like
    a duplicate of a built-in name), numbered when the name is taken."""
    cat = GaitCatalog()
    text = gait_text(passive).encode()
    assert cat.add_upload("a.json", text) == "passive-0.05 (uploaded)"
    assert cat.add_upload("a.json", text) == "passive-0.05 (uploaded 2)"
    assert cat.add(passive) == "passive-0.05 (optimised)"
    names, shipped = cat.names(), GaitCatalog().names()
    assert len(names) == len(set(names)) and names[:len(shipped)] == shipped
    assert all(n.endswith(")") and n.split(" (")[0] + " (" in n for n in names[len(shipped):])


def test_the_passive_gaits_source_says_it_is_the_passive_limit_cycle(session):
    s, _ = session
    assert "passive limit cycle" in s.view.source and "near zero" in s.view.source


def test_derivation_panel_is_mathml_and_code_downloads_are_zips():
    page = derivation_html("two-link")
    assert page.count("<math") >= 8 and "http" not in page  # nothing fetched
    assert "<mi>Yp</mi>" in page and "<mi>ds/dt</mi>" in page and "⊥" not in page  # the docs' names
    for lang in LANGS:
        with zipfile.ZipFile(io.BytesIO(code_archive("two-link", lang))) as zf:
            assert zf.namelist() and all(zf.read(n) for n in zf.namelist())


def test_the_derivation_panel_reads_like_the_docs():
    """Subscripted symbols (L_c, not Lc: "L Lc m" read "LLcm"), the named subexpressions det M and M_22
    with the compact forms of Y, w, B3 in them, long sums printed term by term (so they wrap)."""
    page = derivation_html("two-link")
    assert "<msub><mi>L</mi><mi>c</mi></msub>" in page and "<mi>Lc</mi>" not in page
    assert "<mrow><mi>det</mi><mo>&#8289;</mo><mi>M</mi></mrow><mo>=</mo>" in page  # det M = ..., named
    assert "Named subexpressions" in page and "<msub><mi>M</mi><mn>22</mn></msub><mo>=</mo>" in page
    assert "<msub><mi>B</mi><mn>3</mn></msub><mo>=</mo>" in page and "(every entry)" in page  # B1, B2, B4 vanish
    eq = page.split("<mrow><mi>det</mi><mo>&#8289;</mo><mi>M</mi></mrow><mo>=</mo></mrow></math>")[1].split("</div>")[0]
    assert eq.count("<math>") >= 6, "the sum det M is not printed term by term"


def test_the_passive_knee_models_panel_has_b2_and_b4():
    page = derivation_html("five-link-passive-knees")
    for name in ("2", "4"):
        assert f"<msub><mi>B</mi><mn>{name}</mn></msub><mo>[</mo>" in page, name
    assert "too large to print; see the exported code" in page  # the largest entries are named, not printed


def test_the_panels_values_at_the_cursor_obey_the_models_identities(session):
    """M, Y, Yp, w, s, B3, B5, ds/dt at a sample: Y and Yp M-orthonormal, w and s the walk's, ds/dt equal
    to -s w B3 - B5 and to the walk's own rate of s (central difference)."""
    s, _ = session
    tr = s.view.trajectory
    for k in (7, 23):
        q = s.quantities(k)
        M, Y, Yp = q["M"], q["Y"][:, 0], q["Yp"][:, 0]
        assert np.allclose([Y @ M @ Y, Yp @ M @ Yp, Y @ M @ Yp], [1.0, 1.0, 0.0], atol=1e-9)
        assert np.allclose(Y * q["w"][0] + Yp * q["s"][0], tr.dq[k], rtol=1e-9, atol=1e-12)  # dq = w Y + s Yp
        assert q["w"][0] == pytest.approx(tr.w[k], rel=1e-9) and q["s"][0] == pytest.approx(tr.s[k], rel=1e-9)
        rate = -q["s"][0] * q["w"][0] * q["B3"][0] - q["B5"][0]
        fd = (tr.s[k + 1] - tr.s[k - 1]) / (tr.t[k + 1] - tr.t[k - 1])
        assert q["ds/dt"][0] == pytest.approx(rate, rel=1e-9) and q["ds/dt"][0] == pytest.approx(fd, rel=5e-3)


def test_roa_job_runs_in_the_background_and_reports_its_figure():
    rec = Recorder()
    s = Session(rec, gait="scot-0.40")  # flat ground: the fast (zero-dynamics) path
    s.settings = Settings(steps=2)
    s.resimulate()
    try:
        assert s.start_roa(phase=0.4, offsets=3)
        assert not s.start_roa(phase=0.4, offsets=3)  # one job at a time
        assert rec.done.wait(180), "the RoA job did not finish"
        outcome = rec.outcomes[-1]
        assert outcome.status == "done", outcome.message
        result = rec.roa[-1]
        assert result["tightest_lower"] < 0 < result["tightest_upper"]
        assert len(result["dq2_off"]) == 3 and rec.progress
        assert result["method"] == "fast" and "fast method" in result["message"]
        # the same numbers as the analysis module called directly
        from explorer.analysis.roa import region_of_attraction
        from explorer.gait import load_gait

        direct = region_of_attraction(load_gait("scot-0.40"), 40.0, intervals=2, method="fast")
        assert result["tightest_lower"] == direct.tightest_lower
    finally:
        s.close()


def test_an_roa_job_says_which_ground_it_is_for_and_that_the_pages_rough_ground_is_not_used():
    """The two-link's RoA is that of the limit cycle on the gait's own ground (level; the passive gait's slope):
    with rough ground on the Model tab, the figure says it is not for that ground, and why."""
    from explorer.app.workers import roa, roa_ground

    messages = []
    for gait, sigma in (("scot-0.40", 0.0), ("scot-0.40", 1.0)):
        rec = Recorder()
        s = Session(rec, gait=gait)
        s.settings = Settings(steps=2, terrain_sigma_cm=sigma)
        s.resimulate()
        try:
            got = {}
            s.start_job = lambda name, fn, args, done, **kw: got.update(args) or True  # the job's arguments
            assert s.start_roa(phase=0.4, offsets=2)
        finally:
            s.close()
        assert got["terrain_sigma_cm"] == sigma
        messages.append(roa(got, lambda f, t: None)["message"])
    level, rough = messages
    assert "phase 40 % on level ground: fast method" in level and "rough" not in level
    assert "on level ground, not on the rough ground of the Model tab (terrain sigma 1 cm)" in rough
    assert "no cycle to return to" in rough
    assert roa_ground(0.0, sloped=True) == "on the gait's slope"  # the passive gait's (its RoA is by brute force)
    assert roa_ground(0.5, sloped=True).startswith("on the gait's slope, not on the rough ground")
    from explorer.app.tour import GLOSSARY, STEPS  # the tour and the glossary say so too

    rough_step = next(step for step in STEPS if step.sigma_cm > 0 and step.model == "two-link")
    assert "The **RoA** asks another question, on level ground" in rough_step.text
    assert "limit cycle (on level ground)" in GLOSSARY["RoA"]


def test_cancelling_and_closing_stop_the_job(session):
    s, rec = session
    assert s.start_roa(phase=0.2, offsets=21)
    job = s.job
    s.cancel_job()
    assert rec.done.wait(30)
    assert rec.outcomes[-1].status == "cancelled" and not job._process.is_alive()
    rec.done.clear()
    assert s.start_roa(phase=0.2, offsets=21)
    job = s.job
    s.close()  # the tab closed mid-job
    assert job.outcome is not None and job.outcome.status == "cancelled" and not job._process.is_alive()
    assert s.view is None and not s.start_roa(phase=0.2)


def test_an_roa_job_reports_its_search_while_it_runs():
    """Brute force on the passive gait's slope (the app's slow path): the search's rounds reach the
    listener while the job runs (spread over time, not in a burst at the end), at increasing fractions,
    and the last report is the end at 1."""
    rec = Recorder()
    s = Session(rec, gait="passive-0.05")
    s.settings = Settings(steps=2)
    s.resimulate()
    timed: list[tuple[float, str, float, str]] = []
    rec.job_progress = lambda name, fraction, text: timed.append((time.perf_counter(), name, fraction, text))
    try:
        assert s.start_roa(phase=0.4, offsets=9)
        assert rec.done.wait(180), "the RoA job did not finish"
        assert rec.outcomes[-1].status == "done", rec.outcomes[-1].message
    finally:
        s.close()
    assert {name for _, name, _, _ in timed} == {"RoA"}
    search = [(t, f, text) for t, _, f, text in timed if 0.0 < f < 1.0]
    assert len(search) >= 2, timed
    assert all("brute-force search" in text and "round" in text and "starts so far" in text for _, _, text in search)
    fractions = [f for _, f, _ in search]
    assert all(a < b for a, b in zip(fractions, fractions[1:])), fractions
    assert search[-1][0] - search[0][0] >= 0.15, "the search's reports came in one burst"
    assert timed[-1][2] == 1.0 and "done" in timed[-1][3], timed[-1]
    assert all(f == 0.0 for _, _, f, _ in timed[:timed.index(next(x for x in timed if x[2] > 0))])


def test_a_failed_roa_job_says_why():
    rec = Recorder()
    s = Session(rec, gait="scot-0.40")
    s.settings = Settings(steps=2)
    s.resimulate()
    try:
        assert s.start_roa(phase=1.5, offsets=3)  # 150 %: refused by the RoA function in the worker
        assert rec.done.wait(180), "the RoA job did not finish"
    finally:
        s.close()
    assert rec.outcomes[-1].status == "failed"
    text, error = rec.messages[-1]
    assert error and text.startswith("RoA estimation failed: ValueError: phase must be a percentage"), text


def _quiet_then_done(args, report):
    """A job's target (run in the worker process) that is silent for ``args`` seconds, then reports once."""
    import time

    time.sleep(float(args))
    report(1.0, "working")
    return {"ok": True}


def test_a_job_says_its_worker_is_starting_until_the_worker_reports():
    """The wait before a worker's first report (a new Python process importing the explorer: a dozen seconds on
    a busy machine) is not silent: the job says every second that its worker is starting, with the seconds so
    far, and stops saying so once the worker reports."""
    from explorer.app.jobs import Job

    heard: list[str] = []
    job = Job("RoA", _quiet_then_done, 2.5, on_progress=lambda fraction, text: heard.append(text))
    outcome = job.wait(120)
    assert outcome is not None and outcome.status == "done" and outcome.result == {"ok": True}, outcome
    first = heard.index("working")
    assert first >= 2 and heard[first:] == ["working"], heard
    assert all(t.startswith("starting its worker process") for t in heard[:first]), heard


def test_a_progress_listener_that_fails_does_not_orphan_the_worker():
    """An exception while showing a report (a tab going away) must not end the job's watch: the job still
    ends, and its worker with it."""
    from explorer.app import workers
    from explorer.app.catalog import shared_gait
    from explorer.app.jobs import Job

    def fails(fraction, text):
        raise RuntimeError("the page is gone")

    job = Job("RoA", workers.roa, {"gait": shared_gait("scot-0.40").to_json(), "phase": 0.4, "offsets": 3},
              on_progress=fails)
    outcome = job.wait(180)
    assert outcome is not None and outcome.status == "done", outcome
    assert not job._process.is_alive()


def test_optimise_rejects_an_unknown_objective(session):
    s, rec = session
    assert not s.start_optimise(speed=0.75, step_length=None, objective="fastest")
    assert "unknown objective" in rec.messages[-1][0]


def test_optimise_adds_the_new_gait(session):
    pytest.importorskip("explorer.optimize", reason="optimiser not merged yet")
    s, rec = session
    assert s.start_optimise(speed=0.5, step_length=None, objective="scot")
    assert rec.done.wait(600)
    outcome = rec.outcomes[-1]
    assert outcome.status == "done", outcome.message
    assert rec.gaits, rec.messages
    name = rec.gaits[-1][1]
    assert name in s.catalog.names() and s.catalog.get(name).solver["success"] is True
    texts = [text for _, _, text in rec.progress]
    assert any("attempt 1 of at most" in t and "IPOPT iteration" in t for t in texts), texts


def test_an_optimisation_reports_ipopt_iterations_and_can_be_cancelled_mid_solve(session):
    pytest.importorskip("explorer.optimize", reason="optimiser not merged yet")
    s, rec = session
    iterating = threading.Event()
    rec.job_progress = lambda name, fraction, text: iterating.set() if "IPOPT iteration" in text else None
    assert s.start_optimise(speed=0.55, step_length=0.3, objective="max-coupling")  # three long attempts
    assert iterating.wait(120), "no IPOPT progress"
    job = s.job
    s.cancel_job()
    assert rec.done.wait(30)
    assert rec.outcomes[-1].status == "cancelled" and not job._process.is_alive()


def test_an_infeasible_request_is_explained_and_adds_no_gait(session):
    pytest.importorskip("explorer.optimize", reason="optimiser not merged yet")
    s, rec = session
    names = s.catalog.names()
    assert not s.start_optimise(speed=0.75, step_length=0.95, objective="scot")  # period 1.27 s > 1.20 s
    assert s.job is None or not s.job.running  # refused at once: no worker started
    assert s.catalog.names() == names
    text, error = rec.messages[-1]
    assert error and text.startswith("cannot optimise: speed 0.75 m/s with step length 0.95 m gives a period of "
                                     "1.267 s, outside [0.5, 1.2] s: choose a step length between 0.375 and 0.900 m")


def test_roa_falls_back_to_brute_force_when_the_model_differs_from_the_gaits():
    """With a hip mass the gait was not fitted for, the constraint is not impact invariant: the fast
    path refuses, and the job says it used brute force instead."""
    from explorer.app.workers import roa
    from explorer.gait import load_gait

    gait = load_gait("scot-0.40")
    notes = []
    out = roa({"gait": gait.to_json(), "phase": 0.0, "offsets": 2, "params": {"mH": 10.5}},
              lambda f, msg: notes.append(msg))
    assert out["method"] == "brute" and "fast path does not apply" in out["message"]
    assert out["tightest_lower"] < 0 < out["tightest_upper"]


class FakeScene:
    """Records what :class:`BipedScene` asks of viser's scene API."""

    class Node:
        def __init__(self, scene, kind, name, **props):
            self.scene, self.kind, self.name, self.removed = scene, kind, name, False
            self.__dict__.update(props)

        def remove(self):
            self.removed = True
            self.scene.removed.append(self.name)

    def __init__(self):
        self.config: dict[str, tuple] = {}
        self.added: list[tuple[str, str, dict]] = []
        self.removed: list[str] = []

    def __getattr__(self, attr):
        if attr.startswith("add_"):
            def add(name, **props):
                self.added.append((attr[4:], name, props))
                return FakeScene.Node(self, attr[4:], name, **props)
            return add
        return lambda *args, **kwargs: self.config.__setitem__(attr, (args, kwargs))


def test_the_scene_is_lit_cheaply_and_keeps_its_nodes_across_walks(session):
    """No shadows and no environment map (each costs software WebGL dearly per frame); a new walk of
    the same biped moves and resizes the existing nodes; a new leg length rebuilds the biped; a
    compared walk gets a lane of its own, removed with it."""
    from explorer.app.scene import BipedScene

    s, _ = session
    fake = FakeScene()
    scene = BipedScene(fake)
    assert fake.config["configure_default_lights"][1] == {"enabled": False, "cast_shadow": False}
    assert fake.config["configure_environment_map"][0] == (None,)
    lights = len(fake.added)
    scene.build(s.views())
    assert all(props.get("cast_shadow") is False and props.get("receive_shadow") is False
               for kind, _, props in fake.added if kind in ("cylinder", "icosphere", "box"))
    first = len(fake.added)
    assert first - lights == 5 + 1 + 1  # biped, ground slab, footprints
    slab = next(n for n in scene._ground[0] if n.name == "/world/ground0/slab")
    before = slab.dimensions
    scene.build([s.set_param("mH", 13.0)])
    assert len(fake.added) == first and not fake.removed  # moved and resized, not rebuilt
    assert slab.dimensions != before and not slab.removed
    scene.build([s.set_param("L", 1.1)])
    assert sorted(k for k, _, _ in fake.added[first:]) == ["cylinder", "cylinder", "icosphere", "icosphere", "icosphere"]
    s.set_compare("passive-0.05")
    scene.build(s.views())
    assert any(name.startswith("/world/biped1/") for _, name, _ in fake.added)
    s.set_compare(None)
    scene.build(s.views())
    assert {n for n in fake.removed if n.startswith(("/world/biped1/", "/world/ground1/"))} == {
        name for _, name, _ in fake.added if name.startswith(("/world/biped1/", "/world/ground1/"))}
    s.set_setting(terrain_sigma_cm=0.5, seed=1)  # rough terrain: steps instead of the slab
    scene.build(s.views())
    assert "/world/ground0/slab" in fake.removed and any("/world/ground0/step" in name for _, name, _ in fake.added)
    s.set_setting(terrain_sigma_cm=0.0, steps=3)  # flat again, fewer footprints: new footprints
    scene.build(s.views())
    prints = next(n for n in scene._ground[0] if n.name == "/world/ground0/footprints")
    assert prints.points.shape == (3, 3)


class FakeJob:
    """Stands for :class:`explorer.app.jobs.Job`: ends at once with a given result."""

    result: dict = {}

    def __init__(self, name, target, args, *, on_progress=None, on_done=None):
        self.name, self.outcome = name, None
        on_progress(0.5, "half way")
        self.outcome = JobOutcome(name, "done", "", FakeJob.result, 21.9)
        on_done(self.outcome)

    running = property(lambda self: self.outcome is None)


def test_a_failed_optimisation_is_reported_as_failed_and_adds_no_gait(session, monkeypatch):
    """The worker finished, but IPOPT did not converge: the job's outcome is "failed" with the reason (it
    read "optimise: done after 21.9 s"), and no gait joins the list."""
    from explorer.app import session as session_module

    s, rec = session
    monkeypatch.setattr(session_module, "Job", FakeJob)
    FakeJob.result = {"success": False, "status": "Infeasible_Problem_Detected", "message": "no gait at that speed",
                      "gait": None}
    names = s.catalog.names()
    assert s.start_optimise(speed=0.5, step_length=None, objective="scot")
    outcome = rec.outcomes[-1]
    assert outcome.status == "failed" and "Infeasible_Problem_Detected" in outcome.message
    assert s.catalog.names() == names and not rec.gaits
    assert rec.messages[-1][1] and "optimisation failed" in rec.messages[-1][0]


def test_the_optimise_bar_moves_during_a_solve(monkeypatch):
    """Within one IPOPT attempt the reported fraction rises with the iterations (it counted attempts only,
    and sat at 0 % through a whole solve); it stays below the next attempt's start."""
    from explorer.app import workers
    from explorer.optimize import OptimizeResult

    def fake_optimize_gait(*, speed, step_length, objective, progress):
        for attempt in (1, 2):
            for iteration in range(0, 300, 10):
                progress(attempt, 2, "guess", iteration, 1.0)

        return OptimizeResult.failed("x", "y", 0, 0.0, speed, step_length, objective, "spec", [])

    monkeypatch.setattr(workers, "optimiser", lambda: fake_optimize_gait)
    monkeypatch.setattr(workers, "PROGRESS_PERIOD_S", 0.0)
    got: list[tuple[float, str]] = []
    workers.optimise({"speed": 0.5, "step_length": None, "objective": "scot"}, lambda f, t: got.append((f, t)))
    first = [f for f, t in got if "attempt 1 of" in t]
    second = [f for f, t in got if "attempt 2 of" in t]
    assert len(first) > 10 and all(a < b for a, b in zip(first, first[1:])), first
    assert 0.3 < first[-1] < 0.5 <= second[0]


def test_the_plots_data_downloads_as_csv_with_units(session):
    """One row per sample of each walk on show, the same numbers as the plots, steps from 1."""
    import csv

    from explorer.app.plots import CSV_COLUMNS, plot_csv

    s, _ = session
    scot = GaitCatalog().names()[0]  # the SCOT-optimal built-in gait
    s.set_compare(scot)
    try:
        rows = list(csv.reader(io.StringIO(plot_csv(s.views()).decode("utf-8"))))
    finally:
        s.set_compare(None)
    head, units, body = rows[0], rows[1], rows[2:]
    assert head == ["gait", *CSV_COLUMNS] and units[head.index("s")] == "√kg·m/s"
    a, b = s.views()[0], GaitCatalog().get(scot)
    assert len(body) == len(a.trajectory.t) + sum(1 for r in body if r[0] == scot) and {r[0] for r in body} == {
        "passive-0.05", b.name}
    first = [r for r in body if r[0] == "passive-0.05"]
    col = {c: np.array([float(r[head.index(c)]) for r in first]) for c in CSV_COLUMNS}
    assert np.allclose(col["coupling"], a.trajectory.coupling, rtol=1e-9, atol=1e-12) and col["step"].min() == 1
    assert np.allclose(col["coupling"], col["s"] * col["w"] * col["B3"], rtol=1e-6, atol=1e-12)


def test_the_phase_portraits_limit_cycle_is_where_the_walk_settles():
    """The limit cycle (Newton on the Poincare map) and the walk's last step (8 steps of the closed-loop
    walk from the gait's start) agree in (q2, dq2); the SVG puts the cursor's dot at the sample."""
    import re

    from explorer.app.portrait import portrait_svg
    from explorer.app.views import closed_loop, limit_cycle_curve

    gait, settings = GaitCatalog().get(GaitCatalog().names()[0]), Settings(steps=8)
    q2, dq2 = limit_cycle_curve(gait, settings)
    view = closed_loop(gait, settings).trajectory
    last = view.step == view.step.max()
    walked = np.interp(view.q[last, 1], q2, dq2)
    assert np.max(np.abs(walked - view.dq[last, 1])) < 5e-3
    svg = portrait_svg(view.q[:, 1], view.dq[:, 1], (q2, dq2), 10)
    assert svg.count("<polyline") == 2 and "q2 (rad)" in svg and "dq2 (rad/s)" in svg
    cx, cy = (float(v) for v in re.search(r'<circle cx="([\d.]+)" cy="([\d.]+)"', svg).groups())
    ref = portrait_svg(view.q[:, 1], view.dq[:, 1], (q2, dq2), 40)
    assert (cx, cy) != tuple(float(v) for v in re.search(r'<circle cx="([\d.]+)" cy="([\d.]+)"', ref).groups())
    no_cycle = portrait_svg(view.q[:, 1], view.dq[:, 1], None, 10, note="finding")
    assert no_cycle.count("<polyline") == 1 and "finding" in no_cycle
    # drawn a step at a time (as the app does): one line per step, none across an impact's jump in dq2
    per_step = portrait_svg(view.q[:, 1], view.dq[:, 1], (q2, dq2), 10, steps=view.step)
    assert per_step.count("<title>the walk</title>") == 8 and per_step.count("<polyline") == 9


def test_a_cycle_found_while_the_walk_is_being_drawn_stays_on_the_portrait(monkeypatch):
    """The limit cycle's thread and the new walk's own drawing race: the walk's drawing reads "no cycle yet", the
    cycle arrives and is drawn, then the slower walk drawing is written. Drawings are serialised, so the last one
    reads the state after the cycle and the portrait keeps it (unserialised, the cycle vanished until the next
    redraw: a paused page said "finding the limit cycle" for good)."""
    from explorer.app import portrait as pm
    from explorer.app.views import gait_step

    gait = GaitCatalog().get(GaitCatalog().names()[0])
    settings = Settings(steps=2)
    view = gait_step(gait, settings, reason="a test")
    tr = view.trajectory
    cycle = (tr.q[:, 1].copy(), tr.dq[:, 1].copy())
    read, found = threading.Event(), threading.Event()
    real = pm.portrait_svg

    def slow_svg(q2, dq2, cyc, k, **kw):  # the walk's drawing, having read "no cycle", waits for the cycle
        if cyc is None:
            read.set()
            found.wait(5.0)
            time.sleep(0.3)  # meanwhile the cycle's thread stores it and draws (unless it must wait its turn)
        return real(q2, dq2, cyc, k, **kw)

    def find(_gait, _settings):  # the cycle is found once the walk's drawing has read the state without it
        read.wait(5.0)
        found.set()
        return cycle

    class Html:
        content = ""

    class Gui:
        def add_html(self, content, visible=True):
            return Html()

    monkeypatch.setattr(pm, "portrait_svg", slow_svg)
    monkeypatch.setattr(pm, "limit_cycle_curve", find)
    portrait = pm.PhasePortrait(Gui(), lambda: False)
    portrait.update(view, gait, settings, 0)
    deadline = time.time() + 10.0
    while "<title>limit cycle</title>" not in portrait.html.content:
        assert time.time() < deadline, "the cycle never reached the portrait"
        time.sleep(0.02)
    time.sleep(0.5)  # no later drawing takes it away
    assert "<title>limit cycle</title>" in portrait.html.content and "finding the limit cycle" not in \
        portrait.html.content


def test_the_gaits_own_step_shown_while_the_walker_prepares_is_a_walk_of_the_same_kind():
    """Before the compiled walker is ready a tab shows the gait's own step repeated: a Walk whose trajectory
    carries the generated model's s, w, s w B3 at each sample and whose steps integrate to the gait's J_coup."""
    from explorer.app.views import gait_step

    gait = GaitCatalog().get(GaitCatalog().names()[0])
    view = gait_step(gait, Settings(steps=3), reason="being prepared")
    tr, m = view.trajectory, len(gait.trajectory["t"])
    assert len(tr.t) == 3 * m and view.steps_completed == 3 and not view.fell and "being prepared" in view.source
    assert np.all(np.diff(tr.t) >= 0) and list(np.unique(tr.step)) == [0, 1, 2] and np.all(tr.Fn > 0)
    assert np.allclose(view.coupling_integral[[m - 1, 2 * m - 1, 3 * m - 1]], gait.figures["j_coup"], rtol=1e-6)
    ev = gait.numeric_model.evaluate(tr.q[m + 5], tr.dq[m + 5], gait.parameters)
    assert tr.s[m + 5] == pytest.approx(ev["s"][0], rel=1e-12) and tr.w[m + 5] == pytest.approx(ev["w"][0], rel=1e-12)
    assert tr.coupling[m + 5] == pytest.approx(ev["coupling"][0], rel=1e-9)
    assert np.allclose(view.footholds[:, 0], [0.0, gait.figures["step_length"], 2 * gait.figures["step_length"]])


@pytest.mark.parametrize("lanes", [1, 2])
def test_the_framing_keeps_the_biped_and_its_arrows_inside_a_narrow_or_wide_view(session, lanes):
    """The camera's framing of the two-link (explorer.app.scene.camera_view, as BipedScene.aim sets it): for the 3D
    view's shapes between the docked panels (0.57 wide over tall at 1366 x 768, 0.92 at 1920 x 1080) and wider ones,
    every point of the walk on show (hip ball, feet: the scene keeps the hip where the camera looks) and the ends of
    the Y, Yp arrows in every direction they turn to, with their labels' room, lie inside the view; the biped still
    fills a good part of it. The framing once left out the arrows: in tour step 2 the Yp arrow ran off the top. In a
    projector's narrow view the biped stands over half the view's height: framed for a reach of half its height
    each way (not its feet's), it stood 0.40 of it (0.79 of the 2 units of ``project``)."""
    import math

    from explorer.app import scene as sc

    view = session[0].view
    tr, leg = view.trajectory, view.leg_length
    shift = np.array([-tr.hip[:, 0], np.zeros(len(tr.t)), leg - tr.hip[:, 1]]).T  # as BipedScene.follow
    pts = []
    for lane in range(lanes):
        for k in range(0, len(tr.t), 5):
            hip = sc.to_scene(tr.hip[k], lane * sc.LANE) + shift[k]
            pts += [hip + [0.0, 0.0, sc.HIP_RADIUS * leg],
                    sc.to_scene(tr.stance_foot[k], lane * sc.LANE) + shift[k],
                    sc.to_scene(tr.swing_foot[k], lane * sc.LANE) + shift[k]]
    biped = np.array(pts)
    hip = np.array([0.0, 0.0, leg])
    dirs = [np.array([math.cos(a), math.sin(a)]) for a in np.linspace(0, 2 * math.pi, 36, endpoint=False)]
    tips = np.array([sc.frame_arrows(hip, d, d, sc.ARROW_LENGTH * leg)[0, 1] for d in dirs])
    assert np.ptp(tips[:, 2]) > 1.9 * sc.ARROW_LENGTH * leg  # the arrows point up and down, forward and back
    label = 0.06 * leg  # the room for an arrow's label above its tip
    for aspect in (0.45, 0.57, 0.92, 1.3, 1.9):
        look_at, eye = sc.camera_view(sc.two_link_height(leg), [i * sc.LANE for i in range(lanes)], sc.DEFAULT_FOV,
                                      aspect, span=sc.two_link_span([view] * lanes), arrows=sc.two_link_arrows(leg))
        xy = np.vstack([sc.project(p, look_at, eye, sc.DEFAULT_FOV, aspect)
                        for p in (biped, tips, tips + [0.0, 0.0, label])])
        assert np.all(np.abs(xy) < 1.0), (aspect, np.abs(xy).max(axis=0))
        near = sc.project(biped[: len(biped) // lanes], look_at, eye, sc.DEFAULT_FOV, aspect)
        assert max(np.ptp(near[:, 0]), np.ptp(near[:, 1])) > 0.6  # the biped fills a good part of the width or height
        if aspect == 0.57 and lanes == 1:  # a projector's 1366 x 768 page
            assert np.ptp(near[:, 1]) > 1.0, (aspect, np.ptp(near, axis=0))  # over half the narrow view's height


def test_the_phase_portraits_ticks_read_0_not_minus_0():
    """An axis whose first tick is zero just above the padded minimum (data from 0, padded below it) reads "0":
    it read "-0" (the tick was -0.0); the ticks are round, evenly spaced and inside the axis."""
    import re

    from explorer.app.portrait import _ticks, portrait_svg

    q2 = np.linspace(0.0, 0.4, 50)  # padded to [-0.02, 0.42]: the first tick, ceil(-0.2) * 0.1, was -0.0
    dq2 = np.linspace(-1e-3, 2.0, 50)  # padded to about [-0.16, 2.16]
    svg = portrait_svg(q2, dq2, None, 0)
    labels = re.findall(r'text-anchor="(?:middle|end)">(-?[\d.e+-]+)</text>', svg)
    assert labels.count("0") == 2 and "-0" not in labels, labels
    for lo, hi in ((-0.02, 0.42), (-0.6, -0.0001), (-1.7, 2.2), (-0.013, 0.0071)):
        ticks = _ticks(lo, hi)
        steps = np.diff(ticks)
        assert 4 <= len(ticks) <= 7 and np.allclose(steps, steps[0]) and lo <= ticks[0] and ticks[-1] <= hi, ticks
        assert all(f"{t:g}" != "-0" for t in ticks) and all(abs(t / steps[0] - round(t / steps[0])) < 1e-9
                                                             for t in ticks)
