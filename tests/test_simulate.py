"""The compiled walker (explorer.simulate / explorer.walker): invariants, references, failures, terrain, CLI."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from utils import assert_close

from explorer.cli import main
from explorer.gait import gait_figures, save_gait
from explorer.generated.two_link_walker import NODE_X, NX
from explorer.hybrid import AHEAD_MARGIN, flow, guard, reference_step
from explorer.hzd import HZDController
from explorer.model import ModelError, load_model
from explorer.passive import DEFAULT_GUESS, passive_gait
from explorer.simulate import (
    SimulationError,
    WalkerProblem,
    WalkOptions,
    controller_settings,
    limit_cycle,
    terrain_heights,
    walk,
    walk_many,
)
from explorer.walker import NODE_COLUMNS, REC_COLUMNS, KernelProblem, walk_kernel

MODEL = load_model("two-link")


@pytest.fixture(scope="module")
def gait():
    return passive_gait(0.05)


@pytest.fixture(scope="module")
def cycle(gait):
    lc = limit_cycle(gait)
    assert lc.ok, lc.message
    return lc


def _on_manifold(gait, dq2, q2=None):
    q2 = gait.q2_start if q2 is None else q2
    q1d, s, _ = gait.constraint.evaluate(q2)
    return np.array([q1d, q2, s * dq2, dq2])


def _angular_momentum(q, dq, p, pivot):
    """Angular momentum (z, counter-clockwise) about ``pivot`` from the kinematics of docs/conventions.md, written out here."""
    L, Lc, m, mH, I = p[0], p[1], p[2], p[3], p[4]
    q1, q2 = q
    dq1, dq2 = dq
    a = q2 - q1  # the swing leg's angle from the vertical
    da = dq2 - dq1
    bodies = [  # (mass, position, velocity)
        (mH, L * np.array([np.sin(q2), np.cos(q2)]), L * dq2 * np.array([np.cos(q2), -np.sin(q2)])),
        (m, (L - Lc) * np.array([np.sin(q2), np.cos(q2)]), (L - Lc) * dq2 * np.array([np.cos(q2), -np.sin(q2)])),
        (m, L * np.array([np.sin(q2), np.cos(q2)]) - Lc * np.array([np.sin(a), np.cos(a)]),
         L * dq2 * np.array([np.cos(q2), -np.sin(q2)]) - Lc * da * np.array([np.cos(a), -np.sin(a)])),
    ]
    H = sum(mass * ((r[0] - pivot[0]) * v[1] - (r[1] - pivot[1]) * v[0]) for mass, r, v in bodies)
    return H - I * dq2 - I * da  # link angles grow clockwise: omega_z = -d(angle)/dt


# ---------------------------------------------------------------------------------------------------------
# physics and references


def test_energy_is_conserved_without_torque_on_flat_ground():
    p = MODEL.parameters()
    nodes = np.zeros((5000, len(NODE_COLUMNS)))
    rec = np.zeros((1, len(REC_COLUMNS)))
    ctl = controller_settings(0.0, 0.0, 0.0, 0.0, on=False)  # controller off: u = 0
    problem = KernelProblem(p, p, ctl, np.zeros(4), 1e-11, 1e-13, 1.0, AHEAD_MARGIN)
    status, done, _t, nn, *_ = walk_kernel(DEFAULT_GUESS.copy(), 1, np.zeros(1), problem, rec, True, nodes, True)
    assert nn > 5  # accepted DOP853 steps over the step (energy is checked at each)
    X = nodes[:nn, NODE_X:NODE_X + NX]
    E = np.array([float(np.sum(MODEL.module.energy(x[:2], x[2:], p))) for x in X])
    assert_close(E, np.full(nn, E[0]), rtol=1e-9, atol=1e-10, what="energy along the step")


def test_event_time_against_bisection_on_a_tight_reference(gait):
    w = walk(gait, 1)
    rec = w.steps[0]
    ctl = HZDController(MODEL, gait.p, gait.constraint)
    sol = solve_ivp(lambda t, x: flow(MODEL, gait.p, x, ctl(t, x)), (0, 1.2 * rec.duration), rec.x_start,
                    method="DOP853", rtol=1e-13, atol=1e-14, dense_output=True)

    def h(t):
        return guard(MODEL, gait.p, sol.sol(t))[0]

    t_ref = brentq(h, 0.8 * rec.duration, 1.1 * rec.duration, xtol=1e-15)
    assert_close(rec.duration, t_ref, rtol=0, atol=1e-9, what="heel-strike time")
    assert_close(rec.x_minus, sol.sol(t_ref), rtol=0, atol=1e-8, what="pre-impact state")


def test_impact_conserves_angular_momentum_about_the_new_stance_foot(gait):
    for rec in walk(gait, 3, x0=gait.on_manifold_start + np.array([0.02, 0.0, 0.3, 0.05])).steps:
        q, dq = rec.x_minus[:2], rec.x_minus[2:]
        pos, _, _ = MODEL.module.swing_foot(q, dq, gait.p)
        before = _angular_momentum(q, dq, gait.p, np.asarray(pos))
        after = _angular_momentum(rec.x_plus[:2], rec.x_plus[2:], gait.p, np.zeros(2))
        assert_close(after, before, rtol=1e-10, atol=1e-12, what="angular momentum through the impact")


def test_fixed_point_is_reproduced_by_solve_ivp(gait, cycle):
    ref = reference_step(MODEL, gait.p, cycle.fixed_point, controller=HZDController(MODEL, gait.p, gait.constraint),
                         rtol=1e-12, atol=1e-13)
    assert ref.ok and ref.impact is not None
    assert_close(ref.impact.x_plus, cycle.fixed_point, rtol=0, atol=1e-8, what="fixed point (solve_ivp)")
    assert_close(ref.duration, cycle.step_period, rtol=0, atol=1e-9, what="period")
    assert cycle.residual < 1e-10
    mult = np.abs(cycle.multipliers)
    assert mult[0] < 1 and mult[-1] < 1e-6, mult  # stable, with the extra ~0 multiplier of docs/methods.md#stability
    assert cycle.distance_to_optimised < 1e-3


def test_output_stays_zero_on_the_manifold_and_decays_at_the_gains_rate(gait):
    on = walk(gait, 1, dense=True, samples_per_step=100).trajectory
    y = np.array([q[0] - gait.constraint.evaluate(q[1])[0] for q in on.q])
    assert_close(y, np.zeros_like(y), rtol=0, atol=1e-8, what="y on the manifold")
    y0 = 0.01
    x0 = _on_manifold(gait, gait.x_plus[3]) + np.array([y0, 0, 0, 0])
    tr = walk(gait, 1, x0=x0, dense=True, samples_per_step=200, options=WalkOptions(Kp=500.0, Kd=10.0)).trajectory
    y = np.array([q[0] - gait.constraint.evaluate(q[1])[0] for q in tr.q])
    zeta_wn, wd = 5.0, np.sqrt(500.0 - 25.0)  # y'' + 10 y' + 500 y = 0
    expected = y0 * np.exp(-zeta_wn * tr.t) * (np.cos(wd * tr.t) + zeta_wn / wd * np.sin(wd * tr.t))
    assert_close(y, expected, rtol=0, atol=1e-7, what="y off the manifold")


def test_per_step_scot_and_coupling_agree_with_a_trapezoid_recomputation(gait):
    w = walk(gait, 2, x0=gait.on_manifold_start + np.array([0.01, 0, 0.1, 0]), dense=True, samples_per_step=12000)
    tr = w.trajectory
    for rec in w.steps:
        sel = tr.step == rec.index
        t = tr.t[sel] - tr.t[sel][0]
        X = np.column_stack([tr.q[sel], tr.dq[sel]])
        fig = gait_figures(MODEL, gait.p, t, X, tr.u[sel])
        assert_close(rec.duration, fig["step_period"], rtol=1e-12, what="period")
        assert_close(rec.length, fig["step_length"], rtol=1e-10, what="length")
        # the trapezoid rule is the less accurate side (O(dt^2), and |u dq1| has kinks)
        assert_close(rec.scot, fig["scot"], rtol=1e-5, atol=0, what="SCOT")
        assert_close(rec.j_coup, fig["j_coup"], rtol=0, atol=2e-8 * fig["j_coup_abs"] / 1e-2, what="J_coup")
        assert_close(tr.coupling[sel], tr.s[sel] * tr.w[sel] * tr.B3[sel], what="coupling = s w B3")
    ev = MODEL.evaluate(tr.q[5], tr.dq[5])
    assert_close([tr.s[5], tr.w[5], tr.B3[5]], [ev["s"][0], ev["w"][0], ev["B3"][0][0][0]], what="s, w, B3")


# ---------------------------------------------------------------------------------------------------------
# failures


def test_failures_are_reported_with_their_reason(gait):
    cases = [
        (dict(x0=_on_manifold(gait, 0.3)), "fell backwards"),
        (dict(x0=_on_manifold(gait, 3.6)), "normal force"),
        (dict(x0=_on_manifold(gait, 1.0, q2=1.1)), "hip dropped below half the leg length"),
        (dict(x0=_on_manifold(gait, 1.0, q2=1.7)), "|q2| > pi/2"),
        (dict(x0=[-0.6799471318089352, -0.09689905179611302, -1.337909003569694, 0.9544679988368993],
              options=WalkOptions(Kp=50.0, Kd=2.0), terrain=[-0.0525651801055304]), "invalid impact"),
    ]
    for kwargs, needle in cases:
        w = walk(gait, 1, **kwargs)
        assert w.fell and needle in w.reason and w.steps_completed == 0, (kwargs, w.reason)
    short = dataclasses.replace(gait, figures={**gait.figures, "step_period": 0.1})
    assert "no heel strike within 3 nominal step durations" in walk(short, 1).reason
    broken = dataclasses.replace(gait, alpha=(gait.alpha[0], float("inf"), *gait.alpha[2:]))
    assert "non-finite" in walk(broken, 1, x0=gait.on_manifold_start).reason
    ok = walk(gait, 2)
    assert not ok.fell and ok.reason == "" and ok.steps_completed == 2


def test_the_invalid_impact_agrees_with_the_reference(gait):
    x0 = np.array([-0.6799471318089352, -0.09689905179611302, -1.337909003569694, 0.9544679988368993])
    ref = reference_step(MODEL, gait.p, x0, controller=HZDController(MODEL, gait.p, gait.constraint, 50.0, 2.0),
                         step_height=-0.0525651801055304)
    assert not ref.ok and "invalid impact" in ref.reason


@pytest.mark.parametrize("kwargs, needle", [
    (dict(x0=[np.nan, 0, 0, 1]), "finite"),
    (dict(x0=[0, 0, 1]), "4 values"),
    (dict(options=WalkOptions(plant={"mass": 3.0})), "unknown parameter 'mass'"),
    (dict(options=WalkOptions(plant={"m": -1.0})), "m = -1 is outside"),
    (dict(options=WalkOptions(controller={"Lc": 2.0})), "Lc = 2 must be <= L"),
    (dict(options=WalkOptions(torque_limit=0.0)), "torque_limit"),
    (dict(options=WalkOptions(Kp=float("nan"))), "Kp"),
    (dict(terrain=[0.0]), "terrain has 1 heights for 2 steps"),
    (dict(terrain_sigma=-1.0), "terrain_sigma"),
])
def test_bad_input_raises_a_clear_error(gait, kwargs, needle):
    with pytest.raises(SimulationError, match=None) as info:
        walk(gait, 2, **kwargs)
    assert needle in str(info.value)
    assert isinstance(info.value, ModelError | ValueError)


@pytest.mark.parametrize("call", [
    lambda g: walk(g, 2, Kp=50.0),
    lambda g: walk_many(g, 2, plant={"mH": 11.0}),
    lambda g: limit_cycle(g, rtol=1e-8),
])
def test_a_setting_given_as_a_keyword_names_walk_options(gait, call):
    with pytest.raises(TypeError, match=r"options=WalkOptions\("):
        call(gait)


def test_a_wrong_keyword_lists_the_walk_options(gait):
    with pytest.raises(TypeError, match=r"unknown keyword 'kp' .*WalkOptions\(plant, controller, Kp, Kd"):
        walk(gait, 2, kp=50.0)


def test_settings_are_given_once(gait):
    options = WalkOptions(Kd=5.0)
    with pytest.raises(SimulationError, match="give the walk's settings once"):
        walk(gait, 1, options=options, problem=WalkerProblem.build(gait, options))
    with pytest.raises(TypeError, match="options must be a WalkOptions"):
        walk(gait, 1, options={"Kp": 50.0})  # type: ignore[arg-type]


def test_negative_steps_raise(gait):
    with pytest.raises(SimulationError, match="steps must be a whole number >= 0"):
        walk(gait, -1)
    assert walk(gait, 0).steps_completed == 0


# ---------------------------------------------------------------------------------------------------------
# terrain, mismatch, batches


def test_terrain_is_seeded_and_applied(gait):
    a = walk(gait, 6, terrain_sigma=0.002, seed=7, dense=True)
    b = walk(gait, 6, terrain_sigma=0.002, seed=7)
    c = walk(gait, 6, terrain_sigma=0.002, seed=8)
    ha = [s.foothold_height for s in a.steps]
    assert ha == [s.foothold_height for s in b.steps] and ha != [s.foothold_height for s in c.steps]
    assert_close(ha, terrain_heights(6, 0.002, 7), what="heights")
    for s in a.steps:  # heel strike at the foothold's height above the slope line
        _pos, _vel, height = MODEL.module.swing_foot(s.x_minus[:2], s.x_minus[2:], gait.p)
        assert_close(height[0], s.foothold_height, rtol=0, atol=1e-12, what="foothold height")
    tr = a.trajectory
    gamma = gait.parameters["gamma"]
    for k in range(1, 6):  # the world stance foot accumulates the footholds
        first = tr.stance_foot[tr.step == k][0]
        prev_end = tr.swing_foot[tr.step == k - 1][-1]
        assert_close(first, prev_end, rtol=0, atol=1e-12, what="stance foot = last swing foot")
        expected_y = sum(s.foothold_height - s.length * np.sin(gamma) for s in a.steps[:k])
        assert_close(first[1], expected_y, rtol=0, atol=1e-12, what="world foothold height")
    assert_close(tr.hip, tr.stance_foot + np.column_stack([np.sin(tr.q[:, 1]), np.cos(tr.q[:, 1])]), what="hip")


def test_model_mismatch_changes_speed_but_the_controller_still_walks(gait):
    nominal = walk(gait, 30)
    heavy = walk(gait, 30, options=WalkOptions(plant={"mH": gait.parameters["mH"] * 1.3}))
    assert not nominal.fell and not heavy.fell, heavy.reason
    v0, v1 = nominal.steps[-1].velocity, heavy.steps[-1].velocity
    assert abs(v1 - v0) > 1e-3, (v0, v1)


def test_walk_many_agrees_with_walk(gait):
    seeds = [1, 2, 3]
    sigma = 0.004
    starts = np.array([gait.on_manifold_start, gait.on_manifold_start, _on_manifold(gait, 0.3)])
    many = walk_many(gait, 40, x0s=starts, seeds=seeds, terrain_sigma=sigma)
    for i, seed in enumerate(seeds):
        one = walk(gait, 40, x0=starts[i], terrain_sigma=sigma, seed=seed)
        assert many.steps_completed[i] == one.steps_completed
        assert bool(many.fell[i]) == one.fell and many.reason[i] == one.reason
        if one.steps:
            assert_close(many.mean_step_velocity[i], one.mean_step_velocity, rtol=1e-12, what="mean velocity")
            assert_close(many.mean_scot[i], one.mean_scot, rtol=1e-12, what="mean SCOT")
    assert many.fell[2] and "fell backwards" in many.reason[2]


# ---------------------------------------------------------------------------------------------------------
# command line


def test_cli_simulate_json(gait, tmp_path, capsys):
    path = tmp_path / "g.json"
    save_gait(gait, path)
    assert main(["simulate", "--gait", str(path), "--steps", "3", "--terrain-sigma", "0.1", "--seed", "4",
                 "--param", "mH=11", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["steps_completed"] == 3 and out["fell"] is False and out["reason"] == ""
    assert {"mean_step_velocity", "mean_scot", "steps"} <= set(out) and len(out["steps"]) == 3
    expected = walk(gait, 3, terrain_sigma=0.001, seed=4, options=WalkOptions(plant={"mH": 11.0}))
    assert_close(out["mean_step_velocity"], expected.mean_step_velocity, what="CLI velocity")


@pytest.mark.parametrize("args, needle", [
    (["--steps", "-1"], "--steps must be >= 0"),
    (["--steps", "nan"], "invalid int value"),
    (["--steps", "2", "--kp", "nan"], "Kp must be"),
    (["--steps", "2", "--terrain-sigma", "nan"], "--terrain-sigma"),
    (["--steps", "2", "--param", "foo=1"], "unknown parameter 'foo'"),
])
def test_cli_bad_input_exits_2(gait, tmp_path, capsys, args, needle):
    path = tmp_path / "g.json"
    save_gait(gait, path)
    assert main(["simulate", "--gait", str(path), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


def test_cli_malformed_or_missing_gait_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": 1')
    assert main(["simulate", "--gait", str(bad), "--steps", "2"]) == 2
    assert "not valid JSON" in capsys.readouterr().err
    assert main(["simulate", "--gait", "no-such-gait", "--steps", "2"]) == 2
    assert "no gait file" in capsys.readouterr().err


def test_a_heel_strike_at_the_phase_boundary_is_not_missed():
    """On the nominal cycle the heel strike falls exactly on tau = 1, where the virtual constraint
    switches to its linear extension; a start whose impact lands within round-off of that boundary
    once made the walker take the boundary event first, start the next piece with the foot 1e-15 m
    below the ground, and walk on until the hip fell. Slower starts of the min-coupling gait hit it."""
    from explorer.gait import load_gait

    g = load_gait("min-coupling-0.40")
    cyc = limit_cycle(g)
    vc = g.constraint
    for dd in (-0.03, -0.02, -0.01, 0.01):
        q2, dq2 = float(cyc.fixed_point[1]), float(cyc.fixed_point[3]) + dd
        q1d, s, _ = vc.evaluate(q2)
        w = walk(g, 6, x0=np.array([q1d, q2, s * dq2, dq2]))
        assert not w.fell, (dd, w.reason)
        assert all(abs(r.length - g.figures["step_length"]) < 0.02 for r in w.steps)


def test_numba_cache_is_keyed_by_the_kernel_sources(tmp_path, monkeypatch):
    """Kernels inline code from other modules, which numba's own cache check does not see."""
    import os

    from explorer._numba_cache import source_hash

    assert os.environ["NUMBA_CACHE_DIR"].endswith(source_hash())


def test_no_unflagged_negative_normal_force_inside_a_step():
    """Faster and faster starts of the SCOT gait: a walk that does not fail has Fn >= 0 everywhere on
    its dense trajectory (the walker also checks inside accepted steps when Fn is low at their ends),
    and past some speed the stance foot would lift: the fall is reported as such."""
    from explorer.gait import load_gait

    g = load_gait("scot-0.40")
    cyc = limit_cycle(g)
    vc = g.constraint
    reasons = []
    for dd in np.linspace(0.0, 2.0, 21):
        q2, dq2 = float(cyc.fixed_point[1]) + 0.1, float(cyc.fixed_point[3]) + dd
        q1d, s, _ = vc.evaluate(q2)
        w = walk(g, 1, x0=np.array([q1d, q2, s * dq2, dq2]), dense=True, samples_per_step=3000)
        reasons.append(w.reason)
        if not w.fell:
            assert w.trajectory.Fn.min() >= -1e-9, (dd, w.trajectory.Fn.min())
    assert any("normal force" in r for r in reasons), reasons
