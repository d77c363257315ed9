"""The reduced region of attraction of an n-DOF gait by brute force on the compiled walker, at a few offsets."""

from __future__ import annotations

import numpy as np
import pytest

from explorer.model_gait import load_model_gait
from explorer.model_reference import ReferenceController
from explorer.model_roa import RoaSetup, dtheta_bounds, in_region, manifold_state, roa_setup
from explorer.model_walk import ModelWalkError


@pytest.fixture(scope="module")
def mid() -> RoaSetup:
    return roa_setup(load_model_gait("scot-0.70", "three-link"), 0.5)


def test_starts_are_on_the_zero_dynamics_manifold(mid: RoaSetup) -> None:
    pr = mid.problem
    x = manifold_state(pr, mid.theta + 0.01, mid.dtheta - 0.1)
    y, dy, *_ = ReferenceController(pr).outputs(x[:3], x[3:])
    assert np.max(np.abs(y)) < 1e-12 and np.max(np.abs(dy)) < 1e-12
    assert abs(pr.cvec @ x[:3] - (mid.theta + 0.01)) < 1e-12 and abs(pr.cvec @ x[3:] - (mid.dtheta - 0.1)) < 1e-12
    assert 0.0 < mid.dtheta and -0.2 < mid.theta < 0.2  # mid-step: the stance leg near the vertical, moving on


def test_region_at_a_few_offsets(mid: RoaSetup) -> None:
    assert in_region(mid, 0.0, 0.0)  # the cycle itself
    assert in_region(mid, 0.005, 0.1) and in_region(mid, -0.005, -0.1)
    assert not in_region(mid, 0.0, -mid.dtheta)  # no phase rate: it cannot go on
    assert not in_region(mid, 0.0, 5.0)  # far too fast


def test_dtheta_bounds_bracket_the_cycle_and_are_boundaries() -> None:
    s = roa_setup(load_model_gait("scot-0.70", "three-link"), 0.0)
    lo, hi = dtheta_bounds(s, 0.0, resolution=1e-3)
    assert -s.dtheta < lo < 0.0 < hi
    assert in_region(s, 0.0, lo) and not in_region(s, 0.0, lo - 2e-3)
    assert in_region(s, 0.0, hi) and not in_region(s, 0.0, hi + 2e-3)
    with pytest.raises(ModelWalkError, match="fraction of the step"):
        roa_setup(load_model_gait("scot-0.70", "three-link"), 1.5)
