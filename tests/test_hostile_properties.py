"""Generated hostile input (hypothesis), per loader (JSON reading, gait files, bounded file reads, the
result store) and per command family (eval/derive/export; optimize/simulate/floquet/roa; study *): a
loader returns a valid value or raises its own error, never anything else; a command given one bad
option exits 2 with one line before computing anything."""

from __future__ import annotations

import importlib
import json
import math
import os
import string

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from explorer.cli import main
from explorer.files import InputFileError, read_regular_file
from explorer.gait import BOUNDS, MIN_SAMPLES, GaitError, builtin_gaits, gait_from_json, load_gait, parse_gait_text
from explorer.hzd import MAX_DEGREE
from explorer.jsonio import MAX_DEPTH, MAX_INT_DIGITS, JSONInputError, loads_strict
from explorer.study.store import ResultStore, StoreError

GAIT = builtin_gaits()[0]
# 40 examples a test in CI; HOSTILE_EXAMPLES=500 for a longer hunt
SETTINGS = settings(max_examples=int(os.environ.get("HOSTILE_EXAMPLES", "40")), deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])

hostile_numbers = st.sampled_from(["nan", "inf", "-inf", "1e308", "-1e308", "1e999", "0", "-1", "-0", "9" * 400,
                                   "1e-320", "x", "", "0x10", "1_0", "--1", "NaN", "Infinity"])
hostile_scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**500, 10**500), st.text(max_size=5),
                            st.floats(allow_nan=True, allow_infinity=True), st.just([]), st.just({}))


# --- JSON reading ------------------------------------------------------------------------------------------------

json_values = st.recursive(st.none() | st.booleans() | st.integers(-10**30, 10**30) | st.text(max_size=8)
                           | st.floats(allow_nan=False, allow_infinity=False),
                           lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=4), c, max_size=4),
                           max_leaves=30)
tokens = st.sampled_from(["[", "]", "{", "}", ",", ":", '"a"', "1", "-", "1e999", "NaN", "Infinity", "-Infinity",
                          "9" * (MAX_INT_DIGITS + 1), "null", "true", " ", "\\u0000", '"\\ud800"', "0.5"])


def _depth(v):
    return 1 + max((_depth(x) for x in (v.values() if isinstance(v, dict) else v)), default=0) \
        if isinstance(v, dict | list) else 0


@SETTINGS
@given(value=json_values)
def test_strict_json_reads_what_the_standard_reader_reads(value):
    text = json.dumps(value)
    assert loads_strict(text) == json.loads(text)  # two readers agree on strict JSON within the limits


@SETTINGS
@given(parts=st.lists(tokens, max_size=40), depth=st.integers(0, 3 * MAX_DEPTH))
def test_strict_json_refuses_with_its_own_error(parts, depth):
    text = "[" * depth + "".join(parts) + "]" * depth
    try:
        value = loads_strict(text, source="t")
    except JSONInputError as exc:
        assert str(exc).startswith("t: ")
        return
    json.dumps(value, allow_nan=False)  # what is accepted is strict JSON
    assert _depth(value) <= MAX_DEPTH


# --- gait files ----------------------------------------------------------------------------------------------------

BASE = load_gait(GAIT).to_json()


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(obj, list) and obj:
        for i in sorted({0, min(1, len(obj) - 1), len(obj) - 1}):
            yield from _paths(obj[i], (*prefix, i))


PATHS = [p for p in _paths(BASE) if p and p[0] != "extra"]


@st.composite
def mutated_gaits(draw):
    data = json.loads(json.dumps(BASE))
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS))
        parent = data
        try:
            for k in path[:-1]:
                parent = parent[k]
            kind = draw(st.sampled_from(["replace", "delete", "long", "scale"]))
            if kind == "delete":
                del parent[path[-1]]
            elif kind == "long":
                parent[path[-1]] = [0.1] * draw(st.sampled_from([0, 1, 3, MAX_DEGREE + 2, 5000]))
            elif kind == "scale" and isinstance(parent[path[-1]], float):
                parent[path[-1]] *= draw(st.sampled_from([-1.0, 0.0, 1e300, 2.0]))
            else:
                parent[path[-1]] = draw(hostile_scalars)
        except (KeyError, IndexError, TypeError):
            pass
    return data


@SETTINGS
@given(data=mutated_gaits())
def test_a_gait_loads_valid_or_raises_gait_error(data):
    try:
        text = json.dumps(data)
    except (ValueError, OverflowError):
        return
    try:
        gait = parse_gait_text(text, source="g")
    except GaitError as exc:
        assert str(exc).startswith("g"), exc
        return
    # what loads satisfies every documented bound
    assert 4 <= len(gait.alpha) <= MAX_DEGREE + 1
    assert all(abs(a) <= BOUNDS["alpha"] for a in gait.alpha)
    t = gait.trajectory["t"]
    assert len(t) >= MIN_SAMPLES and t[0] == 0 and np.all(np.diff(t) > 0)
    for k, v in gait.trajectory.items():
        assert np.all(np.isfinite(v)) and np.all(np.abs(v) <= BOUNDS[k])
    assert all(math.isfinite(x) for x in gait.figures.values())
    assert gait.figures["step_period"] > 0 and gait.figures["step_length"] > 0 and gait.figures["speed"] > 0
    assert gait_from_json(json.loads(json.dumps(gait.to_json())), source="again").to_json() == gait.to_json()


