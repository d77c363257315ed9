"""``coupling-explorer reproduce``: run the robustness studies and write a Markdown report.

Writes into ``DIR``: ``report.md`` (tables, figure links, seeds, versions, timings, and the honest notes),
the figures as PNG, and the raw results as JSON (one file per study) and CSV (terrain, mass, RoA). Every
file is written atomically. ``quick`` runs a reduced study (fewer terrains and steps, a coarser RoA grid,
fewer mass changes); the full settings are those of docs/methods.md. With ``store`` (a grid result store) the
correlation study over its SCOT gaits is added; without one the report says it was not run.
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
from ..gait import builtin_gaits, load_gait
from ..jsonio import dumps_strict
from .compare import SPEED_NOTE, compare_gaits, plot_compare
from .correlation import correlation_study, load_store_gaits, plot_correlation
from .floquet import plot_floquet
from .mass import DEFAULT_CHANGES, mass_study, plot_mass
from .roa import plot_roa
from .speed import plot_speed, speed_study
from .terrain import DEFAULT_SIGMAS_CM, plot_terrain, terrain_study

__all__ = ["reproduce", "SETTINGS"]

SETTINGS: dict[str, dict[str, Any]] = {
    "quick": {"terrains": 8, "steps": 200, "sigmas_cm": [0.06, 0.12, 0.20], "speed_steps": 100,
              "mass_changes": [-30, -10, 0, 10, 30], "roa_intervals": 20, "instants": 10, "corr_intervals": 10,
              "corr_limit": 20},
    "full": {"terrains": 200, "steps": 5000, "sigmas_cm": list(DEFAULT_SIGMAS_CM), "speed_steps": 250,
             "mass_changes": list(DEFAULT_CHANGES), "roa_intervals": 100, "instants": 20, "corr_intervals": 20,
             "corr_limit": None},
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
    corr = None
    if store is not None:
        log("correlation study")
        t = time.perf_counter()
        sg = load_store_gaits(store, "scot", cfg["corr_limit"])
        corr = correlation_study(sg, instants=cfg["instants"], intervals=cfg["corr_intervals"], progress=progress)
        timings["correlation"] = time.perf_counter() - t

    figs = {"terrain": "terrain.png", "speed": "speed.png", "mass": "mass.png", "compare": "roa_margins.png",
            "floquet": "floquet.png"}
    plot_terrain(terrain, str(d / figs["terrain"]))
    plot_speed(speed, str(d / figs["speed"]))
    plot_mass(mass, str(d / figs["mass"]))
    plot_compare(comp, str(d / figs["compare"]))
    plot_floquet(comp.floquet, str(d / figs["floquet"]))
    for g, rs in zip(comp.gaits, comp.roa):
        figs[f"roa-{g.name}"] = f"roa-{g.name}.png"
        plot_roa(rs, str(d / figs[f"roa-{g.name}"]))
    if corr is not None:
        figs["correlation"] = "correlation.png"
        plot_correlation(corr, str(d / figs["correlation"]))

    cj = comp.to_json()
    raw = {"terrain.json": terrain.to_json(), "speed.json": speed.to_json(), "mass.json": mass.to_json(),
           "compare.json": cj, "floquet.json": [f.to_json() for f in comp.floquet],
           "roa.json": [r.to_json() for rs in comp.roa for r in rs]}
    if corr is not None:
        raw["correlation.json"] = corr.to_json()
    for name, obj in raw.items():
        atomic_write_text(d / name, dumps_strict(obj, indent=1) + "\n")  # strict JSON: NaN written as null
    atomic_write_text(d / "terrain.csv", _csv([{k: v for k, v in r.to_json().items() if k != "reasons"}
                                               for r in terrain.rows]))
    atomic_write_text(d / "mass.csv", _csv([r.to_json() for r in mass.rows]))
    atomic_write_text(d / "roa.csv", _csv([{"gait": r.gait, "phase": r.phase, "dq2_off": x, "lower": lo, "upper": up}
                                           for rs in comp.roa for r in rs
                                           for x, lo, up in zip(r.dq2_offsets, r.lower, r.upper)]))
    timings["total"] = time.perf_counter() - t_all
    meta = {"seed": seed, "quick": quick, "settings": cfg, "versions": _versions(), "timings_s": timings,
            "command": " ".join(["coupling-explorer", "reproduce", "--out", str(out)] + (["--quick"] if quick else [])
                                + ["--seed", str(seed)] + (["--store", store] if store else []))}
    atomic_write_text(d / "meta.json", dumps_strict(meta, indent=1) + "\n")
    text = _markdown(cj, terrain.to_json(), speed.to_json(records=False), mass.to_json(),
                     corr.to_json() if corr is not None else None, figs, meta)
    atomic_write_text(d / "report.md", text)
    return d / "report.md"


def _markdown(cj: dict[str, Any], tj: dict[str, Any], sj: dict[str, Any], mj: dict[str, Any],
              corr: dict[str, Any] | None, figs: dict[str, str], meta: dict[str, Any]) -> str:
    L: list[str] = ["# Robustness of the built-in gaits: reproduction report", ""]
    L += [f"Command: `{meta['command']}`. Seed {meta['seed']}; "
          f"{'quick (reduced) settings' if meta['quick'] else 'full settings'}: `{json.dumps(meta['settings'])}`.",
          "", f"**Speed.** {SPEED_NOTE}", "",
          "The controller is the HZD law with Kp = 500, Kd = 10 and no torque limit in every study; the nominal "
          "fixed point is the closed-loop limit cycle (not the optimiser's trajectory).", ""]
    L += ["## Gaits and stability", "", "| gait | D (m) | T (s) | SCOT closed loop | SCOT optimiser | J_coup | "
          "Floquet max |", "|---|---|---|---|---|---|---|"]
    for g in cj["gaits"]:
        L.append(f"| {g['name']} | {_fmt(g['step_length'])} | {_fmt(g['step_period'])} | {_fmt(g['scot'])} | "
                 f"{_fmt(g['scot_optimiser'])} | {_fmt(g['j_coup'], '.5f')} | {_fmt(g['floquet_max'])} |")
    L += ["", "One multiplier of each gait is ~0 (a configuration perturbation leaves the post-impact section): "
          "expected.", "", f"![Floquet multipliers]({figs['floquet']})", ""]
    L += ["## Reduced region of attraction (fast path)", "",
          "Tightest bound (signed, rad/s) per phase; in brackets the change of its magnitude vs the SCOT gait.", "",
          "| gait | " + " | ".join(f"{r['phase']:g} %" for r in cj["gaits"][0]["roa"]) + " |",
          "|---|" + "---|" * len(cj["gaits"][0]["roa"])]
    for g in cj["gaits"]:
        cells = [f"{_fmt(r['tightest_bound'], '+.4f')} ({_fmt(r['change_vs_scot'], '+.1f')} %)" for r in g["roa"]]
        L.append(f"| {g['name']} | " + " | ".join(cells) + " |")
    L += ["", f"![RoA margins]({figs['compare']})", ""]
    L += [f"![RoA {g['name']}]({figs['roa-' + g['name']]})" for g in cj["gaits"]]
    L += ["", "## Uneven terrain", "", f"{tj['trials']} terrains per level, up to {tj['steps']} steps, seed "
          f"{tj['seed']}; the same terrains for every gait. Measured cost {1e3 * tj['seconds_per_step']:.2f} ms per "
          f"step ({tj['walked_steps']} steps in {tj['seconds']:.1f} s).", "",
          "| gait | sigma (cm) | mean steps | std | falls / trials |", "|---|---|---|---|---|"]
    L += [f"| {r['gait']} | {r['sigma_cm']:.2f} | {r['mean_steps']:.1f} | {r['std_steps']:.1f} | "
          f"{r['falls']} / {r['trials']} |" for r in tj["results"]]
    L += ["", f"![terrain]({figs['terrain']})", "", "## Speed regulation", "",
          f"sigma {sj['sigma_cm']} cm, {sj['steps']} steps, seed {sj['seed']}.", "",
          "| gait | step velocity (m/s) | SCOT | fell |", "|---|---|---|---|"]
    L += [f"| {r['gait']} | {_fmt(r['mean_velocity'])} +- {_fmt(r['std_velocity'])} | {_fmt(r['mean_scot'])} +- "
          f"{_fmt(r['std_scot'])} | {r['fell']} |" for r in sj["results"]]
    L += ["", f"![speed]({figs['speed']})", "", "## Model uncertainty (hip mass)", "",
          "| gait | " + " | ".join(f"{c:+g} %" for c in meta["settings"]["mass_changes"]) + " |",
          "|---|" + "---|" * len(meta["settings"]["mass_changes"])]
    for name in dict.fromkeys(r["gait"] for r in mj["results"]):
        cells = [("falls" if r["fell"] else f"{1e3 * r['speed_error']:+.2f} mm/s")
                 for r in mj["results"] if r["gait"] == name]
        L.append(f"| {name} | " + " | ".join(cells) + " |")
    L += ["", f"![mass]({figs['mass']})", "", "## Coupling-robustness correlation", ""]
    if corr is None:
        L += ["Not run: no grid store was given (`--store FILE`, from `coupling-explorer study grid`).", ""]
    else:
        L += [f"{corr['gaits']} gaits, K = {corr['instants']} instants: mean rho {_fmt(corr['mean_rho'])}, minimum "
              f"{_fmt(corr['min_rho'])}, {corr['significant']} significant at p < 0.01. Definition: "
              f"{corr['definition']}.", "", f"![correlation]({figs['correlation']})", ""]
    L += ["## Versions and timings", "", f"`{json.dumps(meta['versions'])}`", "",
          "Timings (s): " + ", ".join(f"{k} {v:.1f}" for k, v in meta["timings_s"].items()), "",
          "Raw results: `terrain.json`, `speed.json`, `mass.json`, `compare.json`, `floquet.json`, `roa.json`"
          + (", `correlation.json`" if corr is not None else "") + "; CSV: `terrain.csv`, `mass.csv`, `roa.csv`; "
          "`meta.json` holds the seed, settings and versions.", ""]
    return "\n".join(L)
