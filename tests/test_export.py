"""Every export path (NumPy, C, CasADi, Octave) agrees with lambdified SymPy at random points."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess

import numpy as np
import pytest
import sympy as sp
from conftest import ALL_MODELS
from utils import assert_close, evaluate_dag

from derivations.codegen import export_files, routines
from derivations.codegen.common import identifier
from derivations.codegen.routines import argument_symbols
from derivations.regenerate import generated_dir, shipped_sources

RTOL = 1e-10


def _inputs(d, rng):
    """Random arguments for every routine: states, accelerations, inputs and parameters."""
    model = d.model
    p = np.array([par.default for par in model.parameters]) * rng.uniform(0.8, 1.2, len(model.parameters))
    names = [par.name for par in model.parameters]
    for left, _op, right, _why in model.relations:
        p[names.index(left)] = min(p[names.index(left)], p[names.index(right)])
    return {"q": rng.uniform(-0.6, 0.6, model.n), "dq": rng.uniform(-2, 2, model.n),
            "ddq": rng.uniform(-2, 2, model.n), "u": rng.uniform(-3, 3, model.m), "p": p}


def _reference(d, args):
    """The SymPy expressions evaluated directly (no printing, no CSE): name -> list of flat arrays.

    The two-link model is also checked against plain ``lambdify`` (small enough to print whole)."""
    syms = argument_symbols(d)
    values = {s: float(v) for a in syms for s, v in zip(syms[a], args[a])}
    out = {}
    for r in routines(d):
        exprs = [e for o in r.outputs for e in o.exprs]
        flat = evaluate_dag(exprs, values)
        if d.model.name == "two-link":
            f = sp.lambdify([syms[a] for a in r.args], exprs, modules="numpy")
            assert_close(np.array(f(*[args[a] for a in r.args]), dtype=float), flat, rtol=1e-12,
                         atol=1e-13, what=f"lambdify {r.name}")
        res, i = [], 0
        for o in r.outputs:
            res.append(flat[i:i + o.size])
            i += o.size
        out[r.name] = res
    return out


def _load_module(path, name):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _flat(value):
    if isinstance(value, list):
        return np.concatenate([np.asarray(v, dtype=float).ravel() for v in value])
    return np.asarray(value, dtype=float).ravel()


@pytest.fixture(scope="module", params=ALL_MODELS)
def case(request, derivations_by_name):
    d = derivations_by_name(request.param)
    rng = np.random.default_rng(abs(hash(request.param)) % 2**32)
    args = _inputs(d, rng)
    return d, args, _reference(d, args)


def test_numpy_export(case, tmp_path):
    d, args, ref = case
    files = export_files(d, "numpy")
    for fname, text in files.items():
        (tmp_path / fname).write_text(text)
    mod = _load_module(tmp_path / next(iter(files)), "gen_" + identifier(d.model.name))
    for r in routines(d):
        res = getattr(mod, r.name)(*[args[a] for a in r.args])
        res = res if isinstance(res, tuple) else (res,)
        for o, got, exp in zip(r.outputs, res, ref[r.name]):
            assert np.shape(got) == o.shape
            assert_close(_flat(got), exp, rtol=RTOL, atol=1e-12, what=f"numpy {r.name}.{o.name}")
        if hasattr(mod, r.name + "_flat"):  # the tuple-returning twin used by compiled kernels
            flat = getattr(mod, r.name + "_flat")(*[args[a] for a in r.args])
            assert_close(np.array(flat), np.concatenate(ref[r.name]), rtol=RTOL, atol=1e-12, what=f"{r.name}_flat")
            for o, exp in zip(r.outputs, ref[r.name]):  # the generated offset of each output in the flat tuple
                k = getattr(mod, f"{r.name.upper()}_FLAT_{o.name.upper()}")
                assert_close(np.array(flat[k:k + o.size]), exp, rtol=RTOL, atol=1e-12,
                             what=f"{r.name}_flat at {r.name.upper()}_FLAT_{o.name.upper()}")


def test_casadi_export(case, tmp_path):
    ca = pytest.importorskip("casadi", reason="casadi is a core dependency; install the package")
    d, args, ref = case
    files = export_files(d, "casadi")
    for fname, text in files.items():
        (tmp_path / fname).write_text(text)
    mod = _load_module(tmp_path / next(iter(files)), "gen_ca_" + identifier(d.model.name))
    fns = mod.functions()
    for r in routines(d):
        res = fns[r.name](*[ca.DM(args[a]) for a in r.args])
        res = res if isinstance(res, tuple) else (res,)
        for o, got, exp in zip(r.outputs, res, ref[r.name]):
            # casadi flattens 2-D outputs column-major; compare as matrices
            arr = np.array(got.full())
            if len(o.shape) == 2:
                arr = arr.reshape(o.shape).ravel()
            assert_close(arr.ravel(), exp, rtol=RTOL, atol=1e-12, what=f"casadi {r.name}.{o.name}")
    # composite routines agree with NumPy's
    np_mod = _load_module_from_text(tmp_path, export_files(d, "numpy"))
    ddq = np.array(fns["forward_dynamics"](args["q"], args["dq"], args["u"], args["p"])).ravel()
    assert_close(ddq, np_mod.forward_dynamics(args["q"], args["dq"], args["u"], args["p"]), what="casadi ddq")
    if d.contact is not None:
        got = [np.array(x).ravel() for x in fns["impact_map"](args["q"], args["dq"], args["p"])]
        exp = np_mod.impact_map(args["q"], args["dq"], args["p"])
        for g, e in zip(got, exp):
            assert_close(g, e, rtol=1e-9, atol=1e-11, what="casadi impact")


def _load_module_from_text(tmp_path, files):
    sub = tmp_path / "np"
    sub.mkdir(exist_ok=True)
    fname, text = next(iter(files.items()))
    (sub / fname).write_text(text)
    return _load_module(sub / fname, "np_" + fname[:-3])


_C_DRIVER = r'''
#include <stdio.h>
#include <stdlib.h>
#include "{h}"
static double *readv(int n) {{
  double *v = malloc(sizeof(double) * (n > 0 ? n : 1));
  for (int i = 0; i < n; ++i) {{ if (scanf("%lf", &v[i]) != 1) exit(3); }}
  return v;
}}
static void printv(const char *name, const double *v, int n) {{
  printf("%s", name);
  for (int i = 0; i < n; ++i) {{ printf(" %.17g", v[i]); }}
  printf("\n");
}}
int main(void) {{
  double *q = readv({n}), *dq = readv({n}), *ddq = readv({n}), *u = readv({m}), *p = readv({np});
  (void)ddq; (void)u;
{calls}
  return 0;
}}
'''


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed (.ci/run installs it)")
def test_c_export_compiles_and_agrees(case, tmp_path):
    d, args, ref = case
    files = export_files(d, "c")
    for fname, text in files.items():
        (tmp_path / fname).write_text(text)
    prefix = identifier(d.model.name)
    calls = []
    for r in routines(d):
        decl = " ".join(f"double o{i}[{o.size}];" for i, o in enumerate(r.outputs))
        outs = ", ".join(f"o{i}" for i in range(len(r.outputs)))
        prints = " ".join(f'printv("{r.name}.{o.name}", o{i}, {o.size});' for i, o in enumerate(r.outputs))
        calls.append(f"  {{ {decl} {prefix}_{r.name}({', '.join(r.args)}, {outs}); {prints} }}")
    calls.append(f"  {{ double a[{d.model.n}]; if ({prefix}_forward_dynamics(q, dq, u, p, a)) return 4; "
                 f'printv("forward_dynamics.ddq", a, {d.model.n}); }}')
    if d.contact is not None:
        n = d.model.n
        calls.append(f"  {{ double a[{n}], b[{n}], c[2], e[2]; if ({prefix}_impact_map(q, dq, p, a, b, c, e)) "
                     f'return 5; printv("impact.q", a, {n}); printv("impact.dq", b, {n}); '
                     'printv("impact.impulse", c, 2); printv("impact.foot", e, 2); }')
    driver = _C_DRIVER.format(h=f"{prefix}.h", n=d.model.n, m=d.model.m, np=len(d.model.parameters),
                              calls="\n".join(calls))
    (tmp_path / "driver.c").write_text(driver)
    exe = tmp_path / "driver"
    subprocess.run(["gcc", "-std=c99", "-O1", "-Wall", "-Werror", "-o", str(exe), str(tmp_path / "driver.c"),
                    str(tmp_path / f"{prefix}.c"), "-lm"], check=True, capture_output=True, text=True)
    stdin = " ".join(f"{x:.17g}" for a in ("q", "dq", "ddq", "u", "p") for x in args[a])
    proc = subprocess.run([str(exe)], input=stdin, check=True, capture_output=True, text=True)
    got = {line.split()[0]: np.array([float(x) for x in line.split()[1:]]) for line in proc.stdout.splitlines()}
    for r in routines(d):
        for o, exp in zip(r.outputs, ref[r.name]):
            assert_close(got[f"{r.name}.{o.name}"], exp, rtol=RTOL, atol=1e-12, what=f"C {r.name}.{o.name}")
    np_mod = _load_module_from_text(tmp_path, export_files(d, "numpy"))
    assert_close(got["forward_dynamics.ddq"], np_mod.forward_dynamics(args["q"], args["dq"], args["u"], args["p"]),
                 rtol=1e-9, atol=1e-11, what="C ddq")
    if d.contact is not None:
        exp = np_mod.impact_map(args["q"], args["dq"], args["p"])
        for key, e in zip(("impact.q", "impact.dq", "impact.impulse", "impact.foot"), exp):
            assert_close(got[key], e, rtol=1e-9, atol=1e-11, what=f"C {key}")


@pytest.mark.skipif(shutil.which("octave-cli") is None, reason="GNU Octave is not installed (.ci/run installs it)")
def test_octave_export_agrees(case, tmp_path):
    d, args, ref = case
    files = export_files(d, "octave")
    for fname, text in files.items():
        (tmp_path / fname).write_text(text)
    prefix = identifier(d.model.name)
    lines = ["format long;"]
    for a in ("q", "dq", "ddq", "u", "p"):
        lines.append(f"{a} = [{' '.join(f'{x:.17g}' for x in args[a])}]';")
    for r in routines(d):
        outs = [f"{r.name}_{o.name}" for o in r.outputs]
        lines.append(f"[{', '.join(outs)}] = {prefix}_{r.name}({', '.join(r.args)});")
        for o, var in zip(r.outputs, outs):
            # row-major flattening to match the reference
            perm = list(range(len(o.shape), 0, -1)) if len(o.shape) > 1 else [1, 2]
            lines.append(f"v = permute({var}, [{' '.join(str(x) for x in perm)}]); "
                         f"printf('%s', '{r.name}.{o.name}'); printf(' %.17g', v(:)); printf('\\n');")
    lines.append(f"a = {prefix}_forward_dynamics(q, dq, u, p); printf('ddq'); printf(' %.17g', a); printf('\\n');")
    (tmp_path / "check.m").write_text("\n".join(lines) + "\n")
    proc = subprocess.run(["octave-cli", "--no-gui", "--quiet", "--norc", "check.m"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    got = {line.split()[0]: np.array([float(x) for x in line.split()[1:]]) for line in proc.stdout.splitlines()
           if line.strip()}
    for r in routines(d):
        for o, exp in zip(r.outputs, ref[r.name]):
            assert_close(got[f"{r.name}.{o.name}"], exp, rtol=RTOL, atol=1e-12, what=f"Octave {r.name}.{o.name}")
    np_mod = _load_module_from_text(tmp_path, export_files(d, "numpy"))
    assert_close(got["ddq"], np_mod.forward_dynamics(args["q"], args["dq"], args["u"], args["p"]),
                 rtol=1e-9, atol=1e-11, what="Octave ddq")


def test_shipped_generated_code_is_current():
    fresh = shipped_sources()
    for fname, text in fresh.items():
        shipped = (generated_dir() / fname).read_text()
        assert shipped == text, f"explorer/generated/{fname} is stale: run python -m derivations.regenerate"


def test_export_cli_writes_files(tmp_path):
    from explorer.cli import main

    assert main(["export", "--model", "acrobot", "--lang", "c", "--out", str(tmp_path / "out")]) == 0
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["acrobot.c", "acrobot.h"]
    assert main(["export", "--model", "nope", "--lang", "c", "--out", str(tmp_path / "x")]) == 2
    assert main(["export", "--model", "acrobot", "--lang", "fortran", "--out", str(tmp_path / "x")]) == 2


def test_regenerate_help_writes_nothing(capsys, monkeypatch):
    import derivations.regenerate as regen

    def boom(*_a, **_k):
        raise AssertionError("--help must not generate anything")

    monkeypatch.setattr(regen, "shipped_sources", boom)
    with pytest.raises(SystemExit) as e:
        regen.main(["--help"])
    assert e.value.code == 0
    assert "--check" in capsys.readouterr().out


def test_regenerate_check_lists_stale_files_and_writes_nothing(tmp_path, capsys, monkeypatch):
    import derivations.regenerate as regen

    (tmp_path / "a.py").write_text("current\n")
    (tmp_path / "b.py").write_text("old\n")
    fresh = {"a.py": "current\n", "b.py": "new\n", "c.py": "missing\n"}
    monkeypatch.setattr(regen, "generated_dir", lambda: tmp_path)
    monkeypatch.setattr(regen, "shipped_sources", lambda progress=None: dict(fresh))
    assert regen.main(["--check", "--quiet"]) == 1
    out = capsys.readouterr().out
    assert "b.py" in out and "c.py" in out and "a.py" not in out
    assert (tmp_path / "b.py").read_text() == "old\n" and not (tmp_path / "c.py").exists()
    assert regen.main(["--quiet"]) == 0
    assert regen.main(["--check", "--quiet"]) == 0
    assert (tmp_path / "b.py").read_text() == "new\n" and (tmp_path / "c.py").read_text() == "missing\n"
