"""The correlation study's grid (explorer/study/model_grid.py, model_correlation.py): its points, the SCOT
continuation keeping the better of two candidates, failures recorded and never stored, resuming without solving
again, the driver's narrowed step length, the cluster bootstrap, and the command on three built-in gaits."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from explorer.analysis.model_robustness import spearman_interval
from explorer.model_gait import ModelGait, load_model_gait
from explorer.optimize.ndof_driver import NDofResult, optimize_model_gait
from explorer.optimize.presets import InfeasibleRequest
from explorer.study import model_correlation
from explorer.study.model_grid import GridPoint, continuation_rows, grid_points, solve_grid

BASE = load_model_gait("scot-0.70", "three-link")


class FakeSolver:
    """Stands in for the driver: a copy of a built-in gait whose optimiser value is ``value(point, warm)``, or a
    failure where it is None; counts the calls."""

    def __init__(self, value: Any) -> None:
        self.value = value
        self.calls: list[tuple[float, str, str | None]] = []

    def __call__(self, model: str, speed: float, objective: str, *, warm_start: ModelGait | None, name: str,
                 limits: Any, max_attempts: int) -> NDofResult:
        warm = None if warm_start is None else warm_start.name
        self.calls.append((speed, objective, warm))
        v = self.value(speed, objective, warm)
        if v == "refuse":
            raise InfeasibleRequest(f"speed {speed:g} m/s: no gait is expected")
        if v is None:
            return NDofResult(False, "Infeasible_Problem_Detected", f"no gait at {speed:g} m/s", None, 3, 0.1)
        g = dataclasses.replace(BASE, name=name, objective={**BASE.objective, "name": objective,
                                                             "optimiser_value": v},
                                figures={**BASE.figures, "scot": v})
        return NDofResult(True, "Solve_Succeeded", "solved", g, 3, 0.1)


def test_grid_points_fix_the_step_where_the_period_allows_it() -> None:
    pts = grid_points("three-link", [0.3, 0.6], [0.3, 0.8])
    # T = D / v in [0.5, 1.2] s: 0.3 m at 0.3 and 0.6 m/s, 0.8 m at neither (2.67 s, 1.33 s)
    assert pts == [GridPoint(0.3), GridPoint(0.6), GridPoint(0.3, 0.3), GridPoint(0.6, 0.3)]
    assert GridPoint(0.6, 0.3).name("scot") == "scot-0.60-D0.30" and GridPoint(0.6).limits is None
    with pytest.raises(ValueError, match="outside"):
        grid_points("three-link", [0.6], [1.5])


def test_continuation_keeps_the_better_candidate_and_resumes(tmp_path: Path) -> None:
    # the default guesses find 0.05 at 0.5 m/s but a poor 0.09 at 0.6; warm-started from 0.5's gait, 0.6 gets 0.04
    def value(v: float, obj: str, warm: str | None) -> float:
        if obj != "scot":
            return 1.0
        table: dict[tuple[float, str | None], float] = {(0.5, None): 0.05, (0.6, None): 0.09}
        return table.get((v, warm), 0.04 if v == 0.6 else 0.07)

    fake = FakeSolver(value)
    pts = [GridPoint(0.5), GridPoint(0.6)]
    assert solve_grid("three-link", pts, tmp_path, solve=fake, say=lambda s: None) == []
    kept = {p.stem: load_model_gait(p).objective["optimiser_value"] for p in (tmp_path / "gaits").glob("scot-*")}
    assert kept == {"scot-0.50": 0.05, "scot-0.60": 0.04}  # 0.5 from 0.6's gait (0.07) is not better: not kept
    assert (0.6, "scot", "scot-0.50") in fake.calls and (0.5, "scot", "scot-0.60") in fake.calls
    assert (0.6, "max-coupling", "scot-0.60") in fake.calls  # the coupling gaits start from the kept SCOT gait
    rows = {r["gait"]: r for r in continuation_rows(tmp_path)}
    assert rows["scot-0.60"]["default"] == 0.09 and rows["scot-0.60"]["kept"] == 0.04
    assert rows["scot-0.60"]["source"] == "from scot-0.50"
    assert len(list((tmp_path / "gaits").glob("*.json"))) == 6

    again = FakeSolver(value)
    solve_grid("three-link", pts, tmp_path, solve=again, say=lambda s: None)
    assert again.calls == []  # every gait and every candidate is on file


def test_continuation_only_points_get_no_coupling_gaits(tmp_path: Path) -> None:
    """``coupling_at`` (the comparison's ``--via``): the SCOT gait of the target point by continuation through the
    other speeds, the coupling gaits warm-started from it at the target only; a continuation point that fails is
    recorded, and the target's gaits still solve."""
    fake = FakeSolver(lambda v, obj, warm: None if v == 0.7 else 0.05 if warm is None else 0.04)
    via, target = [GridPoint(0.7), GridPoint(0.8)], GridPoint(0.9)
    failed = solve_grid("five-link", [*via, target], tmp_path, solve=fake, say=lambda s: None, coupling_at={target})
    names = sorted(p.name for p in (tmp_path / "gaits").glob("*.json"))
    assert names == ["max-coupling-0.90.json", "min-coupling-0.90.json", "scot-0.80.json", "scot-0.90.json"]
    assert [f["gait"] for f in failed] == ["scot-0.70"]
    assert load_model_gait(tmp_path / "gaits" / "scot-0.90.json").objective["optimiser_value"] == 0.04  # from 0.8
    assert (0.8, "scot", "scot-0.90") not in fake.calls  # no descending sweep into a continuation-only point
    assert {c for c in fake.calls if c[1] != "scot"} == {(0.9, "max-coupling", "scot-0.90"),
                                                         (0.9, "min-coupling", "scot-0.90")}


def test_a_failed_solve_is_recorded_and_not_stored(tmp_path: Path) -> None:
    fake = FakeSolver(lambda v, obj, warm: None if (v == 0.6 or obj == "min-coupling") else "refuse" if v > 1
                      else 0.05)
    pts = [GridPoint(0.5), GridPoint(0.6), GridPoint(1.3)]
    failed = solve_grid("three-link", pts, tmp_path, solve=fake, say=lambda s: None)
    names = sorted(p.name for p in (tmp_path / "gaits").glob("*.json"))
    assert names == ["max-coupling-0.50.json", "scot-0.50.json"]
    recorded = {f["gait"]: f["message"] for f in json.loads((tmp_path / "failed.json").read_text())}
    assert recorded == {f["gait"]: f["message"] for f in failed}
    assert set(recorded) == {"min-coupling-0.50", "scot-0.60", "max-coupling-0.60", "min-coupling-0.60", "scot-1.30",
                             "max-coupling-1.30", "min-coupling-1.30"}
    assert "no gait at 0.6 m/s" in recorded["scot-0.60"] and "warm-start" in recorded["max-coupling-0.60"]
    assert "refused: speed 1.3 m/s" in recorded["scot-1.30"]  # a refused request is a failure, not a crash
    assert math.isnan(continuation_rows(tmp_path)[1]["kept"])


def test_the_driver_fixes_the_step_length_and_refuses_bad_limits() -> None:
    r = optimize_model_gait("three-link", 0.6, "scot", limits={"D_min": 0.5, "D_max": 0.5}, max_attempts=1)
    assert r.success and r.gait is not None
    assert abs(r.gait.figures["step_length"] - 0.5) < 1e-6 and abs(r.gait.figures["step_period"] - 0.5 / 0.6) < 1e-6
    assert r.gait.constraints["D_min"] == r.gait.constraints["D_max"] == 0.5
    assert r.gait.constraints["narrowed"] == ["D_max", "D_min"]
    with pytest.raises(InfeasibleRequest, match="not one of"):
        optimize_model_gait("three-link", 0.6, limits={"torque_hip": 1.0})
    with pytest.raises(InfeasibleRequest, match="gives 1.2 m/s"):  # 0.3 m at 1.2 m/s: T = 0.25 s < 0.5 s
        optimize_model_gait("three-link", 1.2, limits={"D_min": 0.3, "D_max": 0.3})


def test_cluster_bootstrap_resamples_whole_groups() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=30)
    y = x + 0.5 * rng.normal(size=30)
    plain = spearman_interval(x, y, seed=2, resamples=300)
    one = spearman_interval(x, y, seed=2, resamples=300, groups=range(30))  # groups of one: the pairs bootstrap
    assert one["rho"] == plain["rho"] and one["groups"] == 30 and abs(one["lo"] - plain["lo"]) < 0.1
    # three copies of each pair: the pairs bootstrap sees 90 pairs, the cluster one the 30 groups (wider interval)
    x3, y3, g3 = np.repeat(x, 3), np.repeat(y, 3), np.repeat(np.arange(30), 3)
    narrow = spearman_interval(x3, y3, seed=2, resamples=300)
    wide = spearman_interval(x3, y3, seed=2, resamples=300, groups=g3)
    assert wide["hi"] - wide["lo"] > 1.3 * (narrow["hi"] - narrow["lo"])


