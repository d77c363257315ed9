"""The n-DOF closed-loop walker (three-link, five-link): the compiled walker against the NumPy/SciPy reference, the
controller's invariants, the impact, failures with their reasons, the limit cycle."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from explorer.kernel.bezier import ESTRIN, ESTRIN_SHORT, bezier_coefficients, short_coefficients
from explorer.kernel.multi_step import REC_ABS_WORK, SWING_SCUFF
from explorer.kernel.status import FELL_BACK
from explorer.model import load_model
from explorer.model_gait import load_model_gait
from explorer.model_hzd import symmetric_gait
from explorer.model_reference import ReferenceController, reference_walk
from explorer.model_walk import ModelWalkError, ModelWalkOptions, ModelWalkProblem, limit_cycle, poincare_map, walk

TIGHT = ModelWalkOptions(rtol=1e-11, atol=1e-12)


@pytest.fixture(scope="module")
def gait3():  # type: ignore[no-untyped-def]
    return symmetric_gait("three-link")


def test_compiled_agrees_with_reference(gait3) -> None:  # type: ignore[no-untyped-def]
    w = walk(gait3, 3, options=TIGHT)
    assert w.ok and w.steps_completed == 3
    ref = reference_walk(gait3, 3)
    for k in range(3):
        np.testing.assert_allclose(w.block("minus")[k], ref[k].x_minus, atol=1e-8)
        np.testing.assert_allclose(w.block("plus")[k], ref[k].x_plus, atol=1e-8)
        assert abs(w.records[k, 0] - ref[k].duration) < 1e-8


def test_model_mismatch_agrees_with_reference(gait3) -> None:  # type: ignore[no-untyped-def]
    o = dataclasses.replace(TIGHT, plant={"mT": 11.0, "mH": 14.0})
    w = walk(gait3, 2, options=o)
    assert w.ok
    ref = reference_walk(gait3, 2, options=o)
    for k in range(2):
        np.testing.assert_allclose(w.block("plus")[k], ref[k].x_plus, atol=1e-8)


def test_outputs_stay_on_the_manifold(gait3) -> None:  # type: ignore[no-untyped-def]
    pr = ModelWalkProblem.build(gait3, TIGHT)
    ctl = ReferenceController(pr)
    n = pr.n
    y0, dy0, *_ = ctl.outputs(gait3.x_plus[:n], gait3.x_plus[n:])
    assert np.max(np.abs(y0)) < 1e-12 and np.max(np.abs(dy0)) < 1e-10  # impact invariant by construction
    w = walk(gait3, 2, options=TIGHT, record=True)
    assert w.ok
    X = w.node_states()
    assert X.shape[0] > 20
    worst = max(max(np.max(np.abs(a)) for a in ctl.outputs(x[:n], x[n:])[:2]) for x in X)
    assert worst < 1e-6


def test_compiled_impact_is_the_generated_impact_map(gait3) -> None:  # type: ignore[no-untyped-def]
    w = walk(gait3, 2, options=TIGHT)
    mod = load_model("three-link").module
    p = ModelWalkProblem.build(gait3).p
    for xm, xp in zip(w.block("minus"), w.block("plus")):
        qp, dqp, impulse, foot_v = mod.impact_map(xm[:3], xm[3:], p)
        np.testing.assert_allclose(np.concatenate([qp, dqp]), xp, atol=1e-12)
        assert impulse[1] > 0 and foot_v[1] >= -1e-12


def test_impact_relabels_and_conserves_momentum(gait3) -> None:  # type: ignore[no-untyped-def]
    mod = load_model("three-link").module
    p = ModelWalkProblem.build(gait3).p
    xm = gait3.x_minus
    q, dq = xm[:3], xm[3:]
    qp, dqp, impulse, _v = mod.impact_map(q, dq, p)
    np.testing.assert_allclose(qp, np.array(mod.RELABEL, dtype=float) @ q, atol=1e-15)
    # extended coordinates: Me (dqe+ - dqe-) = E^T Lambda, and the new stance foot at rest (E dqe+ = 0)
    Me = np.asarray(mod.extended_mass_matrix(q, p))
    E = np.asarray(mod.foot_jacobian(q, p))
    n = 3
    A = np.block([[Me, -E.T], [E, np.zeros((2, 2))]])
    rhs = np.concatenate([Me[:, :n] @ dq, np.zeros(2)])
    sol = np.linalg.solve(A, rhs)
    dqe = sol[:n + 2]
    np.testing.assert_allclose(Me @ dqe - Me[:, :n] @ dq, E.T @ sol[n + 2:], atol=1e-10)
    np.testing.assert_allclose(E @ dqe, 0.0, atol=1e-12)
    np.testing.assert_allclose(sol[n + 2:], impulse, atol=1e-12)
    np.testing.assert_allclose(np.array(mod.RELABEL, dtype=float) @ dqe[:n], dqp, atol=1e-12)


def test_decoupling_matrix_against_finite_differences(gait3) -> None:  # type: ignore[no-untyped-def]
    pr = ModelWalkProblem.build(gait3)
    ctl = ReferenceController(pr)
    mod = ctl.module
    n = pr.n
    rng = np.random.default_rng(1)
    x = gait3.x_plus + 0.02 * rng.standard_normal(2 * n)
    q, dq = x[:n], x[n:]

    def ddy(u: np.ndarray) -> np.ndarray:  # d/dt (dy/dt) along the flow with the input u, by central differences
        ddq = np.asarray(mod.forward_dynamics(q, dq, u, pr.p))
        h = 1e-5
        _y, dyp, *_ = ctl.outputs(q + h * dq, dq + h * ddq)
        _y, dym, *_ = ctl.outputs(q - h * dq, dq - h * ddq)
        return (dyp - dym) / (2 * h)

    LgLfh, Lf2h = ctl.decoupling(q, dq, pr.p)
    f0 = ddy(np.zeros(pr.m))
    np.testing.assert_allclose(Lf2h, f0, rtol=1e-6, atol=1e-6)
    for j in range(pr.m):
        e = np.zeros(pr.m)
        e[j] = 1.0
        np.testing.assert_allclose(LgLfh[:, j], ddy(e) - f0, rtol=1e-6, atol=1e-7)


def test_a_fall_is_detected_with_its_reason(gait3) -> None:  # type: ignore[no-untyped-def]
    x0 = gait3.x_plus.copy()
    x0[3:] *= 0.2  # far too slow: the stance leg falls back before heel strike
    w = walk(gait3, 3, x0=x0)
    assert not w.ok and w.status == FELL_BACK and w.steps_completed == 0
    assert "fell backwards" in w.reason


def test_limit_cycle_and_floquet(gait3) -> None:  # type: ignore[no-untyped-def]
    lc = limit_cycle(gait3)
    np.testing.assert_allclose(poincare_map(gait3, lc.x_star), lc.x_star, atol=1e-9)
    mult = np.abs(lc.multipliers)
    assert lc.stable and mult[0] < 1.0
    assert mult[-1] < 1e-4  # the direction along the flow


def test_bad_input_says_what_to_do(gait3) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ModelWalkError, match="alpha must be 2 rows"):
        walk(dataclasses.replace(gait3, alpha=gait3.alpha[:1]), 1)
    with pytest.raises(ModelWalkError, match="x0 must be 6"):
        walk(gait3, 1, x0=[0.0, 1.0])
    with pytest.raises(ModelWalkError, match="unknown parameter"):
        walk(gait3, 1, options=ModelWalkOptions(plant={"nope": 1.0}))
    with pytest.raises(ModelWalkError, match="two-link gaits walk with explorer.simulate"):
        walk(dataclasses.replace(gait3, model="two-link"), 1)


GAIT_FILE = Path(__file__).parent / "data" / "model_gaits" / "three-link-scot-0.50.json"


def test_optimised_three_link_gait_walks_to_its_limit_cycle() -> None:
    g = load_model_gait(GAIT_FILE)
    w = walk(g, 10)
    assert w.ok and w.steps_completed == 10
    np.testing.assert_allclose(w.records[:, 0], g.figures["step_period"], rtol=1e-5)
    np.testing.assert_allclose(w.records[:, 1], g.figures["step_length"], rtol=1e-6)
    lc = limit_cycle(g)
    assert np.max(np.abs(lc.x_star - g.x_plus)) < 1e-4  # the optimiser's periodic orbit, to its tolerances
    assert lc.stable


def test_cli_simulate_model_route(capsys: pytest.CaptureFixture[str]) -> None:
    from explorer.cli import main

    assert main(["simulate", "--model", "three-link", "--gait", str(GAIT_FILE), "--steps", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["steps_completed"] == 3 and not out["fell"]
    assert abs(out["mean_step_velocity"] - 0.5) < 1e-4
    assert main(["simulate", "--model", "three-link", "--gait", "symmetric", "--steps", "2"]) == 0
    assert "2 of 2 steps" in capsys.readouterr().out
    assert main(["simulate", "--model", "five-link", "--gait", str(GAIT_FILE), "--steps", "2"]) == 2
    assert "pass --model three-link" in capsys.readouterr().err


@pytest.fixture(scope="module")
def gait5():  # type: ignore[no-untyped-def]
    return symmetric_gait("five-link", torso=0.2, dtheta=1.5)


def test_five_link_steps_complete_and_agree_with_reference(gait5) -> None:  # type: ignore[no-untyped-def]
    w = walk(gait5, 3, options=TIGHT)
    assert w.ok and w.steps_completed == 3
    ref = reference_walk(gait5, 2)
    for k in range(2):
        np.testing.assert_allclose(w.block("minus")[k], ref[k].x_minus, atol=1e-8)
        np.testing.assert_allclose(w.block("plus")[k], ref[k].x_plus, atol=1e-8)


def test_five_link_limit_cycle(gait5) -> None:  # type: ignore[no-untyped-def]
    lc = limit_cycle(gait5)
    assert lc.stable and lc.residual < 1e-10


def test_five_link_outputs_on_the_manifold_and_failure_reason(gait5) -> None:  # type: ignore[no-untyped-def]
    pr = ModelWalkProblem.build(gait5, TIGHT)
    ctl = ReferenceController(pr)
    w = walk(gait5, 1, options=TIGHT, record=True)
    assert w.ok
    worst = max(max(np.max(np.abs(a)) for a in ctl.outputs(x[:5], x[5:])[:2]) for x in w.node_states())
    assert worst < 1e-6
    slow = gait5.x_plus.copy()
    slow[5:] *= 0.1
    w = walk(gait5, 2, x0=slow)
    assert not w.ok and w.steps_completed == 0 and w.reason


FIVE_LINK_FILE = Path(__file__).parent / "data" / "model_gaits" / "five-link-scot-0.50.json"


def test_optimised_five_link_gait_walks_to_its_limit_cycle() -> None:
    g = load_model_gait(FIVE_LINK_FILE)
    w = walk(g, 10)
    assert w.ok and w.steps_completed == 10
    np.testing.assert_allclose(w.records[:, 0], g.figures["step_period"], rtol=1e-5)
    np.testing.assert_allclose(w.records[:, 1], g.figures["step_length"], rtol=1e-6)
    lc = limit_cycle(g)
    assert np.max(np.abs(lc.x_star - g.x_plus)) < 1e-4 and lc.stable


@pytest.mark.parametrize("model", ["three-link", "five-link"])
def test_generated_walker_kernels_are_the_numpy_model(model: str) -> None:
    """The compiled walker's generated array-form kernels against the generated NumPy module at random states
    (two code paths from one derivation; a parameter-name clash once made the five-link's differ)."""
    import importlib

    gen = importlib.import_module(f"explorer.generated.{model.replace('-', '_')}_walker")
    nm = load_model(model)
    mod, p = nm.module, nm.parameters()
    n = mod.N
    iu = np.triu_indices(n)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, dq, ddq = 0.5 * rng.standard_normal(n), rng.standard_normal(n), rng.standard_normal(n)
        T = np.ravel([[np.sin(a), np.cos(a)] for a in q])
        out = np.zeros(len(iu[0]) + n)
        gen.single_support_into(T, dq, p, out)
        r = -np.asarray(mod.coriolis_matrix(q, dq, p)) @ dq - np.ravel(mod.gravity_vector(q, p))
        np.testing.assert_allclose(out[:len(iu[0])], np.asarray(mod.mass_matrix(q, p))[iu], atol=1e-12)
        np.testing.assert_allclose(out[len(iu[0]):], r, atol=1e-11)
        foot = np.zeros(5)
        gen.swing_foot_into(T, dq, p, 0.0, foot)
        pos, vel, h = mod.swing_foot(q, dq, p)
        np.testing.assert_allclose(foot, np.r_[pos, vel, h], atol=1e-12)
        grf = np.zeros(2)
        gen.ground_reaction_into(T, dq, ddq, p, grf)
        np.testing.assert_allclose(grf, np.ravel(mod.ground_reaction(q, dq, ddq, p)), atol=1e-10)
        m = len(gen.ACTUATED)
        A = np.zeros((n, n + 2 + m))
        gen.mass_solve_into(out, A)  # the generated unrolled Cholesky solve against NumPy's
        rhs = np.column_stack([r, np.asarray(mod.input_matrix(q, p))])
        np.testing.assert_allclose(A[:, n:n + 1 + m], np.linalg.solve(np.asarray(mod.mass_matrix(q, p)), rhs),
                                   rtol=1e-10, atol=1e-12)
        Dm = rng.standard_normal((m, m + 1))
        x = np.linalg.solve(Dm[:, :m], Dm[:, m])
        gen.small_solve_into(Dm)  # the generated unrolled m x m elimination
        np.testing.assert_allclose(Dm[:, m], x, rtol=1e-10, atol=1e-12)


def test_torque_limit_agrees_with_reference() -> None:
    g = load_model_gait(GAIT_FILE)  # peak torque 32 N m: a 25 N m limit binds
    o = dataclasses.replace(TIGHT, torque_limit=25.0)
    w = walk(g, 2, options=o)
    assert w.ok
    assert np.max(np.abs(w.block("plus")[0] - g.x_plus)) > 1e-6  # the limit changes the step
    ref = reference_walk(g, 2, options=o)
    for k in range(2):
        np.testing.assert_allclose(w.block("plus")[k], ref[k].x_plus, atol=1e-8)


def test_terrain_heel_strike_at_the_step_height() -> None:
    g = load_model_gait(GAIT_FILE)
    heights = [0.004, -0.003, 0.002, 0.0]
    w = walk(g, 4, terrain=heights)
    assert w.ok
    np.testing.assert_allclose(w.records[:, 5], heights, atol=1e-9)  # REC_FOOT_Y: the swing foot's height
    with pytest.raises(ModelWalkError, match="terrain must give"):
        walk(g, 4, terrain=[0.0])


@pytest.mark.parametrize("model, name", [("three-link", "scot-0.70"), ("five-link", "scot-0.50")])
def test_exact_output_dynamics_agree_with_the_general_closed_loop(model: str, name: str) -> None:
    """The exact path (the unactuated row alone) walks the same steps as the general closed loop (decoupling
    matrix, Cholesky and m x m solves)."""
    g = load_model_gait(name, model)
    pr = ModelWalkProblem.build(g, TIGHT)
    assert pr.exact and not dataclasses.replace(pr, exact=False).exact
    assert not ModelWalkProblem.build(g, dataclasses.replace(TIGHT, torque_limit=1e3)).exact
    assert not ModelWalkProblem.build(g, dataclasses.replace(TIGHT, control=False)).exact
    a = walk(g, 2, problem=pr)
    b = walk(g, 2, problem=dataclasses.replace(pr, exact=False))
    assert a.ok and b.ok
    smooth = [c for c in range(a.records.shape[1]) if c != REC_ABS_WORK]
    np.testing.assert_allclose(a.records[:, smooth], b.records[:, smooth], rtol=0, atol=1e-9)
    # int sum |u_i dq_i| dt has kinks and is outside the error norm: where the phase event splits a step (its root
    # ~1e-8 s apart between the two paths) moves it by ~1e-8 of its value
    np.testing.assert_allclose(a.records[:, REC_ABS_WORK], b.records[:, REC_ABS_WORK], rtol=1e-6)


def test_a_walk_compiles_each_kernel_for_its_variables_types_only() -> None:
    """Walks of both models, exact and general closed loop, leave no kernel compiled for a literal argument (each
    would be a second compile of it: the event root was compiled for the literals 0 and 1, DOP853's stage input for
    advance's stage 12, the step factor for True and False), and the event root and the step once."""
    from utils import compiled_signatures, literal_signatures

    import explorer.dop853 as dp
    from explorer.kernel import control, decoupling, events, model_kernels, multi_step

    for model, name in (("three-link", "scot-0.70"), ("five-link", "scot-0.50")):
        g = load_model_gait(name, model)
        pr = ModelWalkProblem.build(g)
        for problem in (pr, dataclasses.replace(pr, exact=False)):
            assert walk(g, 2, problem=problem).ok
    assert literal_signatures(dp, control, decoupling, events, model_kernels, multi_step) == []
    assert len(compiled_signatures(multi_step._root)) == 1 and len(compiled_signatures(multi_step.step)) == 1


def test_five_link_steps_up_without_scuffing() -> None:
    """Behind the stance foot the swing foot is measured against the lower of the stance foot's and the previous
    foothold's levels: after a step onto a foothold 1 cm higher the trailing foot starts 1 cm below the new stance
    foot's level, and that is no scuff."""
    g = load_model_gait("scot-0.50", "five-link")
    w = walk(g, 2, terrain=[0.01, 0.01])
    assert w.status != SWING_SCUFF and w.steps_completed >= 1, w.reason
    w = walk(g, 3, terrain=[0.002, 0.002, 0.0])
    assert w.ok, w.reason


def test_short_taylor_layout_walks_the_same_steps_to_the_last_bit() -> None:
    """A constraint of degree < 8 is evaluated from the first 8 Taylor coefficients of each block (the rest are
    zeros): the walk is the one on the full layout of 16, bit for bit; a degree of 8 or more keeps the full one."""
    g = load_model_gait("scot-0.70", "three-link")
    pr = ModelWalkProblem.build(g, TIGHT)
    full = np.stack([bezier_coefficients(row) for row in pr.alpha])
    assert pr.alpha.shape[1] < 8 and pr.coef.shape[1] == 3 * ESTRIN_SHORT + 4 and full.shape[1] == 3 * ESTRIN + 4
    a = walk(g, 2, problem=pr)
    b = walk(g, 2, problem=dataclasses.replace(pr, coef=full))
    assert a.ok and b.ok and a.nfev == b.nfev
    np.testing.assert_array_equal(a.records, b.records)
    high = np.stack([bezier_coefficients(row) for row in np.random.default_rng(3).normal(size=(2, 9))])
    assert short_coefficients(high) is high


def test_later_steps_replay_the_second_steps_sizes() -> None:
    # on the limit cycle the third walking step replays the second's accepted step sizes without its rejected trials
    # (the first's grow from the walk's arbitrary first trial and are not replayed): fewer evaluations, and the
    # states those of one-step walks to the integration tolerance (the step sizes differ)
    g = load_model_gait("scot-0.70", "three-link")
    o = ModelWalkOptions(rtol=1e-8, atol=1e-10)
    x = limit_cycle(g, options=o).x_star
    walks = [walk(g, k, options=o, x0=x) for k in (1, 2, 3, 4)]
    assert all(w.ok for w in walks)
    per_step = np.diff([0] + [w.nfev for w in walks])
    assert per_step[2] < per_step[1] and per_step[3] == per_step[2]
    xk = x
    for k in range(4):
        xk = walk(g, 1, options=o, x0=xk).block("plus")[0]
        np.testing.assert_allclose(walks[3].block("plus")[k], xk, rtol=0, atol=1e-7)
