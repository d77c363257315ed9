"""The n-DOF analyses around the RoA: the terrain study (reproducible with its seed, the two-link's terrains), the
Floquet verdict of every built-in gait, the rank correlation's interval, and the command line with --model."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from explorer.analysis.model_robustness import floquet_row, spearman_interval
from explorer.analysis.model_terrain import model_terrain_study, terrain_trials, tolerance_options
from explorer.analysis.terrain import terrain_seeds
from explorer.cli import main
from explorer.model_cycle import closed_loop_cycle
from explorer.model_gait import builtin_model_gaits, load_model_gait
from explorer.model_walk import walk
from explorer.simulate import terrain_heights

# the five-link max-coupling gait solved before the swing-foot clearance from mid-step on: no closed-loop cycle
EARLY_TOUCHDOWN = Path(__file__).parent / "fixtures" / "five-link-max-coupling-0.50-early-touchdown.json"


def test_terrain_study_is_reproducible_and_walks_the_seeded_terrains() -> None:
    g = load_model_gait("scot-0.70", "three-link")
    a = model_terrain_study([g], sigmas_cm=(0.5, 1.0), trials=3, steps=40, seed=7)
    b = model_terrain_study([g], sigmas_cm=(0.5, 1.0), trials=3, steps=40, seed=7)
    assert [r["steps_completed"] for r in a["rows"]] == [r["steps_completed"] for r in b["rows"]]
    c = model_terrain_study([g], sigmas_cm=(0.5, 1.0), trials=3, steps=40, seed=8)
    assert [r["steps_completed"] for r in a["rows"]] != [r["steps_completed"] for r in c["rows"]]
    # trial 1 of level 1 is the walk on terrain_heights with the two-link study's seed for (seed, level, trial)
    x = closed_loop_cycle(g).cycle.x_star
    s = terrain_seeds(7, 1, 3)[1]
    w = walk(g, 40, x0=x, terrain=terrain_heights(40, 0.01, s))
    assert a["rows"][1]["steps_completed"][1] == w.steps_completed
    assert terrain_trials(g, 0.0, trials=2, steps=10, seed=0, level=0, x0=x)[0] == [10, 10]  # level ground



DOCS = Path(__file__).parent.parent / "docs" / "models-robustness"
# docs/models-robustness.md, the built-in gaits' terrain table (20 terrains of 300 steps, seed 0): mean steps at
# 1 and 2 cm (levels 2 and 3 of 0.25, 0.5, 1, 2 cm), the short walks of the table
BUILTIN_TERRAIN_1_2_CM = {"scot-0.70": (22.75, 12.8), "max-coupling-0.70": (14.6, 6.55),
                          "min-coupling-0.70": (12.4, 6.5)}


def test_the_shipped_three_link_terrain_figures_are_what_the_walker_gives() -> None:
    """The page's built-in terrain rows at 1 and 2 cm and the 0.75 m/s comparison's walks at 1 cm (compare.json,
    steps per trial) are recomputed: one trial more or less of a step moves a mean by 0.05."""
    o = tolerance_options()
    for name, means in BUILTIN_TERRAIN_1_2_CM.items():
        g = load_model_gait(name, "three-link")
        x = closed_loop_cycle(g, options=o).cycle.x_star
        got = [np.mean(terrain_trials(g, s, trials=20, steps=300, seed=0, level=j, x0=x)[0])
               for j, s in ((2, 1.0), (3, 2.0))]
        assert np.allclose(got, means, rtol=0, atol=1e-9), (name, got)
    shipped = json.loads((DOCS / "three-link-0.75" / "compare.json").read_text())["terrain"]
    for row in shipped["rows"]:
        if row["sigma_cm"] != 1.0:
            continue
        g = load_model_gait(DOCS / "three-link-0.75" / "gaits" / f"{row['gait']}.json")
        x = closed_loop_cycle(g, options=o).cycle.x_star
        level = shipped["sigmas_cm"].index(1.0)
        done = terrain_trials(g, 1.0, trials=20, steps=shipped["steps"], seed=shipped["seed"], level=level, x0=x)[0]
        assert done == row["steps_completed"], row["gait"]

@pytest.mark.parametrize("model", ["three-link", "five-link"])
def test_floquet_verdict_of_every_builtin_gait(model: str) -> None:
    for name in builtin_model_gaits(model):
        row = floquet_row(load_model_gait(name, model))
        assert row["verdict"] == "stable" and 0.2 < row["spectral_radius"] < 0.9  # five-link max-coupling 0.35
        assert abs(row["spectral_radius"] - row["zero_dynamics_multiplier"]) < 2e-3


def test_spearman_interval() -> None:
    x = np.arange(12.0)
    r = spearman_interval(x, x**3, seed=1, resamples=200)
    assert r["rho"] == pytest.approx(1.0) and r["lo"] == pytest.approx(1.0) and r["n"] == 12
    rng = np.random.default_rng(0)
    u, v = rng.normal(size=40), rng.normal(size=40)
    a, b = spearman_interval(u, v, seed=3, resamples=300), spearman_interval(u, v, seed=3, resamples=300)
    assert a == b and a["lo"] < a["rho"] < a["hi"] and a["lo"] < 0 < a["hi"]  # independent: the interval holds 0
    assert np.isnan(spearman_interval([1.0, 2.0], [2.0, 1.0])["rho"])  # too few pairs


def test_cli_with_model(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["roa", "--model", "three-link", "--gait", "scot-0.70", "--phase", "20", "--intervals", "10",
                 "--json"]) == 0
    js = json.loads(capsys.readouterr().out)
    assert js["model"] == "three-link" and len(js["lower"]) == 11 and js["tightest_bound"] < 0
    assert main(["floquet", "--model", "five-link", "--gait", "scot-0.50"]) == 0
    assert "stable" in capsys.readouterr().out
    assert main(["floquet", "--model", "five-link", "--gait", str(EARLY_TOUCHDOWN)]) == 1  # no closed-loop cycle
    assert main(["roa", "--model", "three-link", "--gait", "scot-0.50", "--phase", "20"]) == 2  # a five-link name


def test_torso_mass_mismatch_changes_the_speed() -> None:
    from explorer.analysis.model_mismatch import mismatch_study

    res = mismatch_study(load_model_gait("scot-0.70", "three-link"), (0.0, 10.0))
    zero, heavier = res["rows"]
    assert not zero["falls"] and abs(zero["speed_error"]) < 1e-9  # the nominal plant walks the nominal cycle
    assert not heavier["falls"] and 0.02 < heavier["speed_error"] < 0.08  # +0.045 m/s (docs/models-robustness.md)


def test_speed_regulation_on_level_ground_is_the_cycle() -> None:
    from explorer.analysis.model_speed import speed_regulation

    g = load_model_gait("scot-0.70", "three-link")
    (flat,) = speed_regulation([g], sigma_cm=0.0, steps=10)
    assert flat["steps"] == 10 and flat["speed_std"] < 1e-7
    assert abs(flat["speed_mean"] - 0.70) < 1e-3 and abs(flat["scot_mean"] - g.figures["scot"]) < 1e-3
    (rough,) = speed_regulation([g], sigma_cm=0.25, steps=30, seed=2)
    assert rough["speed_std"] > 1e-3  # the terrain spreads the step velocity


def test_terrain_study_names_a_gait_without_a_limit_cycle_and_studies_the_others(capsys) -> None:
    """A five-link gait without a closed-loop cycle (the max-coupling gait solved before the clearance from mid-step
    on, a test fixture: its swing foot touches down early in step 1): the study (and `study terrain --model
    five-link --gaits`) skips it with the reason instead of stopping with an error after the other gaits' work;
    with no gait left the command exits 1."""
    bad = load_model_gait(EARLY_TOUCHDOWN)
    good = load_model_gait("scot-0.50", "five-link")
    res = model_terrain_study([bad, good], sigmas_cm=(0.1,), trials=2, steps=5, seed=0)
    assert [r["gait"] for r in res["rows"]] == ["scot-0.50"]
    assert [k["gait"] for k in res["skipped"]] == ["max-coupling-0.50"] and "invalid impact" in res["skipped"][0]["reason"]
    argv = ["study", "terrain", "--model", "five-link", "--sigmas", "0.1", "--terrains", "2", "--steps", "5"]
    assert main([*argv, "--gaits", f"{EARLY_TOUCHDOWN},scot-0.50"]) == 0
    out = capsys.readouterr().out
    assert "scot-0.50 sigma 0.10 cm" in out and "max-coupling-0.50: not studied" in out
    assert main([*argv, "--gaits", str(EARLY_TOUCHDOWN)]) == 1
    assert "not studied" in capsys.readouterr().out


def test_study_terrain_with_a_model_walks_at_the_rtol_given(capsys) -> None:
    """`study terrain --model three-link --rtol R` integrates at R (it walked at 1e-8 whatever was given): the study
    records R, and its trials are the walks at R (absolute tolerance R * 1e-2) from the limit cycle found at R; a
    tolerance out of range is refused."""
    from explorer.analysis.model_terrain import tolerance_options

    g = load_model_gait([n for n in builtin_model_gaits("three-link") if n.startswith("scot")][0], "three-link")
    argv = ["study", "terrain", "--model", "three-link", "--gaits", g.name, "--sigmas", "1.0", "--terrains", "2",
            "--steps", "6", "--seed", "3", "--json"]
    assert main([*argv, "--rtol", "1e-5"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["rtol"] == 1e-5
    o = tolerance_options(1e-5)
    assert o.rtol == 1e-5 and o.atol == pytest.approx(1e-7, rel=1e-12)
    x = closed_loop_cycle(g, options=o).cycle.x_star
    walks = [walk(g, 6, options=o, x0=x, terrain=terrain_heights(6, 0.01, s)) for s in terrain_seeds(3, 0, 2)]
    assert res["rows"][0]["steps_completed"] == [w.steps_completed for w in walks]
    x_loose, x_tight = (closed_loop_cycle(g, options=tolerance_options(r)).cycle.x_star for r in (1e-5, 1e-8))
    assert not np.array_equal(x_loose, x_tight)  # the tolerance reaches the walks (their start differs)
    with pytest.raises(ValueError, match="rtol must be between"):
        model_terrain_study([g], sigmas_cm=(0.1,), trials=1, steps=2, rtol=1e-3)


def test_the_comparison_table_lists_the_failed_solves() -> None:
    from explorer.analysis.constants import PHASES
    from explorer.analysis.model_compare import compare_table

    res = {"gaits": [{"gait": "min-coupling-1.10", "ok": False, "speed_file": 1.1, "scot_file": 1.2242,
                      "verdict": "no limit cycle", "reason": "the step fails"}], "phases": list(PHASES),
           "terrain": {"trials": 20, "steps": 300, "seed": 0, "sigmas_cm": [0.25], "rows": []},
           "failed": [{"gait": "max-coupling-1.10", "start": "from scot-1.10 (descent_min 1)", "message": "no gait"}]}
    table = compare_table(res)
    assert "| min-coupling-1.10 | 1.10 | - | - | 1.2242 |" in table
    assert "- max-coupling-1.10 (from scot-1.10 (descent_min 1)): no gait" in table
    assert "Failed solves" not in compare_table({**res, "failed": []})