def test_command_measures_and_correlates_built_in_gaits(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                                        ) -> None:
    gdir = tmp_path / "gaits"
    gdir.mkdir()
    for name in ("scot-0.70", "max-coupling-0.70", "min-coupling-0.70"):
        (gdir / f"{name}.json").write_text(
            Path(__file__).parents[1].joinpath("explorer", "gaits", "three-link", f"{name}.json").read_text())
    args = ["--model", "three-link", "--out", str(tmp_path), "--no-solve", "--sigma", "4", "--terrain-steps", "50", "--speeds", "0.7",
            "--steps", "none"]
    assert model_correlation.main(args) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["gaits"] == 3 and s["stable"] == 3 and s["points"] == 1 and s["terrain_sigma_cm"] == 4.0
    assert s["correlations"]["all"]["pooled"] == {}  # three gaits: too few for a rho
    assert (tmp_path / "correlation.png").stat().st_size > 0
    first = (tmp_path / "gaits.csv").read_text()
    assert first.count("\n") == 4 and "0.70/free" in first
    capsys.readouterr()
    assert model_correlation.main(args) == 0  # measured already: kept, not measured again
    assert "scot-0.70: ok" not in capsys.readouterr().out and (tmp_path / "gaits.csv").read_text() == first
    assert model_correlation.main([*args[:-2], "--steps", "2"]) == 2


