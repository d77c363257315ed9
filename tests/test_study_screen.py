"""The speed screen of grid studies: verdicts, store records, resume after kill -9, pool and Dask,
and, with the real optimiser, ruled-out points confirmed infeasible by the full per-point solve."""

from __future__ import annotations

import json
import math
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from test_grid import _figures, _key, _script_env, fake_solve

from explorer.study import SCREEN_STATUS, GridSpec, ResultStore, ScreenRecord, ScreenTask, make_backend, run_grid
from explorer.study.screen import SCREEN_MARGIN, run_screen_task, speed_verdict

ROOT = Path(__file__).resolve().parent.parent
SMALL = GridSpec(dv=0.05, dD=0.05)  # speeds 0.50, 0.55, ..., 1.00
LIMIT = 15.0

# --- a deterministic fake relaxation (top level: picklable for the pool and Dask) ----------------------


def fake_peak(speed: float) -> float:
    """The fake's relaxed minimum peak torque: 10 N m at 0.50 m/s, 100 N m per m/s more."""
    return 10.0 + 100.0 * (speed - 0.5)


def fake_screen(task: ScreenTask) -> ScreenRecord:
    """Above 0.875 m/s no start converges (IPOPT's infeasibility verdict), except that at 0.95 m/s
    the cold pass raises (a solver bug: never evidence). Below, a cold start finds the peak plus
    0.5 N m and a continuation the peak itself, so the verdict must take the smallest."""
    v = task.speed
    if abs(v - 0.95) < 1e-9 and task.pass_ == "cold":
        raise RuntimeError("fake solver bug")
    if v > 0.875:
        return ScreenRecord(task.iv, v, task.pass_, False, None, None, None, "Infeasible_Problem_Detected",
                            "fake: infeasible", task.warm_from, 2, 40, 0.0,
                            [{"status": "Infeasible_Problem_Detected"}] * 2, None)
    peak = fake_peak(v) + (0.5 if task.warm is None else 0.0)
    return ScreenRecord(task.iv, v, task.pass_, True, peak, 0.35, 0.35 / v, "Solve_Succeeded", "fake: converged",
                        task.warm_from, 1, 12, 0.0, [{"status": "Solve_Succeeded", "peak_torque": peak}],
                        (peak, v))


def slow_fake_screen(task: ScreenTask) -> ScreenRecord:
    time.sleep(float(os.environ.get("GRID_SCREEN_SLEEP", "0.02")))
    return fake_screen(task)


def _rec(pass_: str, peak: float | None, statuses: list[str], status: str | None = None) -> ScreenRecord:
    converged = peak is not None
    return ScreenRecord(1, 0.6, pass_, converged, peak, 0.34 if converged else None, None,
                        status or statuses[-1], "", None, len(statuses), 10, 0.1,
                        [{"status": s} for s in statuses], (1.0,) if converged else None)


# --- verdicts -------------------------------------------------------------------------------------------


def test_verdicts_rule_out_only_clear_cases_and_never_on_errors():
    kw = {"limit": LIMIT, "margin": SCREEN_MARGIN}
    # clearly above the limit: ruled out, the reason names the smallest peak over the passes
    v = speed_verdict(1, 0.62, {"cold": _rec("cold", 31.9, ["Solve_Succeeded"]),
                                "up": _rec("up", 31.4, ["Solve_Succeeded"]),
                                "down": _rec("down", 31.6, ["Solve_Succeeded"])}, **kw)
    assert v.screened_out and v.min_peak_torque == 31.4
    assert "with D free the smallest peak torque at 0.62 m/s is 31.4 N m > 15 N m" in v.reason
    # one pass below the threshold is enough to pass, even if the others are far above
    v = speed_verdict(1, 0.53, {"cold": _rec("cold", 40.0, ["Solve_Succeeded"]),
                                "up": _rec("up", 16.4, ["Solve_Succeeded"])}, **kw)
    assert not v.screened_out and v.min_peak_torque == 16.4
    # above the limit but within the margin: solved point by point
    assert not speed_verdict(1, 0.53, {"cold": _rec("cold", 15.9, ["Solve_Succeeded"])}, **kw).screened_out
    assert speed_verdict(1, 0.53, {"cold": _rec("cold", 15.9, ["Solve_Succeeded"])}, limit=LIMIT,
                         margin=0.0).screened_out
    # no gait at any torque: ruled out only on IPOPT's infeasibility verdict from every start
    infeasible = ["Infeasible_Problem_Detected"] * 4
    v = speed_verdict(1, 0.9, {"cold": _rec("cold", None, infeasible)}, **kw)
    assert v.screened_out and v.min_peak_torque is None and "no gait at any torque at 0.9 m/s" in v.reason
    for other in (["Infeasible_Problem_Detected", "Maximum_Iterations_Exceeded"], ["Restoration_Failed"]):
        assert not speed_verdict(1, 0.9, {"cold": _rec("cold", None, other)}, **kw).screened_out
    error = ScreenRecord(1, 0.9, "cold", False, None, None, None, "error", "boom", None, 0, None, 0.0, [])
    v = speed_verdict(1, 0.9, {"cold": error, "up": _rec("up", None, infeasible)}, **kw)
    assert not v.screened_out and "undecided" in v.reason
    assert not speed_verdict(1, 0.9, {"up": _rec("up", None, infeasible)}, **kw).screened_out  # no cold pass
    assert run_screen_task(fake_screen, ScreenTask("spec", (), 190, 0.95, "cold")).status == "error"


