"""n-DOF gait optimisation (three-link): a solved gait satisfies its constraints recomputed in NumPy, is
periodic through the impact map, walks open loop to its own end state, and the command line writes it
(or refuses an infeasible request with a clear message, writing nothing)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from explorer.cli import main
from explorer.model_gait import load_model_gait
from explorer.optimize.collocation import ELEMENTS, basis, element_points
from explorer.optimize.ndof_driver import NDofResult, optimize_model_gait
from explorer.optimize.ndof_models import model_spec
from explorer.optimize.ndof_nlp import defects_between, recheck_ndof

SPEED = 0.5


@pytest.fixture(scope="module")
def solved() -> NDofResult:
    r = optimize_model_gait("three-link", SPEED, "scot")
    assert r.success, r.message
    return r


def test_solution_rechecked(solved: NDofResult) -> None:
    g = solved.gait
    assert g is not None
    spec = model_spec("three-link")
    X = np.vstack([g.q.T, g.dq.T])
    defect, _every, viol, _active = recheck_ndof(spec, "spec", "scot", g.figures["step_period"], X, g.u.T, g.alpha,
                                                 g.p, SPEED)
    assert defect < 1e-6 and max(viol.values()) < 1e-6, viol
    assert g.figures["speed"] == pytest.approx(SPEED, rel=1e-9)
    lim = spec.limits("spec")
    assert np.max(np.abs(g.u)) <= lim["torque_u_hip"] + 1e-6
    assert g.fit_error < 1e-8  # HZD-consistent: the constraints hold at every node
    q_plus, dq_plus, _impulse, _foot = spec.numpy.impact_map(g.q[-1], g.dq[-1], g.p)
    np.testing.assert_allclose(np.concatenate([q_plus, dq_plus]), g.x_plus, atol=1e-7)
    theta = g.q @ np.array(g.phase)
    assert np.all(np.diff(theta) > 0) and theta[0] == pytest.approx(g.theta_start)
    assert defects_between(spec, g.figures["step_period"], X, g.u.T, g.alpha, g.p) < 0.5  # rad/s^2


def test_basis_derivative_against_finite_differences() -> None:
    """The Lagrange basis derivative used between the points (defects_between) against central differences."""
    from explorer.optimize.collocation import MIDPOINTS, basis_derivative

    tau = np.linspace(0.0, 1.0, 7)
    for j in range(4):  # the derivative basis against finite differences of the basis
        fd = (basis(tau + 1e-6)[:, j] - basis(tau - 1e-6)[:, j]) / 2e-6
        np.testing.assert_allclose(basis_derivative(tau)[:, j], fd, atol=1e-6)
    assert np.all((MIDPOINTS > 0) & (MIDPOINTS < 1))


def test_open_loop_walks_to_its_end(solved: NDofResult) -> None:
    """The optimised torque (its collocation polynomials) applied open loop from x+ reaches x- at T."""
    g = solved.gait
    assert g is not None
    spec = model_spec("three-link")
    n, T = spec.n, g.figures["step_period"]
    h = T / ELEMENTS

    def u_of(t: float) -> np.ndarray:
        k = min(int(t / h), ELEMENTS - 1)
        return (g.u[element_points(k)].T @ basis(np.array([t / h - k]))[0])

    def f(t: float, x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[n:], spec.numpy.forward_dynamics(x[:n], x[n:], u_of(t), g.p)])

    sol = solve_ivp(f, (0.0, T), g.x_plus, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(sol.y[:, -1], g.x_minus, atol=5e-3)


def test_cli_writes_model_gait(tmp_path: Path, capsys: pytest.CaptureFixture[str], solved: NDofResult) -> None:
    out = tmp_path / "g.json"
    assert main(["optimize", "--model", "three-link", "--speed", str(SPEED), "--objective", "scot",
                 "--out", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["success"] and report["written"] == str(out)
    g = load_model_gait(out)
    assert g.model == "three-link" and g.alpha.shape == (2, 7)


@pytest.mark.parametrize("argv, message", [
    (["--speed", "5"], "outside"),
    (["--speed", "1.5"], "gaits from 0.30 to 1.20 m/s"),  # inside the D / T box, above the swept range
    (["--speed", "0.5", "--objective", "min-peak-torque"], "not available for three-link"),
    (["--speed", "0.5", "--step-length", "0.4"], "two-link options"),
])
def test_cli_refuses(tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str) -> None:
    out = tmp_path / "g.json"
    assert main(["optimize", "--model", "three-link", *argv, "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_sweep_table_says_what_bounds_each_speed() -> None:
    from explorer.optimize.ndof_models import SPEC_SPEED_RANGES, speed_range_text
    from explorer.optimize.ndof_range import SweepPoint, sweep_table

    pts = [SweepPoint(0.5, True, {"step_length": 0.32, "step_period": 0.64, "scot": 0.02}, ["swing-speed"], [], 1.0),
           SweepPoint(1.3, False, {}, [], [("Infeasible_Problem_Detected", "swing-clearance", 1.2e-3)], 9.0)]
    table = sweep_table(pts).splitlines()
    assert table[2].startswith("| 0.50 | yes | 0.320 | 0.640 | 0.0200 | active: swing-speed")
    assert "Infeasible_Problem_Detected, worst swing-clearance (0.0012)" in table[3]
    lo, hi, _none = SPEC_SPEED_RANGES["three-link"]
    assert lo < SPEED < hi and f"mid-point {(lo + hi) / 2:.2f}" in speed_range_text("three-link")


def test_min_abs_coupling_from_the_scot_gait(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                            solved: NDofResult) -> None:
    """``optimize --objective min-abs-coupling`` solves the SCOT gait first and starts from it; IPOPT's objective
    equals the objective recomputed in NumPy with the slacks replaced by |c| (every slack tight), its quadrature
    of |c| agrees with the dense figure ``j_coup_abs``, and the gait is no more coupled in absolute value than the
    SCOT gait it started from."""
    from explorer.optimize.ndof_nlp import recompute_objective

    out = tmp_path / "abs.json"
    assert main(["optimize", "--model", "three-link", "--speed", str(SPEED), "--objective", "min-abs-coupling",
                 "--out", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["success"] and report["attempts"][0]["guess"] == "warm start from scot-0.50"
    g, scot = load_model_gait(out), solved.gait
    assert scot is not None and g.objective["name"] == "min-abs-coupling"
    X = np.vstack([g.q.T, g.dq.T])
    T = g.figures["step_period"]
    value = recompute_objective(model_spec("three-link"), "min-abs-coupling", T, X, g.u.T, g.alpha, g.p)
    assert value == pytest.approx(g.objective["optimiser_value"], rel=1e-6, abs=1e-9)
    assert g.objective["recomputed_value"] == pytest.approx(value)
    reg = g.objective["regularizer"] * g.figures["torque2"]  # the torque term the objective adds
    # the Radau quadrature of |c| at the points (the NLP's) against the dense trapezoid (20 samples per element):
    # |c| has a kink wherever c changes sign, which the quadrature does not resolve (they differ by 6 % here)
    assert value - reg == pytest.approx(g.figures["j_coup_abs"], rel=0.1)
    assert g.figures["j_coup_abs"] <= scot.figures["j_coup_abs"] + 1e-6
    assert abs(g.figures["j_coup"]) <= g.figures["j_coup_abs"] + 1e-12


def test_recheck_against_narrowed_limits() -> None:
    """The re-check takes the limits a gait was solved under: the shipped SCOT gait (D = 0.469 m, T = 0.670 s)
    passes under the preset and violates a step length fixed 1 cm longer and a period bound 0.02 s
    shorter by those amounts, every other row as under the preset."""
    spec = model_spec("three-link")
    g = load_model_gait("three-link/scot-0.70")
    X, T, D = np.vstack([g.q.T, g.dq.T]), g.figures["step_period"], g.figures["step_length"]

    def recheck(**kw: Any) -> tuple[dict[str, float], list[str]]:
        _d, _e, viol, active = recheck_ndof(spec, "spec", "scot", T, X, g.u.T, g.alpha, g.p, g.constraints["speed"],
                                            **kw)
        return viol, active

    preset, active = recheck()
    assert preset["step-length"] == preset["step-period"] == 0.0 and "step-length" not in active
    lim = {**spec.limits("spec"), "D_min": D + 0.01, "D_max": D + 0.01, "T_max": T - 0.02}
    narrowed, active_n = recheck(limits=lim)
    assert narrowed["step-length"] == pytest.approx(0.01, rel=1e-9)
    assert narrowed["step-period"] == pytest.approx(0.02, rel=1e-9)
    assert {k: v for k, v in narrowed.items() if k not in ("step-length", "step-period")} == \
        {k: v for k, v in preset.items() if k not in ("step-length", "step-period")}
    assert {"step-length", "step-period"} <= set(active_n)


def test_transcription_bounds_under_narrowed_limits(solved: NDofResult) -> None:
    """The NLP's bounds under limits come from the table's rows: the preset's reproduce the built ones exactly,
    narrowed step-length and period limits move the step-length row and the period's bound only, and limits that
    would add a row (a mid-step clearance the three-link has not) are refused."""
    from explorer.optimize.ndof_nlp import NDOF_HZD_DEGREE, ndof_transcription

    tr = ndof_transcription("three-link", "scot", "spec", NDOF_HZD_DEGREE)  # the fixture's (cached)
    built = (tr.lbz, tr.ubz, tr.lbg, tr.ubg)
    lim = model_spec("three-link").limits("spec")
    for got, want in zip(tr.bounds(dict(lim)), built):
        np.testing.assert_array_equal(got, want)
    lbz, ubz, lbg, ubg = tr.bounds({**lim, "D_min": 0.5, "D_max": 0.5, "T_min": 0.6, "T_max": 1.0})
    step = np.array([n == "step-length" for n in tr.g_names])
    assert step.sum() == 1 and lbg[step] == ubg[step] == 0.5
    np.testing.assert_array_equal(lbg[~step], tr.lbg[~step])
    np.testing.assert_array_equal(ubg[~step], tr.ubg[~step])
    assert (lbz[0], ubz[0]) == (0.6, 1.0) and tr.z_names[0] == "step-period"
    np.testing.assert_array_equal(lbz[1:], tr.lbz[1:])
    np.testing.assert_array_equal(ubz[1:], tr.ubz[1:])
    with pytest.raises(ValueError, match="mid-step-clearance"):
        tr.bounds({**lim, "clearance": 0.02})


def test_nlp_rows_and_recheck_agree(solved: NDofResult) -> None:
    """The NLP's own view of the solution (its g against its bounds, and its variable bounds) and the NumPy re-check
    of the same table's rows report the same violations, constraint by constraint (the rows whose re-check is not
    scaled)."""
    from explorer.optimize.ndof_driver import _pack
    from explorer.optimize.ndof_nlp import NDOF_HZD_DEGREE, ndof_transcription

    g = solved.gait
    assert g is not None
    tr = ndof_transcription("three-link", "scot", "spec", NDOF_HZD_DEGREE)
    X, T = np.vstack([g.q.T, g.dq.T]), g.figures["step_period"]
    z = _pack(tr, T, X, g.u.T, g.alpha, g.p)
    ix = tr.index
    z[0], z[ix["X"]:ix["U"]], z[ix["U"]:ix["S"]] = T, X.T.ravel(), g.u.ravel()  # the solution itself, not clipped
    gv = np.array(tr.solver.get_function("nlp_g")(z, np.concatenate([g.p, [SPEED]]))).ravel()
    own: dict[str, float] = {}
    for names, val, lo, hi in ((tr.g_names, gv, tr.lbg, tr.ubg), (tr.z_names, z, tr.lbz, tr.ubz)):
        for name, e in zip(names, np.maximum(np.maximum(lo - val, val - hi), 0.0)):
            own[name] = max(own.get(name, 0.0), float(e))
    _d, _e, viol, _a = recheck_ndof(model_spec("three-link"), "spec", "scot", T, X, g.u.T, g.alpha, g.p, SPEED)
    unscaled = set(viol) - {"torque", "torque-slew"}
    assert unscaled <= set(own) and len(unscaled) >= 15 and max(own.values()) > 0
    for name in unscaled:  # abs: two evaluations of a violation at rounding (periodicity 2.8e-12 against 3.9e-12)
        assert viol[name] == pytest.approx(own[name], rel=1e-6, abs=1e-11), name


def test_end_rows_are_one_table() -> None:
    """The two-link's and the n-DOF models' constraint tables hold the same end-row objects, in the same order (so
    the two NLPs and their re-checks cannot drift apart), and only the n-DOF table has rows between the points."""
    from explorer.optimize.constraints import END_CONSTRAINTS, TABLE
    from explorer.optimize.ndof_constraints import ndof_table

    for table in (TABLE, ndof_table("three-link"), ndof_table("five-link")):
        assert [c for c in table if any(c is e for e in END_CONSTRAINTS)] == list(END_CONSTRAINTS)
    assert not [c for c in TABLE + ndof_table("three-link") if c.stage == "midpoint"]
    assert [c.name for c in ndof_table("five-link") if c.stage == "midpoint"] == [
        "equations-of-motion-between", "virtual-constraint-between", "dynamics-between", "normal-force-between"]


def test_shared_subexpressions_are_the_same_nlp() -> None:
    """``ndof_transcription`` (by default the common subexpressions of f and g shared before differentiation) is the
    same NLP as the graph as built (``cse=False``, the default before): the objective, the constraints, their Jacobian and the Hessian of the Lagrangian
    agree at random points within the bounds, to rounding."""
    from explorer.optimize.ndof_nlp import NDOF_HZD_DEGREE, ndof_transcription

    plain = ndof_transcription("three-link", "scot", "spec", NDOF_HZD_DEGREE, cse=False)
    shared = ndof_transcription("three-link", "scot", "spec", NDOF_HZD_DEGREE)
    assert plain.g_names == shared.g_names and plain.n_z == shared.n_z
    np.testing.assert_array_equal(plain.lbg, shared.lbg)
    np.testing.assert_array_equal(plain.lbz, shared.lbz)
    rng = np.random.default_rng(3)
    p = np.concatenate([model_spec("three-link").numpy.DEFAULTS, [SPEED]])
    lo, hi = np.maximum(plain.lbz, -2.0), np.minimum(plain.ubz, 2.0)
    for _ in range(2):
        z = lo + (hi - lo) * rng.random(plain.n_z)
        lam = rng.standard_normal(len(plain.lbg))
        for name, args in (("nlp_f", (z, p)), ("nlp_g", (z, p)), ("nlp_jac_g", (z, p)),
                           ("nlp_hess_l", (z, p, 1.0, lam))):
            a = plain.solver.get_function(name)(*args)
            b = shared.solver.get_function(name)(*args)
            a, b = (a if isinstance(a, tuple | list) else [a]), (b if isinstance(b, tuple | list) else [b])
            for x, y in zip(a, b):
                x, y = ca.DM(x), ca.DM(y)
                assert x.sparsity() == y.sparsity(), name
                xv, yv = np.array(x.nonzeros()), np.array(y.nonzeros())
                np.testing.assert_allclose(yv, xv, rtol=1e-9, atol=1e-9 * max(1.0, float(np.max(np.abs(xv)))))
