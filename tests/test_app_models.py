"""The three-link and five-link bipeds in the app (issue #16): on the wire, as a browser receives them. Choosing
a model lists its built-in gaits and shows its gait walking (the optimiser's own step until the n-DOF walker is
compiled, then the closed-loop walk), the scene has the model's segments, the coupling plot one curve per
coupling term and their sum, and the derivation panel follows the model."""

from __future__ import annotations

import time

import numpy as np
import pytest

from explorer.model_gait import builtin_model_gaits, load_model_gait
from explorer.model_trajectory import gait_step_trajectory

pytest.importorskip("msgspec", reason="viser's wire format needs msgspec")
pytest.importorskip("websockets.sync.client", reason="websockets is not installed")

from test_app_wire import Wire, _wait  # noqa: E402  (tests/ is on sys.path: rootdir conftest)


def _choose(wire: Wire, handle, value: str) -> float:
    t0 = time.perf_counter()
    wire.send({"type": "GuiUpdateMessage", "uuid": handle._impl.uuid, "updates": {"value": value}})
    return t0


def test_the_coupling_terms_sum_to_the_step_integral_j_coup():
    """The plotted terms s w_p B3^p sum to c, whose integral over the optimiser's step is its J_coup figure."""
    for model in ("three-link", "five-link"):
        gait = load_model_gait([n for n in builtin_model_gaits(model) if n.startswith("scot")][0], model)
        tr = gait_step_trajectory(gait, 2)
        first = tr.step == 0
        assert tr.terms.shape == (len(tr.t), gait.m)
        assert np.allclose(tr.terms.sum(axis=1), tr.coupling)
        j = float(np.trapezoid(tr.coupling[first], tr.t[first]))
        assert j == pytest.approx(gait.figures["j_coup"], rel=0.02, abs=1e-4), model


def test_choosing_three_link_shows_its_gait_with_segments_and_one_curve_per_term(connected):
    app, ui, wire = connected
    mode = ui.models
    t0 = _choose(wire, mode.choice, "three-link")
    _wait(lambda: mode.active and mode.traj is not None and mode.traj.model == "three-link", timeout=60)
    assert set(mode.gait.options) == set(builtin_model_gaits("three-link"))
    assert mode.gait.value.startswith("scot") and mode.gait.visible and not ui.gait.visible
    assert ui.reading.model.value == "three-link"  # the derivation panel follows
    traj = mode.traj
    assert "torso top" in traj.point_names and len(traj.segments) == 3  # stance leg, swing leg, torso

    def segments_sent():
        return [m for _, w in wire.since(t0) for m in w if m["type"] == "LineSegmentsMessage"
                and m["name"] == "/model/links"]

    _wait(lambda: bool(segments_sent()), timeout=10)
    ui.session.clock.playing = False
    time.sleep(0.1)  # a frame in flight
    mode.show(cursor=True)
    k = traj.sample_at(ui.session.clock.t)
    pts = np.asarray(mode.stage._nodes["links"].points)  # what was sent (the wire carries it as a binary buffer)
    assert pts.shape == (3, 2, 3)
    torso = traj.points[k, traj.point_names.index("torso top")]
    assert np.allclose(pts[2, 1], [torso[0], 0.0, torso[1]], atol=1e-5)  # the torso's top, where the model has it
    ui.session.clock.playing = True
    plots = mode.stage.plot_handles()
    coupling = plots["coupling"]
    labels = [s["label"] for s in coupling.series]
    assert labels[1:4] == ["s w_q1 B3^q1", "s w_q3 B3^q3", "c (sum)"], labels
    data = coupling.data
    assert len(data) == 1 + 2 + 1 + 2 + 1  # t, one per term, the sum, the value scale's envelope (low, high), cursor
    assert np.allclose(np.asarray(data[1]) + np.asarray(data[2]), np.asarray(data[3]))
    assert {"coupling", "s", "w", "u"} <= set(plots)
    assert "torques" in plots["u"].title and "N m" in plots["u"].axes[1]["label"]
    assert not any(h.visible for h in ui.plots._handles.values())  # the two-link plots stand aside
    # the closed-loop walk replaces the optimiser's step once the n-DOF walker is compiled
    assert mode.warmup.ready.wait(900), mode.warmup.preparing()
    _wait(lambda: mode.traj is not None and "closed-loop" in mode.traj.source, timeout=120)
    assert "closed-loop" in ui.status.content and mode.traj.steps_completed >= 1
    # the derivation panel shows the three-link's values at the cursor (once its equations are built)
    _wait(lambda: any("ce-val'>s = " in v.content for v in ui.reading.values), timeout=300)
    assert ui.reading.note.content == ""