# --- the screen in a study, with the fake solver and the fake relaxation ----------------------------------


def _screen_rows(path: Path) -> dict[tuple[int, str], tuple[int, float | None, float | None, int]]:
    with sqlite3.connect(path) as c:
        return {(iv, p): (conv, peak, warm, n) for iv, p, conv, peak, warm, n in
                c.execute("SELECT iv, pass, converged, peak_torque, warm_from, solves FROM speed_screen")}


def test_screen_rules_out_infeasible_speeds_and_passes_feasible_ones(tmp_path):
    with ResultStore.open(tmp_path / "s.db") as store:
        report = run_grid(SMALL, store, solve=fake_solve, screen=fake_screen, progress=False)
        rows = {(r.iv, r.iD): r for r in store.results(report.key)}
        assert report.left == 0 and len(rows) == len(SMALL)
        for (iv, iD), r in rows.items():
            v = r.result.speed
            if 0.575 < v < 0.875 or v > 0.975 or abs(v - 0.9) < 1e-9:  # peak > 16.5 N m, or no gait at any torque
                assert r.result.status == SCREEN_STATUS and not r.ok and r.result.iterations is None, (v, r.result.status)
                assert store.gait(report.key, iv, iD) is None
                if v < 0.875:  # the continuation's value (the cold pass found 0.5 N m more)
                    assert f"at {v:g} m/s is {fake_peak(v):.1f} N m > 15 N m" in r.result.message
                else:
                    assert "no gait at any torque" in r.result.message
                assert r.result.step_period == pytest.approx(r.result.step_length / v)
            else:  # 0.50 and 0.55 m/s pass; at 0.95 m/s the cold pass failed (undecided): the fake solver ran
                assert r.result.status != SCREEN_STATUS and (r.ok or r.result.status == "Infeasible_Problem_Detected")
        assert report.run_screened == report.screened == sum(r.result.status == SCREEN_STATUS for r in rows.values())
        assert report.run_solved + report.run_failed + report.run_screened == len(SMALL)
        assert report.speeds == 11 and report.speeds_screened_out == 8
        summary = json.loads(store._conn.execute(
            "SELECT summary_json FROM results WHERE status = ? LIMIT 1", (SCREEN_STATUS,)).fetchone()[0])
        assert summary["speed_screen"]["screened_out"] and len(summary["speed_screen"]["passes"]) == 3
    screen = _screen_rows(tmp_path / "s.db")
    assert len(screen) == 3 * 11
    # the chains: up warm-starts from the speed below, down from the speed above, where it converged
    assert screen[(11, "up")][2] == pytest.approx(0.5) and screen[(10, "down")][2] == pytest.approx(0.55)
    assert screen[(10, "up")][3] == 0  # the first speed of the up chain has nothing to continue from
    assert screen[(18, "up")][3] == 2  # continued from 0.85 m/s, where the fake converged
    assert screen[(19, "up")][3] == 0 and screen[(20, "up")][3] == 0  # nothing converged at 0.90 / 0.95
    # a second run redoes nothing
    with ResultStore.open(tmp_path / "s.db") as store:
        again = run_grid(SMALL, store, solve=fake_solve, screen=fake_screen, progress=False)
        assert (again.run_solved, again.run_failed, again.run_screened, again.screen_passes_run) == (0, 0, 0, 0)
    # without the screen every point is solved: same gaits where both solved
    with ResultStore.open(tmp_path / "off.db") as store:
        off = run_grid(SMALL, store, solve=fake_solve, screen=fake_screen, speed_screen=False, progress=False)
        assert off.run_screened == 0 and off.run_solved + off.run_failed == len(SMALL)
        assert off.screen_passes_run == 0 and not off.speed_screen