# --- bounded reads and the store -----------------------------------------------------------------------------------


@SETTINGS
@given(content=st.binary(max_size=3000), limit=st.integers(0, 4000))
def test_bounded_reads_return_the_file_or_refuse(tmp_path, content, limit):
    p = tmp_path / "f"
    p.write_bytes(content)
    if len(content) <= limit:
        assert read_regular_file(p, limit) == content
    else:
        with pytest.raises(InputFileError, match="larger than the limit"):
            read_regular_file(p, limit)


SQLITE_MAGIC = b"SQLite format 3\x00"


@SETTINGS
@given(content=st.one_of(st.binary(max_size=2000), st.binary(max_size=2000).map(lambda b: SQLITE_MAGIC + b)),
       kind=st.sampled_from(["file", "fifo", "dir"]))
def test_the_store_opens_or_refuses_with_store_error(tmp_path_factory, content, kind):
    d = tmp_path_factory.mktemp("store")
    p = d / "s.db"
    if kind == "fifo":
        os.mkfifo(p)
    elif kind == "dir":
        p.mkdir()
    else:
        p.write_bytes(content)
    try:
        with ResultStore.open(p, create=False) as store:
            store.export_csv(d / "out.csv")
    except StoreError as exc:
        assert str(p) in str(exc)


# --- command families ----------------------------------------------------------------------------------------------


@pytest.fixture
def no_compute(monkeypatch):
    import explorer.analysis.floquet
    import explorer.analysis.roa
    import explorer.analysis.speed
    import explorer.analysis.terrain
    import explorer.optimize
    import explorer.simulate
    import explorer.study.run

    def never(*args, **kwargs):
        raise AssertionError("the computation was reached")

    for mod, name in [(importlib.import_module("derivations.derive"), "derive"), (explorer.optimize, "optimize_gait"),
                      (explorer.simulate, "walk"), (explorer.analysis.floquet, "floquet"),
                      (explorer.analysis.roa, "region_of_attraction"), (explorer.analysis.terrain, "terrain_study"),
                      (explorer.analysis.speed, "speed_study"), (explorer.study.run, "run_grid")]:
        monkeypatch.setattr(mod, name, never)


def _refused(capsys, argv):
    rc = main(argv)
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and out == "", (argv, rc, err)


words = st.text(string.ascii_letters + string.punctuation + " ", max_size=6)


@SETTINGS
@given(q=st.lists(hostile_numbers | st.floats().map(repr), min_size=0, max_size=3),
       dq=st.lists(st.floats(allow_nan=True, allow_infinity=True).map(repr), min_size=2, max_size=2),
       param=st.tuples(st.sampled_from(["m", "mH", "L", "Lc", "I", "g", "mass", ""]), hostile_numbers))
def test_eval_answers_finite_json_or_exit_2(capsys, q, dq, param):
    argv = ["eval", "--q", *q, "--dq", *dq, "--param", "=".join(param), "--json"]
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's own --help path is not reachable here; anything else is a bug
        raise AssertionError(argv) from exc
    out, err = capsys.readouterr()
    if rc == 0:
        def bad(name):
            raise AssertionError(f"{name} in the output of {argv}")
        result = json.loads(out, parse_constant=bad)
        assert all(v is not None for v in result.values())
    else:
        assert rc == 2 and len(err.strip().splitlines()) == 1 and out == "", (argv, err)


@SETTINGS
@given(which=st.sampled_from(["derive-model", "derive-out", "export-lang", "export-out", "export-model"]),
       word=words)
def test_derive_and_export_refuse_before_deriving(capsys, no_compute, tmp_path, which, word):
    (tmp_path / "f.txt").write_text("x")
    bad_out = f"{tmp_path}/no/x{word}" if word else str(tmp_path / "f.txt")  # a missing folder, or a file
    argv = {"derive-model": ["derive", "--model", word + "?"],
            "derive-out": ["derive", "--out", bad_out if word else str(tmp_path)],
            "export-lang": ["export", "--lang", word + "?", "--out", str(tmp_path / "g")],
            "export-out": ["export", "--lang", "c", "--out", bad_out],
            "export-model": ["export", "--model", word + "?", "--lang", "c", "--out", str(tmp_path / "g")]}[which]
    _refused(capsys, argv)


