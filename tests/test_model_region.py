"""The n-DOF fast reduced RoA (hybrid zero dynamics) against the brute force on the compiled walker, and the zero
dynamics against the closed loop: the multiplier is the slowest Floquet multiplier, the cycle is the walker's."""

from __future__ import annotations

import numpy as np
import pytest

from explorer.analysis.model_region import fast_inside, model_region_of_attraction, nominal
from explorer.analysis.model_zero_dynamics import model_zero_dynamics
from explorer.model_cycle import closed_loop_cycle
from explorer.model_gait import load_model_gait
from explorer.model_roa import in_region, roa_setup
from explorer.model_walk import ModelWalkError

# the two methods' boundaries agree within this (rad/s): the brute force bisects to 1e-4, and its normal-force check
# between the walker's accepted steps differentiates the recorded nodes' cubic Hermite interpolant (a few 1e-4 off
# where the normal force binds the upper boundary)
AGREE = 1e-3


@pytest.mark.parametrize(("model", "name", "phase"), [("three-link", "scot-0.70", 50.0),
                                                       ("three-link", "scot-0.70", 100.0),  # on the guard
                                                       ("five-link", "scot-0.50", 0.0)])
def test_fast_region_agrees_with_brute_force(model: str, name: str, phase: float) -> None:
    g = load_model_gait(name, model)
    fast = model_region_of_attraction(g, phase, intervals=1)
    brute = model_region_of_attraction(g, phase, intervals=1, method="brute")
    assert abs(fast.nominal_theta - brute.nominal_theta) < 1e-6
    assert abs(fast.nominal_dtheta - brute.nominal_dtheta) < 1e-5
    assert np.array_equal(np.isnan(fast.lower), np.isnan(brute.lower))  # the same empty columns
    assert np.any(np.isfinite(fast.lower))
    ok = np.isfinite(fast.lower)
    assert np.max(np.abs(fast.lower[ok] - brute.lower[ok])) < AGREE
    assert np.max(np.abs(fast.upper[ok] - brute.upper[ok])) < AGREE


def test_fast_oracle_agrees_with_the_walker_on_scattered_starts() -> None:
    g = load_model_gait("scot-0.70", "three-link")
    zd = model_zero_dynamics(g)
    s = roa_setup(g, 0.2)
    th, dth = nominal(zd, 20.0)
    assert abs(th - s.theta) < 1e-6 and abs(dth - s.dtheta) < 1e-5
    for d_theta, d_dtheta in [(0.0, 0.0), (0.008, -0.3), (-0.006, 0.9), (0.004, 2.5), (0.0, -0.8)]:
        assert fast_inside(zd, th + d_theta, dth + d_dtheta) == in_region(s, d_theta, d_dtheta), (d_theta, d_dtheta)


@pytest.mark.parametrize(("model", "name"), [("three-link", "scot-0.70"), ("three-link", "min-coupling-0.70"),
                                             ("five-link", "scot-0.50")])
def test_zero_dynamics_multiplier_is_the_slowest_floquet_multiplier(model: str, name: str) -> None:
    g = load_model_gait(name, model)
    zd = model_zero_dynamics(g)
    c = closed_loop_cycle(g)
    # the closed-form multiplier of the restricted map against the central-difference Jacobian of the full map
    assert abs(zd.lam - c.cycle.spectral_radius) < 2e-3
    # the restricted map's fixed point is the walker's cycle, and its period the closed-loop step period
    x = zd.state(zd.theta_plus, np.sqrt(2.0 * zd.zeta_star) / zd.at(zd.theta_plus).I[0])
    assert np.max(np.abs(x - c.cycle.x_star)) < 1e-5
    assert abs(zd.cycle_time()[1][-1] - c.figures["step_period"]) < 1e-5


def test_region_result_and_bad_input() -> None:
    g = load_model_gait("scot-0.70", "three-link")
    zd = model_zero_dynamics(g)
    r = model_region_of_attraction(g, 0.0, zd=zd)
    assert r.dtheta_offsets.shape == (101,) and np.all(np.isfinite(r.lower)) and np.all(r.lower < 0) and np.all(r.upper > 0)
    assert r.tightest_bound == r.tightest_lower < 0  # deceleration binds just after impact
    assert r.area > 0 and r.to_json()["nominal"]["dtheta"] == pytest.approx(0.8752, abs=1e-4)
    with pytest.raises(ValueError, match="percentage"):
        model_region_of_attraction(g, 120.0)
    with pytest.raises(ValueError, match="method"):
        model_region_of_attraction(g, 0.0, method="slow")
    with pytest.raises(ModelWalkError, match="tables are of"):
        model_region_of_attraction(load_model_gait("min-coupling-0.70", "three-link"), 0.0, zd=zd)


def test_the_brute_force_normal_force_check_skips_the_heel_strikes_zero_length_interval() -> None:
    """A five-link start at 40 % that walks (the zero dynamics say inside, and so does every start 0.02 rad/s
    either side): its recorded heel strike has two nodes 1e-17 s apart (the event and its projection onto the
    guard), where the Hermite derivative is no velocity; interpolated, its normal force came out at -76 N and a
    hole opened in the brute-force region (upper boundary 2.13 against 2.52 rad/s)."""
    g = load_model_gait("scot-0.50", "five-link")
    setup = roa_setup(g, 0.40)
    assert in_region(setup, 0.0, 2.14) and in_region(setup, 0.0, 2.2)
    assert fast_inside(model_zero_dynamics(g), setup.theta, setup.dtheta + 2.14)
