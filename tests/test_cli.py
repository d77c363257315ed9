"""The command line: eval's JSON contract, bad input with exit status 2, derive's output."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from utils import assert_close

from explorer.cli import main
from explorer.model import ModelError, load_model

KEYS = {"M", "C", "G", "B", "Y", "Yp", "w", "s", "B1", "B2", "B3", "B4", "B5", "coupling", "ds_dt"}


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "explorer", *args], capture_output=True, text=True, timeout=120)


def test_eval_json_through_the_console_entry_point():
    proc = _run("eval", "--model", "two-link", "--q", "0.3", "0.15", "--dq", "-0.8", "1.1",
                "--param", "mH=12", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert KEYS <= set(out)
    assert out["parameters"]["mH"] == 12.0
    M = np.array(out["M"])
    # M11 = I + m Lc^2 with the defaults I = 0.02, m = 3, Lc = 0.5
    assert_close(M[0, 0], 0.02 + 3 * 0.25, what="M11")
    assert_close(M, M.T, what="M symmetric")
    assert np.shape(out["Y"]) == (2, 1) and np.shape(out["Yp"]) == (2, 1)
    assert np.shape(out["B3"]) == (1, 1, 1)
    s, w, B3, B5 = out["s"][0], out["w"][0], out["B3"][0][0][0], out["B5"][0]
    assert_close(out["coupling"][0], s * w * B3, what="coupling")
    assert_close(out["ds_dt"][0], -s * w * B3 - B5, what="ds_dt")


@pytest.mark.parametrize("args, needle", [
    (["--model", "biped9", "--q", "0", "0", "--dq", "0", "0"], "unknown model"),
    (["--q", "0", "0", "--dq", "0", "0", "--param", "mass=3"], "unknown parameter 'mass'"),
    (["--q", "0", "--dq", "0", "0"], "q needs 2 values"),
    (["--q", "0", "0", "--dq", "0", "0", "0"], "dq needs 2 values"),
    (["--q", "0", "0", "--dq", "0", "0", "--param", "m=-1"], "parameter m = -1 is outside"),
    (["--q", "0", "0", "--dq", "0", "0", "--param", "Lc=1.5"], "Lc = 1.5 must be <= L = 1"),
    (["--q", "0", "0", "--dq", "0", "0", "--param", "Lc=0"], "parameter Lc = 0 is outside"),
    (["--q", "0", "nan", "--dq", "0", "0"], "must be finite"),
    (["--q", "0", "0", "--dq", "0", "0", "--param", "m"], "NAME=VALUE"),
    (["--q", "0", "x", "--dq", "0", "0"], "invalid float"),
])
def test_eval_bad_input_exits_2_with_one_line(args, needle):
    proc = _run("eval", *args, "--json")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert needle in lines[0]
    assert proc.stdout == ""


def test_no_arguments_starts_the_app_and_help_keeps_the_overview(capsys, monkeypatch):
    import explorer.app

    calls = []
    monkeypatch.setattr(explorer.app, "serve", lambda host, port, open_browser: calls.append((host, port)) or 0)
    assert main([]) == 0
    assert calls == [("127.0.0.1", 8080)]
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "two-link" in out and "derive" in out and "export" in out and "serve" in out


def test_derive_writes_a_walkthrough(tmp_path):
    out = tmp_path / "walk.json"
    assert main(["derive", "--model", "two-link", "--format", "json", "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["model"] == "two-link"
    assert len(doc["steps"]) >= 10
    assert main(["derive", "--model", "two-link", "--format", "pdf"]) == 2


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(["two-link", "acrobot", "five-link"]), data=st.data())
def test_parameter_validation_accepts_the_range_and_refuses_outside(name, data):
    model = load_model(name)
    mod = model.module
    i = data.draw(st.integers(0, len(mod.PARAMETERS) - 1))
    key = mod.PARAMETERS[i]
    lo, hi, lo_in, hi_in = mod.RANGES[i]
    bad = data.draw(st.one_of(st.floats(max_value=lo, allow_nan=False).filter(lambda v: v < lo or not lo_in),
                              st.floats(min_value=hi, allow_nan=False, allow_infinity=True)
                              .filter(lambda v: v > hi or not hi_in)))
    with pytest.raises(ModelError, match=key):
        model.parameters({key: bad})
    p = model.parameters({})
    assert_close(p, np.array(mod.DEFAULTS), what="defaults")
