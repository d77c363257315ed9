"""HZD controller: the output dynamics are exactly ddy + Kd dy + Kp y = 0, and the constraint is
invariant under the impact it was built for."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from utils import assert_close

from explorer.hybrid import flow
from explorer.hzd import Bezier, HZDController, VirtualConstraint, impact_invariant_constraint
from explorer.model import ModelError, load_model


@pytest.fixture(scope="module")
def setup():
    model = load_model("two-link")
    p = model.parameters()
    vc = impact_invariant_constraint(model, p, np.array([0.4, 0.2]), slope_end=0.5, interior=[-0.2, 0.1, 0.3])
    return model, p, vc


def _run(model, p, ctl, x0, t_end=0.25):
    sol = solve_ivp(lambda t, x: flow(model, p, x, ctl(t, x)), (0, t_end), x0, method="DOP853", rtol=1e-11,
                    atol=1e-12, dense_output=True)
    assert sol.success
    return sol


def test_bezier_end_conditions_and_linear_extension():
    b = Bezier((0.0, 1.0, -1.0, 2.0))
    assert_close(b(0.0)[0], 0.0, what="b(0)")
    assert_close(b(1.0)[0], 2.0, what="b(1)")
    assert_close(b(0.0)[1], 3 * (1.0 - 0.0), what="b'(0) = M (a1 - a0)")
    assert_close(b(1.0)[1], 3 * (2.0 - -1.0), what="b'(1) = M (aM - aM-1)")
    v, d, dd = b(1.5)
    assert_close([v, d, dd], [2.0 + 9.0 * 0.5, 9.0, 0.0], what="C1 linear extension")
    h = 1e-6
    assert_close(b(0.3)[1], (b(0.3 + h)[0] - b(0.3 - h)[0]) / (2 * h), rtol=1e-7, what="derivative")
    assert_close(b(0.3)[2], (b(0.3 + h)[1] - b(0.3 - h)[1]) / (2 * h), rtol=1e-6, what="second derivative")


def test_output_stays_zero_from_an_on_manifold_start(setup):
    model, p, vc = setup
    ctl = HZDController(model, p, vc)
    q1d, s, _ = vc.evaluate(vc.q2_start)
    x0 = np.array([q1d, vc.q2_start, s * 1.2, 1.2])
    sol = _run(model, p, ctl, x0)
    ys = np.array([vc.output(sol.sol(t)) for t in np.linspace(0, 0.25, 26)])
    assert np.max(np.abs(ys)) < 1e-8


def test_output_decays_at_the_rate_the_gains_imply(setup):
    model, p, vc = setup
    Kp, Kd = 500.0, 10.0
    ctl = HZDController(model, p, vc, Kp=Kp, Kd=Kd)
    q1d, s, _ = vc.evaluate(vc.q2_start)
    y0, dy0 = 0.02, -0.1
    x0 = np.array([q1d + y0, vc.q2_start, s * 1.2 + dy0, 1.2])
    sol = _run(model, p, ctl, x0, t_end=0.2)
    # y'' + Kd y' + Kp y = 0: underdamped with w = sqrt(Kp - Kd^2/4), decay Kd/2
    w = np.sqrt(Kp - Kd**2 / 4)
    for t in np.linspace(0.0, 0.2, 11):
        y_exact = np.exp(-Kd / 2 * t) * (y0 * np.cos(w * t) + (dy0 + Kd / 2 * y0) / w * np.sin(w * t))
        assert_close(vc.output(sol.sol(t))[0], y_exact, atol=1e-7, rtol=0, what=f"y({t:.2f})")


def test_the_constraint_is_invariant_under_the_nominal_impact(setup):
    model, p, vc = setup
    mod = model.module
    for dq2 in (0.7, 1.3):
        q1d, s, _ = vc.evaluate(vc.q2_end)
        q_plus, dq_plus, _, _ = mod.impact_map(np.array([q1d, vc.q2_end]), np.array([s * dq2, dq2]), p)
        y, dy = vc.output(np.concatenate([q_plus, dq_plus]))
        assert abs(y) < 1e-12 and abs(dy) < 1e-12
    # and a constraint without the impact conditions is not invariant (the check can fail)
    wrong = VirtualConstraint(Bezier(tuple(vc.bezier.alpha[:1]) + (0.0,) + tuple(vc.bezier.alpha[2:])),
                              vc.q2_start, vc.q2_end)
    q1d, s, _ = wrong.evaluate(wrong.q2_end)
    q_plus, dq_plus, _, _ = mod.impact_map(np.array([q1d, wrong.q2_end]), np.array([s, 1.0]), p)
    assert abs(wrong.output(np.concatenate([q_plus, dq_plus]))[1]) > 1e-3


def test_torque_limit_saturates(setup):
    model, p, vc = setup
    ctl = HZDController(model, p, vc, torque_limit=2.0)
    q1d, s, _ = vc.evaluate(vc.q2_start)
    u = ctl(0.0, np.array([q1d + 0.3, vc.q2_start, s, 1.0]))
    assert abs(u[0]) == pytest.approx(2.0)


def test_a_degenerate_phase_is_refused():
    with pytest.raises(ModelError, match="q2_end > q2_start"):
        VirtualConstraint(Bezier((0.0, 1.0)), 0.2, 0.2)