def test_five_link_has_knees_and_two_link_comes_back(connected):
    app, ui, wire = connected
    mode = ui.models
    _choose(wire, mode.choice, "five-link")
    _wait(lambda: mode.traj is not None and mode.traj.model == "five-link" and mode.stage.model == "five-link",
          timeout=120)
    assert {"stance knee", "swing knee", "torso top"} <= set(mode.traj.point_names)
    assert len(mode.traj.segments) == 5
    labels = [s["label"] for s in mode.stage.plot_handles()["coupling"].series]
    assert len([x for x in labels if x.startswith("s w_")]) == 4  # one per actuated direction
    # the legends' abbreviations (ks, hs, hw, kw, th) are named over the plots, the unactuated one said to be
    key = mode.stage.key.content
    assert "**ks** stance knee angle" in key and "**th** stance shin angle from the vertical (unactuated)" in key, key
    _choose(wire, mode.choice, "two-link")
    _wait(lambda: mode.model is None, timeout=30)
    assert mode.stage.key.content == ""
    assert ui.gait.visible and not mode.gait.visible and all(h.visible for h in ui.plots._handles.values())
    assert ui.scene.world.visible and not mode.stage.frame.visible


def test_every_coordinate_in_the_n_dof_legends_is_named():
    """Each n-DOF model's legends abbreviate its coordinates (``s w_ks B3^ks``, ``w_hw``): the line over its plots
    names every one from the model's own description (the generated module's header), the actuated ones apart."""
    from explorer.app.models import coordinate_descriptions, coordinate_key
    from explorer.model import load_model

    want = {"ks": "stance knee angle", "hs": "stance hip angle (torso to stance thigh)",
            "hw": "swing hip angle (swing thigh to torso)", "kw": "swing knee angle",
            "th": "stance shin angle from the vertical"}
    assert coordinate_descriptions("five-link") == want
    assert coordinate_descriptions("three-link")["q2"] == "stance-leg angle from the vertical"
    for model in ("three-link", "five-link", "five-link-passive-knees"):
        mod = load_model(model).module
        names, key = coordinate_descriptions(model), coordinate_key(model)
        assert list(names) == list(mod.COORDINATES) and all(names.values()), names
        for c, actuated in zip(mod.COORDINATES, mod.ACTUATED):
            item = f"**{c}** {names[c]}{'' if actuated else ' (unactuated)'}"
            assert f"{item};" in key or f"{item}." in key, (c, key)


def _three_link_walking(ui) -> None:
    mode = ui.models
    if mode.choice.value != "three-link":
        mode.choice.value = "three-link"
    assert mode.warmup.ready.wait(900), mode.warmup.preparing()
    _wait(lambda: mode.traj is not None and mode.traj.model == "three-link" and "closed-loop" in mode.traj.source,
          timeout=120)


