"""Gait optimisation: the solution obeys the dynamics, the impact and every constraint; figures are
recomputed independently; infeasible requests are refused or reported; built-in gaits regenerate."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from utils import assert_close

import explorer.generated.two_link as tl
from explorer.builtin import BUILTIN_OBJECTIVES, BUILTIN_SPEED, generate
from explorer.cli import main
from explorer.gait import GaitError, builtin_gaits, load_gait, parse_gait_text, save_gait
from explorer.optimize import (
    C_MAT,
    DEGREE,
    ELEMENTS,
    LIMITS,
    QUAD,
    InfeasibleRequest,
    check_request,
    optimize_gait,
)
from explorer.optimize.collocation import basis


@pytest.fixture(scope="module")
def solved():
    result = optimize_gait(speed=0.5, objective="scot")
    assert result.success, result.message
    return result


def _collocation(result):
    c = result.gait.extra["collocation"]
    return c["T"], np.array(c["X"]).T, np.array(c["U"])


def test_radau_tables():
    # the quadrature integrates degree-4 polynomials exactly and gives the start point no weight
    tau = np.array([0.0, 0.15505102572168222, 0.6449489742783179, 1.0])
    assert_close(QUAD @ tau**4, 1 / 5, rtol=1e-12, what="Radau quadrature of tau^4")
    assert abs(QUAD[0]) < 1e-12
    # the differentiation matrix is exact for cubics
    assert_close(C_MAT.T @ tau**3, 3 * tau**2, rtol=1e-12, atol=1e-12, what="d(tau^3)/dtau")


def test_dynamics_hold_between_collocation_points(solved):
    """Integrate each element with solve_ivp under the solution's torque polynomial: the end state
    must equal the next element's start (the collocation defect in between, not at the points)."""
    T, X, U = _collocation(solved)
    p = solved.gait.p
    h = T / ELEMENTS
    worst = 0.0
    for k in range(ELEMENTS):
        idx = [k * DEGREE + j for j in range(DEGREE + 1)]

        def rhs(t, x, idx=idx):
            u = basis(np.array([t / h]))[0] @ U[idx]
            return np.concatenate([x[2:], tl.forward_dynamics(x[:2], x[2:], np.array([u]), p)])

        sol = solve_ivp(rhs, (0.0, h), X[:, idx[0]], method="DOP853", rtol=1e-12, atol=1e-12)
        worst = max(worst, float(np.max(np.abs(sol.y[:, -1] - X[:, idx[-1]]))))
    # the transcription's own error (h = T/30, bang-bang torque segments): ~1e-5 rad per element
    assert worst < 1e-4, f"largest end-of-element mismatch {worst:.2e}"
    assert solved.max_defect < 1e-7


def test_periodic_through_the_impact(solved):
    T, X, U = _collocation(solved)
    q_plus, dq_plus, impulse, foot_velocity = tl.impact_map(X[:2, -1], X[2:, -1], solved.gait.p)
    assert_close(np.concatenate([q_plus, dq_plus]), X[:, 0], atol=1e-8, rtol=0, what="x(0) = Delta(x(T))")
    assert impulse[1] > 0 and foot_velocity[1] >= 0, "the impact is valid"


def test_constraints_hold_independently(solved):
    """Table II recomputed from the gait's samples with other formulas than the optimiser's."""
    g = solved.gait
    T, X, U = _collocation(solved)
    lim = LIMITS["spec"]
    tol = 1e-6
    assert np.all(np.abs(X[:2]) <= lim["q_max"] + tol)
    assert np.all(X[3] > 0)
    assert np.all(np.abs(U) <= lim["torque"] + tol)
    assert lim["T_min"] - tol <= T <= lim["T_max"] + tol
    p = g.p
    # step length from the point positions (not the swing-foot routine) and the speed
    foot = tl.points(X[:2, -1], p)[2]  # rows: stance foot, hip, swing foot
    D = float(foot[0])
    assert lim["D_min"] - tol <= D <= lim["D_max"] + tol
    assert abs(D / T - 0.5) < 1e-8
    assert abs(foot[1]) < 1e-8, "the swing foot is on the ground at T"
    # ground reaction from the momentum balance: F = d(momentum)/dt + M_tot g, by central differences
    mtot = p[3] + 2 * p[2]
    t = g.trajectory["t"]
    k = np.arange(5, len(t) - 5, 7)
    L, Lc = p[0], p[1]

    def com_x_y(q1, q2):
        hip = L * np.array([np.sin(q2), np.cos(q2)])
        stance = (L - Lc) * np.array([np.sin(q2), np.cos(q2)])
        swing = hip - Lc * np.array([np.sin(q2 - q1), np.cos(q2 - q1)])
        return (p[3] * hip + p[2] * stance + p[2] * swing) / mtot

    tr = g.trajectory
    com = np.array([com_x_y(a, b) for a, b in zip(tr["q1"], tr["q2"])])
    acc = np.gradient(np.gradient(com, t, axis=0), t, axis=0)
    Fn = mtot * (acc[k, 1] + p[5])
    Ft = mtot * acc[k, 0]
    assert np.all(Fn >= lim["fn_min"] - 0.5), f"smallest normal force {Fn.min():.2f} N"
    assert np.all(np.abs(Ft) <= lim["friction"] * Fn + 0.5)
    # swing-foot horizontal speed over the last 10 %, at the points where Table II imposes it (the
    # collocation points: between them the polynomial may exceed it a little, see the gait's report)
    i0 = int(0.9 * ELEMENTS) * DEGREE
    q1, q2, dq1, dq2 = X[:, i0:]
    vx = L * (np.cos(q2) * dq2 - np.cos(q2 - q1) * (dq2 - dq1))
    assert np.max(np.abs(vx)) <= lim["swing_speed"] + 1e-6
    assert solved.violations and max(solved.violations.values()) < 1e-6


