"""Grid studies: the grid, the result store, resume after kill -9, failures, CSV, the Dask path."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import signal
import sqlite3
import subprocess
import sys
import time
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from explorer.cli import main
from explorer.gait import Gait
from explorer.optimize import OptimizeResult
from explorer.study import (
    DEFAULT_GRID_SIZE,
    GridError,
    GridRecord,
    GridSpec,
    GridTask,
    ResultStore,
    ScreenRecord,
    ScreenTask,
    StoreError,
    StudyKey,
    make_backend,
    run_grid,
)
from explorer.study.grid import neighbours
from explorer.study.run import outcome_from_result, run_task

# --- a cheap deterministic fake solver (top level: picklable for the pool and Dask) ------------------


def _default_params() -> dict[str, float]:
    from explorer.model import load_model

    m = load_model("two-link")
    return {k: float(v) for k, v in zip(m.parameter_names, m.parameters())}


def FakeResult(success: bool, status: str, message: str, gait: Gait | None, iterations: int, solve_time_s: float,
               max_defect: float, speed: float, step_length: float, step_period: float, scot: float, j_coup: float,
               guess: str) -> OptimizeResult:
    """The optimiser's own record, with the fake's figures."""
    return OptimizeResult(success, status, message, gait, iterations, solve_time_s, max_defect, {}, [], speed,
                          step_length, step_period, scot, j_coup, guess)


def fake_fails(iv: int, iD: int) -> bool:
    """The points where the fake solver fails on a first attempt."""
    return (iv + 2 * iD) % 11 == 0


def fake_solve(task: GridTask) -> FakeResult:
    v, D = task.speed, task.step_length
    T = D / v
    scot = 0.1 + (v - 0.75) ** 2 + (D - 0.6) ** 2 + (0.001 if task.objective != "scot" else 0.0)
    j_coup = math.sin(7 * v) * math.cos(5 * D)
    guess = "warm" if task.warm_start is not None else "heuristic"
    if fake_fails(task.iv, task.iD) and task.attempt == 1:
        return FakeResult(False, "Infeasible_Problem_Detected", "fake: infeasible", None, 17, 0.001, 0.1,
                          v, D, T, float("nan"), float("nan"), guess)
    t = np.linspace(0.0, T, 5)
    traj = {"t": t, "q1": 0.2 - 0.4 * t / T, "q2": -0.3 + 0.6 * t / T, "dq1": -0.4 / T + 0 * t,
            "dq2": 0.6 / T + 0 * t, "u": np.sin(t)}
    gait = Gait(f"fake-{task.iv}-{task.iD}", "two-link", _default_params(), {"name": task.objective},
                {"preset": task.preset}, {"success": True, "status": "Solve_Succeeded", "hzd_consistent": task.hzd}, traj,
                (0.2, 0.1, -0.1, -0.2), -0.3, 0.3, fit_error=0.0,
                figures={"step_length": D, "step_period": T, "speed": v, "scot": scot, "j_coup": j_coup})
    return FakeResult(True, "Solve_Succeeded", "fake: solved", gait, 10 + task.iD % 7, 0.001, 1e-9,
                      v, D, T, scot, j_coup, guess)


def passing_fake_screen(task: ScreenTask) -> ScreenRecord:
    """A speed screen that passes every speed (peak torque 1 N m), so the fake solver sees every point."""
    return ScreenRecord(task.iv, task.speed, task.pass_, True, 1.0, 0.5, 0.5 / task.speed, "Solve_Succeeded",
                        "fake: passes", task.warm_from, 1, 1, 0.0, [{"status": "Solve_Succeeded"}], (1.0,))


def slow_fake_solve(task: GridTask) -> FakeResult:
    """The fake with a pause (``GRID_FAKE_SLEEP`` seconds, default 3 ms), so a run can be stopped midway."""
    time.sleep(float(os.environ.get("GRID_FAKE_SLEEP", "0.003")))
    return fake_solve(task)


# --- helpers ------------------------------------------------------------------------------------------

ROOT = Path(__file__).resolve().parent.parent
TESTS = Path(__file__).resolve().parent
SMALL = GridSpec(dv=0.05, dD=0.05)  # 11 x 14 lattice points, 108 kept


def _key(store: ResultStore, grid: GridSpec = SMALL, objective: str = "scot") -> StudyKey:
    from explorer.study import study_key

    return study_key(store, grid, objective=objective, preset="spec", params=None)


def _figures(store: ResultStore, key: StudyKey) -> dict[tuple[int, int], tuple[Any, ...]]:
    """What a result is, without the timing and the warm start that depend on scheduling."""
    return {(r.iv, r.iD): (r.ok, r.result.status, *(None if math.isnan(x) else x for x in (
        r.result.speed, r.result.step_length, r.result.step_period, r.result.scot, r.result.j_coup)), r.result.iterations)
            for r in store.results(key)}


def _script_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(TESTS), env.get("PYTHONPATH", "")])
    return env


# CLI in a subprocess with the fake solver in place of the optimiser (the study runner looks the
# default solver up at call time); the pool's workers import the fake from this module.
CLI_WITH_FAKE = """
import sys
import explorer.study.run as run
import explorer.study.screen as screen
import test_grid
run.default_solve = test_grid.slow_fake_solve
screen.default_speed_screen = test_grid.passing_fake_screen
run.check_default_solver = lambda objective, preset: None
from explorer.cli import main
sys.exit(main(sys.argv[1:]))
"""


# A point's fake solve time where a test signals the run mid-way: slow enough that the whole grid (4,764 points,
# about 48 s on 2 workers) cannot end between the test seeing its rows and the signal arriving, on a loaded machine
# too (at 3 ms a point it once ended first, and the Ctrl-C test saw exit status 0); the signal lands after about 1 s.
MID_RUN_SLEEP = 0.02


def _cli_with_fake(*args: str, sleep: float = 0.003) -> subprocess.Popen[str]:
    env = {**_script_env(), "GRID_FAKE_SLEEP": str(sleep)}
    return subprocess.Popen([sys.executable, "-c", CLI_WITH_FAKE, *args], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True, cwd=ROOT)


def _rows(path: Path) -> int:
    try:
        with sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=5) as c:
            return int(c.execute("SELECT COUNT(*) FROM results").fetchone()[0])
    except sqlite3.Error:
        return 0


def _wait_rows(proc: subprocess.Popen[str], path: Path, n: int) -> None:
    deadline = time.monotonic() + 120
    while _rows(path) < n:
        assert proc.poll() is None, f"the study ended before {n} rows: {proc.communicate()}"
        assert time.monotonic() < deadline, "no progress in 120 s"
        time.sleep(0.05)


# --- the grid -----------------------------------------------------------------------------------------


def test_default_grid_has_the_spec_count_and_respects_every_bound_exactly():
    g = GridSpec()
    pts = g.points()
    assert len(pts) == len(g) == DEFAULT_GRID_SIZE == 4764
    assert (g.iv_range, g.iD_range) == (range(100, 201), range(30, 96))  # 101 speeds x 66 step lengths
    kept = {(p.iv, p.iD) for p in pts}
    assert len(kept) == len(pts)
    for iv in g.iv_range:  # independent check in exact rationals: kept <=> 1/2 <= D/v <= 6/5
        for iD in g.iD_range:
            T = Fraction(iD, 100) / Fraction(iv, 200)
            assert ((iv, iD) in kept) == (Fraction(1, 2) <= T <= Fraction(6, 5)), (iv, iD)
    for p in pts:
        assert p.speed == iv_speed(p.iv) and p.step_length == p.iD / 100
    assert (pts[0].speed, pts[0].step_length) == (0.5, 0.3)
    assert (pts[-1].speed, pts[-1].step_length) == (1.0, 0.95)


def iv_speed(iv: int) -> float:
    return float(Fraction(iv, 200))


def test_points_on_the_period_bounds_are_kept_where_naive_floats_drop_them():
    g = GridSpec()
    kept = {(p.iv, p.iD) for p in g.points()}
    naive = {(100 + i, 30 + j) for i in range(101) for j in range(66)
             if 0.5 <= (0.30 + 0.01 * j) / (0.50 + 0.005 * i) <= 1.2}
    assert naive < kept
    lost = kept - naive
    # T = 0.5 s at (0.66, 0.33), (0.82, 0.41), (0.84, 0.42), (0.90, 0.45); T = 1.2 s at (0.70, 0.84), (0.725, 0.87)
    assert lost == {(132, 33), (164, 41), (168, 42), (180, 45), (140, 84), (145, 87)}
    assert g.point(132, 33).step_period == 0.5 and g.point(140, 84).step_period == 1.2


def test_sub_ranges_share_lattice_indices_and_other_spacings_count_exactly():
    full = {(p.iv, p.iD): p for p in GridSpec().points()}
    sub = GridSpec(v_min=0.6, v_max=0.7, d_min=0.5, d_max=0.6).points()
    assert sub and all(full[(p.iv, p.iD)] == p for p in sub)
    g = GridSpec(dv=0.01, dD=0.02)
    expect = sum(1 for iv in range(50, 101) for iD in range(15, 48) if 100 * iv <= 200 * 2 * iD <= 120 * iv * 2)
    assert len(g) == expect == sum(1 for iv in range(50, 101) for iD in range(15, 48)
                                   if Fraction(1, 2) <= Fraction(2 * iD, iv) <= Fraction(6, 5))


@pytest.mark.parametrize("kwargs", [{"dv": 0.0}, {"dv": -0.005}, {"dD": 0.0}, {"dv": float("nan")},
                                    {"v_min": 1.0, "v_max": 0.5}, {"d_min": 0.0}, {"t_min": 2.0},
                                    {"v_min": 0.501, "v_max": 0.502, "dv": 0.005}])
def test_bad_grids_are_refused(kwargs):
    with pytest.raises(GridError):
        GridSpec(**kwargs)


def test_solve_order_puts_a_neighbour_of_every_point_first():
    pts = GridSpec().points()
    seen: set[tuple[int, int]] = set()
    for k, p in enumerate(pts):
        first_two = neighbours(p.iv, p.iD)[:2]
        assert k == 0 or any(nb in seen for nb in first_two), p
        seen.add((p.iv, p.iD))


# --- the store ----------------------------------------------------------------------------------------


def test_store_round_trip_and_failed_attempts_are_never_gaits(tmp_path):
    with ResultStore.open(tmp_path / "s.db") as store:
        report = run_grid(SMALL, store, solve=fake_solve, progress=False)
        key = report.key
        points = SMALL.points()
        n_fail = sum(fake_fails(p.iv, p.iD) for p in points)
        assert 0 < n_fail < len(points)
        assert (report.solved, report.failed, report.left) == (len(points) - n_fail, n_fail, 0)
        assert store.count(key) == (len(points) - n_fail, n_fail)
        for p in points:
            gait = store.gait(key, p.iv, p.iD)
            expected = fake_solve(GridTask("scot", "spec", (), p.iv, p.iD, p.speed, p.step_length))
            if fake_fails(p.iv, p.iD):
                assert gait is None and store.gait_text(key, p.iv, p.iD) is None
            else:
                assert gait is not None and expected.gait is not None
                assert gait.to_json() == expected.gait.to_json()
        assert {(iv, iD) for iv, iD, _ in store.gaits(key)} == {(p.iv, p.iD) for p in points
                                                                  if not fake_fails(p.iv, p.iD)}
        failed = store.results(key, ok=False)
        assert {r.result.status for r in failed} == {"Infeasible_Problem_Detected"}
        assert all(math.isnan(r.result.scot) and r.result.message == "fake: infeasible" for r in failed)
        # warm starts come from points stored before, at a lattice neighbour
        rows = {(r.iv, r.iD): r for r in store.results(key)}
        order = [(p.iv, p.iD) for p in points]
        for r in rows.values():
            if r.warm_from is not None:
                nb = tuple(int(x) for x in r.warm_from.split(","))
                assert nb in neighbours(r.iv, r.iD) and rows[nb].ok and order.index(nb) < order.index((r.iv, r.iD))
        assert sum(r.warm_from is not None for r in rows.values()) >= len(points) - n_fail - 1
        # a re-run does nothing; --retry-failed solves the failed points again (attempt 2 succeeds)
        again = run_grid(SMALL, store, solve=fake_solve, progress=False)
        assert (again.run_solved, again.run_failed) == (0, 0)
        retry = run_grid(SMALL, store, solve=fake_solve, progress=False, retry_failed=True)
        assert (retry.run_solved, retry.run_failed, retry.solved, retry.failed) == (n_fail, 0, len(points), 0)
        assert {r.attempts for r in store.results(key) if fake_fails(r.iv, r.iD)} == {2}
        # the database refuses a failed row with a gait
        with pytest.raises(sqlite3.IntegrityError):
            store._conn.execute("UPDATE results SET ok = 0 WHERE iv = ? AND iD = ?", (points[0].iv, points[0].iD))
        assert store.integrity_check() == "ok"


def test_outcomes_guard_against_bad_solver_results():
    p = SMALL.points()[3]
    task = GridTask("scot", "spec", (), p.iv, p.iD, p.speed, p.step_length)
    good = fake_solve(task)
    assert outcome_from_result(task, good).ok
    moved = dataclasses.replace(good, step_length=p.step_length + 0.01)
    assert outcome_from_result(task, moved).result.status == "wrong-point"
    no_gait = dataclasses.replace(good, gait=None)
    assert outcome_from_result(task, no_gait).result.status == "no-gait"
    bad_gait = dataclasses.replace(good, gait=Gait(**{**good.gait.__dict__, "model": "nope"}))
    bad = outcome_from_result(task, bad_gait)
    assert (bad.ok, bad.result.status, bad.gait_json) == (False, "invalid-gait", None)
    crashed = run_task(_raising_solve, task)
    assert (crashed.ok, crashed.result.status) == (False, "error") and "boom" in crashed.result.message
    with pytest.raises(ValueError):
        GridRecord(1, 1, OptimizeResult.not_solved("x", "", 1.0, 1.0, "scot", "spec"), gait_json="{}")


def _raising_solve(task: GridTask) -> FakeResult:
    raise RuntimeError("boom")


def test_not_a_store_and_other_schema_versions_are_refused(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("hello\n")
    with pytest.raises(StoreError, match="not a result store"):
        ResultStore.open(text)
    other = tmp_path / "other.db"
    with sqlite3.connect(other) as c:
        c.execute("CREATE TABLE t (x)")
    with pytest.raises(StoreError, match="not a coupling-explorer result store"):
        ResultStore.open(other)
    path = tmp_path / "s.db"
    ResultStore.open(path).close()
    with sqlite3.connect(path) as c:
        c.execute("UPDATE store_schema SET version = 99")
    with pytest.raises(StoreError, match="schema version 99"):
        ResultStore.open(path)
    with pytest.raises(StoreError, match="no result store"):
        ResultStore.open(tmp_path / "missing.db", create=False)
    assert text.read_text() == "hello\n" and not (tmp_path / "missing.db").exists()


def test_csv_export_holds_every_row(tmp_path):
    store_path, out = tmp_path / "s.db", tmp_path / "out" / "grid.csv"
    with ResultStore.open(store_path) as store:
        key = run_grid(SMALL, store, solve=fake_solve, progress=False).key
        rows = {(r.iv, r.iD): r for r in store.results(key)}
    assert main(["study", "export", "--store", str(store_path), "--csv", str(out)]) == 2  # no folder out/
    assert not out.parent.exists()  # folders above an output are never created
    out.parent.mkdir()
    assert main(["study", "export", "--store", str(store_path), "--csv", str(out)]) == 0
    with out.open(newline="") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == len(rows) == len(SMALL)
    for line in table:
        r = rows[(int(line["iv"]), int(line["iD"]))]
        assert int(line["ok"]) == r.ok and line["status"] == r.result.status and line["params_fp"] == key.params_fp
        assert float(line["speed"]) == r.result.speed and float(line["step_length"]) == r.result.step_length
        if r.ok:
            assert float(line["scot"]) == r.result.scot and float(line["j_coup"]) == r.result.j_coup
        else:
            assert line["scot"] == "" and line["j_coup"] == ""
    assert not [p for p in out.parent.iterdir() if p.name != "grid.csv"]  # no temporary file left


# --- interruption ---------------------------------------------------------------------------------------


def test_resume_after_kill_9_loses_and_duplicates_nothing(tmp_path):
    path = tmp_path / "s.db"
    grid_args = ["study", "grid", "--objective", "scot", "--dv", "0.01", "--dD", "0.01", "--store", str(path),
                 "--quiet"]
    grid = GridSpec(dv=0.01, dD=0.01)
    proc = _cli_with_fake(*grid_args, "--workers", "2", sleep=MID_RUN_SLEEP)
    try:
        _wait_rows(proc, path, 200)
        os.killpg(proc.pid, signal.SIGKILL)  # the parent and its pool, mid-run
        proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == -signal.SIGKILL
    before = _rows(path)
    assert 200 <= before < len(grid), "the kill should land mid-run"
    with ResultStore.open(path) as store:
        assert store.integrity_check() == "ok"
        report = run_grid(grid, store, solve=fake_solve, progress=False)
        assert report.run_solved + report.run_failed == len(grid) - before  # nothing redone
        assert report.left == 0 and report.solved + report.failed == len(grid)
        (n, distinct) = store._conn.execute("SELECT COUNT(*), COUNT(DISTINCT iv || ',' || iD) FROM results").fetchone()
        assert n == distinct == len(grid)
        assert store.integrity_check() == "ok"
        resumed = _figures(store, report.key)
    with ResultStore.open(tmp_path / "ref.db") as ref:
        clean = _figures(ref, run_grid(grid, ref, solve=fake_solve, progress=False).key)
    assert resumed == clean


def test_ctrl_c_stops_cleanly_and_says_how_to_resume(tmp_path):
    path = tmp_path / "s.db"
    args = ["study", "grid", "--objective", "scot", "--dv", "0.01", "--dD", "0.01", "--store", str(path), "--quiet"]
    proc = _cli_with_fake(*args, "--workers", "2", sleep=MID_RUN_SLEEP)
    try:
        _wait_rows(proc, path, 100)
        os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "resume" in err and "Traceback" not in err
    stored = _rows(path)
    assert f"{stored - sum(fake_fails(*k) for k in _keys(path))} solved" in err
    proc = _cli_with_fake(*args, "--workers", "1", "--json", sleep=0.0)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    summary = json.loads(out)
    assert summary["run_solved"] + summary["run_failed"] == len(GridSpec(dv=0.01, dD=0.01)) - stored
    assert summary["left"] == 0 and _rows(path) == len(GridSpec(dv=0.01, dD=0.01))


def _keys(path: Path) -> list[tuple[int, int]]:
    with sqlite3.connect(path) as c:
        return [(int(a), int(b)) for a, b in c.execute("SELECT iv, iD FROM results")]


# --- distribution ---------------------------------------------------------------------------------------


def test_process_pool_and_dask_local_cluster_give_the_local_results(tmp_path, monkeypatch, capsys):
    distributed = pytest.importorskip("distributed")
    with ResultStore.open(tmp_path / "serial.db") as store:
        serial = _figures(store, run_grid(SMALL, store, solve=fake_solve, progress=False).key)
    with ResultStore.open(tmp_path / "pool.db") as store:
        report = run_grid(SMALL, store, solve=fake_solve, backend=make_backend(workers=2), progress=False)
        assert report.backend == "pool"
        assert _figures(store, report.key) == serial
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        with ResultStore.open(tmp_path / "dask.db") as store:
            report = run_grid(SMALL, store, solve=fake_solve, backend=make_backend(cluster=cluster.scheduler_address),
                              progress=False)
            assert report.backend == "dask" and report.left == 0
            assert _figures(store, report.key) == serial
        # the command line's --cluster path, with the fake in place of the optimiser
        import explorer.study.run as run
        import explorer.study.screen as screen

        monkeypatch.setattr(run, "default_solve", fake_solve)
        monkeypatch.setattr(screen, "default_speed_screen", passing_fake_screen)
        monkeypatch.setattr(run, "check_default_solver", lambda objective, preset: None)
        code = main(["study", "grid", "--objective", "scot", "--dv", "0.05", "--dD", "0.05", "--store",
                     str(tmp_path / "cli.db"), "--cluster", cluster.scheduler_address, "--quiet", "--json"])
        out = json.loads(capsys.readouterr().out)
        assert code == 0 and out["backend"] == "dask" and out["run_solved"] + out["run_failed"] == len(SMALL)
        with ResultStore.open(tmp_path / "cli.db") as store:
            assert _figures(store, _key(store)) == serial


def test_progress_bar_on_stderr_counts_solved_and_failed(tmp_path, capsys):
    with ResultStore.open(tmp_path / "s.db") as store:
        report = run_grid(SMALL, store, solve=fake_solve, progress=True)
    captured = capsys.readouterr()
    assert captured.out == ""
    last = captured.err.replace("\r", "\n").strip().splitlines()[-1]
    assert f"{len(SMALL)}/{len(SMALL)}" in last
    assert f"solved {report.run_solved}, failed {report.run_failed}" in last and report.run_failed > 0
    with ResultStore.open(tmp_path / "s.db") as store:
        run_grid(SMALL, store, solve=fake_solve, progress=False, retry_failed=True)
    assert capsys.readouterr().err == ""


# --- the command line -----------------------------------------------------------------------------------


@pytest.mark.parametrize("extra, needle", [
    (["--dv", "0"], "dv"),
    (["--dD", "-0.01"], "dD"),
    (["--speed-range", "0.5-1.0"], "--speed-range"),
    (["--length-range", "0.9:0.3"], "step-length range"),
    (["--workers", "0"], "--workers"),
    (["--limit", "-1"], "--limit"),
    (["--param", "m=-3"], "m"),
])
def test_bad_grid_options_exit_2_with_one_line(tmp_path, capsys, extra, needle):
    code = main(["study", "grid", "--objective", "scot", "--store", str(tmp_path / "s.db"), *extra])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "s.db").exists()


def test_non_store_files_and_unreachable_clusters_exit_2(tmp_path, capsys, monkeypatch):
    import explorer.study.run as run

    monkeypatch.setattr(run, "check_default_solver", lambda objective, preset: None)
    text = tmp_path / "notes.txt"
    text.write_text("not a store\n")
    assert main(["study", "grid", "--objective", "scot", "--store", str(text), "--workers", "1"]) == 2
    assert "not a result store" in capsys.readouterr().err
    assert main(["study", "export", "--store", str(text), "--csv", str(tmp_path / "x.csv")]) == 2
    assert "not a result store" in capsys.readouterr().err
    assert main(["study", "export", "--store", str(tmp_path / "none.db"), "--csv", str(tmp_path / "x.csv")]) == 2
    assert "no result store" in capsys.readouterr().err
    code = main(["study", "grid", "--objective", "scot", "--store", str(tmp_path / "s.db"),
                 "--cluster", "tcp://127.0.0.1:9"])
    err = capsys.readouterr().err
    assert code == 2 and "cannot reach a Dask scheduler" in err and len(err.strip().splitlines()) == 1
    assert text.read_text() == "not a store\n" and not (tmp_path / "x.csv").exists()


# --- the real optimiser ---------------------------------------------------------------------------------


def test_a_tiny_grid_with_the_real_optimiser(tmp_path):
    pytest.importorskip("explorer.optimize", reason="the gait optimiser is not on this branch yet")
    from explorer.optimize import optimize_gait

    # 0.50 m/s, D = 0.37 ... 0.40 m: feasible under the spec constraints (a second each at most)
    grid = GridSpec(v_min=0.5, v_max=0.5, d_min=0.37, d_max=0.40)
    assert len(grid) == 4
    with ResultStore.open(tmp_path / "real.db") as store:
        report = run_grid(grid, store, objective="scot", progress=False)  # the default solver, serially
        assert report.left == 0 and report.solved + report.failed == 4 and report.solved >= 1
        rows = store.results(report.key)
        assert [(r.iv, r.iD) for r in rows] == [(100, 37), (100, 38), (100, 39), (100, 40)]
        for k, r in enumerate(rows):
            gait = store.gait(report.key, r.iv, r.iD)
            # each point is warm-started from the previous one exactly when that one was solved
            assert r.warm_from == (f"100,{r.iD - 1}" if k and rows[k - 1].ok else None)
            if not r.ok:
                assert gait is None and r.result.status and r.result.message
                continue
            assert gait is not None and gait.solver["success"] is True
            assert abs(gait.figures["speed"] - r.result.speed) <= 1e-5 and abs(gait.figures["step_length"] - r.result.step_length) <= 1e-5
            assert r.result.scot == gait.figures["scot"] and math.isfinite(r.result.scot) and r.result.scot > 0
            assert r.result.iterations is not None and r.result.iterations > 0 and math.isfinite(r.result.max_defect)
        first = rows[0]
        if first.ok:  # the stored result is the optimiser's own (screened, as the grid solves), cold-started
            direct = optimize_gait(speed=first.result.speed, step_length=first.result.step_length, objective="scot", screen=True)
            assert direct.success and abs(direct.scot - first.result.scot) <= 1e-9 * direct.scot


def test_a_store_written_before_the_one_record_type_reads_identically(tmp_path):
    """tests/fixtures/store-v1.sqlite was written by the code before GridRecord (2 solved, 1 failed and
    3 speed-screened points of real solves); its rows, gaits, CSV and screen passes read as they did then."""
    import hashlib
    import shutil

    fixtures = Path(__file__).parent / "fixtures"
    expected = json.loads((fixtures / "store-v1.expected.json").read_text())
    path = tmp_path / "store.sqlite"
    shutil.copy(fixtures / "store-v1.sqlite", path)

    def none_for_nan(x: Any) -> Any:
        return None if isinstance(x, float) and math.isnan(x) else x

    with ResultStore.open(path, create=False) as store:
        rows = store.results()
        got = [{"key": dataclasses.asdict(r.key), "iv": r.iv, "iD": r.iD, "ok": r.ok, "warm_from": r.warm_from,
                "attempts": r.attempts,
                **{f: none_for_nan(getattr(r.result, f)) for f in ("status", "message", "speed", "step_length",
                                                                   "step_period", "scot", "j_coup", "iterations",
                                                                   "solve_time_s", "max_defect", "guess")}}
               for r in rows]
        assert got == expected["results"]
        assert list(store.count()) == expected["count"]
        assert hashlib.sha256(store.csv_text().encode()).hexdigest() == expected["csv_sha256"]
        texts = {f"{r.iv},{r.iD}": store.gait_text(r.key, r.iv, r.iD) for r in rows if r.ok}
        assert {k: hashlib.sha256(t.encode()).hexdigest() for k, t in texts.items()} == expected["gait_sha256"]
        assert all(store.gait(r.key, r.iv, r.iD) is not None for r in rows if r.ok)
        assert all(store.gait(r.key, r.iv, r.iD) is None for r in rows if not r.ok)
        key = rows[0].key
        screen = store.screen_records(key.preset, key.params_fp, key.dv)
        assert {f"{iv},{pass_}": {**{k: v for k, v in dataclasses.asdict(rec).items() if k != "solution"},
                                  "solution_len": len(rec.solution or ())}
                for (iv, pass_), rec in screen.items()} == expected["screen"]


def test_grid_passes_the_hzd_mode_through_and_a_store_keeps_one_mode(tmp_path, capsys):
    grid = GridSpec(v_min=0.5, v_max=0.55, dv=0.05, d_min=0.3, d_max=0.4, dD=0.05)
    with ResultStore.open(tmp_path / "hzd.db") as store:
        report = run_grid(grid, store, solve=fake_solve, progress=False, hzd=True)
        assert report.hzd_consistent and report.to_json()["hzd_consistent"] is True
        rows = store.results(report.key)
        assert rows and all(r.hzd_consistent for r in rows) and store.hzd_consistent() is True
        assert all(store.gait(r.key, r.iv, r.iD).solver["hzd_consistent"] is True for r in rows if r.ok)
        before = _figures(store, report.key)
        with pytest.raises(StoreError, match="holds gaits of the HZD-consistent optimisation"):
            run_grid(grid, store, solve=fake_solve, progress=False)  # the free mode into an HZD store
        assert _figures(store, report.key) == before and len(before) == len(rows)  # nothing written
    p = next(q for q in grid.points() if not fake_fails(q.iv, q.iD))
    free_gait = fake_solve(GridTask("scot", "spec", (), p.iv, p.iD, p.speed, p.step_length))
    wrong = outcome_from_result(GridTask("scot", "spec", (), p.iv, p.iD, p.speed, p.step_length, hzd=True), free_gait)
    assert (wrong.ok, wrong.result.status, wrong.gait_json) == (False, "wrong-mode", None)
    # a store written before the option is of the free optimisation: the CLI refuses an HZD study into it
    import shutil

    old = tmp_path / "old.sqlite"
    shutil.copy(Path(__file__).parent / "fixtures" / "store-v1.sqlite", old)
    assert main(["study", "grid", "--objective", "scot", "--hzd-consistent", "--store", str(old), "--workers", "1",
                 "--quiet"]) == 2
    assert "holds gaits of the free optimisation" in capsys.readouterr().err
    with ResultStore.open(old, create=False) as store:
        assert store.hzd_consistent() is False and store.count() == (2, 4)


def test_named_speed_ranges(tmp_path, capsys):
    from explorer.study.grid import SPEED_RANGES

    assert SPEED_RANGES["feasible"] == (0.25, 0.52) and SPEED_RANGES["paper"] == (0.50, 1.00)
    for name, (lo, hi) in SPEED_RANGES.items():
        assert main(["study", "grid", "--objective", "scot", "--speed-range", name, "--store", str(tmp_path / f"{name}.db"),
                     "--workers", "1", "--limit", "0", "--no-speed-screen", "--quiet", "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["grid_size"] == len(GridSpec(v_min=lo, v_max=hi)) == out["left"]
    assert len(GridSpec(v_min=0.5, v_max=1.0)) == DEFAULT_GRID_SIZE  # the default stays the published grid
    assert main(["study", "grid", "--objective", "scot", "--speed-range", "fast", "--store", str(tmp_path / "x.db")]) == 2
    assert "or one of paper, feasible" in capsys.readouterr().err