def test_a_plant_mismatch_rewalks_the_gait_and_a_fall_says_where_and_why(connected):
    """The plant's sliders change the simulated biped, not the controller's model: the walk with the gait's own
    model walks every step; a much heavier torso is a mismatch the status names, and the walk falls (its step,
    its reason); the sliders back at the gait's model walk it again."""
    app, ui, wire = connected
    _three_link_walking(ui)
    mode = ui.models
    sliders = mode.params.sliders["three-link"]
    assert mode.params.folders["three-link"].visible and not mode.params.folders["five-link"].visible
    assert not ui.params["mH"].visible  # the two-link's sliders stand aside
    assert not mode.traj.fell and "no mismatch" in ui.status.content
    sliders["mT"].value = 2.0 * float(load_model_gait(mode.gait.value, "three-link").parameters["mT"])
    _wait(lambda: "model mismatch" in ui.status.content, timeout=30)
    assert "mT 10 → 20 kg (+100 %)" in ui.status.content and "the controller keeps the gait's model" in ui.status.content
    assert mode.options().plant["mT"] == 20.0 and mode._parameters["mT"] == 20.0  # the panel's values: the plant's
    tr = mode.traj
    if tr.fell:  # the status says in which step and why
        assert f"FELL in step {tr.steps_completed + 1}**: {tr.reason}" in ui.status.content
    sliders["mT"].value = 10.0
    sliders["g"].value = 19.6  # twice the gravity: this plant cannot walk the gait (the controller's g is 9.81)
    _wait(lambda: mode.traj.fell, timeout=30)
    assert "FELL in step" in ui.status.content and mode.traj.reason in ui.status.content
    clock = ui.session.clock  # played to its end, the walk stops there, red, the phase line saying why
    clock.t, clock.playing = mode.traj.duration - 0.02, True
    _wait(lambda: not clock.playing, timeout=10)
    _wait(lambda: "**FELL in step 1**" in ui.phase.content and mode.stage._fallen.get(""), timeout=10)
    assert clock.t == mode.traj.duration and ui.play.label == "Play"
    clock.playing = True
    mode.params._reset("three-link")
    _wait(lambda: not mode.traj.fell and "no mismatch" in ui.status.content, timeout=30)


def test_comparing_two_gaits_draws_both_with_their_coupling_and_limit_cycles(connected):
    """Max- against min-coupling: a second biped in the next lane, a plot of the two coupling sums, and the phase
    portrait (theta, dtheta) with each limit cycle's Floquet multipliers (all inside the unit circle)."""
    app, ui, wire = connected
    _three_link_walking(ui)
    mode = ui.models
    ui.tour.go(5)  # the tour's step on the three-link biped sets this up
    _wait(lambda: mode.other is not None, timeout=30)
    assert mode.gait.value.startswith("max-coupling") and mode.compare.value.startswith("min-coupling")
    assert "links_b" in mode.stage._nodes and "**B: " in ui.status.content
    compare = mode.stage.plot_handles()["compare"]
    assert compare.visible and "min-coupling" in compare.title
    data = compare.data
    n = len(mode.traj.t)  # the time axis: A's samples, then B's beyond A's end (where A has none: NaN, a gap)
    assert np.allclose(data[1][:n], mode.traj.coupling, atol=1e-9) and np.all(np.isnan(data[1][n:]))
    assert np.all(np.isfinite(data[2][data[0] <= mode.other.duration]))
    if mode.traj.duration != mode.other.duration:
        assert "ended at" in mode.stage.note.content and "its curves stop there" in mode.stage.note.content
    _wait(lambda: mode.portrait.html.content.count("Floquet multipliers") == 2, timeout=60)
    html = mode.portrait.html.content
    assert "(θ, dθ/dt)" in html and html.count("(stable)") == 2
    for key in [w[3] for w in mode.portrait._walks]:
        mags = np.abs(mode.portrait.cycle(key).multipliers)
        assert mags[0] < 1.0 and np.all(np.diff(mags) <= 1e-12)  # largest first
    mode.compare.value = "(none)"
    _wait(lambda: mode.other is None and not mode.stage.plot_handles()["compare"].visible, timeout=30)
    assert "links_b" not in mode.stage._nodes


