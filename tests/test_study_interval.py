"""The interval rule of grid studies: which step lengths it cuts, that it holds back points rather than
guess, that it never changes a gait (fake solver, serial and pool), and, with the real optimiser on a
band of the feasible grid, that the gaits are those of docs/correlation/grid.csv."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from test_grid import _figures, fake_solve, passing_fake_screen

from explorer.optimize import OptimizeResult
from explorer.study import GridSpec, GridTask, ResultStore, make_backend, run_grid
from explorer.study.interval import CONFIRM, INTERVAL_STATUS, IntervalRule

ROOT = Path(__file__).resolve().parent.parent
SMALL = GridSpec(dv=0.05, dD=0.05)  # speeds 0.50 ... 1.00 by 0.05, step lengths 0.30 ... 0.95 by 0.05


def band_end(iv: int) -> int:
    """The fake's last step-length index with a gait at speed index ``iv`` (an interval from the start)."""
    return 8 + iv % 3


def banded_solve(task: GridTask) -> OptimizeResult:
    """Gaits up to :func:`band_end`, the per-point screen's verdict beyond (top level: picklable)."""
    if task.iD <= band_end(task.iv):
        return fake_solve(task)
    return OptimizeResult(False, "screened-infeasible", "fake: peak torque above the limit", None, 40, 0.001, math.nan,
                          {}, [], task.speed, task.step_length, task.step_length / task.speed, math.nan, math.nan,
                          "heuristic")


def gapped_solve(task: GridTask) -> OptimizeResult:
    """Like :func:`banded_solve`, but the first step length past the band fails for another reason (not
    evidence) at even speed indices."""
    if task.iD == band_end(task.iv) + 1 and task.iv % 2 == 0:
        return OptimizeResult(False, "Maximum_Iterations_Exceeded", "fake: no convergence", None, 3000, 0.001,
                              math.nan, {}, [], task.speed, task.step_length, task.step_length / task.speed,
                              math.nan, math.nan, "heuristic")
    return banded_solve(task)


def test_rule_cuts_after_confirm_infeasible_past_the_last_gait_only():
    rule = IntervalRule({1: [30, 31, 32, 33, 34, 35]})
    assert CONFIRM == 2
    rule.observe(1, 30, True, "Solve_Succeeded")
    rule.observe(1, 31, True, "Solve_Succeeded")
    assert rule.cut(1, 34) is None
    rule.observe(1, 32, False, "screened-infeasible")
    assert rule.cut(1, 34) is None and rule.cut(1, 33) is None  # one failure is not enough
    assert rule.held(1, 34, [(1, 33)]) and not rule.held(1, 34, [(2, 33)])
    rule.observe(1, 33, False, "screened-infeasible")
    assert rule.cut(1, 34) == (31, [32, 33]) and rule.cut(1, 35) == (31, [32, 33])
    assert rule.cut(1, 33) is None and rule.cut(1, 30) is None
    assert "0.31 m" in rule.reason(1, 35, 0.5, 0.01) and "0.32 m, 0.33 m" in rule.reason(1, 35, 0.5, 0.01)
    other = IntervalRule({1: [30, 31, 32, 33]})
    other.observe(1, 30, False, "screened-infeasible")  # no gait yet at this speed: nothing is cut
    other.observe(1, 31, False, "screened-infeasible")
    assert other.cut(1, 33) is None
    broken = IntervalRule({1: [30, 31, 32, 33]})
    broken.observe(1, 30, True, "Solve_Succeeded")
    broken.observe(1, 31, False, "Maximum_Iterations_Exceeded")  # not evidence
    broken.observe(1, 32, False, "screened-infeasible")
    assert broken.cut(1, 33) is None
    with pytest.raises(ValueError, match="confirm"):
        IntervalRule({}, confirm=0)


@pytest.mark.parametrize("workers", [1, 2])
def test_rule_keeps_every_gait_and_cuts_only_past_the_band(tmp_path, workers):
    with ResultStore.open(tmp_path / "off.db") as off, ResultStore.open(tmp_path / "on.db") as on:
        r0 = run_grid(SMALL, off, solve=banded_solve, screen=passing_fake_screen, progress=False,
                      interval_rule=False)
        r1 = run_grid(SMALL, on, solve=banded_solve, screen=passing_fake_screen, progress=False,
                      backend=make_backend(workers=workers))
        assert r0.cut == 0 and r1.cut == r1.run_cut > 0 and r1.interval_rule
        f0, f1 = _figures(off, r0.key), _figures(on, r1.key)
        assert {k: v for k, v in f0.items() if v[0]} == {k: v for k, v in f1.items() if v[0]}  # the same gaits
        assert set(f0) == set(f1)  # every point has a stored outcome
        rows = {(r.iv, r.iD): r for r in on.results(r1.key)}
        for (iv, iD), row in rows.items():
            last = max((j for (a, j), x in rows.items() if a == iv and x.ok), default=10**6)  # gaps: no evidence
            past = sorted(j for (a, j) in rows if a == iv and last < j < iD)
            if row.result.status == INTERVAL_STATUS:
                assert len(past) >= CONFIRM and not row.ok and iD > band_end(iv)
                assert all(rows[(iv, j)].result.status == "screened-infeasible" for j in past[:CONFIRM])
            elif iD > band_end(iv) and all(rows[(iv, j)].result.status != "Infeasible_Problem_Detected"
                                           for (a, j) in rows if a == iv and j > last - 1):
                assert len(past) < CONFIRM + workers  # solved only while the boundary was being confirmed
        again = run_grid(SMALL, on, solve=banded_solve, screen=passing_fake_screen, progress=False)
        assert again.run_solved == again.run_failed == again.run_cut == 0 and again.cut == r1.cut