@st.composite
def walking_commands(draw):
    """One of optimize/simulate/floquet/roa with exactly one bad option."""
    cmd = draw(st.sampled_from(["optimize", "simulate", "floquet", "roa"]))
    bad = draw(hostile_numbers.filter(lambda x: x not in ("0x10", "1_0")))
    valid = {"optimize": {"--speed": "0.5"}, "simulate": {"--gait": GAIT, "--steps": "3"},
             "floquet": {"--gait": GAIT}, "roa": {"--gait": GAIT, "--phase": "20"}}[cmd]
    extra = {"optimize": {"--speed": "pos", "--step-length": "pos"},
             "simulate": {"--steps": "count", "--terrain-sigma": "nonneg", "--kp": "pos", "--kd": "pos",
                          "--torque-limit": "pos", "--seed": "count", "--param": "param", "--gait": "gait"},
             "floquet": {"--fd-step": "pos", "--plot": "plot", "--gait": "gait"},
             "roa": {"--phase": "phase", "--range": "pos", "--intervals": "count1", "--plot": "plot",
                     "--gait": "gait"}}[cmd]
    option = draw(st.sampled_from(sorted(extra)))
    kind = extra[option]
    if kind == "pos":
        value = bad if bad not in ("1e308", "1e-320") else "-" + bad
    elif kind == "nonneg":
        value = bad if bad not in ("0", "-0", "1e308", "1e-320") else "-1"
    elif kind in ("count", "count1"):
        value = draw(st.sampled_from(["-1", "1.5", "x", "-" + "9" * 30] + (["0"] if kind == "count1" else [])))
        if option == "--steps":
            value = draw(st.sampled_from([value, "1000000000", "100001"]))
    elif kind == "param":
        value = draw(st.sampled_from(["m=" + bad, "nope=1", "m", "mH=-1"]))
    elif kind == "phase":
        value = draw(st.sampled_from(["7", "nan", "-20", "1e308", "x", "21"]))
    elif kind == "plot":
        value = draw(st.sampled_from(["/no/such/folder/f.png", "f.txt", "f", "/", "f.jpeg"]))
    else:
        value = draw(st.sampled_from(["/dev/zero", "/", "no-such-gait", "", "/etc/hostname"]))
    return [cmd, *[x for k, v in {**valid, option: value}.items() for x in (k, v)]]


@SETTINGS
@given(argv=walking_commands())
def test_walking_commands_refuse_one_bad_option_before_computing(capsys, no_compute, argv):
    _refused(capsys, argv)


@st.composite
def study_commands(draw):
    """One of the study commands with one bad option."""
    sub = draw(st.sampled_from(["grid", "export", "terrain", "speed", "mass", "compare", "correlation"]))
    bad_count = draw(st.sampled_from(["0", "-1", "1000000000", "x"]))
    bad_list = draw(st.sampled_from(["0:1:1e-12", "1:0:0.1", "a,b", "nan,1", "0:1:0", ""]))
    bad_plot = draw(st.sampled_from(["/no/such/folder/f.png", "f.txt", "/"]))
    argv = {
        "grid": ["study", "grid", "--objective", "scot", "--store", "/tmp/hostile-never.db",
                 *draw(st.sampled_from([["--dv", draw(hostile_numbers)], ["--speed-range", "0.5:1e9"],
                                        ["--length-range", "x"], ["--workers", "0"], ["--limit", "-1"],
                                        ["--dD", "1e-12"], ["--param", "m=0"]]))],
        "export": ["study", "export", "--store", draw(st.sampled_from(["/dev/zero", "/", "/no/such.db"])),
                   "--csv", "/tmp/x.csv"],
        "terrain": ["study", "terrain", "--gaits", GAIT,
                    *draw(st.sampled_from([["--sigmas", bad_list], ["--terrains", bad_count], ["--steps", bad_count],
                                           ["--seed", "-1"], ["--rtol", draw(hostile_numbers)],
                                           ["--plot", bad_plot], ["--store", "/"]]))],
        "speed": ["study", "speed", "--gaits", GAIT,
                  *draw(st.sampled_from([["--sigma", "nan"], ["--steps", bad_count], ["--plot", bad_plot]]))],
        "mass": ["study", "mass", "--gaits", GAIT,
                 *draw(st.sampled_from([[f"--range={bad_list}"], ["--range=-100,0"], ["--plot", bad_plot]]))],
        "compare": ["study", "compare", "--gaits", GAIT,
                    *draw(st.sampled_from([["--intervals", bad_count], ["--terrains", bad_count],
                                           ["--steps", bad_count], ["--plot", bad_plot]]))],
        "correlation": ["study", "correlation", "--store", draw(st.sampled_from(["/dev/zero", "/", "/no/such.db"])),
                        *draw(st.sampled_from([[], ["--instants", "2"], ["--intervals", bad_count]]))],
    }[sub]
    return argv


@SETTINGS
@given(argv=study_commands())
def test_study_commands_refuse_one_bad_option_before_computing(capsys, no_compute, argv):
    _refused(capsys, argv)