def test_the_roa_and_optimise_jobs_run_for_the_model_and_a_refused_request_stores_nothing(connected):
    app, ui, wire = connected
    _three_link_walking(ui)
    mode, s = ui.models, ui.session
    got: list = []
    ui.roa_result = got.append  # what the page would draw
    heard: list[float] = []
    shown = ui.job_progress
    ui.job_progress = lambda *a: (heard.append(time.perf_counter()), shown(*a))
    ui.roa_offsets.value = 1
    assert ui._start_roa()
    s.job.wait(300)
    assert s.job.outcome.status == "done", s.job.outcome.message
    res = got[-1]
    assert res["x_label"] == "d_theta (rad)" and res["lower"][0] < 0 < res["upper"][0]
    # the plant is the gait's model and the gains the defaults: the zero dynamics answer (milliseconds)
    assert res["gait"] == f"three-link {mode.gait.value}" and "zero dynamics" in res["message"]
    assert heard and np.all(np.diff([s.job._t0, *heard, time.perf_counter()])[:-1] < 2.0)  # no silent wait over 2 s
    before = mode.names("three-link")
    ui.opt_speed.value = 0.3  # a slow speed the bounds allow: a solve that may fail is never a gait
    ui.opt_objective.value = "max-abs-coupling"  # not an n-DOF objective: refused before a job starts
    assert not ui._start_optimise() and "not available for three-link" in ui.error.content
    ui.opt_objective.value = "scot"
    assert ui._start_optimise()
    time.sleep(1.0)
    s.cancel_job()
    assert s.job.wait(30).status == "cancelled" and mode.names("three-link") == before
    from explorer.app.jobs import JobOutcome
    from explorer.app.workers import optimise_verdict

    failed = {"success": False, "status": "Infeasible_Problem_Detected", "message": "no gait", "gait": None}
    why = optimise_verdict(failed)  # what the session makes of a finished solve that failed
    assert why.startswith("Infeasible_Problem_Detected")
    mode._optimised(JobOutcome("optimise", "failed", why, failed, 1.0))
    assert mode.names("three-link") == before and "optimisation failed: Infeasible" in ui.error.content


def test_an_roa_job_on_rough_ground_says_plainly_that_it_is_for_level_ground(connected):
    """The page walks rough ground (Model tab) but the RoA is the limit cycle's, on level ground: the job's figure
    says so, and why, rather than leave the rough ground on show as if it were analysed."""
    app, ui, wire = connected
    _three_link_walking(ui)
    s = ui.session
    got: list = []
    ui.roa_result = got.append
    ui.roa_offsets.value = 1
    try:
        for sigma in (0.0, 0.5):
            ui.sigma.value = sigma
            _wait(lambda: ("ground: level" in ui.status.content) == (sigma == 0.0), timeout=60)
            assert ui._start_roa()
            assert s.job.wait(300).status == "done", s.job.outcome.message
        level, rough = got[-2]["message"], got[-1]["message"]
        assert "on level ground:" in level and "rough" not in level
        assert "on level ground, not on the rough ground of the Model tab (terrain sigma 0.5 cm)" in rough
        assert "no cycle to return to" in rough
    finally:
        ui.sigma.value = 0.0
        del ui.roa_result


def test_the_link_to_a_view_carries_the_model_its_gaits_and_its_plant(connected):
    """A link made on the three-link biped (a gait compared, a plant changed) opens that view again."""
    from explorer.app.link import link_path, values_from_path

    app, ui, wire = connected
    _three_link_walking(ui)
    mode = ui.models
    mode.tour(True)
    mode.params.sliders["three-link"]["mT"].value = 12.0
    _wait(lambda: "mT 10 → 12 kg" in ui.status.content, timeout=30)
    values = values_from_path(link_path(ui._values()))
    assert values["model"] == "three-link" and values["mparam.mT"] == 12.0
    assert values["model.gait"].startswith("max-coupling") and values["model.compare"].startswith("min-coupling")
    shared = values_from_path("/" + ui.share.value.split("/", 3)[3])  # the Walk tab's box has them
    assert {k: shared.get(k) for k in values if k.startswith("model")} == {k: v for k, v in values.items()
                                                                          if k.startswith("model")}
    mode.choice.value = "two-link"
    _wait(lambda: mode.model is None, timeout=30)
    mode.params._reset("three-link")
    ui._open_link(values)
    _wait(lambda: mode.other is not None and "mT 10 → 12 kg" in ui.status.content, timeout=60)
    assert (mode.gait.value, mode.compare.value) == (values["model.gait"], values["model.compare"])


