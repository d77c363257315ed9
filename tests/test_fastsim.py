"""The compiled step agrees with the solve_ivp reference, passive and under HZD control."""

from __future__ import annotations

import numpy as np
import pytest
from utils import assert_close

from explorer.fastsim import fast_step
from explorer.hybrid import reference_step
from explorer.hzd import HZDController, impact_invariant_constraint
from explorer.model import load_model
from explorer.passive import passive_limit_cycle

GOSWAMI = {"m": 5.0, "I": 0.0}
SLOPE = np.deg2rad(3.0)


@pytest.fixture(scope="module")
def passive():
    g = passive_limit_cycle(SLOPE, params=GOSWAMI)
    assert g.ok
    return g


def test_passive_fixed_point_reproduced_by_the_compiled_step(passive):
    p = load_model("two-link").parameters({**GOSWAMI, "gamma": SLOPE})
    r = fast_step(p, passive.fixed_point, rtol=1e-10, atol=1e-12)
    assert r.ok, r.reason
    assert_close(r.x_plus, passive.fixed_point, atol=1e-7, rtol=0, what="fixed point")
    assert_close(r.duration, passive.step_period, atol=1e-8, rtol=0, what="step period")


def test_closed_loop_step_agrees_with_the_reference():
    model = load_model("two-link")
    p = model.parameters()
    vc = impact_invariant_constraint(model, p, np.array([0.4, 0.2]), slope_end=0.5, interior=[-0.2, 0.1, 0.3])
    q1d, s, _ = vc.evaluate(vc.q2_start)
    x0 = np.array([q1d + 0.01, vc.q2_start, s * 1.4, 1.4])
    ref = reference_step(model, p, x0, controller=HZDController(model, p, vc))
    fast = fast_step(p, x0, constraint=vc, rtol=1e-11, atol=1e-13)
    assert ref.ok and fast.ok
    assert_close(fast.x_minus, ref.x_minus, atol=1e-7, rtol=0, what="pre-impact state")
    assert_close(fast.x_plus, ref.impact.x_plus, atol=1e-7, rtol=0, what="post-impact state")
    assert_close(fast.duration, ref.duration, atol=1e-8, rtol=0, what="step duration")


def test_falls_are_reported():
    p = load_model("two-link").parameters({**GOSWAMI, "gamma": SLOPE})
    r = fast_step(p, np.array([-0.5421, -0.2187, 0.7146, 0.2]))
    assert not r.ok and "fell backwards" in r.reason