def test_correlations_separate_the_speed_from_the_gait_shape() -> None:
    # across points coupling and every robustness figure rise with the speed; within a point they are opposed
    rows = []
    for i, v in enumerate(np.linspace(0.3, 1.2, 10)):
        for k, obj in enumerate(("scot", "max-coupling", "min-coupling")):
            c = v + 0.02 * k
            rows.append({"gait": f"{obj}-{v:.2f}", "ok": True, "objective": obj, "point": f"{v:.2f}/free",
                         "speed": v, "step_length": 0.3 + 0.05 * i, "j_coup": c, "j_coup_abs": c, "c_mean_abs": c,
                         **{m: 3 * v - 0.02 * k for m in ("area_mean", "margin_min", "terrain_mean_steps",
                                                          "spectral_radius")}})
    out = model_correlation.correlations(rows, resamples=40)
    assert out["all"]["pooled"]["j_coup_abs vs area_mean"]["rho"] > 0.9
    within = out["all"]["within_point"]["j_coup_abs vs area_mean"]
    assert within["rho"] == pytest.approx(-1.0) and within["groups"] == 10 and within["n"] == 30
    assert out["scot"]["within_point"] == {} and out["scot"]["pooled"]["j_coup vs margin_min"]["n"] == 10


def test_a_scot_gait_put_in_the_folder_is_kept(tmp_path: Path) -> None:
    # the 0.75 m/s comparison's folder holds its gaits without a continuation record: nothing is solved again
    (tmp_path / "gaits").mkdir()
    (tmp_path / "gaits" / "scot-0.70.json").write_text(
        Path(__file__).parents[1].joinpath("explorer", "gaits", "three-link", "scot-0.70.json").read_text())
    fake = FakeSolver(lambda v, obj, warm: 0.01)
    assert solve_grid("three-link", [GridPoint(0.7)], tmp_path, solve=fake, objectives=("scot",),
                      say=lambda s: None) == []
    assert fake.calls == [] and not (tmp_path / "continuation.json").exists()