def test_a_tab_closed_mid_job_cancels_its_n_dof_job(connected):
    """A page that goes away while its three-link RoA job runs: the job is cancelled, nothing reaches the page."""
    app, _, _ = connected
    before = set(app.clients)
    other = Wire(f"ws://127.0.0.1:{app.port}")
    _wait(lambda: set(app.clients) - before, timeout=60)
    ui = app.clients[next(iter(set(app.clients) - before))]
    _three_link_walking(ui)
    ui.roa_offsets.value = 21
    assert ui._start_roa()
    job = ui.session.job
    other.close()
    _wait(lambda: job.outcome is not None, timeout=60)
    assert job.outcome.status == "cancelled" and ui.session.closed


def test_the_app_roa_takes_the_zero_dynamics_where_they_answer_and_they_agree_with_the_brute_force():
    """The RoA job's one switch (explorer.app.model_workers.model_roa_bounds): the 1-D zero dynamics when the plant
    is the gait's model and the gains the defaults, the brute force on the walker otherwise; on the same offsets
    both give the same d_dtheta boundaries."""
    from explorer.app.model_workers import fast_roa_applies, model_roa_bounds
    from explorer.model_gait import load_model_gait
    from explorer.model_walk import ModelWalkOptions

    gait = load_model_gait("scot-0.70", "three-link")
    assert fast_roa_applies(gait, ModelWalkOptions())
    assert fast_roa_applies(gait, ModelWalkOptions(plant={"mT": gait.parameters["mT"]}))  # no change
    assert not fast_roa_applies(gait, ModelWalkOptions(plant={"mT": 1.2 * gait.parameters["mT"]}))
    assert not fast_roa_applies(gait, ModelWalkOptions(Kp=400.0))
    assert not fast_roa_applies(gait, ModelWalkOptions(torque_limit=50.0))
    d = np.linspace(-0.01, 0.01, 3)
    fast, how = model_roa_bounds(gait, 0.5, d, ModelWalkOptions(), lambda i: None)
    assert how == "fast"
    brute, how_b = model_roa_bounds(gait, 0.5, d, ModelWalkOptions(), lambda i: None, method="brute")
    assert how_b == "brute"
    assert np.allclose(np.array(fast), np.array(brute), rtol=0, atol=1e-3, equal_nan=True)
    assert all(lo < 0 < hi for lo, hi in fast)
    alone, _ = model_roa_bounds(gait, 0.5, [0.0], ModelWalkOptions(), lambda i: None)
    assert np.allclose(alone, fast[1:2], rtol=0, atol=1e-12)
    # any offsets, in any order: the columns of the region at those offsets
    from explorer.analysis.model_region import model_region_of_attraction

    region = model_region_of_attraction(gait, 50.0, range_=0.01, intervals=4)
    odd, _ = model_roa_bounds(gait, 0.5, [0.005, -0.01], ModelWalkOptions(), lambda i: None)
    assert np.allclose(odd, [(region.lower[k], region.upper[k]) for k in (3, 0)], rtol=0, atol=1e-12, equal_nan=True)


