"""``coupling-explorer reproduce``: run the robustness studies and write a Markdown report.

Writes into ``DIR``: ``report.md`` (the paper's section IV analysis by analysis, Table III-V and Fig. 3-6,
each beside the published value, with figure links, seeds, versions, timings and the honest notes), the
figures as PNG, and the raw results as JSON (one file per study) and CSV (terrain, mass, RoA). Every file is
written atomically, and ``report.md`` is rendered from the JSON files alone (:func:`render_report`), so the
shipped tables can be checked against the shipped results. ``quick`` runs a reduced study (fewer terrains and
steps, a coarser RoA grid, fewer mass changes, no relaxed-preset solves); the full settings are those of
docs/methods.md and also solve the three objectives at 0.75 m/s under the relaxed preset ``relaxed-torque-65``
(written to ``DIR/relaxed-torque-65/``). With ``store`` (a grid result store) the correlation study over its
SCOT gaits is added; without one the report says where the correlation study is.
"""

from __future__ import annotations

import csv
import io
import json
import math
import platform
import sys
import time
from pathlib import Path
from typing import Any

from ..files import atomic_write_text
from ..gait import Gait, builtin_gaits, load_gait, parse_gait_text
from ..jsonio import dumps_strict
from .compare import SPEED_NOTE, compare_gaits, plot_compare, plot_roa_overlay
from .correlation import correlation_study, load_store_gaits, plot_correlation
from .floquet import floquet, plot_floquet
from .mass import DEFAULT_CHANGES, mass_study, plot_mass
from .published import paper_sections, relaxed_section
from .roa import plot_roa
from .speed import plot_speed, speed_study
from .terrain import DEFAULT_SIGMAS_CM, plot_terrain, terrain_study

__all__ = ["reproduce", "render_report", "relaxed_comparison", "SETTINGS", "RELAXED_PRESET", "RELAXED_SPEED"]

RELAXED_PRESET = "relaxed-torque-65"  # Table II with 65 N m instead of 15 N m: the paper's speed becomes feasible
RELAXED_SPEED = 0.75
SETTINGS: dict[str, dict[str, Any]] = {
    "quick": {"terrains": 8, "steps": 200, "sigmas_cm": [0.06, 0.12, 0.20], "speed_steps": 100,
              "mass_changes": [-30, -10, 0, 10, 30], "roa_intervals": 20, "instants": 10, "corr_intervals": 10,
              "corr_limit": 20, "relaxed": False},
    "full": {"terrains": 200, "steps": 5000, "sigmas_cm": list(DEFAULT_SIGMAS_CM), "speed_steps": 250,
             "mass_changes": list(DEFAULT_CHANGES), "roa_intervals": 100, "instants": 20, "corr_intervals": 20,
             "corr_limit": None, "relaxed": True},
}


def _fmt(v: Any, spec: str = ".4f") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return format(v, spec) if isinstance(v, int | float) else str(v)


