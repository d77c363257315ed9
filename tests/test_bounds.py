"""The identities behind docs/feasibility.md (explorer.analysis.bounds): the momentum identity and the
work / impact-loss equality, exactly along an integrated step and at the impact, and to solver
accuracy on the built-in gaits; the impact-loss floor found by the optimiser."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from explorer.analysis.bounds import (
    _collocation,
    _params,
    angular_momentum,
    com,
    impact_loss_floor,
    momentum_identity,
    work_identity,
)
from explorer.builtin import BUILTIN_OBJECTIVES, BUILTIN_SPEED
from explorer.gait import load_gait
from explorer.generated import two_link as mod
from explorer.model import load_model
from explorer.optimize import dense_solution

BUILTIN = [f"{o}-{BUILTIN_SPEED:.2f}" for o in BUILTIN_OBJECTIVES]


def _setup(name: str = "scot-0.40"):
    gait = load_gait(name)
    par = _params(gait)
    p = load_model("two-link").parameters(par)
    return gait, par, p


def test_angular_momentum_is_the_momentum_conjugate_to_q2():
    """Two code paths: the point-mass sum of bounds.angular_momentum against -(M(q) dq)[1] of the
    generated model (turning q2 with q1 fixed rotates the whole biped about the stance foot, clockwise)."""
    _gait, par, p = _setup()
    rng = np.random.default_rng(0)
    for x in rng.uniform([-0.8, -0.8, -2.0, 0.1], [0.8, 0.8, 2.0, 2.0], size=(5, 4)):
        conjugate = -(mod.mass_matrix(x[:2], p) @ x[2:])[1]
        assert angular_momentum(x, par)[0] == pytest.approx(conjugate, rel=1e-12, abs=1e-12)


def test_momentum_and_energy_change_exactly_along_an_integrated_step():
    """dH/dt = -M g x_cm and dE/dt = u dq1 along a trajectory integrated at rtol 1e-11 (no periodicity
    needed), and at the impact H+ (about the new foot) = H- - D M v_cm,y(T-)."""
    gait, par, p = _setup()
    T, X, U = _collocation(gait)
    t, _Xd, ud = dense_solution(T, X.T, U, per_element=40)
    M = par["mH"] + 2 * par["m"]

    def rhs(tt, y):
        x = y[:4]
        u = np.interp(tt, t, ud)
        ddq = mod.forward_dynamics(x[:2], x[2:], np.array([u]), p)
        return [x[2], x[3], ddq[0], ddq[1], com(x, par)[0][0], u * x[2]]

    t1 = 0.8 * T  # well before heel strike: the open-loop flow drifts from the gait but stays a step
    sol = solve_ivp(rhs, (0.0, t1), [*X[0], 0.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-12)
    x0, x1 = sol.y[:4, 0], sol.y[:4, -1]
    int_xcm, work = sol.y[4, -1], sol.y[5, -1]
    dH = angular_momentum(x1, par)[0] - angular_momentum(x0, par)[0]
    assert dH == pytest.approx(-M * par["g"] * int_xcm, rel=1e-8)
    energy = [sum(float(e[0]) for e in mod.energy(x[:2], x[2:], p)) for x in (x0, x1)]
    assert energy[1] - energy[0] == pytest.approx(work, rel=1e-7)
    # impact, about the new stance foot at x = D
    xm = X[-1]
    q_plus, dq_plus, _imp, _foot = mod.impact_map(xm[:2], xm[2:], p)
    D = float(mod.points(xm[:2], p)[2, 0])
    vy = com(xm, par)[3][0]
    H_plus = angular_momentum(np.concatenate([q_plus, dq_plus]), par)[0]
    assert H_plus == pytest.approx(angular_momentum(xm, par)[0] - D * M * vy, rel=1e-10)


@pytest.mark.parametrize("name", BUILTIN)
def test_momentum_identity_on_builtin_gaits(name):
    """M g int x_cm dt = D M |v_cm,y(T-)| on the built-in gaits, to the collocation's accuracy (measured
    2.1e-3, 1.5e-4, 4.4e-6 relative); the centre of mass leads the stance foot on average."""
    m = momentum_identity(load_gait(name))
    assert m.lhs > 0 and m.mean_lead > 0 and m.vy_minus < 0
    assert m.lhs == pytest.approx(m.rhs, rel=5e-3)
    assert m.mean_lead == pytest.approx(m.step_length * abs(m.vy_minus) / (9.81 * m.step_period), rel=5e-3)


@pytest.mark.parametrize("name", BUILTIN)
def test_hip_work_equals_impact_loss_on_builtin_gaits(name):
    """int u dq1 dt = KE(T-) - KE(0+) (measured 3.9e-3, 1.0e-4, 4.4e-3 relative: the HZD-consistent
    transcription ties dq1 to q1's polynomial only approximately), and SCOT M g D bounds both."""
    w = work_identity(load_gait(name))
    assert w.impact_loss > 0
    assert w.hip_work == pytest.approx(w.impact_loss, rel=1e-2)
    assert w.scot_energy >= w.hip_work


def test_impact_loss_floor_is_below_the_builtin_scot_gait():
    """The smallest loss at the SCOT gait's (v, D) is a real minimum: no larger than that gait's own
    heel-strike loss, positive, and its SCOT floor below the gait's SCOT."""
    gait = load_gait("scot-0.40")
    floor = impact_loss_floor(BUILTIN_SPEED, round(gait.figures["step_length"], 6), "spec", warm_slopes=())
    assert floor.found
    assert 0 < floor.loss <= work_identity(gait).impact_loss * (1 + 1e-6)
    assert floor.scot_floor < gait.figures["scot"]


def test_shipped_identity_tables_match_their_command():
    """The identity tables of docs/feasibility.md are what `python3 -m explorer.analysis.bounds` prints
    (its fast part, without IPOPT)."""
    from pathlib import Path

    from explorer.analysis.bounds import compute, tables

    doc = (Path(__file__).resolve().parents[1] / "docs" / "feasibility.md").read_text()
    rows = [line for line in tables(compute(lambda _msg: None, quick=True)).splitlines() if line.startswith("| ")]
    assert len(rows) == 8  # two tables: a header and the three built-in gaits each
    missing = [row for row in rows if row not in doc]
    assert not missing, f"regenerate docs/feasibility.md with python3 -m explorer.analysis.bounds: {missing}"