FIVE_LINK_GRID = Path(__file__).parents[1] / "docs" / "models-robustness" / "five-link-grid"


def _shipped_rows() -> list[dict[str, Any]]:
    import csv

    with open(FIVE_LINK_GRID / "gaits.csv", newline="") as fh:
        return [{k: model_correlation._cell(v) for k, v in r.items() if v != ""} for r in csv.DictReader(fh)]


def test_the_shipped_five_link_grid_row_and_correlations_are_the_commands() -> None:
    """docs/models-robustness/five-link-grid: the row of ``max-coupling-0.50`` (a built-in gait, one of the grid's)
    is what the command measures with the grid's seed, noise level and budget, and ``summary.json``'s correlations
    are those of the shipped ``gaits.csv`` (the page's table is read from them)."""
    from explorer.analysis.model_robustness import gait_measures

    rows = _shipped_rows()
    row = next(r for r in rows if r["gait"] == "max-coupling-0.50")
    got = gait_measures(load_model_gait("max-coupling-0.50", "five-link"), seed=int(row["seed"]),
                        sigma_cm=row["terrain_sigma_cm"], steps=int(row["terrain_steps_budget"]))
    assert got["ok"] and row["ok"] is True
    for k in ("j_coup", "j_coup_abs", "area_mean", "margin_min", "spectral_radius", "scot"):
        assert got[k] == pytest.approx(row[k], rel=2e-5, abs=1e-12), k
    assert got["terrain_mean_steps"] == row["terrain_mean_steps"]
    assert got["terrain_completed"] == row["terrain_completed"]
    summary = json.loads((FIVE_LINK_GRID / "summary.json").read_text())
    again = model_correlation.correlations(rows, seed=summary["seed"])
    assert json.dumps(again, sort_keys=True) == json.dumps(summary["correlations"], sort_keys=True)  # NaN too