def test_scot_recomputed_from_the_collocation_points(solved):
    """The reported SCOT (trapezoid on 20 samples per element of the solution's polynomials)
    against a 200-sample-per-element integration of the same polynomials; the optimiser's own
    Radau quadrature of the slacks differs by more, because |u dq1| has kinks inside elements."""
    from explorer.optimize import dense_solution

    T, X, U = _collocation(solved)
    p = solved.gait.p
    t, Xd, ud = dense_solution(T, X, U, per_element=200)
    weight = (p[3] + 2 * p[2]) * p[5]
    fine = float(np.trapezoid(np.abs(ud * Xd[:, 2]), t)) / (weight * solved.step_length)
    assert_close(solved.scot, fine, rtol=2e-4, what="SCOT")
    h = T / ELEMENTS
    quadrature = sum(h * QUAD[r] * abs(U[k * DEGREE + r] * X[2, k * DEGREE + r])
                     for k in range(ELEMENTS) for r in range(1, DEGREE + 1)) / (weight * solved.step_length)
    assert abs(quadrature - fine) / fine < 0.02
    assert solved.gait.figures["scot"] == solved.scot


def test_warm_start_converges_to_the_same_gait(solved):
    again = optimize_gait(speed=0.5, objective="scot", warm_start=solved.gait)
    assert again.success
    assert again.guess.startswith("warm start")
    assert_close(again.scot, solved.scot, rtol=1e-5, what="SCOT")
    assert again.iterations <= solved.iterations + 5


def test_builtin_gaits_order_coupling_and_regenerate():
    names = builtin_gaits()
    expected = [f"{o}-{BUILTIN_SPEED:.2f}" for o in BUILTIN_OBJECTIVES]
    assert sorted(names) == sorted(expected)
    gaits = {n.rsplit("-", 1)[0]: load_gait(n) for n in names}
    J = {k: g.figures["j_coup"] for k, g in gaits.items()}
    assert J["max-coupling"] >= J["scot"] - 1e-9 >= J["min-coupling"] - 2e-9
    assert J["max-coupling"] > J["min-coupling"]
    fresh = {name: parse_gait_text(text) for name, text in generate().items()}
    for fname, gait in fresh.items():
        shipped = load_gait(fname[:-5])
        assert gait.name == shipped.name == fname[:-5]
        for key in ("step_length", "step_period", "scot", "j_coup"):
            assert_close(gait.figures[key], shipped.figures[key], rtol=1e-6, atol=1e-9, what=f"{fname} {key}")
        assert_close(np.array(gait.alpha), np.array(shipped.alpha), rtol=1e-5, atol=1e-7, what=f"{fname} alpha")


def test_infeasible_speed_reported_with_evidence():
    result = optimize_gait(speed=0.75, objective="scot", max_attempts=2)
    assert not result.success and result.gait is None
    assert len(result.attempts) >= 2
    assert all(a["max_violation"] > 1e-6 or a["status"] != "Solve_Succeeded" for a in result.attempts)
    assert "no gait found at 0.75 m/s" in result.message


def test_minimum_peak_torque_exceeds_the_limit_at_075():
    """The feasibility objective: a gait at 0.75 m/s needs far more than the 15 N m of Table II."""
    result = optimize_gait(speed=0.75, objective="min-peak-torque")
    assert result.success, result.message
    T, X, U = _collocation(result)
    assert np.max(np.abs(U)) > 2 * LIMITS["spec"]["torque"]