def test_screen_leaves_stored_attempts_and_retry_keeps_screened_points(tmp_path):
    with ResultStore.open(tmp_path / "s.db") as store:
        run_grid(SMALL, store, solve=fake_solve, speed_screen=False, limit=30, progress=False)
        before = {(r.iv, r.iD): r.result.status for r in store.results(_key(store))}
        report = run_grid(SMALL, store, solve=fake_solve, screen=fake_screen, progress=False)
        after = {(r.iv, r.iD): r.result.status for r in store.results(report.key)}
        assert all(after[k] == s for k, s in before.items())  # the screen writes only points with no result
        retry = run_grid(SMALL, store, solve=fake_solve, screen=fake_screen, retry_failed=True, progress=False)
        assert retry.run_screened == 0 and retry.screened == report.screened
        assert retry.run_failed + retry.run_solved == sum(1 for s in after.values()
                                                          if s not in ("Solve_Succeeded", SCREEN_STATUS))


CLI_WITH_FAKE_SCREEN = """
import sys
import explorer.study.run as run
import explorer.study.screen as screen
import test_grid, test_study_screen
run.default_solve = test_grid.slow_fake_solve
screen.default_speed_screen = test_study_screen.slow_fake_screen
run.check_default_solver = lambda objective, preset: None
from explorer.cli import main
sys.exit(main(sys.argv[1:]))
"""


def _screen_count(path: Path) -> int:
    try:
        with sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=5) as c:
            return int(c.execute("SELECT COUNT(*) FROM speed_screen").fetchone()[0])
    except sqlite3.Error:
        return 0


def test_resume_after_kill_9_in_the_screen_phase_redoes_no_pass(tmp_path):
    path = tmp_path / "s.db"
    grid = GridSpec(dv=0.01, dD=0.01)  # 51 speeds, 153 passes
    env = {**_script_env(), "GRID_SCREEN_SLEEP": "0.05", "GRID_FAKE_SLEEP": "0.003"}
    proc = subprocess.Popen([sys.executable, "-c", CLI_WITH_FAKE_SCREEN, "study", "grid", "--objective", "scot",
                             "--dv", "0.01", "--dD", "0.01", "--store", str(path), "--quiet", "--workers", "2"],
                            env=env, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True, cwd=ROOT)
    try:
        deadline = time.monotonic() + 120
        while _screen_count(path) < 40:
            assert proc.poll() is None, f"the study ended early: {proc.communicate()}"
            assert time.monotonic() < deadline, "no progress in 120 s"
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGKILL)  # the parent and its pool, mid-screen
        proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    before = _screen_count(path)
    assert 40 <= before < 153, "the kill should land in the screen phase"
    with ResultStore.open(path) as store:
        assert store.integrity_check() == "ok"
        report = run_grid(grid, store, solve=fake_solve, screen=fake_screen, progress=False)
        passes_run = sum(1 for k, row in _screen_rows(path).items() if row[3] > 0)
        assert report.screen_passes_run <= 153 - before and report.left == 0
        assert _screen_count(path) == 153 and passes_run >= report.screen_passes_run
        resumed = _figures(store, report.key)
    with ResultStore.open(tmp_path / "ref.db") as ref:
        clean = _figures(ref, run_grid(grid, ref, solve=fake_solve, screen=fake_screen, progress=False).key)
    assert resumed == clean
    assert sum(r[1] == SCREEN_STATUS for r in clean.values()) > len(grid) // 2