def test_a_failed_coupling_solve_is_recorded_and_skipped_on_resume(tmp_path: Path) -> None:
    """A coupling solve that fails is recorded in continuation.json (reason, status, iterations, guesses, start),
    never stored as a gait, skipped by a resumed run (still listed in failed.json), and solved again with
    ``retry_failed`` or from another start (here: other limits)."""
    def fails(v: float, obj: str, warm: str | None) -> float | None:
        return None if obj == "min-coupling" else 0.05

    pts = [GridPoint(0.5)]
    first = FakeSolver(fails)
    failed = solve_grid("three-link", pts, tmp_path, solve=first, say=lambda s: None)
    assert [f["gait"] for f in failed] == ["min-coupling-0.50"] and failed[0]["start"] == "from scot-0.50"
    assert not (tmp_path / "gaits" / "min-coupling-0.50.json").exists()
    log = json.loads((tmp_path / "continuation.json").read_text())
    rec = log["min-coupling-0.50"]["from scot-0.50"]
    assert rec["failed"] == "no gait at 0.5 m/s" and rec["iterations"] == 3
    assert rec["status"] == "Infeasible_Problem_Detected" and rec["start_value"] == 0.05
    assert "value" in log["max-coupling-0.50"]["from scot-0.50"]
    assert [r["gait"] for r in continuation_rows(tmp_path)] == ["scot-0.50"]  # the SCOT points only

    again = FakeSolver(lambda v, obj, warm: 0.05)  # would solve it now: a resumed run does not ask
    failed = solve_grid("three-link", pts, tmp_path, solve=again, say=lambda s: None)
    assert again.calls == [] and failed[0]["gait"] == "min-coupling-0.50" and failed[0]["recorded"] is True
    assert json.loads((tmp_path / "failed.json").read_text())[0]["message"] == "no gait at 0.5 m/s"

    other = FakeSolver(fails)  # other limits: another start, tried (and recorded separately)
    solve_grid("three-link", pts, tmp_path, solve=other, say=lambda s: None, coupling_limits={"descent_min": 0.1})
    assert other.calls == [(0.5, "min-coupling", "scot-0.50")]
    assert "from scot-0.50 (descent_min 0.1)" in json.loads((tmp_path / "continuation.json").read_text()
                                                           )["min-coupling-0.50"]

    retry = FakeSolver(lambda v, obj, warm: 0.05)
    assert solve_grid("three-link", pts, tmp_path, solve=retry, say=lambda s: None, retry_failed=True) == []
    assert retry.calls == [(0.5, "min-coupling", "scot-0.50")]
    assert (tmp_path / "gaits" / "min-coupling-0.50.json").exists()


def test_a_failed_scot_candidate_is_tried_again_only_when_asked(tmp_path: Path) -> None:
    first = FakeSolver(lambda v, obj, warm: None)
    solve_grid("three-link", [GridPoint(0.5)], tmp_path, solve=first, objectives=("scot",), say=lambda s: None)
    rec = json.loads((tmp_path / "continuation.json").read_text())["scot-0.50"]["default guesses"]
    assert rec["iterations"] == 3 and rec["guesses"] == [] and "no gait" in rec["failed"]
    skip = FakeSolver(lambda v, obj, warm: 0.05)
    solve_grid("three-link", [GridPoint(0.5)], tmp_path, solve=skip, objectives=("scot",), say=lambda s: None)
    assert skip.calls == []
    solve_grid("three-link", [GridPoint(0.5)], tmp_path, solve=skip, objectives=("scot",), say=lambda s: None,
               retry_failed=True)
    assert skip.calls == [(0.5, "scot", None)] and (tmp_path / "gaits" / "scot-0.50.json").exists()


def test_the_driver_imposes_a_least_descent_speed_at_touch_down() -> None:
    """``limits={"descent_min": v}``: the swing foot's vertical velocity at touch-down <= -v, re-checked and
    recorded; out of range refused."""
    from explorer.model import load_model
    from explorer.optimize.ndof_models import model_spec

    spec = model_spec("three-link")
    p = load_model("three-link").parameters()

    def descent(g: ModelGait) -> float:
        return -float(spec.numpy.swing_foot(g.q[-1], g.dq[-1], p)[1][1])

    free = optimize_model_gait("three-link", 0.6, "scot", max_attempts=1)
    assert free.success and free.gait is not None
    v = descent(free.gait) + 0.1  # more than the gait's own: the row binds
    r = optimize_model_gait("three-link", 0.6, "scot", limits={"descent_min": v}, max_attempts=1)
    assert r.success and r.gait is not None
    assert descent(r.gait) == pytest.approx(v, abs=1e-6) and "descending" in r.gait.solver["active"]
    assert r.gait.constraints["descent_min"] == v and r.gait.constraints["narrowed"] == ["descent_min"]
    assert r.gait.figures["scot"] >= free.gait.figures["scot"] - 1e-9
    with pytest.raises(InfeasibleRequest, match="descent_min"):
        optimize_model_gait("three-link", 0.6, limits={"descent_min": 0.0})