@pytest.mark.parametrize("speed, length, why", [
    (0.5, 0.7, "period"), (0.5, 0.2, "step length"), (-1.0, None, "positive"), (3.0, None, "outside"),
    (float("nan"), None, "positive")])
def test_requests_refused_before_solving(speed, length, why):
    with pytest.raises(InfeasibleRequest, match=why):
        check_request(speed, length)


def test_cli_optimize_json_and_file(tmp_path, capsys):
    out = tmp_path / "g.json"
    assert main(["optimize", "--objective", "torque2", "--speed", "0.5", "--out", str(out), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("status", "step_length", "step_period", "speed", "scot", "j_coup", "iterations", "solve_time_s"):
        assert key in data
    assert data["status"] == "Solve_Succeeded"
    gait = load_gait(out)
    assert math.isclose(gait.figures["speed"], 0.5, rel_tol=1e-7)


def test_cli_refuses_and_never_writes_a_failed_solve(tmp_path, capsys):
    out = tmp_path / "g.json"
    assert main(["optimize", "--speed", "0.5", "--step-length", "0.7", "--out", str(out)]) == 2
    assert "period" in capsys.readouterr().err
    assert main(["optimize", "--speed", "0.8", "--out", str(out), "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["success"] is False
    assert not out.exists()
    assert main(["optimize", "--speed", "0.5", "--objective", "fastest"]) == 2


def test_failed_solve_is_not_a_gait(tmp_path):
    gait = load_gait("scot-0.40")
    data = gait.to_json()
    data["solver"]["success"] = False
    with pytest.raises(GaitError, match="not a gait"):
        parse_gait_text(json.dumps(data))
    from dataclasses import replace

    with pytest.raises(GaitError):
        save_gait(replace(gait, solver={**gait.solver, "success": False}), tmp_path / "x.json")
    assert not (tmp_path / "x.json").exists()


@pytest.mark.parametrize("speed, length", [(0.5, 0.35), (0.5, 0.45), (0.52, 0.35)])
def test_feasibility_screen_agrees_with_the_full_solve(speed, length):
    """The grid's screen (min-peak-torque first) reaches the same verdict, and the same gait, as the
    full multi-guess solve."""
    screened = optimize_gait(speed=speed, step_length=length, screen=True)
    full = optimize_gait(speed=speed, step_length=length)
    assert screened.success == full.success
    if full.success:
        assert_close(screened.scot, full.scot, rtol=1e-4, what="SCOT")
    else:
        assert screened.status == "screened-infeasible" and screened.gait is None
        assert "peak torque" in screened.message or "without a torque limit" in screened.message


def test_absolute_coupling_objectives_order_the_absolute_integral():
    """max-abs-coupling (c = c+ - c-, complementarity) and min-abs-coupling (slacks) bracket the
    SCOT gait's integral of |s w B3|, recomputed from the solution."""
    gaits = {o: optimize_gait(speed=0.5, objective=o) for o in ("max-abs-coupling", "scot", "min-abs-coupling")}
    assert all(r.success for r in gaits.values()), {o: r.message for o, r in gaits.items()}
    a = {o: r.gait.figures["j_coup_abs"] for o, r in gaits.items()}
    assert a["max-abs-coupling"] > a["scot"] > a["min-abs-coupling"] > 0
    assert gaits["max-abs-coupling"].gait.objective["coupling"] == "absolute"


def test_gait_names_say_what_was_solved():
    r = optimize_gait(speed=0.5, step_length=0.32, screen=True)
    assert r.success and r.gait.name == "scot-0.5-0.32"
    assert optimize_gait(speed=0.5, objective="torque2", name="mine").gait.name == "mine"


def _perturbations(T, X, U, D, p):
    """One way past each constraint of the table: ``name -> (T, X, U, v, D_fixed, W, limits)`` changes."""
    lim = LIMITS["spec"]
    end_reversed = X.copy()
    end_reversed[2:, -1] *= -1.0  # the pre-impact velocities reversed: the trailing foot is driven down
    dug_in = X.copy()
    dug_in[1, -2] += 0.02  # the last point but one: the swing foot below the ground
    assert tl.swing_foot(dug_in[:2, -2], dug_in[2:, -2], p)[2][0] < 0
    stopped = X.copy()
    stopped[2:, -1] = 0.0  # no velocity at the impact: neither descending nor an impulse
    return {
        "q-bounds": {"X": _set(X, (1, 40), lim["q_max"] + 0.05)},
        "dq2-positive": {"X": _set(X, (3, 40), -0.5)},
        "torque": {"U": _set(U, 40, lim["torque"] + 5.0)},
        "friction": {"limits": {**lim, "friction": 1e-3}},
        "normal-force": {"limits": {**lim, "fn_min": 1e3}},
        "swing-speed": {"limits": {**lim, "swing_speed": 1e-4}},
        "swing-clearance": {"X": dug_in},
        "torque-slew": {"limits": {**lim, "slew": 1.0}},
        "heel-strike": {"X": _set(X, (1, -1), X[1, -1] + 0.01)},
        "descending": {"X": stopped},
        "impact-impulse": {"X": stopped},
        "trailing-foot-lifts": {"X": end_reversed},
        "periodicity": {"X": _set(X, (0, 0), X[0, 0] + 0.01)},
        "step-length": {"limits": {**lim, "D_max": D - 0.02}},
        "step-period": {"limits": {**lim, "T_max": T - 0.02}},
        "speed": {"v": 0.6},
        "fixed-step-length": {"D_fixed": D + 0.05},
    }


def _set(a, where, value):
    out = np.array(a, dtype=float)
    out[where] = value
    return out


def test_constraint_table_recheck_names_each_violated_bound(solved):
    """Each constraint of the one table, pushed past its bound on a solved gait, is named by the NumPy
    re-check and by the NLP's own rows (two code paths over the same table); the solution itself passes both."""
    from explorer.optimize import CONSTRAINT_TABLE
    from explorer.optimize.guesses import initial_clearance_weights
    from explorer.optimize.nlp import check_solution, nlp_violations, pack, transcription

    T, X, U = _collocation(solved)
    p = solved.gait.p
    D = solved.step_length
    tr = transcription("scot", "spec", True)
    W = initial_clearance_weights()
    cases = _perturbations(T, X, U, D, p)
    # the HZD-consistent rows: tests/test_hzd_nlp.py
    assert set(cases) == {c.name for c in CONSTRAINT_TABLE if not c.hzd}, "every constraint of the table has a case here"

    def both(T_, X_, U_, v, D_fixed, limits=None):
        _d, viol, _a = check_solution(tr, T_, X_, U_, p, v, D_fixed, W, limits=limits)
        P = np.concatenate([p, [v, D_fixed], W])
        return viol, nlp_violations(tr, pack(tr, T_, X_, U_, p), P)

    viol, nlp = both(T, X, U, 0.5, D)
    assert max(viol.values()) < 1e-6 and max(nlp.values()) < 1e-6, (viol, nlp)
    assert set(viol) == set(nlp) - {"dynamics", "slack"} == set(cases)  # the collocation and slack rows aside
    for name, change in cases.items():
        args = {"T": T, "X": X, "U": U, "v": 0.5, "D_fixed": D, **change}
        limits = args.pop("limits", None)
        viol, nlp = both(args["T"], args["X"], args["U"], args["v"], args["D_fixed"], limits)
        assert viol[name] > 1e-4, f"the re-check does not name {name}: {viol}"
        if limits is None:  # the NLP was built with the preset's limits: its rows see the moved solution
            assert nlp[name] > 1e-4, f"the NLP's rows do not name {name}: {nlp}"


def test_objective_registry_serves_the_command_lines_and_the_grid(capsys):
    from explorer.optimize import OBJECTIVE_REGISTRY, OBJECTIVES
    from explorer.study.run import StudyError, check_default_solver

    assert OBJECTIVES == tuple(OBJECTIVE_REGISTRY)
    for argv in (["optimize", "--help"], ["study", "grid", "--help"]):
        with pytest.raises(SystemExit):
            main(argv)
        text = "".join(capsys.readouterr().out.split())  # argparse wraps lines, also at hyphens
        for o in OBJECTIVE_REGISTRY.values():
            assert "".join(f"{o.name} ({o.description})".split()) in text, (argv, o.name)
    with pytest.raises(StudyError, match="unknown objective 'fastest'.*min-impact-loss"):
        check_default_solver("fastest", "spec")
    assert main(["optimize", "--objective", "fastest", "--speed", "0.5"]) == 2
    assert "known: " + ", ".join(OBJECTIVES) in capsys.readouterr().err


def test_the_package_names_are_the_functions_not_submodules():
    """Every public name of explorer.optimize, read after the submodules are loaded, is what it says
    (a submodule named like an exported function would shadow it)."""
    import types

    import explorer.optimize as package
    from explorer.optimize import optimize_gait as _loads_every_submodule  # noqa: F401

    for name in package.__all__:
        assert not isinstance(getattr(package, name), types.ModuleType), name
    assert callable(package.transcription) and callable(package.optimize_gait)
