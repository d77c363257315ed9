"""The built-in three-link and five-link gaits walked to their closed-loop limit cycles: the fixed point is the
optimiser's post-impact state, and the closed loop's SCOT and J_coup are the gait file's figures."""

from __future__ import annotations

import json

import numpy as np
import pytest

from explorer.model_cycle import closed_loop_cycle, coupling_rate, step_figures
from explorer.model_gait import builtin_model_gaits, load_model_gait
from explorer.model_walk import ModelWalkError, ModelWalkProblem, walk

# the five-link max-coupling gait does not walk in closed loop (its normal force goes negative in step 1,
# docs/methods.md): not listed; its min-coupling gait is, with its own tolerances below
CYCLING = [("three-link", name) for name in builtin_model_gaits("three-link")] + [("five-link", "scot-0.50")]


@pytest.mark.parametrize(("model", "name"), CYCLING)
def test_builtin_gait_walks_to_its_limit_cycle_with_its_figures(model: str, name: str) -> None:
    g = load_model_gait(name, model)
    c = closed_loop_cycle(g)
    assert c.offset < 1e-3  # the optimiser's periodic orbit, to its collocation tolerances
    assert c.cycle.multipliers.shape == (2 * g.n,) and np.all(np.isfinite(c.cycle.multipliers))
    assert c.cycle.stable  # spectral radii 0.58 to 0.87 (docs/methods.md)
    for figure in ("scot", "step_period", "step_length"):
        assert c.relative_error(g.figures, figure) < 0.01, (figure, c.figures[figure], g.figures[figure])
    # the signed coupling against the scale of its integrand (the five-link SCOT gait's J_coup is -3.9e-4 of 0.076)
    assert abs(c.figures["j_coup"] - g.figures["j_coup"]) < 0.01 * g.figures["j_coup_abs"]


def test_five_link_min_coupling_walks_to_a_stable_cycle_near_its_orbit() -> None:
    """Solved with the unactuated dynamics bounded between the points (dynamics-between) and the phase-coordinate
    rows: its cycle is 2.2e-3 from the file's post-impact state and its SCOT 1.3 % from the file's (the
    dynamics-between bound is active along the step)."""
    g = load_model_gait("min-coupling-0.50", "five-link")
    c = closed_loop_cycle(g)
    assert c.offset < 3e-3 and c.cycle.stable
    for figure, tol in (("scot", 0.02), ("j_coup", 0.01), ("step_period", 0.01), ("step_length", 0.01)):
        assert c.relative_error(g.figures, figure) < tol, (figure, c.figures[figure], g.figures[figure])


def test_three_link_builtin_gaits_are_all_listed() -> None:
    assert {"scot-0.70", "min-coupling-0.70", "max-coupling-0.70"} <= set(builtin_model_gaits("three-link"))


def test_j_coup_of_the_walk_against_the_gait_file_trajectory() -> None:
    """Two paths: the coupling integrated on the walk's nodes, and on the optimiser's own nodes (trapezoid)."""
    g = load_model_gait("scot-0.70", "three-link")
    pr = ModelWalkProblem.build(g)
    w = walk(g, 1, problem=pr, record=True)
    f = step_figures(pr, w, 0)
    c = np.array([coupling_rate("three-link", q, dq, g.p) for q, dq in zip(g.q, g.dq, strict=True)])
    assert abs(f["j_coup"] - float(np.trapezoid(c, g.t))) < 2e-3 * abs(f["j_coup"])
    with pytest.raises(ModelWalkError, match="record=True"):
        step_figures(pr, walk(g, 1, problem=pr), 0)
    with pytest.raises(ModelWalkError, match="not completed"):
        step_figures(pr, w, 1)


def test_cli_simulates_a_builtin_gait_by_name(capsys: pytest.CaptureFixture[str]) -> None:
    from explorer.cli import main

    assert main(["simulate", "--model", "three-link", "--gait", "min-coupling-0.70", "--steps", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["steps_completed"] == 3 and not out["fell"]  # strikes at theta_end: the phase boundary's heel strike
    assert abs(out["mean_step_velocity"] - 0.7) < 1e-3
    assert main(["simulate", "--model", "three-link", "--gait", "no-such-gait", "--steps", "1"]) == 2
    assert "built-in" in capsys.readouterr().err


# the five-link max-coupling gait's swing foot grazes the ground at an interior point of the optimised step (0 m at
# 59 % of it): the closed loop touches down there, at 0.71 s of the 1.20 s step (docs/methods.md)
_FIVE_LINK_WALKING = [n for n in builtin_model_gaits("five-link") if not n.startswith("max-coupling")]


@pytest.mark.parametrize("name", _FIVE_LINK_WALKING)
def test_five_link_shipped_gaits_walk_in_closed_loop(name: str) -> None:
    """The shipped five-link gaits that walk do 10 closed-loop steps from their own post-impact state at their
    speed."""
    g = load_model_gait(name, "five-link")
    w = walk(g, 10)
    assert w.ok and w.steps_completed == 10, w.reason
    speed = w.records[:, 1] / w.records[:, 0]
    assert np.all(np.abs(speed - g.figures["speed"]) < 0.05 * g.figures["speed"]), speed


def test_five_link_max_coupling_touches_down_early() -> None:
    """What the max-coupling gait does instead (so a fix of it fails this test and updates the docs): an impact
    at about 0.71 s of the first step, with the trailing foot's velocity or the impulse of the wrong sign."""
    from explorer.kernel import status as ks

    g = load_model_gait("max-coupling-0.50", "five-link")
    w = walk(g, 1)
    assert w.status == ks.INVALID_IMPACT and w.steps_completed == 0, w.reason
    assert 0.5 < w.t_fail < 0.9 * g.figures["step_period"], w.t_fail