def test_a_failure_that_is_not_evidence_breaks_the_confirming_run(tmp_path):
    with ResultStore.open(tmp_path / "s.db") as store:
        r = run_grid(SMALL, store, solve=gapped_solve, screen=passing_fake_screen, progress=False)
        rows = {(x.iv, x.iD): x for x in store.results(r.key)}
        for (iv, iD), row in rows.items():
            if row.result.status == INTERVAL_STATUS:
                assert iv % 2 == 1 or iD > band_end(iv) + 1 + CONFIRM


# --- the real optimiser on a band of the feasible grid ---------------------------------------------------

BAND = (0.515, 0.52)  # speeds 0.515 and 0.52 m/s: 7 and 4 gaits, 58 points without one


def _shipped(lo: float, hi: float) -> dict[tuple[int, int], tuple[bool, float]]:
    out = {}
    with open(ROOT / "docs" / "correlation" / "grid.csv", newline="") as fh:
        for r in csv.DictReader(fh):
            if r["objective"] == "scot" and lo - 1e-9 <= float(r["speed"]) <= hi + 1e-9:
                out[(int(r["iv"]), int(r["iD"]))] = (r["ok"] == "1", float(r["scot"]) if r["ok"] == "1" else math.nan)
    return out


def test_real_band_keeps_the_shipped_gaits_and_cuts_the_rest(tmp_path):
    """The SCOT band solved with the rule (serial): the gaits of the shipped feasible grid, the same SCOT to
    1e-6 relative, every other point failed (screened or cut), and the cut points beyond the boundary."""
    shipped = _shipped(*BAND)
    grid = GridSpec(v_min=BAND[0], v_max=BAND[1])
    with ResultStore.open(tmp_path / "band.db") as store:
        r = run_grid(grid, store, objective="scot", progress=False)
        rows = {(x.iv, x.iD): x for x in store.results(r.key)}
    assert set(rows) == set(shipped)
    gaits = {k for k, x in rows.items() if x.ok}
    assert gaits == {k for k, (ok, _) in shipped.items() if ok}
    rel = [abs(rows[k].result.scot - shipped[k][1]) / shipped[k][1] for k in gaits]
    assert max(rel) <= 1e-6, rel
    cut = [k for k, x in rows.items() if x.result.status == INTERVAL_STATUS]
    assert len(cut) >= 40 and r.cut == len(cut)
    for iv in {k[0] for k in rows}:
        last = max(iD for a, iD in gaits if a == iv)
        assert all(iD > last + CONFIRM for a, iD in cut if a == iv)
    assert np.all([not x.ok for k, x in rows.items() if k not in gaits])


def test_cli_rule_on_by_default_and_off_with_the_flag(tmp_path, monkeypatch, capsys):
    from explorer.cli import main
    from explorer.study import run, screen

    monkeypatch.setattr(run, "default_solve", banded_solve)
    monkeypatch.setattr(screen, "default_speed_screen", passing_fake_screen)
    args = ["study", "grid", "--objective", "scot", "--dv", "0.05", "--dD", "0.05", "--workers", "1", "--quiet"]
    assert main([*args, "--store", str(tmp_path / "on.db")]) == 0
    assert "by the interval rule" in capsys.readouterr().out
    assert main([*args, "--store", str(tmp_path / "off.db"), "--no-interval-rule"]) == 0
    assert "interval rule" not in capsys.readouterr().out
    with ResultStore.open(tmp_path / "on.db") as on, ResultStore.open(tmp_path / "off.db") as off:
        cut = {(r.iv, r.iD) for r in on.results() if r.result.status == INTERVAL_STATUS}
        assert cut and not any(r.result.status == INTERVAL_STATUS for r in off.results())
        assert {(r.iv, r.iD) for r in on.results(ok=True)} == {(r.iv, r.iD) for r in off.results(ok=True)}
        assert all("interval rule" in r.result.message for r in on.results() if (r.iv, r.iD) in cut)
