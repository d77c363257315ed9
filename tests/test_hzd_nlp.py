"""HZD-consistent optimisation: the closed loop walks the optimiser's gait (every built-in gait), the
NumPy re-check of the virtual-constraint conditions catches a wrong constraint, and a relaxed
preset is named in every output it produces."""

from __future__ import annotations

import json

import numpy as np
import pytest
from utils import assert_close

import explorer.generated.two_link as tl
from explorer.analysis.floquet import floquet
from explorer.builtin import BUILTIN_OBJECTIVES, BUILTIN_SPEED, relaxed_table
from explorer.cli import main
from explorer.gait import builtin_gaits, load_gait
from explorer.hzd import impact_invariant_constraint
from explorer.model import load_model
from explorer.optimize import optimize_gait
from explorer.optimize.hzd import HZD_DEGREE

BUILTIN = builtin_gaits()


def _collocation(gait):
    c = gait.extra["collocation"]
    X = np.array(c["X"]).T
    U = np.array(c["U"])
    ddq = np.array([tl.forward_dynamics(X[:2, i], X[2:, i], np.array([U[i]]), gait.p) for i in range(X.shape[1])]).T
    return X, ddq


def test_every_builtin_gait_is_hzd_consistent_at_the_builtin_speed():
    assert sorted(BUILTIN) == sorted(f"{o}-{BUILTIN_SPEED:.2f}" for o in BUILTIN_OBJECTIVES)
    for name in BUILTIN:
        g = load_gait(name)
        assert g.solver["hzd_consistent"] is True, name
        assert len(g.alpha) == HZD_DEGREE + 1
        assert g.fit_error < 1e-4, f"{name}: fit error {g.fit_error:.2e} rad"


@pytest.mark.parametrize("name", BUILTIN)
def test_closed_loop_walks_the_optimised_gait(name):
    """Targets of the HZD-consistent solve: the closed-loop limit cycle (Newton on the walker's
    Poincare map) within 1e-3 of the optimiser's post-impact state, SCOT and J_coup within 1 %, stable."""
    g = load_gait(name)
    f = floquet(g)
    assert f.ok, f.message
    assert f.distance_to_optimised < 1e-3, f"{name}: fixed point {f.distance_to_optimised:.2e} from the optimiser's"
    for key in ("scot", "j_coup"):
        assert_close(f.closed_loop[key], g.figures[key], rtol=0.01, what=f"{name} closed-loop {key}")
    assert f.stable, f"{name}: largest multiplier {f.largest:.4f}"


def test_the_solved_constraint_is_impact_invariant():
    """The first two and last two coefficients rebuilt by the impact map from the pre-impact state
    (the construction of explorer.hzd) equal the solved ones: a second code path."""
    model = load_model("two-link")
    for name in BUILTIN:
        g = load_gait(name)
        X, _ = _collocation(g)
        x_minus = X[:, -1]
        rebuilt = impact_invariant_constraint(model, g.p, x_minus[:2], float(x_minus[2] / x_minus[3]),
                                              list(g.alpha[2:-2]))
        assert_close(rebuilt.bezier.alpha, g.alpha, rtol=0, atol=1e-6, what=f"{name} alpha")
        assert_close([rebuilt.q2_start, rebuilt.q2_end], [g.q2_start, g.q2_end], rtol=0, atol=1e-8,
                     what=f"{name} phase range")


def _hzd_views(name):
    """The NumPy re-check ``(violations, active)`` and the NLP's own rows (violations; two code paths over the one
    constraint table) of the shipped gait ``name``, as functions ``(alpha, X) -> ...`` of its coefficients and states."""
    from explorer.optimize.guesses import initial_clearance_weights
    from explorer.optimize.nlp import check_solution, nlp_violations, pack, transcription

    g = load_gait(name)
    c = g.extra["collocation"]
    T, U, v, W = c["T"], np.array(c["U"]), g.constraints["speed"], initial_clearance_weights()
    # called as optimize_gait calls it, so that the cached build is shared
    tr = transcription(g.objective["name"], "spec", False, watch=False, hzd=HZD_DEGREE, expect_infeasible=False)

    def z_of(alpha, X):
        z = pack(tr, T, X, U, g.p)
        z[tr.index["A"]:] = alpha
        return z

    def recheck(alpha, X):
        return check_solution(tr, T, X, U, g.p, v, None, W, z=z_of(alpha, X))[1:]

    def nlp(alpha, X):
        return nlp_violations(tr, z_of(alpha, X), np.concatenate([g.p, [v, 0.0], W]))

    return tr, np.array(g.alpha), np.array(c["X"]).T, recheck, nlp


