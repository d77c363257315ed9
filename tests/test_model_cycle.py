"""The built-in three-link and five-link gaits walked to their closed-loop limit cycles: the fixed point is the
optimiser's post-impact state, and the closed loop's SCOT and J_coup are the gait file's figures."""

from __future__ import annotations

import json

import numpy as np
import pytest

from explorer.model_cycle import closed_loop_cycle, coupling_rate, step_figures
from explorer.model_gait import builtin_model_gaits, load_model_gait
from explorer.model_walk import ModelWalkError, ModelWalkProblem, walk

# the five-link min-coupling gait has its own tolerances below
CYCLING = [("three-link", name) for name in builtin_model_gaits("three-link")] + \
    [("five-link", "scot-0.50"), ("five-link", "max-coupling-0.50")]


@pytest.mark.parametrize(("model", "name"), CYCLING)
def test_builtin_gait_walks_to_its_limit_cycle_with_its_figures(model: str, name: str) -> None:
    g = load_model_gait(name, model)
    c = closed_loop_cycle(g)
    assert c.offset < 1e-3  # the optimiser's periodic orbit, to its collocation tolerances
    assert c.cycle.multipliers.shape == (2 * g.n,) and np.all(np.isfinite(c.cycle.multipliers))
    assert c.cycle.stable  # spectral radii 0.35 to 0.87 (docs/methods.md)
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


@pytest.mark.parametrize("name", builtin_model_gaits("five-link"))
def test_five_link_shipped_gaits_walk_in_closed_loop(name: str) -> None:
    """The shipped five-link gaits (all three walk) do 10 closed-loop steps from their own post-impact state at
    their speed."""
    g = load_model_gait(name, "five-link")
    w = walk(g, 10)
    assert w.ok and w.steps_completed == 10, w.reason
    speed = w.records[:, 1] / w.records[:, 0]
    assert np.all(np.abs(speed - g.figures["speed"]) < 0.05 * g.figures["speed"]), speed


def test_five_link_max_coupling_walks_to_its_cycle_and_clears_the_ground_ahead() -> None:
    """The max-coupling gait solved with the swing foot at least 0.03 m above the ground from mid-step to the last
    10 % of the step (mid-step-clearance) walks to a stable cycle: offset 3.1e-5, largest multiplier 0.348, J_coup
    0.210 (docs/methods.md). Its swing foot keeps that clearance at the gait's nodes in the window, and the
    figures are the regeneration's (python -m explorer.builtin_models --model five-link)."""
    from explorer.optimize.ndof_constraints import times
    from explorer.optimize.ndof_models import model_spec

    g = load_model_gait("max-coupling-0.50", "five-link")
    c = closed_loop_cycle(g)
    assert c.offset < 1e-4 and c.cycle.stable
    assert float(np.max(np.abs(c.cycle.multipliers))) == pytest.approx(0.348, abs=5e-3)
    assert g.figures["j_coup"] == pytest.approx(0.210, abs=2e-3) and g.figures["scot"] == pytest.approx(0.259, abs=2e-3)
    s = np.asarray(times())
    h = np.array([model_spec("five-link").numpy.swing_foot(q, dq, g.p)[0][1] for q, dq in zip(g.q, g.dq, strict=True)])
    assert h[(s >= 0.5) & (s <= 0.9)].min() > 0.03 - 1e-6


def test_a_five_link_gait_whose_swing_foot_grazes_ahead_touches_down_early() -> None:
    """The max-coupling gait solved before that clearance (kept as a test fixture) grazes the ground ahead of the
    stance foot at 59 % of its step: the closed loop touches down there, at about 0.71 s of the 1.20 s step, an
    impact off the guard (the trailing foot's velocity or the impulse of the wrong sign)."""
    from pathlib import Path

    from explorer.kernel import status as ks

    g = load_model_gait(Path(__file__).parent / "fixtures" / "five-link-max-coupling-0.50-early-touchdown.json")
    w = walk(g, 1)
    assert w.status == ks.INVALID_IMPACT and w.steps_completed == 0, w.reason
    assert 0.5 < w.t_fail < 0.9 * g.figures["step_period"], w.t_fail
