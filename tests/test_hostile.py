"""Hostile input, one test per defect class: each bad input is refused with exit status 2 and one line
naming the problem, before any computation (the expensive functions are replaced by ones that fail the
test if reached), and nothing is written. ``benchmarks/hostile.py`` runs the whole corpus as real
commands; ``test_hostile_properties.py`` generates such inputs."""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
import time

import pytest

import explorer.cli as cli
from explorer.app.catalog import GaitCatalog
from explorer.cli import main
from explorer.files import InputFileError, atomic_write_text, read_regular_file
from explorer.gait import MAX_FILE_BYTES, GaitError, builtin_gaits, gait_text, load_gait, parse_gait_text
from explorer.hzd import MAX_DEGREE
from explorer.jsonio import dumps_strict
from explorer.study.grid import MAX_LATTICE_POINTS, GridError, GridSpec

GAIT = builtin_gaits()[0]


def _never(*args, **kwargs):
    raise AssertionError("the computation was reached: the bad input should have been refused before it")


@pytest.fixture
def base():
    return load_gait(GAIT).to_json()


@pytest.fixture
def no_compute(monkeypatch):
    """Every expensive entry point of the commands fails the test if reached."""
    import explorer.analysis.floquet
    import explorer.analysis.roa
    import explorer.feasibility
    import explorer.optimize
    import explorer.simulate

    for mod, name in [(importlib.import_module("derivations.derive"), "derive"), (explorer.optimize, "optimize_gait"),
                      (explorer.simulate, "walk"), (explorer.analysis.floquet, "floquet"),
                      (explorer.analysis.roa, "region_of_attraction"), (explorer.feasibility, "feasibility_scan")]:
        monkeypatch.setattr(mod, name, _never)


def refused(capsys, argv, needle=""):
    """``main(argv)`` exits 2 with one line on standard error containing ``needle``, nothing on standard output."""
    rc = main(argv)
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert rc == 2, (argv, err)
    assert len(lines) == 1 and lines[0].startswith("coupling-explorer: error: "), err
    assert needle in lines[0], lines[0]
    assert out == ""
    return lines[0]


def _mutated(base, fn):
    data = json.loads(json.dumps(base))
    fn(data)
    return json.dumps(data)


# --- 1. degree of the virtual constraint ------------------------------------------------------------------------


@pytest.mark.parametrize("n", [MAX_DEGREE + 2, 2000, 1_000_000])
def test_bezier_degree_is_bounded_at_load_and_upload(base, n):
    text = _mutated(base, lambda g: g["virtual_constraint"].update(alpha=[0.1] * n))
    with pytest.raises(GaitError, match="alpha"):
        parse_gait_text(text)
    catalog = GaitCatalog()
    before = catalog.names()
    with pytest.raises(GaitError, match="alpha|too large"):  # 10^6 coefficients exceed the upload size too
        catalog.add_upload("big.json", text.encode())
    assert catalog.names() == before  # the refused gait is not in the list
    ok = _mutated(base, lambda g: None)
    assert len(parse_gait_text(ok).alpha) <= MAX_DEGREE + 1


# --- 2. JSON limits -------------------------------------------------------------------------------------------


@pytest.mark.parametrize("make, needle", [
    (lambda t: "[" * 100_000 + "]" * 100_000, "nested too deeply"),
    (lambda t: t[:-1] + ', "extra": ' + '{"a": ' * 200 + "1" + "}" * 200 + "}", "nested too deeply"),
    (lambda t: t.replace('"scot": ', '"scot": ' + "9" * 5000 + ', "x": ', 1), "5000 digits"),
    (lambda t: t.replace('"scot": ', '"scot": NaN, "x": ', 1), "NaN is not JSON"),
    (lambda t: t.replace('"scot": ', '"scot": -Infinity, "x": ', 1), "Infinity is not JSON"),
    (lambda t: t.replace('"scot": ', '"scot": 1e999, "x": ', 1), "too large"),
    (lambda t: t[:1000], "not valid JSON"),
])
def test_json_limits_are_gait_errors_in_files_and_uploads(base, tmp_path, capsys, make, needle):
    text = make(json.dumps(base))
    with pytest.raises(GaitError, match=needle):
        parse_gait_text(text)
    with pytest.raises(GaitError, match=needle):
        GaitCatalog().add_upload("x.json", text.encode())
    path = tmp_path / "g.json"
    path.write_text(text)
    refused(capsys, ["simulate", "--gait", str(path), "--steps", "2"], needle)


def test_json_output_is_strict():
    text = dumps_strict({"a": float("nan"), "b": [float("inf"), 1.5], "c": (float("-inf"),)})
    assert json.loads(text, parse_constant=_never) == {"a": None, "b": [None, 1.5], "c": [None]}