def _csv(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return buf.getvalue()


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    import matplotlib
    import numba
    import numpy
    import scipy

    try:
        ours = version("coupling-explorer")
    except PackageNotFoundError:
        ours = "not installed (source tree)"
    return {"python": platform.python_version(), "numpy": numpy.__version__, "scipy": scipy.__version__,
            "numba": numba.__version__, "matplotlib": matplotlib.__version__,
            "coupling-explorer": ours}


def relaxed_comparison(out: Path, *, preset: str = RELAXED_PRESET, speed: float = RELAXED_SPEED,
                       progress: bool = False) -> dict[str, Any]:
    """The three objectives solved at ``speed`` under ``preset`` (without the virtual constraint in the NLP: the
    HZD-consistent solve finds no gait there, docs/feasibility.md), each gait written to ``out/preset/`` and its
    closed loop checked (limit cycle and Floquet multipliers). Every name and row carries the preset."""
    from ..builtin import generate
    from ..optimize import LIMITS

    if progress:
        print(f"solving the three objectives at {speed:g} m/s under the relaxed preset {preset} (a few minutes)",
              file=sys.stderr, flush=True)
    info = {"preset": preset, "speed": speed, "hzd": False, "directory": preset,
            "description": f"every limit of Table II except the hip torque, {LIMITS[preset]['torque']:g} N m instead "
                           f"of {LIMITS['spec']['torque']:g} N m."}
    try:
        files = generate(speed, preset, hzd=False)
    except RuntimeError as exc:  # a failed solve is reported, never stored as a gait
        return {**info, "error": str(exc), "gaits": []}
    sub = out / preset
    sub.mkdir(parents=True, exist_ok=True)
    rows = []
    for fname, text in files.items():
        atomic_write_text(sub / fname, text)
        g = parse_gait_text(text, source=fname)
        rows.append(_relaxed_row(g, preset))
    return {**info, "gaits": rows}


def _relaxed_row(g: Gait, preset: str) -> dict[str, Any]:
    f = g.figures
    try:
        fl = floquet(g)
        closed: dict[str, Any] = {"ok": fl.ok, "message": fl.message, **fl.closed_loop,
                                  "floquet_max": fl.largest if fl.ok else None}
    except (ValueError, RuntimeError, FloatingPointError) as exc:  # the closed loop cannot even start
        closed = {"ok": False, "message": str(exc)}
    return {"name": g.name, "preset": g.constraints.get("preset", preset), "step_length": f["step_length"],
            "step_period": f["step_period"], "scot": f["scot"], "j_coup": f["j_coup"],
            "hzd_consistent": bool(g.solver.get("hzd_consistent")), "fit_error": g.fit_error, "closed_loop": closed}


def reproduce(out: str | Path, *, quick: bool = False, seed: int = 0, store: str | None = None,
              progress: bool = False, cluster: str | None = None) -> Path:
    """Run the studies and write the report into ``out``; returns the report's path. ``cluster``: a Dask
    scheduler address for the terrain study's batches (the rest runs here)."""
    cfg = SETTINGS["quick" if quick else "full"]
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()
    timings: dict[str, float] = {}
    gaits = [load_gait(n) for n in builtin_gaits()]

    def log(msg: str) -> None:
        if progress:
            print(msg, file=sys.stderr, flush=True)

    log("terrain study")
    t = time.perf_counter()
    # finished terrain batches are kept in the report directory: a stopped reproduction resumes there
    terrain = terrain_study(gaits, sigmas_cm=cfg["sigmas_cm"], trials=cfg["terrains"], steps=cfg["steps"], seed=seed,
                            progress=progress, store=str(d / "terrain-store.sqlite"), cluster=cluster)
    timings["terrain"] = time.perf_counter() - t
    log("speed study")
    t = time.perf_counter()
    speed = speed_study(gaits, steps=cfg["speed_steps"], seed=seed)
    timings["speed"] = time.perf_counter() - t
    log("mass study")
    t = time.perf_counter()
    mass = mass_study(gaits, changes=cfg["mass_changes"])
    timings["mass"] = time.perf_counter() - t
    log("compare (Floquet, RoA at six phases)")
    t = time.perf_counter()
    comp = compare_gaits(gaits, intervals=cfg["roa_intervals"], terrain=terrain, speed=speed, mass=mass,
                         progress=progress)
    timings["compare"] = time.perf_counter() - t
    relaxed = None
    if cfg.get("relaxed"):
        t = time.perf_counter()
        relaxed = relaxed_comparison(d, progress=progress)
        timings["relaxed"] = time.perf_counter() - t
    corr = None
    if store is not None:
        log("correlation study")
        t = time.perf_counter()
        sg = load_store_gaits(store, "scot", cfg["corr_limit"])
        corr = correlation_study(sg, instants=cfg["instants"], intervals=cfg["corr_intervals"], progress=progress)
        timings["correlation"] = time.perf_counter() - t

    figs = {"terrain": "terrain.png", "speed": "speed.png", "mass": "mass.png", "compare": "roa_margins.png",
            "floquet": "floquet.png", "roa_q2plus": "roa-q2plus.png"}
    plot_terrain(terrain, str(d / figs["terrain"]))
    plot_speed(speed, str(d / figs["speed"]))
    plot_mass(mass, str(d / figs["mass"]))
    plot_compare(comp, str(d / figs["compare"]))
    plot_floquet(comp.floquet, str(d / figs["floquet"]))
    plot_roa_overlay([rs[0] for rs in comp.roa], str(d / figs["roa_q2plus"]))
    for g, rs in zip(comp.gaits, comp.roa):
        figs[f"roa-{g.name}"] = f"roa-{g.name}.png"
        plot_roa(rs, str(d / figs[f"roa-{g.name}"]))
    if corr is not None:
        figs["correlation"] = "correlation.png"
        plot_correlation(corr, str(d / figs["correlation"]))

    raw = {"terrain.json": terrain.to_json(), "speed.json": speed.to_json(), "mass.json": mass.to_json(),
           "compare.json": comp.to_json(), "floquet.json": [f.to_json() for f in comp.floquet],
           "roa.json": [r.to_json() for rs in comp.roa for r in rs]}
    if relaxed is not None:
        raw["relaxed.json"] = relaxed
    if corr is not None:
        raw["correlation.json"] = corr.to_json()
    for name, obj in raw.items():
        atomic_write_text(d / name, dumps_strict(obj, indent=1) + "\n")  # strict JSON: NaN written as null
    for stale in ("relaxed.json", "correlation.json"):  # left by an earlier run with other settings
        if stale not in raw and (d / stale).exists():
            (d / stale).unlink()
    atomic_write_text(d / "terrain.csv", _csv([{k: v for k, v in r.to_json().items() if k != "reasons"}
                                               for r in terrain.rows]))
    atomic_write_text(d / "mass.csv", _csv([r.to_json() for r in mass.rows]))
    atomic_write_text(d / "roa.csv", _csv([{"gait": r.gait, "phase": r.phase, "dq2_off": x, "lower": lo, "upper": up}
                                           for rs in comp.roa for r in rs
                                           for x, lo, up in zip(r.dq2_offsets, r.lower, r.upper)]))
    timings["total"] = time.perf_counter() - t_all
    meta = {"seed": seed, "quick": quick, "settings": cfg, "versions": _versions(), "timings_s": timings,
            "figures": figs,
            "command": " ".join(["coupling-explorer", "reproduce", "--out", str(out)] + (["--quick"] if quick else [])
                                + ["--seed", str(seed)] + (["--store", store] if store else []))}
    atomic_write_text(d / "meta.json", dumps_strict(meta, indent=1) + "\n")
    atomic_write_text(d / "report.md", render_report(d))
    return d / "report.md"


def render_report(d: str | Path) -> str:
    """The Markdown of the report in ``d``, from the JSON files there alone (``reproduce`` writes them first)."""
    d = Path(d)

    def read(name: str) -> Any:
        path = d / name
        return json.loads(path.read_text()) if path.exists() else None

    return _markdown(read("compare.json"), read("terrain.json"), read("speed.json"), read("mass.json"),
                     read("correlation.json"), read("relaxed.json"), read("meta.json"))


def _markdown(cj: dict[str, Any], tj: dict[str, Any], sj: dict[str, Any], mj: dict[str, Any],
              corr: dict[str, Any] | None, relaxed: dict[str, Any] | None, meta: dict[str, Any]) -> str:
    figs = meta["figures"]
    L: list[str] = ["# The paper's section IV at 0.40 m/s, beside the published values", ""]
    L += [f"Command: `{meta['command']}`. Seed {meta['seed']}; "
          f"{'quick (reduced) settings' if meta['quick'] else 'full settings'}: `{json.dumps(meta['settings'])}`.",
          "", f"**Speed.** {SPEED_NOTE} The published values are at 0.75 m/s, ours at 0.40 m/s: the columns "
          "headed *published* say so.", "",
          "**Published values.** This project states only the published SCOT-optimal gait's step length (0.595 m) "
          "and SCOT (0.013); every other published figure is marked *not stated here*. Where the project states "
          "the direction of a published finding it is given beside ours, with whether ours agrees (computed from "
          "the numbers below).", "",
          "The controller is the HZD law with Kp = 500, Kd = 10 and no torque limit in every study; the nominal "
          "fixed point is the closed-loop limit cycle (not the optimiser's trajectory).", ""]
    L += paper_sections(cj, tj, sj, mj, figs)
    L += relaxed_section(relaxed)
    L += ["## Stability (Floquet)", "", "| gait | largest multiplier | multipliers (magnitude) |", "|---|---|---|"]
    for g in cj["gaits"]:
        L.append(f"| {g['name']} | {_fmt(g['floquet_max'])} | " + ", ".join(f"{m:.4f}" for m in g["multipliers"])
                 + " |")
    L += ["", "One multiplier of each gait is ~0 (a configuration perturbation leaves the post-impact section): "
          "expected.", "", f"![Floquet multipliers]({figs['floquet']})", "",
          "## Region of attraction per gait and phase", ""]
    L += [f"![RoA {g['name']}]({figs['roa-' + g['name']]})" for g in cj["gaits"]]
    L += ["", "## Coupling-robustness correlation", ""]
    if corr is None:
        L += ["Not run in this report: the correlation over the whole feasible grid (0.25-0.52 m/s) is its own "
              "study, `coupling-explorer study correlation --store FILE --out DIR`, with its own page in the "
              "documentation (*Coupling and robustness over the feasible grid*). `--store FILE` adds it here.", ""]
    else:
        L += [f"{corr['gaits']} gaits, K = {corr['instants']} instants: mean rho {_fmt(corr['mean_rho'])}, minimum "
              f"{_fmt(corr['min_rho'])}, {corr['significant']} significant at p < 0.01. Definition: "
              f"{corr['definition']}.", "", f"![correlation]({figs['correlation']})", ""]
    L += ["## Versions and timings", "", f"`{json.dumps(meta['versions'])}`", "",
          "Timings (s): " + ", ".join(f"{k} {v:.1f}" for k, v in meta["timings_s"].items()), "",
          "Raw results: `terrain.json`, `speed.json`, `mass.json`, `compare.json`, `floquet.json`, `roa.json`"
          + (", `relaxed.json`" if relaxed is not None else "") + (", `correlation.json`" if corr is not None else "")
          + "; CSV: `terrain.csv`, `mass.csv`, `roa.csv`; `meta.json` holds the seed, settings, versions and figure "
          "names. `report.md` is rendered from these files alone.", ""]
    return "\n".join(L)