def test_the_model_walks_the_terrain_drawn_and_a_fall_says_its_step_and_landing_height(connected):
    """The Model tab's terrain (sigma, seed) under the three-link: the footholds stand at the two-link's seeded
    step heights (their running sum), the ground has one step per foothold with its top there, the status names the
    ground, a fall its step, reason and landing height; the link to the view carries the terrain."""
    from explorer.app.link import link_path, values_from_path
    from explorer.app.models import footholds
    from explorer.simulate import terrain_heights

    app, ui, wire = connected
    _three_link_walking(ui)
    mode = ui.models
    mode.tour(False)  # the SCOT gait alone
    mode.params._reset("three-link")  # on the gait's own model
    ui.steps.value = 8
    ui.seed.value = 3
    ui.sigma.value = 1.0
    _wait(lambda: "ground: rough, step heights from N(0, 1 cm), seed 3" in ui.status.content, timeout=30)
    g = load_model_gait(mode.gait.value, "three-link")  # the gait's own figures beside its walk
    assert (f"its optimised step: {g.figures['speed']:.2f} m/s, SCOT {g.figures['scot']:.4f}, J_coup "
            f"{g.figures['j_coup']:.4f} √kg·m/s") in ui.status.content
    h = terrain_heights(8, 0.01, 3)
    feet = footholds(mode.traj)
    assert not mode.traj.fell and len(feet) == 9  # eight stance feet and the last landing
    assert np.allclose(feet[1:, 1], np.cumsum(h), atol=1e-9)  # each landing h[k] over its stance foot
    boxes = mode.stage._grounds[""]
    assert [b.name for b in boxes[:2]] == ["/model/ground/step0", "/model/ground/step1"] and len(boxes) == 10
    assert np.allclose([b.position[2] + 0.025 for b in boxes[:-1]], feet[:, 1], atol=1e-6)  # the steps' tops
    ui.sigma.value = 2.0  # seed 3: the second landing, 5.1 cm below its stance foot, is too much
    _wait(lambda: mode.traj.fell, timeout=30)
    assert "**three-link scot-0.70: FELL in step 2**: fell backwards" in ui.status.content
    assert "this step's landing point 5.11 cm below its stance foot" in ui.status.content
    values = values_from_path(link_path(ui._values()))
    assert (values["sigma"], values["seed"], values["model"]) == (2.0, 3.0, "three-link")
    mode.choice.value = "two-link"
    _wait(lambda: mode.model is None, timeout=30)
    ui.sigma.value, ui.seed.value = 0.0, 0
    ui._open_link(values)
    _wait(lambda: mode.traj is not None and mode.traj.fell and "seed 3" in ui.status.content, timeout=60)
    ui.sigma.value, ui.seed.value = 0.0, 0
    _wait(lambda: "ground: level" in ui.status.content and not mode.traj.fell, timeout=30)
    assert [b.name for b in mode.stage._grounds[""][:-1]] == ["/model/ground/slab"]


def test_a_new_walk_after_a_fall_does_not_keep_the_falls_notice(connected):
    """A walk fell and the animation stopped at its end (the phase line says where and why); the next walk (here:
    level ground again) starts at t = 0 with its own phase line, not the old walk's fall, though no frame runs."""
    app, ui, wire = connected
    _three_link_walking(ui)
    mode = ui.models
    mode.tour(False)
    mode.params._reset("three-link")
    steps = ui.steps.value
    if not ui.session.clock.playing:
        ui._toggle_play()
    try:
        ui.steps.value, ui.seed.value, ui.sigma.value = 8, 3, 2.0  # falls in step 2 (the test above)
        _wait(lambda: mode.traj.fell, timeout=60)
        _wait(lambda: not ui.session.clock.playing and "**FELL in step 2**" in ui.phase.content, timeout=60)
        ui.sigma.value = 0.0
        _wait(lambda: not mode.traj.fell, timeout=60)
        assert ui.phase.content == "step 1, t = 0.00 s" and not ui.session.clock.playing
    finally:
        ui.sigma.value, ui.seed.value, ui.steps.value = 0.0, 0, steps
        if not ui.session.clock.playing:
            ui._toggle_play()


def test_each_model_is_framed_whole_in_its_lanes():
    """The camera's framing (explorer.app.scene.camera_view): for a biped as tall as the two-link's, the three-link's
    and the five-link's points stand, alone or with a second lane, in a tall or a wide view, the nearest lane's
    biped (feet to top, and its reach ahead and behind) lies inside the field of view, and fills a good part of its
    height (the view of a three-link torso cut at the top, or of a biped a fifth of the view's height, is gone)."""
    import math

    from explorer.app.models import ModelStage
    from explorer.app.scene import DEFAULT_FOV, FRAME_REACH, LANE, camera_view, two_link_height

    tops = [two_link_height(1.0)]
    for model in ("three-link", "five-link"):
        tr = gait_step_trajectory(load_model_gait(builtin_model_gaits(model)[0], model), 1)
        stage = ModelStage.__new__(ModelStage)
        stage.traj, stage.other = tr, None
        tops.append(stage.height())
    assert tops[1] > 1.5 * tops[0]  # the torso stands well above the legs
    for top in tops:
        for lanes in ([0.0], [0.0, LANE]):
            for aspect in (0.6, 1.8):
                look_at, eye = camera_view(top, lanes, DEFAULT_FOV, aspect)
                fwd = (look_at - eye) / np.linalg.norm(look_at - eye)
                right = np.cross(fwd, [0.0, 0.0, 1.0])
                right /= np.linalg.norm(right)
                up = np.cross(right, fwd)
                t = math.tan(DEFAULT_FOV / 2)
                heights = []
                for x in (-FRAME_REACH * top, 0.0, FRAME_REACH * top):
                    for z in (0.0, top):
                        d = np.array([x, min(lanes), z]) - eye
                        depth = float(d @ fwd)
                        assert abs(float(d @ up)) / depth < t and abs(float(d @ right)) / depth < t * aspect
                        heights.append(float(d @ up) / depth)
                assert (max(heights) - min(heights)) / (2 * t) > 0.4  # the biped fills much of the view's height


