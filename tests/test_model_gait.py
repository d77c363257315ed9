"""The n-DOF gait file (explorer.model_gait): round trip, and malformed files refused with a clear message."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from explorer.model import load_model
from explorer.model_gait import FORMAT, GaitError, ModelGait, load_model_gait, model_gait_from_json, save_model_gait


def _gait(model: str = "three-link", K: int = 7) -> ModelGait:
    nm = load_model(model)
    n, m = nm.n, nm.m
    rng = np.random.default_rng(1)
    t = np.linspace(0.0, 0.6, K)
    phase = (0.0, 1.0, 0.0) if n == 3 else (0.5, 0.0, 0.0, 0.0, 1.0)
    return ModelGait("test", model, dict(zip(nm.parameter_names, map(float, nm.parameters()))),
                     {"name": "scot"}, {"preset": "spec"}, {"success": True, "status": "Solve_Succeeded"},
                     t, rng.normal(size=(K, n)) * 0.2, rng.normal(size=(K, n)), rng.normal(size=(K, m)),
                     phase, -0.2, 0.2, rng.normal(size=(m, 6)) * 0.1, fit_error=1e-9,
                     figures={"speed": 0.5, "step_length": 0.3, "step_period": 0.6, "scot": 0.1, "j_coup": 0.0,
                      "torque2": 1.0, "peak_torque": 2.0})


@pytest.mark.parametrize("model", ["three-link", "five-link"])
def test_round_trip(tmp_path: Path, model: str) -> None:
    g = _gait(model)
    path = tmp_path / "g.json"
    save_model_gait(g, path)
    back = load_model_gait(path)
    assert back.model == model and back.n == g.n and back.m == g.m
    for key in ("t", "q", "dq", "u", "alpha"):
        np.testing.assert_array_equal(getattr(back, key), getattr(g, key))
    np.testing.assert_array_equal(back.x_plus, np.concatenate([g.q[0], g.dq[0]]))
    np.testing.assert_array_equal(back.x_minus, np.concatenate([g.q[-1], g.dq[-1]]))
    assert back.phase == g.phase and back.figures == g.figures
    assert json.loads(path.read_text())["format"] == FORMAT


def _broken(edit) -> dict:  # type: ignore[no-untyped-def]
    data = _gait().to_json()
    edit(data)
    return data


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.update(format="coupling-explorer-gait"), "not an n-DOF model gait file"),
    (lambda d: d.update(model="two-link"), "has no model gait format"),
    (lambda d: d["solver"].update(success=False), "a failed solve is not a gait"),
    (lambda d: d["trajectory"]["q"][2].pop(), r"trajectory.q\[2\]: expected a list of 3 numbers"),
    (lambda d: d["trajectory"]["u"].pop(), "trajectory.u: 6 rows"),
    (lambda d: d["trajectory"]["t"].reverse(), "starts at"),
    (lambda d: d["virtual_constraints"].update(phase=[0, 1]), "phase: 2 coefficients, expected 3"),
    (lambda d: d["virtual_constraints"]["alpha"].pop(), "alpha: 1 rows, expected 2"),
    (lambda d: d["virtual_constraints"].update(theta_end=-0.2), "the phase must advance"),
    (lambda d: d["figures"].pop("scot"), "missing 'scot'"),
    (lambda d: d["figures"].update(step_period=1.0), "but the trajectory lasts"),
    (lambda d: d["parameters"].pop("mT"), "missing mT"),
    (lambda d: d["trajectory"]["dq"][0].__setitem__(0, "x"), "expected a finite number"),
])
def test_malformed_refused(edit, message: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(GaitError, match=message):
        model_gait_from_json(_broken(edit))


def test_failed_solve_not_saved(tmp_path: Path) -> None:
    g = _gait()
    bad = ModelGait(**{**g.__dict__, "solver": {"success": False}})
    with pytest.raises(GaitError, match="not saved"):
        save_model_gait(bad, tmp_path / "bad.json")
    assert not (tmp_path / "bad.json").exists()


def test_missing_file_message() -> None:
    with pytest.raises(GaitError, match="no gait file"):
        load_model_gait("no-such-gait.json")


@pytest.mark.parametrize("name", ["scot-0.70", "min-coupling-0.70"])
def test_gait_figures_work_on_the_actuated_velocities_of_a_model_whose_inputs_are_not_its_first_coordinates(name):
    """The three-link biped's inputs act on q1 and q3 (B's rows 0 and 2). The step figures recomputed from the
    stored samples by the trapezoidal rule (explorer.gait.gait_figures) agree with the optimiser's own figures;
    reading the power from dq1 and dq2, the first m velocities, gives a SCOT 40 % or more too low."""
    from explorer.gait import gait_figures
    g = load_model_gait(name, "three-link")
    model = load_model("three-link")
    p = model.parameters(g.parameters)
    B = model.module.input_matrix(g.q[0], p)
    assert np.allclose(B[1], 0.0) and not np.allclose(B[2], 0.0)  # q2 is the unactuated coordinate, q3 is not
    fig = gait_figures(model, p, g.t, np.hstack([g.q, g.dq]), g.u)
    # 91 samples: the trapezoid against the collocation quadrature differs by about 0.5 %
    assert fig["scot"] == pytest.approx(g.figures["scot"], rel=0.01)
    assert fig["torque2"] == pytest.approx(g.figures["torque2"], rel=0.01)
    assert fig["step_length"] == pytest.approx(g.figures["step_length"], rel=1e-9)