# --- 3. non-regular files -------------------------------------------------------------------------------------


def test_non_regular_files_are_refused_without_blocking(tmp_path, capsys):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    (tmp_path / "dir").mkdir()
    start = time.perf_counter()
    for path, needle in [(fifo, "FIFO"), ("/dev/zero", "device"), (tmp_path / "dir", "directory")]:
        with pytest.raises(GaitError, match=needle):
            load_gait(path)
        refused(capsys, ["floquet", "--gait", str(path)], needle)
    assert time.perf_counter() - start < 30  # (a FIFO used to block forever; no timing is asserted beyond that)


def test_reads_never_go_past_the_limit(tmp_path):
    p = tmp_path / "big.json"
    with p.open("wb") as fh:
        fh.truncate(MAX_FILE_BYTES + 1)  # sparse
    with pytest.raises(GaitError, match="larger than the limit"):
        load_gait(p)
    q = tmp_path / "small"
    q.write_bytes(b"x" * 1000)
    assert read_regular_file(q, 1000) == b"x" * 1000
    with pytest.raises(InputFileError, match="larger than the limit of 999"):
        read_regular_file(q, 999)


# --- 4. outputs checked before computing ----------------------------------------------------------------------


@pytest.mark.parametrize("argv, needle", [
    (["roa", "--gait", GAIT, "--phase", "20", "--plot", "{d}/r.txt"], "extension '.txt'"),
    (["floquet", "--gait", GAIT, "--plot", "{d}/f.bogus"], "extension '.bogus'"),
    (["floquet", "--gait", GAIT, "--plot", "{d}/fig"], "no extension"),
    (["floquet", "--gait", GAIT, "--plot", "{d}"], "is a directory"),
    (["feasibility", "--plot", "{d}/f.jpg"], ".png, .svg, .pdf"),
    (["optimize", "--speed", "0.5", "--out", "{d}/g.txt"], ".json"),
    (["optimize", "--speed", "0.5", "--out", "{d}"], "is a directory"),
    (["derive", "--out", "{d}"], "is a directory"),
    (["export", "--lang", "c", "--out", "{d}/file.txt"], "not a directory"),
    (["study", "mass", "--gaits", GAIT, "--plot", "{d}/m.gif"], "extension '.gif'"),
])
def test_outputs_are_checked_before_computing(tmp_path, capsys, no_compute, argv, needle):
    (tmp_path / "file.txt").write_text("x")
    line = refused(capsys, [a.format(d=tmp_path) for a in argv], needle)
    assert str(tmp_path) in line  # the user's path, not a temporary file


def test_a_failed_atomic_write_names_the_users_path(tmp_path):
    target = tmp_path / "adir"
    target.mkdir()
    with pytest.raises(OSError) as info:
        atomic_write_text(target, "x")
    assert info.value.filename == str(target)
    assert os.listdir(tmp_path) == ["adir"] and os.listdir(target) == []


# --- 5, 6. resource limits --------------------------------------------------------------------------------------


@pytest.mark.parametrize("steps, dense, needle", [(10**9, False, "931.3 GiB"), (10**8, False, "limit is 100,000"),
                                                  (10**5, True, "with the dense trajectory")])
def test_huge_walks_are_refused_before_starting(capsys, monkeypatch, no_compute, steps, dense, needle):
    monkeypatch.setattr("explorer.gait.load_gait", _never)
    refused(capsys, ["simulate", "--gait", GAIT, "--steps", str(steps), *(["--dense"] if dense else [])], needle)


@pytest.mark.parametrize("kwargs, count", [({"v_max": 1e9}, "13,199,999,993,466"), ({"dv": 1e-12}, "33,000,000,000,066")])
def test_huge_grids_are_counted_and_refused(capsys, kwargs, count):
    with pytest.raises(GridError, match=count):
        GridSpec(**kwargs)
    option = ["--speed-range", "0.5:1e9"] if "v_max" in kwargs else ["--dv", "1e-12"]
    refused(capsys, ["study", "grid", "--objective", "scot", "--store", "/nonexistent/g.db", *option],
            f"limit of {MAX_LATTICE_POINTS:,}")


def test_long_lists_are_counted_before_they_are_made(capsys, no_compute):
    refused(capsys, ["study", "mass", "--gaits", GAIT, "--range=-30:30:1e-12"], "60,000,000,000,001 values")
    refused(capsys, ["feasibility", "--speeds", "0.5:0.8:1e-9"], "values, more than the limit")


# --- 7. non-finite results --------------------------------------------------------------------------------------