def test_each_n_dof_models_points_over_its_step_stay_inside_its_framing():
    """The framing of the three-link and the five-link by their own points (explorer.app.scene.camera_view with
    ModelStage.height and ModelStage.span, as ModelMode.aim sets it): every point of each model's step (the torso's
    top, the feet, the knees; placed as the scene follows: hip where the camera looks, stance foot's ground at the
    scene's level), in each lane, lies inside the view at the 3D view's shapes at 1366 x 768 (0.57) and 1920 x 1080
    (0.92) and wider."""
    from explorer.app.models import ModelStage
    from explorer.app.scene import DEFAULT_FOV, LANE, camera_view, project

    for model in ("three-link", "five-link"):
        tr = gait_step_trajectory(load_model_gait(builtin_model_gaits(model)[0], model), 1)
        stage = ModelStage.__new__(ModelStage)
        stage.traj, stage.other = tr, None
        hip, foot = tr.point_names.index("hip"), tr.point_names.index("stance foot")
        P = tr.points - np.stack([tr.points[:, hip, 0], tr.points[:, foot, 1]], axis=1)[:, None, :]
        lo, hi = stage.span()
        assert lo < 0.0 < hi and np.isclose(P[..., 0].min(), lo) and np.isclose(P[..., 0].max(), hi)
        for lanes in ([0.0], [0.0, LANE]):
            pts = np.array([(x, lane, z) for lane in lanes for x, z in P.reshape(-1, 2)])
            for aspect in (0.45, 0.57, 0.92, 1.9):
                look_at, eye = camera_view(stage.height(), lanes, DEFAULT_FOV, aspect, span=stage.span())
                xy = project(pts, look_at, eye, DEFAULT_FOV, aspect)
                assert np.all(np.abs(xy) < 1.0), (model, lanes, aspect, np.abs(xy).max(axis=0))


def test_an_roa_figure_is_shown_only_under_the_model_it_was_estimated_for(connected):
    """A two-link RoA's figure and text leave the page with the two-link biped and come back with it; a three-link
    RoA's figure replaces it and is hidden in turn under the two-link biped."""
    app, ui, wire = connected
    mode = ui.models
    draw = type(ui).roa_result  # the page's own drawing (another test may have replaced the instance's)
    two = {"gait": "scot-0.40", "model": "two-link", "phase": 0.4, "dq2_off": [-0.01, 0.01], "lower": [-0.2, -0.1],
           "upper": [0.1, 0.2], "area": 0.004, "tightest_lower": -0.1, "tightest_upper": 0.1, "message": "two"}
    try:
        if mode.choice.value != "two-link":
            mode.choice.value = "two-link"
            _wait(lambda: mode.model is None, timeout=60)
        draw(ui, two)
        assert ui.roa_plot.visible and ui.roa_text.visible and "RoA of scot-0.40" in ui.roa_plot.title
        _three_link_walking(ui)
        assert not ui.roa_plot.visible and not ui.roa_text.visible  # not this model's region
        three = {**two, "model": "three-link", "gait": "three-link scot-0.70", "x_label": "d_theta (rad)",
                 "y_label": "d_dtheta (rad/s)", "message": "three"}
        draw(ui, three)
        assert ui.roa_plot.visible and "three-link scot-0.70" in ui.roa_plot.title and "three" in ui.roa_text.content
        mode.choice.value = "two-link"
        _wait(lambda: mode.model is None, timeout=60)
        assert not ui.roa_plot.visible and not ui.roa_text.visible
    finally:
        if mode.choice.value != "two-link":
            mode.choice.value = "two-link"
