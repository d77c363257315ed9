"""Passive walking: the reference hybrid simulation and the limit cycle by Newton's method."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from utils import assert_close

from explorer.hybrid import guard, reference_step
from explorer.model import ModelError, load_model
from explorer.passive import passive_limit_cycle, poincare_map

GOSWAMI = {"m": 5.0, "I": 0.0}  # the compass gait of Goswami, Thuilot and Espiau (1998): a = b = 0.5 m
SLOPE = np.deg2rad(3.0)


@pytest.fixture(scope="module")
def gait():
    g = passive_limit_cycle(SLOPE, params=GOSWAMI)
    assert g.ok, g.message
    return g


def test_reproduces_the_published_compass_gait(gait):
    """Goswami et al. (1998), 3 degrees: stance 0.2187 rad behind the vertical, swing leg 0.3234 rad,
    rates 1.0918 and 0.3772 rad/s (4-digit published values)."""
    q1, q2, dq1, dq2 = gait.fixed_point
    assert_close([-q2, q2 - q1, dq2, dq2 - dq1], [0.2187, 0.3234, 1.0918, 0.3772], atol=1e-3, rtol=0,
                 what="published fixed point")
    assert np.max(np.abs(gait.floquet_multipliers)) < 1.0


def test_fixed_point_is_periodic_and_multipliers_do_not_depend_on_the_difference_step(gait):
    model = load_model("two-link")
    p = model.parameters({**GOSWAMI, "gamma": SLOPE})
    x1 = poincare_map(model, p, gait.fixed_point)[0]
    assert_close(x1, gait.fixed_point, atol=1e-9, rtol=0, what="P(x*) = x*")
    other = passive_limit_cycle(SLOPE, params=GOSWAMI, fd_step=1e-5)
    a = np.sort(np.abs(gait.floquet_multipliers))
    b = np.sort(np.abs(other.floquet_multipliers))
    assert_close(a, b, atol=1e-4, rtol=0, what="Floquet multipliers")
    assert np.min(a) < 1e-4, "the off-section multiplier is near zero"


def test_energy_lost_at_impact_equals_the_potential_energy_released_per_step(gait):
    model = load_model("two-link")
    mod = model.module
    p = model.parameters({**GOSWAMI, "gamma": SLOPE})
    r = reference_step(model, p, gait.fixed_point)
    n = 2

    def energy(x):
        T, V = mod.energy(x[:n], x[n:], p)
        return T[0] + V[0], T[0]

    e_start, _ = energy(gait.fixed_point)
    e_pre, t_pre = energy(r.x_minus)
    assert abs(e_pre - e_start) < 1e-8, "no input: energy is conserved in single support"
    _, t_post = energy(r.impact.x_plus)
    total_mass = 10.0 + 2 * 5.0
    released = total_mass * 9.81 * gait.step_length * np.sin(SLOPE)
    assert_close(t_pre - t_post, released, rtol=1e-7, atol=1e-9, what="impact loss = M g D sin(gamma)")
    h, dh, x_sw = guard(model, p, r.x_minus)
    assert abs(h) < 1e-9 and dh < 0 and x_sw > 0


def test_a_bad_start_falls_with_its_reason():
    model = load_model("two-link")
    p = model.parameters({**GOSWAMI, "gamma": SLOPE})
    r = reference_step(model, p, np.array([-0.5421, -0.2187, 0.7146, 0.2]))
    assert not r.ok and "fell backwards" in r.reason
    with pytest.raises(ModelError, match="failed"):
        poincare_map(model, p, np.array([-0.5421, -0.2187, 0.7146, 0.2]))


def test_passive_cli_json_and_bad_slope():
    proc = subprocess.run([sys.executable, "-m", "explorer", "passive", "--slope", str(SLOPE), "--param", "m=5",
                           "--param", "I=0", "--json"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["ok"] and len(out["fixed_point"]) == 4 and len(out["floquet_multipliers"]) == 4
    assert 0.5 < out["step_length"] < 0.6 and 0.7 < out["step_period"] < 0.8
    bad = subprocess.run([sys.executable, "-m", "explorer", "passive", "--slope", "-0.1", "--json"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "downhill" in bad.stderr
