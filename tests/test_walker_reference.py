"""The compiled walker (explorer.walker) against the solve_ivp reference (explorer.hybrid), passive and under
HZD control, one step at a time (these checks were the superseded Dormand-Prince 5(4) step's)."""

from __future__ import annotations

import numpy as np
import pytest
from utils import assert_close

from explorer.generated.two_link_walker import NX, REC_DURATION, REC_WORK, REC_X_MINUS, REC_X_PLUS
from explorer.hybrid import AHEAD_MARGIN, reference_step
from explorer.hzd import HZDController, impact_invariant_constraint
from explorer.model import load_model
from explorer.passive import passive_limit_cycle
from explorer.simulate import controller_settings
from explorer.walker import FELL_BACK, NO_IMPACT, NODE_COLUMNS, REC_COLUMNS, STATUS, KernelProblem, walk_kernel

GOSWAMI = {"m": 5.0, "I": 0.0}
SLOPE = np.deg2rad(3.0)


OFF = controller_settings(0.0, 0.0, 0.0, 0.0, on=False)


def _one_step(p, x0, ctl, alpha, rtol, atol, t_max=3.0):  # type: ignore[no-untyped-def]
    rec = np.zeros((1, len(REC_COLUMNS)))
    nodes = np.zeros((1, len(NODE_COLUMNS)))
    out = walk_kernel(np.asarray(x0, dtype=float), 1, np.zeros(1), KernelProblem(p, p, ctl, alpha, rtol, atol, t_max,
                      AHEAD_MARGIN), rec, True, nodes, False)
    return out.status, out.steps, rec[0]


@pytest.fixture(scope="module")
def passive():  # type: ignore[no-untyped-def]
    g = passive_limit_cycle(SLOPE, params=GOSWAMI)
    assert g.ok
    return g


def test_passive_fixed_point_reproduced_by_the_walker_with_the_controller_off(passive) -> None:  # type: ignore[no-untyped-def]
    p = load_model("two-link").parameters({**GOSWAMI, "gamma": SLOPE})
    status, done, r = _one_step(p, passive.fixed_point, OFF, np.zeros(4), 1e-10, 1e-12)
    assert status == 0 and done == 1, STATUS[status]
    assert_close(r[REC_X_PLUS:REC_X_PLUS + NX], passive.fixed_point, atol=1e-7, rtol=0, what="fixed point")
    assert_close(r[REC_DURATION], passive.step_period, atol=1e-8, rtol=0, what="step period")
    assert r[REC_WORK] == 0.0  # no torque, no work


def test_closed_loop_step_agrees_with_the_reference() -> None:
    model = load_model("two-link")
    p = model.parameters()
    vc = impact_invariant_constraint(model, p, np.array([0.4, 0.2]), slope_end=0.5, interior=[-0.2, 0.1, 0.3])
    q1d, s, _ = vc.evaluate(vc.q2_start)
    x0 = np.array([q1d + 0.01, vc.q2_start, s * 1.4, 1.4])
    ref = reference_step(model, p, x0, controller=HZDController(model, p, vc))
    ctl = controller_settings(vc.q2_start, vc.q2_end, 500.0, 10.0)
    status, done, r = _one_step(p, x0, ctl, np.asarray(vc.bezier.alpha, dtype=float), 1e-11, 1e-13)
    assert ref.ok and status == 0 and done == 1, STATUS[status]
    assert_close(r[REC_X_MINUS:REC_X_MINUS + NX], ref.x_minus, atol=1e-7, rtol=0, what="pre-impact state")
    assert_close(r[REC_X_PLUS:REC_X_PLUS + NX], ref.impact.x_plus, atol=1e-7, rtol=0, what="post-impact state")
    assert_close(r[REC_DURATION], ref.duration, atol=1e-8, rtol=0, what="step duration")


def test_a_passive_fall_is_reported() -> None:
    p = load_model("two-link").parameters({**GOSWAMI, "gamma": SLOPE})
    status, done, _r = _one_step(p, np.array([-0.5421, -0.2187, 0.7146, 0.2]), OFF, np.zeros(4), 1e-10,
                                 1e-12)
    assert status == FELL_BACK and done == 0
    assert "fell backwards" in STATUS[status]


@pytest.mark.parametrize("rtol", [1e-8, 1e-10])
def test_a_heel_strike_after_t_max_is_not_taken(passive, rtol) -> None:  # type: ignore[no-untyped-def]
    """The time limit is exact: a strike 1e-6 of a period after ``t_max`` is not one within it, even inside the
    integration step that reaches ``t_max`` (which used to take it, so the region of attraction's stall boundary
    moved with the step sizes)."""
    p = load_model("two-link").parameters({**GOSWAMI, "gamma": SLOPE})
    T = passive.step_period
    status, done, r = _one_step(p, passive.fixed_point, OFF, np.zeros(4), rtol, rtol * 1e-2, T * (1 + 1e-6))
    assert status == 0 and done == 1 and r[REC_DURATION] == pytest.approx(T, abs=1e-6 * T)
    status, done, _r = _one_step(p, passive.fixed_point, OFF, np.zeros(4), rtol, rtol * 1e-2, T * (1 - 1e-6))
    assert status == NO_IMPACT and done == 0, STATUS[status]


@pytest.mark.parametrize("rtol, bound", [(1e-8, 2e-6), (1e-10, 2e-8)])
def test_work_and_coupling_integrals_converge(rtol, bound) -> None:  # type: ignore[no-untyped-def]
    """The per-step work ``int |u dq1| dt`` (the SCOT's numerator) and ``J_coup`` ride along without error control:
    against the same walk at rtol 1e-13 they are within ``bound`` (measured: 4e-7 at rtol 1e-8, 5e-9 at 1e-10).
    ``max-coupling-0.50`` (the former built-in gait, kept as a test fixture for this) on rough ground has steps where
    the power turns negative and back inside one integration step, which a test of the step's two ends alone missed (a
    relative error of 1e-4 at rtol 1e-8). (On the HZD-consistent ``max-coupling-0.40`` the work's error at rtol 1e-8
    is larger, 5.7e-6: the bounds here are those measured on this fixture.)"""
    from pathlib import Path

    from explorer.gait import load_gait
    from explorer.simulate import limit_cycle, terrain_heights

    gait = load_gait(Path(__file__).resolve().parent / "fixtures" / "max-coupling-0.50.json")
    x0 = limit_cycle(gait).fixed_point
    heights = terrain_heights(30, 0.0006, 0)
    ctl = controller_settings(gait.q2_start, gait.q2_end, 500.0, 10.0)

    def records(tol: float) -> np.ndarray:
        rec = np.zeros((30, len(REC_COLUMNS)))
        problem = KernelProblem(gait.p, gait.p, ctl, np.asarray(gait.alpha, dtype=float), tol, tol * 1e-2,
                                3.0 * gait.figures["step_period"], AHEAD_MARGIN)
        out = walk_kernel(x0, 30, heights, problem, rec, True, np.zeros((1, len(NODE_COLUMNS))), False)
        assert out.status == 0 and out.steps == 30, STATUS[out.status]
        return rec

    got, ref = records(rtol), records(1e-13)
    for col in ("work", "j_coup"):
        i = REC_COLUMNS.index(col)
        assert_close(got[:, i], ref[:, i], rtol=bound, atol=0, what=col)
