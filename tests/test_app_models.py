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

from test_app_wire import Wire, _free_port, _wait  # noqa: E402  (tests/ is on sys.path: rootdir conftest)


@pytest.fixture(scope="module")
def connected():
    from explorer.app.server import ExplorerServer

    app = ExplorerServer("127.0.0.1", _free_port(), gait="passive-0.05")
    wire = Wire(f"ws://127.0.0.1:{app.port}")
    deadline = time.time() + 60
    while not app.clients and time.time() < deadline:
        time.sleep(0.05)
    assert app.clients, "the server did not take the connection"
    yield app, next(iter(app.clients.values())), wire
    wire.close()
    app.stop()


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
    assert len(data) == 1 + 2 + 1 + 1  # t, one per term, the sum, the cursor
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
    _choose(wire, mode.choice, "two-link")
    _wait(lambda: mode.model is None, timeout=30)
    assert ui.gait.visible and not mode.gait.visible and all(h.visible for h in ui.plots._handles.values())
    assert ui.scene.world.visible and not mode.stage.frame.visible
