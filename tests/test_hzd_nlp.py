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
from explorer.optimize.hzd import HZD_DEGREE, hzd_violations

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


def test_the_recheck_catches_a_wrong_constraint():
    g = load_gait(BUILTIN[0])
    X, ddq = _collocation(g)
    alpha = np.array(g.alpha)
    ok = hzd_violations(X, ddq, alpha)
    assert max(ok.values()) < 1e-6, ok
    interior = alpha.copy()
    interior[len(alpha) // 2] += 1e-3
    assert hzd_violations(X, ddq, interior)["virtual-constraint"] > 1e-5
    end = alpha.copy()
    end[-2] += 1e-3  # the end slope no longer matches the pre-impact state
    assert hzd_violations(X, ddq, end)["impact-invariance"] > 1e-3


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
