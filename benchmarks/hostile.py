"""Hostile-input corpus: every command line, gait file and output path a user (or an attacker) might
give by mistake, run as the real command, with the outcome of each counted.

Outcomes: *clean exit 2* (exit status 2, one line on standard error naming the problem, nothing on
standard output), *traceback*, *hang* (no answer within ``--timeout`` seconds, 10 by default),
*wrong result* (anything else: another exit status, several lines, output written, a bare ``NaN`` in
a JSON output). A few valid commands are in the corpus as controls: they must exit 0 with strict JSON.
Each answer's time is measured too (the target: every bad input answered within 2 s).

The corpus: bad command lines of every command; malformed gait files (not JSON, deep nesting, a
5,000-digit integer, NaN, 1e999, 2,000 and 10^6 Bezier coefficients, alpha of 1e300, every ``t``
equal to 0, two samples, a negative period, a 30 MB file, ...); ``/dev/zero``, a FIFO, a directory;
bad outputs (unsupported figure formats, missing folders, directories for files, files for
directories); stores that are not stores.

Run: ``python3 benchmarks/hostile.py`` (about 4 minutes on 2 cores), or ``--root OTHER_CHECKOUT`` to
run the same corpus against another copy of the project (e.g. the baseline) with its ``explorer``;
``--only WORD`` runs the cases whose label contains WORD; ``--jobs 2`` runs two at a time.
Each command is limited to 4 GiB of memory.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MEMORY_LIMIT = 4 << 30


@dataclass(frozen=True)
class Case:
    label: str
    argv: tuple[str, ...]
    expect: int = 2  # 0: a control that must succeed with strict JSON on standard output


@dataclass(frozen=True)
class Outcome:
    case: Case
    kind: str  # "clean", "traceback", "hang", "wrong"
    seconds: float
    detail: str


def _gait_json(root: Path) -> dict:
    gaits = sorted((root / "explorer" / "gaits").glob("scot-*.json"))
    return json.loads(gaits[0].read_text())


def _builtin_name(root: Path) -> str:
    return sorted((root / "explorer" / "gaits").glob("scot-*.json"))[0].stem


def gait_files(d: Path, base: dict) -> dict[str, Path]:
    """Malformed gait files, each a mutation of a valid one (or no JSON at all)."""
    out: dict[str, Path] = {}

    def put(name: str, text: str | bytes) -> None:
        p = d / f"{name}.json"
        p.write_bytes(text if isinstance(text, bytes) else text.encode())
        out[name] = p

    def mutate(name: str, fn) -> None:  # noqa: ANN001 (a one-off callback)
        data = json.loads(json.dumps(base))
        fn(data)
        put(name, json.dumps(data))

    put("empty", "")
    put("not-json", "this is not a gait")
    put("truncated", json.dumps(base)[:5000])
    put("top-level-list", "[1, 2, 3]")
    put("binary", bytes(range(256)) * 10)
    put("utf16", json.dumps(base).encode("utf-16"))
    put("deep-nesting", "[" * 100_000 + "]" * 100_000)
    put("deep-nesting-in-extra", json.dumps(base)[:-1] + ', "extra": ' + "{\"a\": " * 5000 + "1" + "}" * 5000 + "}")
    put("int-5000-digits", json.dumps(base).replace('"step_period": ', '"step_period": ' + "9" * 5000 + ", \"x\": ", 1))
    put("nan", json.dumps(base).replace('"scot": ', '"scot": NaN, "y": ', 1))
    put("infinity", json.dumps(base).replace('"scot": ', '"scot": Infinity, "y": ', 1))
    put("1e999", json.dumps(base).replace('"scot": ', '"scot": 1e999, "y": ', 1))
    mutate("alpha-2000", lambda g: g["virtual_constraint"].update(alpha=[0.1] * 2000))
    mutate("alpha-1e6", lambda g: g["virtual_constraint"].update(alpha=[0.1] * 1_000_000))
    mutate("alpha-3", lambda g: g["virtual_constraint"].update(alpha=[0.1] * 3))
    mutate("alpha-1e300", lambda g: g["virtual_constraint"]["alpha"].__setitem__(3, 1e300))
    mutate("alpha-huge-int", lambda g: g["virtual_constraint"]["alpha"].__setitem__(3, 10**400))
    mutate("alpha-strings", lambda g: g["virtual_constraint"].update(alpha=["a"] * 13))
    mutate("t-all-zero", lambda g: g["trajectory"].update(t=[0.0] * len(g["trajectory"]["t"])))
    mutate("t-decreasing", lambda g: g["trajectory"].update(t=g["trajectory"]["t"][::-1]))
    mutate("t-not-from-0", lambda g: g["trajectory"].update(t=[x + 1 for x in g["trajectory"]["t"]]))

    def two(g: dict) -> None:
        for k in g["trajectory"]:
            g["trajectory"][k] = g["trajectory"][k][:2]
    mutate("two-samples", two)
    mutate("length-mismatch", lambda g: g["trajectory"].update(u=g["trajectory"]["u"][:-1]))
    mutate("negative-period", lambda g: g["figures"].update(step_period=-g["figures"]["step_period"]))
    mutate("period-mismatch", lambda g: g["figures"].update(step_period=2 * g["figures"]["step_period"]))
    mutate("zero-length", lambda g: g["figures"].update(step_length=0.0))
    mutate("q2-reversed", lambda g: g["virtual_constraint"].update(q2_start=g["virtual_constraint"]["q2_end"]))
    mutate("q-1e300", lambda g: g["trajectory"]["q1"].__setitem__(5, 1e300))
    mutate("failed-solve", lambda g: g["solver"].update(success=False))
    mutate("unknown-model", lambda g: g.update(model="biped9"))
    mutate("negative-mass", lambda g: g["parameters"].update(m=-1.0))
    mutate("missing-trajectory", lambda g: g.pop("trajectory"))
    mutate("trajectory-list", lambda g: g.update(trajectory=[1, 2]))
    mutate("version-2", lambda g: g.update(version=2))
    mutate("name-number", lambda g: g.update(name=5))
    mutate("bool-period", lambda g: g["figures"].update(step_period=True))
    big = d / "30MB.json"
    with big.open("wb") as fh:  # sparse: no disk used
        fh.truncate(30_000_000)
    out["30MB"] = big
    return out


def corpus(d: Path, root: Path) -> list[Case]:
    base = _gait_json(root)
    g = _builtin_name(root)
    fifo = d / "fifo"
    os.mkfifo(fifo)
    folder = d / "a-folder"
    folder.mkdir()
    afile = d / "a-file.txt"
    afile.write_text("x")
    (d / "zero-link").symlink_to("/dev/zero")
    files = gait_files(d, base)
    C = Case
    cases: list[Case] = []
    # --- command lines ------------------------------------------------------------------------------------
    bad_lines = {
        "no such command": ["frobnicate"],
        "no such option": ["eval", "--frob"],
        "eval missing --dq": ["eval", "--q", "0", "0"],
        "eval nan q": ["eval", "--q", "nan", "0", "--dq", "0", "0"],
        "eval inf dq": ["eval", "--q", "0", "0", "--dq", "inf", "0"],
        "eval 1e308 q": ["eval", "--q", "1e308", "0.2", "--dq", "-1", "1", "--json"],
        "eval 1e300 dq": ["eval", "--q", "0.4", "0.2", "--dq", "1e300", "1e300", "--json"],
        "eval 1e308 q table": ["eval", "--q", "1e308", "0.2", "--dq", "-1", "1"],
        "eval word": ["eval", "--q", "zero", "0", "--dq", "0", "0"],
        "eval three q": ["eval", "--q", "0", "0", "0", "--dq", "0", "0"],
        "eval unknown model": ["eval", "--model", "biped9", "--q", "0", "0", "--dq", "0", "0"],
        "eval unknown param": ["eval", "--q", "0", "0", "--dq", "0", "0", "--param", "mass=3"],
        "eval param nan": ["eval", "--q", "0", "0", "--dq", "0", "0", "--param", "m=nan"],
        "eval param inf": ["eval", "--q", "0", "0", "--dq", "0", "0", "--param", "m=inf"],
        "eval param no value": ["eval", "--q", "0", "0", "--dq", "0", "0", "--param", "m"],
        "eval param =": ["eval", "--q", "0", "0", "--dq", "0", "0", "--param", "=3"],
        "eval param huge": ["eval", "--q", "0", "0", "--dq", "0", "0", "--param", "m=1e308"],
        "eval huge int": ["eval", "--q", "9" * 5000, "0", "--dq", "0", "0"],
        "derive unknown model": ["derive", "--model", "biped9"],
        "derive bad format": ["derive", "--format", "pdf"],
        "export no lang": ["export", "--out", str(d / "gen")],
        "export bad lang": ["export", "--lang", "fortran", "--out", str(d / "gen")],
        "export unknown model": ["export", "--model", "x", "--lang", "c", "--out", str(d / "gen")],
        "passive nan slope": ["passive", "--slope", "nan"],
        "passive negative slope": ["passive", "--slope", "-0.1"],
        "passive huge slope": ["passive", "--slope", "1e300"],
        "passive bad param": ["passive", "--slope", "0.05", "--param", "m=-5"],
        "optimize nan speed": ["optimize", "--speed", "nan"],
        "optimize inf speed": ["optimize", "--speed", "inf"],
        "optimize zero speed": ["optimize", "--speed", "0"],
        "optimize negative speed": ["optimize", "--speed", "-1"],
        "optimize bad objective": ["optimize", "--speed", "0.5", "--objective", "fastest"],
        "optimize bad preset": ["optimize", "--speed", "0.5", "--preset", "none"],
        "optimize infeasible period": ["optimize", "--speed", "0.5", "--step-length", "0.7"],
        "optimize bad warm start": ["optimize", "--speed", "0.5", "--warm-start", str(d / "nope.json")],
        "optimize warm start fifo": ["optimize", "--speed", "0.5", "--warm-start", str(fifo)],
        "optimize bad param": ["optimize", "--speed", "0.5", "--param", "L=-1"],
        "feasibility bad speeds": ["feasibility", "--speeds", "a:b:c"],
        "feasibility zero step": ["feasibility", "--speeds", "0.5:0.8:0"],
        "feasibility tiny step": ["feasibility", "--speeds", "0.5:0.8:1e-12"],
        "feasibility negative": ["feasibility", "--speeds", "-0.5,0.6"],
        "feasibility bad preset": ["feasibility", "--preset", "none"],
        "serve bad port": ["serve", "--port", "70000", "--no-browser"],
        "serve negative port": ["serve", "--port", "-1", "--no-browser"],
        "simulate no gait": ["simulate", "--steps", "3"],
        "simulate unknown gait": ["simulate", "--gait", "walking-fast", "--steps", "3"],
        "simulate negative steps": ["simulate", "--gait", g, "--steps", "-1"],
        "simulate 1e9 steps": ["simulate", "--gait", g, "--steps", "1000000000"],
        "simulate 1e8 steps": ["simulate", "--gait", g, "--steps", "100000000"],
        "simulate 1e5 dense": ["simulate", "--gait", g, "--steps", "100000", "--dense", "--json"],
        "simulate float steps": ["simulate", "--gait", g, "--steps", "2.5"],
        "simulate nan sigma": ["simulate", "--gait", g, "--steps", "3", "--terrain-sigma", "nan"],
        "simulate negative sigma": ["simulate", "--gait", g, "--steps", "3", "--terrain-sigma", "-1"],
        "simulate negative seed": ["simulate", "--gait", g, "--steps", "3", "--terrain-sigma", "0.1", "--seed", "-1"],
        "simulate nan kp": ["simulate", "--gait", g, "--steps", "3", "--kp", "nan"],
        "simulate negative kd": ["simulate", "--gait", g, "--steps", "3", "--kd", "-10"],
        "simulate zero torque limit": ["simulate", "--gait", g, "--steps", "3", "--torque-limit", "0"],
        "simulate bad plant param": ["simulate", "--gait", g, "--steps", "3", "--param", "mH=-1"],
        "simulate bad controller param": ["simulate", "--gait", g, "--steps", "3", "--controller-param", "x=1"],
        "floquet unknown gait": ["floquet", "--gait", "nope"],
        "floquet nan fd": ["floquet", "--gait", g, "--fd-step", "nan"],
        "floquet negative fd": ["floquet", "--gait", g, "--fd-step", "-1"],
        "floquet huge fd": ["floquet", "--gait", g, "--fd-step", "1e300"],
        "roa bad phase": ["roa", "--gait", g, "--phase", "7"],
        "roa nan phase": ["roa", "--gait", g, "--phase", "nan"],
        "roa zero range": ["roa", "--gait", g, "--phase", "20", "--range", "0"],
        "roa inf range": ["roa", "--gait", g, "--phase", "20", "--range", "inf"],
        "roa zero intervals": ["roa", "--gait", g, "--phase", "20", "--intervals", "0"],
        "roa 1e9 intervals": ["roa", "--gait", g, "--phase", "20", "--intervals", "1000000000"],
        "roa bad method": ["roa", "--gait", g, "--phase", "20", "--method", "magic"],
        "reproduce no out": ["reproduce"],
        "reproduce negative seed": ["reproduce", "--out", str(d / "rep"), "--seed", "-3"],
        "reproduce missing store": ["reproduce", "--out", str(d / "rep"), "--store", str(d / "nope.db")],
        "study nothing": ["study"],
        "study bad command": ["study", "frob"],
        "grid no store": ["study", "grid", "--objective", "scot"],
        "grid huge speed range": ["study", "grid", "--objective", "scot", "--store", str(d / "g.db"),
                                  "--speed-range", "0.5:1e9"],
        "grid tiny dv": ["study", "grid", "--objective", "scot", "--store", str(d / "g.db"), "--dv", "1e-12"],
        "grid tiny dD": ["study", "grid", "--objective", "scot", "--store", str(d / "g.db"), "--dD", "1e-300"],
        "grid zero dv": ["study", "grid", "--objective", "scot", "--store", str(d / "g.db"), "--dv", "0"],
        "grid nan dv": ["study", "grid", "--objective", "scot", "--store", str(d / "g.db"), "--dv", "nan"],
        "grid reversed range": ["study", "grid", "--objective", "scot", "--store", str(d / "g.db"),
                                "--speed-range", "1.0:0.5"],
        "grid bad range": ["study", "grid", "--objective", "scot", "--store", str(d / "g.db"), "--speed-range", "fast"],
        "grid nan range": ["study", "grid", "--objective", "scot", "--store", str(d / "g.db"),
                           "--speed-range", "nan:1"],
        "grid bad objective": ["study", "grid", "--objective", "fastest", "--store", str(d / "g.db")],
        "grid negative limit": ["study", "grid", "--objective", "scot", "--store", str(d / "g.db"), "--limit", "-1"],
        "grid zero workers": ["study", "grid", "--objective", "scot", "--store", str(d / "g.db"), "--workers", "0"],
        "grid bad param": ["study", "grid", "--objective", "scot", "--store", str(d / "g.db"), "--param", "m=0"],
        "grid workers and cluster": ["study", "grid", "--objective", "scot", "--store", str(d / "g.db"),
                                     "--workers", "1", "--cluster", "tcp://x:1"],
        "export missing store": ["study", "export", "--store", str(d / "nope.db"), "--csv", str(d / "x.csv")],
        "terrain bad sigmas": ["study", "terrain", "--gaits", g, "--sigmas", "x"],
        "terrain negative sigma": ["study", "terrain", "--gaits", g, "--sigmas", "-1,0.1"],
        "terrain tiny step": ["study", "terrain", "--gaits", g, "--sigmas", "0:1:1e-12"],
        "terrain zero terrains": ["study", "terrain", "--gaits", g, "--terrains", "0"],
        "terrain 1e9 steps": ["study", "terrain", "--gaits", g, "--steps", "1000000000"],
        "terrain 1e5 x 1e5": ["study", "terrain", "--gaits", g, "--terrains", "100000", "--steps", "100000"],
        "terrain nan rtol": ["study", "terrain", "--gaits", g, "--rtol", "nan"],
        "terrain negative seed": ["study", "terrain", "--gaits", g, "--seed", "-1"],
        "terrain unknown gait": ["study", "terrain", "--gaits", "nope"],
        "terrain empty gaits": ["study", "terrain", "--gaits", ","],
        "speed nan sigma": ["study", "speed", "--gaits", g, "--sigma", "nan"],
        "speed 1e9 steps": ["study", "speed", "--gaits", g, "--steps", "1000000000"],
        "speed zero steps": ["study", "speed", "--gaits", g, "--steps", "0"],
        "mass tiny step": ["study", "mass", "--gaits", g, "--range=-30:30:1e-12"],
        "mass -100 %": ["study", "mass", "--gaits", g, "--range=-100,0"],
        "mass bad range": ["study", "mass", "--gaits", g, "--range", "lots"],
        "compare zero intervals": ["study", "compare", "--gaits", g, "--intervals", "0"],
        "compare 1e9 steps": ["study", "compare", "--gaits", g, "--steps", "1000000000"],
        "correlation missing store": ["study", "correlation", "--store", str(d / "nope.db")],
        "correlation 2 instants": ["study", "correlation", "--store", str(d / "nope.db"), "--instants", "2"],
    }
    cases += [C(f"argv: {k}", tuple(v)) for k, v in bad_lines.items()]
    # --- gait files, through simulate (and a few through floquet, roa and optimize's warm start) ---------
    specials = {"dev-zero": "/dev/zero", "fifo": str(fifo), "directory": str(folder), "missing": str(d / "nope.json"),
                "symlink-to-dev-zero": str(d / "zero-link"), "dev-null": "/dev/null"}
    for name, path in {**{k: str(v) for k, v in files.items()}, **specials}.items():
        cases.append(C(f"gait: {name} (simulate)", ("simulate", "--gait", path, "--steps", "3", "--json")))
    for name in ("alpha-2000", "alpha-1e6", "negative-period", "deep-nesting", "int-5000-digits", "t-all-zero"):
        cases.append(C(f"gait: {name} (floquet)", ("floquet", "--gait", str(files[name]), "--json")))
        cases.append(C(f"gait: {name} (roa)", ("roa", "--gait", str(files[name]), "--phase", "20", "--json")))
    for name in ("alpha-1e6", "nan"):
        cases.append(C(f"gait: {name} (study terrain)", ("study", "terrain", "--gaits", str(files[name]))))
    cases.append(C("gait: fifo (optimize warm start)", ("optimize", "--speed", "0.5", "--warm-start", str(fifo))))
    # --- outputs --------------------------------------------------------------------------------------------
    missing = d / "no-such-folder"
    outs = {
        "roa --plot r.txt": ["roa", "--gait", g, "--phase", "20", "--plot", str(d / "r.txt")],
        "floquet --plot f.bogus": ["floquet", "--gait", g, "--plot", str(d / "f.bogus")],
        "floquet --plot no extension": ["floquet", "--gait", g, "--plot", str(d / "figure")],
        "floquet --plot a directory": ["floquet", "--gait", g, "--plot", str(folder)],
        "floquet --plot missing folder": ["floquet", "--gait", g, "--plot", str(missing / "f.png")],
        "feasibility --plot .jpg": ["feasibility", "--plot", str(d / "f.jpg")],
        "mass --plot missing folder": ["study", "mass", "--gaits", g, "--plot", str(missing / "m.png")],
        "terrain --plot .txt": ["study", "terrain", "--gaits", g, "--plot", str(d / "t.txt")],
        "speed --plot a directory": ["study", "speed", "--gaits", g, "--plot", str(folder)],
        "compare --plot .gif": ["study", "compare", "--gaits", g, "--plot", str(d / "c.gif")],
        "derive --out a directory": ["derive", "--out", str(folder)],
        "derive --out missing folder": ["derive", "--out", str(missing / "x.md")],
        "export --out a file": ["export", "--lang", "c", "--out", str(afile)],
        "export --out missing folder": ["export", "--lang", "c", "--out", str(missing / "gen")],
        "optimize --out .txt": ["optimize", "--speed", "0.5", "--out", str(d / "g.txt")],
        "optimize --out missing folder": ["optimize", "--speed", "0.5", "--out", str(missing / "g.json")],
        "optimize --out a directory": ["optimize", "--speed", "0.5", "--out", str(folder)],
        "grid --store a directory": ["study", "grid", "--objective", "scot", "--store", str(folder)],
        "grid --store /dev/zero": ["study", "grid", "--objective", "scot", "--store", "/dev/zero"],
        "grid --store a fifo": ["study", "grid", "--objective", "scot", "--store", str(fifo)],
        "grid --store a text file": ["study", "grid", "--objective", "scot", "--store", str(afile)],
        "grid --store missing folder": ["study", "grid", "--objective", "scot", "--store", str(missing / "g.db")],
        "export --store a fifo": ["study", "export", "--store", str(fifo), "--csv", str(d / "x.csv")],
        "export --store a text file": ["study", "export", "--store", str(afile), "--csv", str(d / "x.csv")],
        "export --csv missing folder": ["study", "export", "--store", str(afile), "--csv", str(missing / "x.csv")],
        "terrain --store a directory": ["study", "terrain", "--gaits", g, "--store", str(folder)],
        "terrain --store a fifo": ["study", "terrain", "--gaits", g, "--store", str(fifo)],
        "terrain --store missing folder": ["study", "terrain", "--gaits", g, "--store", str(missing / "t.db")],
        "correlation --store a fifo": ["study", "correlation", "--store", str(fifo)],
        "correlation --store a text file": ["study", "correlation", "--store", str(afile)],
        "reproduce --out a file": ["reproduce", "--out", str(afile)],
        "reproduce --out missing folder": ["reproduce", "--out", str(missing / "rep")],
    }
    cases += [C(f"output: {k}", tuple(v)) for k, v in outs.items()]
    # --- controls: valid commands, strict JSON -------------------------------------------------------------
    cases.append(C("control: eval", ("eval", "--q", "0.4", "0.2", "--dq", "-1", "1", "--json"), expect=0))
    cases.append(C("control: eval singular-looking state", ("eval", "--q", "3.14159", "0", "--dq", "50", "-50",
                                                           "--json"), expect=0))
    cases.append(C("control: simulate", ("simulate", "--gait", g, "--steps", "3", "--json"), expect=0))
    return cases


def _strict(text: str) -> bool:
    def bad(name: str) -> None:
        raise ValueError(name)
    try:
        json.loads(text, parse_constant=bad)
        return True
    except ValueError:
        return False


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def run_case(case: Case, root: Path, cwd: Path, timeout: float) -> Outcome:
    env = {**os.environ, "PYTHONPATH": str(root), "PYTHONWARNINGS": "default"}
    start = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-m", "explorer", *case.argv], capture_output=True, text=True,
                              timeout=timeout, cwd=cwd, env=env, stdin=subprocess.DEVNULL, preexec_fn=_limit_memory)
    except subprocess.TimeoutExpired:
        return Outcome(case, "hang", time.perf_counter() - start, f"no answer within {timeout:g} s")
    seconds = time.perf_counter() - start
    err = proc.stderr.strip()
    if "Traceback (most recent call last)" in err:
        return Outcome(case, "traceback", seconds, err.splitlines()[-1][:200])
    if case.expect == 0:
        ok = proc.returncode == 0 and _strict(proc.stdout)
        return Outcome(case, "clean" if ok else "wrong", seconds,
                       f"exit {proc.returncode}" + ("" if _strict(proc.stdout) else ", output is not strict JSON"))
    lines = err.splitlines()
    if proc.returncode == 2 and len(lines) == 1 and not proc.stdout.strip():
        return Outcome(case, "clean", seconds, lines[0][:200])
    return Outcome(case, "wrong", seconds, f"exit {proc.returncode}, {len(lines)} line(s) on stderr: "
                   f"{(lines[-1] if lines else '')[:160]!r}; stdout {len(proc.stdout)} chars")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=ROOT, help="the checkout whose explorer is run (default: this one)")
    ap.add_argument("--only", default="", help="run the cases whose label contains this text")
    ap.add_argument("--timeout", type=float, default=10.0, help="seconds before a command counts as a hang")
    ap.add_argument("--jobs", type=int, default=1, choices=(1, 2), help="commands run at once (default 1)")
    ap.add_argument("--verbose", action="store_true", help="print every case's outcome, not only the failures")
    args = ap.parse_args(argv)
    root = args.root.resolve()
    with tempfile.TemporaryDirectory(prefix="hostile-") as tmp:
        d = Path(tmp)
        cases = [c for c in corpus(d, root) if args.only in c.label]
        print(f"running {len(cases)} hostile inputs against {root} ({args.jobs} at a time, "
              f"hang after {args.timeout:g} s) ...", file=sys.stderr, flush=True)
        # a first command loads (or compiles) the walker's kernels, so that no case is timed with the compilation
        subprocess.run([sys.executable, "-m", "explorer", "simulate", "--gait", _builtin_name(root), "--steps", "1"],
                       capture_output=True, cwd=d, env={**os.environ, "PYTHONPATH": str(root)})
        with ThreadPoolExecutor(args.jobs) as pool:
            outcomes = list(pool.map(lambda c: run_case(c, root, d, args.timeout), cases))
    counts = {k: sum(o.kind == k for o in outcomes) for k in ("clean", "traceback", "hang", "wrong")}
    slow = [o for o in outcomes if o.kind != "hang" and o.seconds > 2.0]
    for o in outcomes:
        if args.verbose or o.kind != "clean" or o.seconds > 2.0:
            print(f"{o.kind:>9} {o.seconds:6.2f} s  {o.case.label}: {o.detail}")
    times = sorted(o.seconds for o in outcomes if o.kind != "hang")
    median = times[len(times) // 2] if times else float("nan")
    fast = len(outcomes) - len(slow) - counts["hang"]
    print(f"\ntried {len(outcomes)}: clean exit 2 (or control ok) {counts['clean']}, traceback {counts['traceback']}, "
          f"hang {counts['hang']}, wrong result {counts['wrong']}; answered within 2 s: {fast} "
          f"(median {median:.2f} s, slowest {max(times) if times else float('nan'):.2f} s)")
    return 0 if counts["traceback"] == counts["hang"] == counts["wrong"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
