"""The walk's settings shared by the two walkers: one check of the gains, the torque limit and the tolerances, each
walker raising its own error with the same message; each walker's own default tolerances."""

from __future__ import annotations

import dataclasses

import pytest

from explorer.gait import load_gait
from explorer.model_gait import load_model_gait
from explorer.model_walk import ModelWalkError, ModelWalkOptions, ModelWalkProblem
from explorer.problem import SimulationError, WalkerProblem, WalkOptions

BAD = [
    ({"Kp": -1.0}, "Kp must be a finite number >= 0, got -1.0"),
    ({"Kd": float("nan")}, "Kd must be a finite number >= 0, got nan"),
    ({"Kp": "500"}, "Kp must be a finite number >= 0, got '500'"),
    ({"torque_limit": 0.0}, r"torque_limit must be a positive number of N m \(or None for no limit\), got 0.0"),
    ({"rtol": 0.0}, r"rtol must be in \(0, 1\), got 0.0"),
    ({"atol": 1.0}, r"atol must be in \(0, 1\), got 1.0"),
]


@pytest.mark.parametrize(("bad", "message"), BAD)
def test_both_walkers_refuse_the_same_settings_alike(bad: dict[str, object], message: str) -> None:
    with pytest.raises(SimulationError, match=f"^{message}$"):
        WalkerProblem.build(load_gait("scot-0.40"), WalkOptions(**bad))  # type: ignore[arg-type]
    with pytest.raises(ModelWalkError, match=f"^{message}$"):
        ModelWalkProblem.build(load_model_gait("scot-0.70", "three-link"), ModelWalkOptions(**bad))  # type: ignore[arg-type]


def test_a_gait_without_a_period_is_refused_by_both() -> None:
    two = load_gait("scot-0.40")
    with pytest.raises(SimulationError, match="no positive step_period figure"):
        WalkerProblem.build(dataclasses.replace(two, figures={**two.figures, "step_period": 0.0}))
    three = load_model_gait("scot-0.70", "three-link")
    with pytest.raises(ModelWalkError, match="no positive step_period figure"):
        ModelWalkProblem.build(dataclasses.replace(three, figures={"speed": 0.7}))


def test_each_walker_keeps_its_defaults() -> None:
    two, n_dof = WalkOptions(), ModelWalkOptions()
    assert (two.rtol, two.atol) == (1e-10, 1e-12)
    assert (n_dof.rtol, n_dof.atol, n_dof.control) == (1e-8, 1e-10, True)
    assert (two.Kp, two.Kd, two.torque_limit) == (n_dof.Kp, n_dof.Kd, n_dof.torque_limit) == (500.0, 10.0, None)
    assert not isinstance(n_dof, WalkOptions)  # the two-link walker refuses the n-DOF record (resolve_problem)
    assert WalkerProblem.build(load_gait("scot-0.40")).t_max == pytest.approx(3.0 * load_gait("scot-0.40")
                                                                              .figures["step_period"])