def test_pool_and_dask_local_cluster_screen_like_the_serial_run(tmp_path):
    distributed = pytest.importorskip("distributed")
    grid = GridSpec(dv=0.05, dD=0.1)
    runs = {}
    with ResultStore.open(tmp_path / "serial.db") as store:
        runs["serial"] = _figures(store, run_grid(grid, store, solve=fake_solve, screen=fake_screen,
                                                  progress=False).key)
    with ResultStore.open(tmp_path / "pool.db") as store:
        report = run_grid(grid, store, solve=fake_solve, screen=fake_screen, backend=make_backend(workers=2),
                          progress=False)
        assert report.backend == "pool" and report.run_screened > 0
        runs["pool"] = _figures(store, report.key)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        with ResultStore.open(tmp_path / "dask.db") as store:
            report = run_grid(grid, store, solve=fake_solve, screen=fake_screen,
                              backend=make_backend(cluster=cluster.scheduler_address), progress=False)
            assert report.backend == "dask" and report.left == 0
            runs["dask"] = _figures(store, report.key)
    assert runs["pool"] == runs["serial"] and runs["dask"] == runs["serial"]
    screens = {name: _screen_rows(tmp_path / f"{name}.db") for name in ("serial", "pool", "dask")}
    assert screens["pool"] == screens["serial"] and screens["dask"] == screens["serial"]


def test_progress_shows_the_screen_phase_and_the_screened_count(tmp_path, capsys):
    with ResultStore.open(tmp_path / "s.db") as store:
        report = run_grid(SMALL, store, solve=fake_solve, screen=fake_screen, progress=True)
    err = capsys.readouterr().err.replace("\r", "\n")
    assert "speed screen" in err and "33/33" in err
    last = err.strip().splitlines()[-1]
    assert f"{len(SMALL)}/{len(SMALL)}" in last
    assert f"solved {report.run_solved}, failed {report.run_failed}, screened {report.run_screened}" in last


# --- the real optimiser -----------------------------------------------------------------------------------


def test_real_screen_rules_out_060_keeps_050_and_the_full_solve_agrees(tmp_path):
    """0.60 m/s needs about 24 N m even with D free (Table II feasibility): ruled out; 0.50 m/s (13.1 N m)
    passes and is solved point by point. Two ruled-out points, drawn with a seed, are then solved in
    full (SCOT from every initial guess, no screen) and must be infeasible, and their own fixed-D
    peak-torque minimum may not be below the relaxed one."""
    pytest.importorskip("casadi")
    from explorer.feasibility import relaxed_peak_torque
    from explorer.optimize import optimize_gait

    grid = GridSpec(v_min=0.5, v_max=0.6, dv=0.1, d_min=0.37, d_max=0.40)
    assert len(grid) == 8
    with ResultStore.open(tmp_path / "real.db") as store:
        report = run_grid(grid, store, objective="scot", progress=False)
        rows = store.results(report.key)
        assert report.left == 0 and report.speeds_screened_out == 1
        fast = [r for r in rows if r.result.speed == pytest.approx(0.6)]
        slow = [r for r in rows if r.result.speed == pytest.approx(0.5)]
        assert all(r.result.status == SCREEN_STATUS and not r.ok for r in fast)
        assert all(r.result.status != SCREEN_STATUS for r in slow) and any(r.ok for r in slow)
        verdict = {round(v.speed, 3): v for v in report.verdicts}
        relaxed = verdict[0.6].min_peak_torque
        assert relaxed is not None and 23.0 < relaxed < 25.5  # feasibility table: 24.25 N m
        assert verdict[0.5].min_peak_torque == pytest.approx(13.07, abs=0.05)
        assert f"is {relaxed:.1f} N m > 15 N m" in fast[0].result.message
    rng = np.random.default_rng(4)
    for r in [fast[i] for i in rng.choice(len(fast), size=2, replace=False)]:
        full = optimize_gait(speed=r.result.speed, step_length=r.result.step_length, objective="scot")
        assert not full.success and full.gait is None, (r.result.speed, r.result.step_length, full.message)
        own = optimize_gait(speed=r.result.speed, step_length=r.result.step_length, objective="min-peak-torque")
        if own.success:
            assert own.gait is not None
            peak = float(np.max(np.abs(own.gait.extra["collocation"]["U"])))
            assert peak >= relaxed - 1e-3, f"the fixed-D minimum {peak} is below the relaxed {relaxed}"
    # the relaxation from a cold start agrees with the continuation's value
    cold = relaxed_peak_torque(0.6)
    assert cold.converged and math.isclose(cold.peak_torque, relaxed, rel_tol=1e-4)