@pytest.mark.parametrize("q, dq", [(["1e308", "0.2"], ["-1", "1"]), (["0.4", "0.2"], ["1e300", "1e300"])])
def test_non_finite_eval_results_are_refused(capsys, q, dq):
    refused(capsys, ["eval", "--q", *q, "--dq", *dq, "--json"], "is not finite at this state")
    refused(capsys, ["eval", "--q", *q, "--dq", *dq], "is not finite at this state")


# --- 8. loader gaps ---------------------------------------------------------------------------------------------


def _two_samples(g):
    for k in g["trajectory"]:
        g["trajectory"][k] = g["trajectory"][k][:2]


@pytest.mark.parametrize("fn, field", [
    (lambda g: g["trajectory"].update(t=[0.0] * len(g["trajectory"]["t"])), "trajectory.t"),
    (_two_samples, "trajectory.t: 2 samples"),
    (lambda g: g["virtual_constraint"]["alpha"].__setitem__(3, 1e300), "alpha[3]"),
    (lambda g: g["virtual_constraint"]["alpha"].__setitem__(3, 10**330), "alpha[3]"),
    (lambda g: g["figures"].update(step_period=-g["figures"]["step_period"]), "figures.step_period"),
    (lambda g: g["figures"].update(step_period=2 * g["figures"]["step_period"]), "figures.step_period"),
    (lambda g: g["trajectory"].update(t=[x + 1 for x in g["trajectory"]["t"]]), "trajectory.t: starts at"),
    (lambda g: g["trajectory"]["q1"].__setitem__(5, 1e300), "trajectory.q1[5]"),
    (lambda g: g["figures"].update(speed=0), "figures.speed"),
])
def test_loader_gaps_name_the_field(base, tmp_path, capsys, fn, field):
    text = _mutated(base, fn)
    with pytest.raises(GaitError, match=field.replace("[", r"\[").replace("]", r"\]")):
        parse_gait_text(text, source="g")
    path = tmp_path / "g.json"
    path.write_text(text)
    refused(capsys, ["floquet", "--gait", str(path)], field)


def test_every_written_gait_loads_again(tmp_path):
    for name in builtin_gaits():
        gait = load_gait(name)
        assert parse_gait_text(gait_text(gait)).to_json() == gait.to_json()


# --- 9. one rule for missing folders, KeyError, roa --phase, exit codes ---------------------------------------


@pytest.mark.parametrize("argv", [
    ["derive", "--out", "{m}/x.md"],
    ["export", "--lang", "c", "--out", "{m}/gen"],
    ["optimize", "--speed", "0.5", "--out", "{m}/g.json"],
    ["study", "export", "--store", "{d}/s.db", "--csv", "{m}/x.csv"],
    ["floquet", "--gait", GAIT, "--plot", "{m}/f.png"],
    ["study", "grid", "--objective", "scot", "--store", "{m}/g.db"],
    ["study", "terrain", "--gaits", GAIT, "--store", "{m}/t.db"],
    ["reproduce", "--out", "{m}/report"],
])
def test_missing_output_folders_are_refused_everywhere(tmp_path, capsys, no_compute, argv):
    missing = tmp_path / "no-such-folder"
    refused(capsys, [a.format(d=tmp_path, m=missing) for a in argv], "does not exist")
    assert not missing.exists()


def test_an_internal_key_error_is_not_a_usage_error(monkeypatch):
    def broken(args):
        return {}["missing"]

    monkeypatch.setattr(cli, "_eval", broken)
    with pytest.raises(KeyError):
        main(["eval", "--q", "0", "0", "--dq", "0", "0"])


def test_invalid_roa_phase_is_refused_before_any_set_up(capsys, monkeypatch, no_compute):
    monkeypatch.setattr("explorer.gait.load_gait", _never)
    refused(capsys, ["roa", "--gait", GAIT, "--phase", "7"], "--phase 7 is not one of the phases")


def test_exit_codes_are_documented_and_kept(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    help_text = capsys.readouterr().out
    readme = (os.path.dirname(__file__) + "/../README.md")
    with open(readme, encoding="utf-8") as fh:
        text = fh.read()
    for doc in (help_text, text):
        assert "exit status" in doc.lower() and all(f"{c} " in doc for c in ("0", "1", "2"))
    assert main(["eval", "--q", "0.4", "0.2", "--dq", "-1", "1", "--json"]) == 0
    json.loads(capsys.readouterr().out, parse_constant=_never)
    refused(capsys, ["eval", "--q", "0.4"])
    # an internal error through the console entry point: a traceback and exit 1, not a usage error
    code = ("import sys, explorer.cli as c; c._eval = lambda a: {}['x']; "
            "sys.exit(c.main(['eval', '--q', '0', '0', '--dq', '0', '0']))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and "KeyError" in proc.stderr