HZD_ROWS = ("virtual-constraint", "impact-invariance", "phase-span")


@pytest.mark.parametrize("name", BUILTIN)
def test_the_hzd_rows_recheck_the_shipped_gaits(name):
    """Every shipped gait passes the rows of the constraint table, the virtual constraint's among them, in NumPy and in
    the NLP; the NumPy re-check gives the violations and active constraints recorded when the gait was solved."""
    g = load_gait(name)
    _tr, alpha, X, recheck, nlp = _hzd_views(name)
    (viol, active), own = recheck(alpha, X), nlp(alpha, X)
    assert set(HZD_ROWS) <= set(viol) and set(HZD_ROWS) <= set(own)
    assert max(viol.values()) < 1e-6, viol
    assert max(own[n] for n in HZD_ROWS) < 1e-6, own
    assert set(viol) == set(g.solver["violations"]) and active == g.solver["active"]
    for key, value in g.solver["violations"].items():
        assert_close(viol[key], value, rtol=0, atol=1e-12, what=f"{name} {key}")


def test_the_recheck_catches_a_wrong_constraint():
    """A wrong interior coefficient is named ``virtual-constraint``, a wrong end slope ``impact-invariance``, a phase
    that does not advance ``phase-span``, by the NumPy re-check and by the NLP's rows alike."""
    _tr, alpha, X, recheck, nlp = _hzd_views(f"scot-{BUILTIN_SPEED:.2f}")
    interior = alpha.copy()
    interior[len(alpha) // 2] += 1e-3
    end = alpha.copy()
    end[-2] += 1e-3  # the end slope no longer matches the pre-impact state
    back = X.copy()
    back[1, -1] = X[1, 0] - 0.01
    for view in (lambda a, x: recheck(a, x)[0], nlp):
        assert view(interior, X)["virtual-constraint"] > 1e-5
        assert view(end, X)["impact-invariance"] > 1e-3
        assert view(alpha, back)["phase-span"] > 1e-2
    assert recheck(alpha, back)[0]["virtual-constraint"] == np.inf  # tau is undefined: the re-check fails it outright


def test_a_shipped_gait_resolves_to_its_own_objective():
    """Warm-started from itself, the HZD-consistent solve of a shipped gait returns to its objective (solver
    tolerance): the table's rows define the same problem the gait was solved under."""
    g = load_gait(f"scot-{BUILTIN_SPEED:.2f}")
    r = optimize_gait(speed=BUILTIN_SPEED, objective="scot", warm_start=g, hzd=True, max_attempts=1)
    assert r.success and r.gait is not None, r.message
    stored = g.solver["attempts"][-1]["objective"]
    assert_close(r.gait.solver["attempts"][-1]["objective"], stored, rtol=1e-8, what="objective")


def test_relaxed_preset_is_named_in_every_output(tmp_path, capsys):
    preset = "relaxed-torque-65"
    r = optimize_gait(speed=0.75, objective="scot", preset=preset, max_attempts=2)
    assert r.success, r.message
    assert preset in r.gait.name and r.to_json()["preset"] == preset
    assert r.gait.constraints["preset"] == preset and r.gait.constraints["torque"] == 65.0
    table = relaxed_table([r.gait], preset)
    assert preset in table.splitlines()[0] and preset in table
    out = tmp_path / "g.json"
    assert main(["optimize", "--speed", "0.75", "--preset", preset, "--warm-start", str(_save(r.gait, tmp_path)),
                 "--out", str(out), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["preset"] == preset
    written = load_gait(out)
    assert preset in written.name and written.constraints["preset"] == preset


def _save(gait, tmp_path):
    from explorer.gait import save_gait

    path = tmp_path / "warm.json"
    save_gait(gait, path)
    return path
