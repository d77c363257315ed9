"""Robustness analyses: RoA fast path vs brute force, Floquet, terrain reproducibility, mass, compare, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from utils import assert_close, boundary_probes

from explorer.analysis.cli import study_main
from explorer.analysis.correlation import _pearson
from explorer.analysis.floquet import floquet
from explorer.analysis.roa import (
    TOLERANCE,
    _brute_oracle,
    _fast_oracle,
    _starts,
    _stepwise_oracle,
    region_of_attraction,
    roa_context,
)
from explorer.analysis.zero_dynamics import STEP_OK, zero_dynamics
from explorer.cli import main
from explorer.gait import builtin_gaits, load_gait
from explorer.hybrid import reset
from explorer.simulate import limit_cycle

GAITS = builtin_gaits()


@pytest.fixture(scope="module")
def contexts():
    return {n: roa_context(load_gait(n)) for n in GAITS}


@pytest.mark.parametrize("name", GAITS)
def test_fast_roa_boundaries_are_where_brute_force_changes(contexts, name):
    """Every boundary of the fast path, on a coarse grid of offsets at three phases: the start
    2 TOLERANCE inside the reported value converges in the compiled walker and the start 2 TOLERANCE
    further out does not, so the two boundaries agree to within twice the bisection tolerance.
    (Where a boundary is set by the "heel strike within 3 nominal durations" rule near a stall, the
    step time diverges and the two methods place it up to about one tolerance apart: 8e-5 rad/s on
    scot-0.40 at 60 %, where solve_ivp sides with the walker.)"""
    ctx = contexts[name]
    for phase in (0, 60, 100):
        r = region_of_attraction(ctx.gait, phase, intervals=2, context=ctx)
        q2c = r.nominal_q2 + r.dq2_offsets
        dq2c = np.full(len(q2c), r.nominal_dq2)
        brute = _brute_oracle(ctx, q2c, dq2c)
        js, dd = boundary_probes(r.lower, r.upper, TOLERANCE)
        res = brute(js, dd)
        assert res.size, f"{name} {phase}%: empty region"
        assert np.all(res[0::2]), f"{name} {phase}%: a reported boundary start falls in the walker: {dd}"
        assert not np.any(res[1::2]), f"{name} {phase}%: a start outside the boundary converges in the walker"
        # an empty column is empty for both: the nominal-speed start fails in the walker too
        empty = [j for j in range(len(q2c)) if not np.isfinite(r.lower[j])]
        if empty:
            assert not np.any(brute(np.array(empty), np.zeros(len(empty))))


@pytest.mark.parametrize("name", ["max-coupling-0.40", "min-coupling-0.40"])
def test_the_pre_impact_start_on_the_guard_impacts_at_once(contexts, name):
    """Phase 100 %, zero offset: the nominal pre-impact state lies on the guard (its q2 within rounding of the
    crossing). Its step is the impact itself, which lands on the fixed point, in the walker and in the
    fast paths alike; the impact map of the reference module lands there too."""
    ctx = contexts[name]
    zd = ctx.zd
    q2n, dq2n = ctx.nominal(100)
    assert abs(q2n - zd.q2_minus) < 1e-12
    st, zm, t = zd.step(q2n, zd.zeta(q2n, dq2n))
    assert st == STEP_OK and abs(t) < 1e-12  # no flow before the impact
    assert_close(zd.lam * zm, zd.zeta_star, rtol=1e-6, what="post-impact energy against the restricted map's fixed point")
    g = ctx.gait
    x0 = _starts(ctx, np.array([q2n]), np.array([dq2n]))[0]
    assert_close(reset(g.numeric_model, g.p, x0).x_plus, ctx.cycle.fixed_point, rtol=0, atol=1e-8,
                 what="impact map of the pre-impact start")
    q2c, dq2c = np.array([q2n]), np.array([dq2n])
    js, dd = np.zeros(3, dtype=int), np.array([-0.02, 0.0, 0.02])
    brute = _brute_oracle(ctx, q2c, dq2c)(js, dd)
    assert np.all(brute)
    assert np.array_equal(_fast_oracle(ctx, q2c, dq2c)(js, dd), brute)
    assert np.array_equal(_stepwise_oracle(ctx, q2c, dq2c)(js, dd), brute)
    # 1e-12 rad before the guard the start flows to it and impacts; 1e-12 rad past it the foot is below the
    # ground and meets no guard ahead (outside in every path: "on the guard" is a rounding tolerance only)
    q2c, dq2c = q2n + np.array([-1e-12, 1e-12]), np.full(2, dq2n)
    js, dd = np.arange(2), np.zeros(2)
    brute = _brute_oracle(ctx, q2c, dq2c)(js, dd)
    assert list(brute) == [True, False]
    assert np.array_equal(_fast_oracle(ctx, q2c, dq2c)(js, dd), brute)
    assert np.array_equal(_stepwise_oracle(ctx, q2c, dq2c)(js, dd), brute)


def test_full_brute_force_search_matches_fast_path(contexts):
    """The whole search by brute force (one gait, one phase, three offsets) gives the same boundaries."""
    ctx = contexts["scot-0.40"]
    f = region_of_attraction(ctx.gait, 20, intervals=2, context=ctx, method="fast")
    b = region_of_attraction(ctx.gait, 20, intervals=2, context=ctx, method="brute")
    assert_close(b.lower, f.lower, rtol=0, atol=TOLERANCE, what="lower boundary")
    assert_close(b.upper, f.upper, rtol=0, atol=TOLERANCE, what="upper boundary")
    assert f.tightest_bound < 0 and f.area > 0


def test_fast_oracle_equals_brute_oracle_at_scattered_starts(contexts):
    ctx = contexts["min-coupling-0.40"]
    q2n, dq2n = ctx.nominal(40)
    q2c = q2n + np.array([-0.008, 0.0, 0.006])
    dq2c = np.full(3, dq2n)
    js = np.repeat(np.arange(3), 5)
    dd = np.tile([-0.3, -0.05, 0.0, 0.2, 0.6], 3)
    assert np.array_equal(_fast_oracle(ctx, q2c, dq2c)(js, dd), _brute_oracle(ctx, q2c, dq2c)(js, dd))


@pytest.mark.parametrize("name", GAITS)
def test_floquet_multipliers(contexts, name):
    """The multipliers with another finite-difference step agree; the slowest one equals the closed-form
    zero-dynamics multiplier; one is ~0 (off-section); the gait is stable."""
    g = load_gait(name)
    a = floquet(g, cycle=contexts[name].cycle)
    b = floquet(g, fd_step=2e-4)
    ma, mb = np.sort(np.abs(a.multipliers)), np.sort(np.abs(b.multipliers))
    assert_close(ma[-1], mb[-1], rtol=2e-3, what="slowest multiplier, two FD steps")
    assert_close(mb[-1], zero_dynamics(g).lam, rtol=1e-3, what="slowest multiplier vs zero dynamics")
    assert ma[0] < 1e-6 and a.stable
    js = a.to_json()
    assert js["multipliers"][-1]["kind"].startswith("off-section")
    assert js["distance_to_optimised"] < 1e-2


def test_passive_gait_closed_loop_fixed_point_and_multiplier():
    """The passive gait under HZD control on its slope: the closed-loop fixed point is the passive one
    (u ~ 0 along it) and the slowest closed-loop multiplier is the zero-dynamics one."""
    from explorer.passive import passive_gait

    g = passive_gait(0.05)
    lc = limit_cycle(g)
    assert lc.ok
    assert_close(lc.fixed_point, g.x_plus, rtol=0, atol=5e-3, what="fixed point vs passive cycle")
    f = floquet(g, cycle=lc)
    assert_close(f.largest, zero_dynamics(g).lam, rtol=5e-3, what="passive gait: zero-dynamics multiplier")


def test_terrain_reproducible_and_same_terrains_for_every_gait():
    from explorer.analysis.terrain import terrain_seeds, terrain_study

    g = [load_gait("scot-0.40"), load_gait("min-coupling-0.40")]
    a = terrain_study(g, sigmas_cm=[0.2], trials=4, steps=60, seed=7)
    b = terrain_study(g[::-1], sigmas_cm=[0.2], trials=4, steps=60, seed=7)
    ra = {r.gait: r.to_json() for r in a.rows}
    rb = {r.gait: r.to_json() for r in b.rows}
    assert ra == rb  # same seed, other gait order: identical
    assert terrain_seeds(7, 0, 4) == terrain_seeds(7, 0, 4) != terrain_seeds(8, 0, 4)
    from explorer.simulate import terrain_heights, walk

    # the batch equals single walks on the terrains drawn from the same seeds (the same terrain per gait)
    lc = limit_cycle(g[1])
    single = [walk(g[1], 60, x0=lc.fixed_point, terrain=terrain_heights(60, 0.002, s)).steps_completed
              for s in terrain_seeds(7, 0, 4)]
    assert ra["min-coupling-0.40"]["mean_steps"] == pytest.approx(np.mean(single))


def test_speed_study_mean_is_mean_of_records():
    from explorer.analysis.speed import speed_study

    r = speed_study([load_gait("scot-0.40")], steps=30, seed=3).rows[0]
    assert len(r.velocities) == 30
    assert r.velocity.mean == pytest.approx(float(np.mean(r.velocities)), rel=1e-14)
    assert r.velocity.std == pytest.approx(float(np.std(r.velocities)), rel=1e-14)
    assert r.scot.mean == pytest.approx(float(np.mean(r.scots)), rel=1e-14)
    assert abs(r.velocity.mean - load_gait("scot-0.40").figures["speed"]) < 0.1  # near the nominal speed


def test_mass_study_zero_change_is_zero_error():
    from explorer.analysis.mass import mass_study

    res = mass_study([load_gait("scot-0.40")], changes=[-20, 0, 20], settle=30)
    rows = {r.hip_mass_change: r for r in res.rows}
    assert rows[0.0].speed_error == 0.0 and not rows[0.0].fell
    assert rows[20.0].speed_error < 0 < rows[-20.0].speed_error  # heavier hip, slower walk (measured)


def test_pearson_matches_scipy():
    from scipy.stats import pearsonr

    rng = np.random.default_rng(1)
    x, y = rng.normal(size=20), rng.normal(size=20)
    r, p = _pearson(x, y)
    ref = pearsonr(x, y)
    assert r == pytest.approx(ref.statistic) and p == pytest.approx(ref.pvalue)


def test_compare_json_keys(capsys):
    assert study_main(["compare", "--gaits", "scot-0.40,max-coupling-0.40", "--intervals", "4", "--terrains", "2",
                       "--steps", "20", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert "0.40 m/s" in out["note"]
    for g in out["gaits"]:
        assert {"name", "step_length", "step_period", "scot", "floquet_max", "roa", "terrain", "speed_regulation",
                "mass"} <= set(g)
        assert [r["phase"] for r in g["roa"]] == [0, 20, 40, 60, 80, 100]
        assert all({"phase", "tightest_bound", "change_vs_scot"} <= set(r) for r in g["roa"])
    assert all(r["change_vs_scot"] == 0.0 for r in out["gaits"][0]["roa"] if r["change_vs_scot"] is not None)


def test_roa_cli_json(capsys):
    assert main(["roa", "--gait", "scot-0.40", "--phase", "40", "--intervals", "10", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"phase", "dq2_offsets", "lower", "upper", "tightest_bound", "area", "method"} <= set(out)
    assert len(out["dq2_offsets"]) == 11 and out["method"] == "fast"


@pytest.mark.parametrize("argv, words", [
    (["roa", "--gait", "scot-0.40", "--phase", "30"], "not one of the phases"),
    (["roa", "--gait", "scot-0.40", "--phase", "40", "--range", "-0.01"], "positive"),
    (["roa", "--gait", "no-such-gait", "--phase", "40"], "no gait file"),
    (["floquet", "--gait", "no-such-gait"], "no gait file"),
    (["study", "terrain", "--sigmas", "0.2:0.1:0.02"], "START:STOP:STEP"),
    (["study", "terrain", "--terrains", "0"], ">= 1"),
    (["study", "terrain", "--rtol", "0.5", "--terrains", "1", "--steps", "2"], "rtol must be between"),
    (["study", "speed", "--gaits", "nope"], "no gait file"),
    (["study", "mass", "--range=-120:0:10"], "> -100"),
    (["study", "correlation", "--store", "/nonexistent/store.sqlite"], "no such file"),
])
def test_bad_input_exits_2(capsys, argv, words):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "error" in err and words in err


def test_reproduce_quick_writes_every_table_and_figure(tmp_path, monkeypatch):
    from explorer.analysis import report

    small = dict(report.SETTINGS["quick"], terrains=2, steps=20, sigmas_cm=[0.1], speed_steps=10,
                 mass_changes=[0, 10], roa_intervals=2)
    monkeypatch.setitem(report.SETTINGS, "quick", small)
    path = report.reproduce(tmp_path, quick=True, seed=5)
    text = path.read_text()
    for section in ("Table III", "Table IV", "Table V", "Fig. 3", "Fig. 4", "Fig. 5", "Fig. 6", "Stability (Floquet)",
                    "relaxed-torque-65", "Coupling-robustness correlation", "0.40 m/s", "published at 0.75 m/s"):
        assert section in text
    for f in ("terrain.png", "speed.png", "mass.png", "roa_margins.png", "floquet.png", "roa-q2plus.png",
              "terrain.csv", "mass.csv", "roa.csv", "compare.json", "meta.json"):
        assert (tmp_path / f).stat().st_size > 0, f
        assert f"({f})" in text or f.endswith((".csv", ".json"))
    assert json.loads((tmp_path / "meta.json").read_text())["seed"] == 5
    first = json.loads((tmp_path / "terrain.json").read_text())
    assert first["reused_batches"] == 0
    # run again into the same directory: the terrain batches come from its store, with the same results
    report.reproduce(tmp_path, quick=True, seed=5)
    again = json.loads((tmp_path / "terrain.json").read_text())
    assert again["reused_batches"] == len(again["results"]) == 3 and again["walked_steps"] == 0
    assert again["results"] == first["results"]


def test_reproduce_with_an_unreachable_cluster_exits_2(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path / "r"), "--quick", "--cluster", "tcp://127.0.0.1:9"]) == 2
    assert "--cluster tcp://127.0.0.1:9" in capsys.readouterr().err


def test_terrain_study_on_a_dask_cluster_equals_the_local_run():
    """Each (gait, noise level) batch as a task on a real LocalCluster (loopback, two worker processes):
    the same seeded terrains, the same rows."""
    distributed = pytest.importorskip("distributed", reason="dask[distributed] is in the test extra")
    from explorer.analysis.terrain import terrain_study
    from explorer.gait import load_gait

    gaits = [load_gait("scot-0.40"), load_gait("max-coupling-0.40")]
    local = terrain_study(gaits, sigmas_cm=[0.1, 0.5], trials=3, steps=20, seed=4)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        remote = terrain_study(gaits, sigmas_cm=[0.1, 0.5], trials=3, steps=20, seed=4,
                               cluster=cluster.scheduler_address)
    assert [r.__dict__ for r in remote.rows] == [r.__dict__ for r in local.rows]
    assert len(local.rows) == 4


def test_terrain_study_at_its_tolerance_gives_the_steps_of_the_default_tolerance():
    """The study's rtol 1e-8 against the simulator's default 1e-10: the same steps before failure on every
    trial (seeded terrains where the gaits fall at different steps)."""
    from explorer.analysis.terrain import DEFAULT_RTOL, _batch, terrain_seeds

    assert DEFAULT_RTOL == 1e-8
    for name in builtin_gaits():
        g = load_gait(name)
        x0 = [float(v) for v in limit_cycle(g).fixed_point]
        seeds = terrain_seeds(3, 0, 8)
        coarse = _batch(g.to_json(), 150, x0, 0.002, seeds, 1e-8)
        fine = _batch(g.to_json(), 150, x0, 0.002, seeds, 1e-10)
        assert coarse == fine, name
        assert 0 < sum(coarse[1]) < 8 or len(set(coarse[0])) > 1  # falls happen, at different steps


def test_terrain_store_resumes_a_killed_study_and_refuses_a_foreign_file(tmp_path):
    """A study killed (SIGKILL) after some batches were stored resumes from the store: the finished batches
    are reused, the rest computed, and the rows equal an uninterrupted run's. A corrupt stored batch is
    recomputed; a file that is not a store is refused with exit status 2."""
    import os
    import signal
    import sqlite3
    import subprocess
    import sys
    import time

    from explorer.analysis.terrain import terrain_study

    store = tmp_path / "terrain.sqlite"
    args = ["--gaits", "scot-0.40,min-coupling-0.40", "--sigmas", "0.12,0.2", "--terrains", "3", "--steps", "400",
            "--seed", "2"]
    code = ("import sys; from explorer.cli import main; "
            f"sys.exit(main(['study', 'terrain', *{args!r}, '--store', {str(store)!r}]))")
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=os.path.dirname(os.path.dirname(__file__)),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    stored = 0
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if store.exists():
            try:
                with sqlite3.connect(str(store)) as db:
                    stored = db.execute("SELECT COUNT(*) FROM batches").fetchone()[0]
            except sqlite3.OperationalError:  # the table is not there yet
                stored = 0
            if stored >= 1:
                break
        time.sleep(0.05)
    if proc.poll() is None:
        proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert stored >= 1
    gaits = [load_gait("scot-0.40"), load_gait("min-coupling-0.40")]
    kw = dict(sigmas_cm=[0.12, 0.2], trials=3, steps=400, seed=2)
    resumed = terrain_study(gaits, store=str(store), **kw)
    fresh = terrain_study(gaits, **kw)
    assert resumed.reused_batches >= 1
    assert [r.__dict__ for r in resumed.rows] == [r.__dict__ for r in fresh.rows]
    again = terrain_study(gaits, store=str(store), **kw)
    assert again.reused_batches == 4 and again.walked_steps == 0
    assert [r.__dict__ for r in again.rows] == [r.__dict__ for r in fresh.rows]
    with sqlite3.connect(str(store)) as db:  # a damaged batch is recomputed, not used
        db.execute("UPDATE batches SET value = '{\"steps_completed\": [1]}' WHERE rowid = 1")
    repaired = terrain_study(gaits, store=str(store), **kw)
    assert repaired.reused_batches == 3
    assert [r.__dict__ for r in repaired.rows] == [r.__dict__ for r in fresh.rows]
    foreign = tmp_path / "notes.sqlite"
    foreign.write_bytes(b"these are not the batches you are looking for" * 50)
    assert main(["study", "terrain", "--gaits", "scot-0.40", "--terrains", "1", "--steps", "5", "--store",
                 str(foreign)]) == 2
    assert foreign.read_bytes().startswith(b"these are not")
