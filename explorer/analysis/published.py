"""The paper's section IV, analysis by analysis: our results at 0.40 m/s beside the published values.

The paper compares its three gaits at 0.75 m/s; the built-in gaits are at 0.40 m/s, the mid-point of the
speed range where the model has gaits under Table II (docs/feasibility.md). Of the published figures this
project states only the SCOT-optimal gait's step length (0.595 m) and SCOT (0.013)
(:data:`explorer.builtin.PUBLISHED_075`): every other published cell reads "not stated here" and is never
filled in. Where the project states the *direction* of a published finding (:data:`DIRECTIONS`), it is put
beside ours with a verdict computed from our numbers (:func:`verdicts`), so a changed result changes the
verdict. Everything here renders the JSON that ``coupling-explorer reproduce`` writes; nothing is computed
from a model.
"""

from __future__ import annotations

import math
from typing import Any

from ..builtin import NOT_STATED, PUBLISHED_075

__all__ = ["DIRECTIONS", "OBJECTIVES", "objective_of", "published", "verdicts", "paper_sections", "relaxed_section"]

OBJECTIVES = ("scot", "max-coupling", "min-coupling")
PUB_SPEED = 0.75
RELATIVE = 0.01  # a figure counts as larger than another only by more than 1 %

# The directions of published findings that this project states, per analysis; None: the project states none.
DIRECTIONS: dict[str, str | None] = {
    "table3": "the coupling-minimising gait takes a longer step, with a longer period, at a higher SCOT than the "
              "SCOT-optimal gait",
    "table4": "the coupling-minimising gait has the highest SCOT",
    "table5": None,
    "fig3": "at every noise level the coupling-maximising gait walks furthest and the coupling-minimising gait "
            "falls first",
    "fig4": None,
    "fig5": None,
    "fig6": None,
}


def objective_of(name: str) -> str | None:
    """The objective a gait's name starts with (``min-coupling-0.40`` -> ``min-coupling``), else None."""
    return next((o for o in OBJECTIVES if name == o or name.startswith(o + "-")), None)


def published(name: str, key: str) -> str:
    """The published value of ``key`` for the gait of the same objective at 0.75 m/s, or "not stated here"."""
    value = PUBLISHED_075.get(objective_of(name) or "", {}).get(key)
    return NOT_STATED if value is None else f"{value:g}"


def _f(v: Any, spec: str = ".4f") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return format(v, spec) if isinstance(v, int | float) else str(v)


def _larger(a: float | None, b: float | None) -> bool:
    """``a`` exceeds ``b`` by more than :data:`RELATIVE` of ``|b|``."""
    return a is not None and b is not None and a - b > RELATIVE * abs(b)


def _pct(a: float | None, b: float | None) -> str:
    return "-" if a is None or b is None or b == 0 else f"{100 * (a - b) / abs(b):+.1f} %"


def _by_objective(rows: list[dict[str, Any]], key: str = "name") -> dict[str, dict[str, Any]]:
    return {o: r for r in rows if (o := objective_of(str(r[key]))) is not None}


def _direction_lines(key: str, ours: str) -> list[str]:
    d = DIRECTIONS[key]
    return ["", f"**Published direction** (as this project states it): {d if d else NOT_STATED}. "
                f"**Ours:** {ours}", ""]


def _table3_verdict(rows: list[dict[str, Any]], d: str = "step_length", t: str = "step_period",
                    c: str = "scot") -> str:
    by = _by_objective(rows)
    if "scot" not in by or "min-coupling" not in by:
        return "not comparable (the SCOT-optimal or the coupling-minimising gait is missing)."
    s, m = by["scot"], by["min-coupling"]
    checks = {"a longer step": _larger(m[d], s[d]), "a longer period": _larger(m[t], s[t]),
              "a higher SCOT": _larger(m[c], s[c])}
    failed = [k for k, ok in checks.items() if not ok]
    nums = (f"D {_f(m[d], '.3f')} against {_f(s[d], '.3f')} m ({_pct(m[d], s[d])}), T {_f(m[t], '.3f')} against "
            f"{_f(s[t], '.3f')} s ({_pct(m[t], s[t])}), SCOT {_f(m[c])} against {_f(s[c])} ({_pct(m[c], s[c])})")
    if not failed:
        return f"agrees: {nums}."
    return f"does not agree (not {', not '.join(failed)}, by more than 1 %): {nums}."


def _table4_verdict(rows: list[dict[str, Any]]) -> str:
    by = _by_objective(rows, "gait")
    if "min-coupling" not in by or len(by) < 2:
        return "not comparable (the coupling-minimising gait or the others are missing)."
    m = by["min-coupling"]["mean_scot"]
    others = {o: r["mean_scot"] for o, r in by.items() if o != "min-coupling"}
    nums = ", ".join(f"{o} {_f(v)}" for o, v in others.items())
    if all(_larger(m, v) for v in others.values()):
        return f"agrees: mean SCOT {_f(m)} against {nums}."
    return f"does not agree: mean SCOT {_f(m)} against {nums}."


def _fig3_verdict(results: list[dict[str, Any]]) -> str:
    levels = sorted({r["sigma_cm"] for r in results})
    held = []
    for s in levels:
        by = _by_objective([r for r in results if r["sigma_cm"] == s], "gait")
        if len(by) == 3:
            held.append(by["max-coupling"]["mean_steps"] > by["scot"]["mean_steps"] > by["min-coupling"]["mean_steps"])
    if len(held) != len(levels) or not levels:
        return "not comparable (one of the three gaits is missing at some level)."
    bad = [f"{s:.2f}" for s, ok in zip(levels, held) if not ok]
    if not any(held):
        return f"does not agree at any of the {len(levels)} noise levels ({', '.join(bad)} cm)."
    if not bad:
        return (f"agrees at all {len(levels)} noise levels (mean steps: coupling-maximising > SCOT > "
                "coupling-minimising).")
    return (f"agrees at {sum(held)} of {len(levels)} noise levels; not at {', '.join(bad)} cm (mean steps "
            "coupling-maximising > SCOT > coupling-minimising does not hold there).")


def _fig4_summary(rows: list[dict[str, Any]], nominal: dict[str, float]) -> str:
    bias = [abs(r["mean_velocity"] - nominal[r["gait"]]) for r in rows
            if r["mean_velocity"] is not None and r["gait"] in nominal]
    spread = [r for r in rows if r["std_velocity"] is not None]
    if not bias or not spread:
        return "no step velocities to compare."
    wide = max(spread, key=lambda r: r["std_velocity"])
    fell = [f"{r['gait']} fell after {r['steps']} steps" for r in rows if r["fell"]]
    return (f"every mean step velocity is within {1e3 * max(bias):.1f} mm/s of its gait's nominal speed; the widest "
            f"spread is {wide['gait']}'s (std {1e3 * wide['std_velocity']:.1f} mm/s)"
            + (f"; {', '.join(fell)}" if fell else "") + ".")


def verdicts(cj: dict[str, Any], tj: dict[str, Any], sj: dict[str, Any]) -> dict[str, str]:
    """Our verdict on each published direction (:data:`DIRECTIONS`), from the report's JSON."""
    return {"table3": _table3_verdict(cj["gaits"]), "table4": _table4_verdict(sj["results"]),
            "fig3": _fig3_verdict(tj["results"])}


def paper_sections(cj: dict[str, Any], tj: dict[str, Any], sj: dict[str, Any], mj: dict[str, Any],
                   figs: dict[str, str]) -> list[str]:
    """Markdown: Table III, IV, V and Fig. 3-6, each beside the published value, from the report's JSON."""
    v = verdicts(cj, tj, sj)
    gaits = cj["gaits"]
    names = [g["name"] for g in gaits]
    pub = f"published at {PUB_SPEED} m/s"
    L: list[str] = ["## Table III: the three gaits", "",
                    f"| gait | D (m) | {pub} | T (s) | {pub} | SCOT closed loop | SCOT optimiser | {pub} | J_coup |",
                    "|---|---|---|---|---|---|---|---|---|"]
    for g in gaits:
        L.append(f"| {g['name']} | {_f(g['step_length'], '.3f')} | {published(g['name'], 'step_length')} | "
                 f"{_f(g['step_period'], '.3f')} | {NOT_STATED} | {_f(g['scot'])} | {_f(g['scot_optimiser'])} | "
                 f"{published(g['name'], 'scot')} | {_f(g['j_coup'], '.5f')} |")
    L += ["", "D, T and the first SCOT are those of the closed-loop limit cycle (HZD controller); the second SCOT "
          "is the optimiser's. The published period is not stated here (with v = D / T, the published step "
          f"length gives {PUBLISHED_075['scot']['step_length'] / PUB_SPEED:.3f} s)."]
    L += _direction_lines("table3", v["table3"])

    L += ["## Table IV: speed regulation", "",
          f"sigma {sj['sigma_cm']:g} cm, {sj['steps']} steps, seed {sj['seed']}; mean +- standard deviation over the "
          "completed steps (before the fall where the walk fell).", "",
          f"| gait | step velocity (m/s) | {pub} | SCOT | {pub} | steps | fell |", "|---|---|---|---|---|---|---|"]
    for r in sj["results"]:
        L.append(f"| {r['gait']} | {_f(r['mean_velocity'])} +- {_f(r['std_velocity'])} | {NOT_STATED} | "
                 f"{_f(r['mean_scot'])} +- {_f(r['std_scot'])} | {NOT_STATED} | {r['steps']} | "
                 + (f"yes ({r['reason']})" if r["fell"] else "no") + " |")
    L += _direction_lines("table4", v["table4"])

    phases = [r["phase"] for r in gaits[0]["roa"]]
    ref = cj["reference"]
    others = [n for n in names if n != ref]
    L += ["## Table V: tightest bound of the region of attraction", "",
          f"The tightest bound of the reference gait `{ref}` (signed, rad/s; the smallest |ddq2_off| on either "
          "boundary) and the change of the others' magnitude relative to it, "
          "100 (|r| - |r_ref|) / |r_ref| (positive: a wider margin). Fast path, "
          f"{len(gaits[0]['roa'])} phases.", "",
          f"| phase | {ref} (rad/s) | {pub} | " + " | ".join(f"{n} change | {pub}" for n in others) + " |",
          "|---|---|---|" + "---|---|" * len(others)]
    roa = {g["name"]: g["roa"] for g in gaits}
    for k, ph in enumerate(phases):
        cells = [f"{_f(roa[n][k]['change_vs_scot'], '+.1f')} % | {NOT_STATED}" for n in others]
        L.append(f"| {ph:g} % | {_f(roa[ref][k]['tightest_bound'], '+.4f')} | {NOT_STATED} | "
                 + " | ".join(cells) + " |")
    ours = "; ".join(f"{n} wider than {ref} at {sum(1 for r in roa[n] if (r['change_vs_scot'] or 0) > 0)}, narrower "
                     f"at {sum(1 for r in roa[n] if (r['change_vs_scot'] or 0) < 0)} of {len(phases)} phases"
                     for n in others)
    L += _direction_lines("table5", ours + ".")
    L += [f"![RoA margins per phase]({figs['compare']})", ""]

    L += ["## Fig. 3: uneven terrain", "",
          f"{tj['trials']} terrains per level, up to {tj['steps']} steps, seed {tj['seed']}; the same terrains for "
          "every gait. Mean steps before failure (standard deviation; falls of the trials); a trial that reaches "
          "the budget counts the budget, so a mean with fewer falls than trials is a lower bound.", "",
          "| sigma (cm) | " + " | ".join(names) + f" | {pub} |", "|---|" + "---|" * (len(names) + 1)]
    for s in sorted({r["sigma_cm"] for r in tj["results"]}):
        row = {r["gait"]: r for r in tj["results"] if r["sigma_cm"] == s}
        cells = [f"{row[n]['mean_steps']:.1f} ({row[n]['std_steps']:.1f}; {row[n]['falls']}/{row[n]['trials']})"
                 if n in row else "-" for n in names]
        L.append(f"| {s:.2f} | " + " | ".join(cells) + f" | {NOT_STATED} |")
    L += _direction_lines("fig3", v["fig3"])
    L += [f"![Steps before failure against the foothold noise]({figs['terrain']})", ""]

    nominal = {g["name"]: g["speed"] for g in gaits}
    L += ["## Fig. 4: step-velocity densities", "",
          f"The densities of Table IV's step velocities (sigma {sj['sigma_cm']:g} cm, {sj['steps']} steps).", "",
          f"| gait | nominal closed-loop speed (m/s) | mean step velocity - nominal (mm/s) | std (mm/s) | {pub} |",
          "|---|---|---|---|---|"]
    for r in sj["results"]:
        v0, mv = nominal.get(r["gait"]), r["mean_velocity"]
        bias = 1e3 * (mv - v0) if v0 is not None and mv is not None else None
        L.append(f"| {r['gait']} | {_f(v0)} | {_f(bias, '+.2f')} | "
                 f"{_f(None if r['std_velocity'] is None else 1e3 * r['std_velocity'], '.2f')} | {NOT_STATED} |")
    L += _direction_lines("fig4", _fig4_summary(sj["results"], nominal))
    L += [f"![Step-velocity densities]({figs['speed']})", ""]

    L += ["## Fig. 5: region of attraction at q2+ (phase 0 %)", "",
          f"| gait | tightest lower (rad/s) | tightest upper (rad/s) | area (rad rad/s) | {pub} |",
          "|---|---|---|---|---|"]
    for g in gaits:
        r0 = g["roa"][0]
        L.append(f"| {g['name']} | {_f(r0['tightest_lower'], '+.4f')} | {_f(r0['tightest_upper'], '+.4f')} | "
                 f"{_f(r0['area'], '.3e')} | {NOT_STATED} |")
    areas = {g["name"]: g["roa"][0]["area"] for g in gaits}
    rel = ", ".join(f"{n} {_pct(a, areas[ref])}" for n, a in areas.items() if n != ref)
    L += _direction_lines("fig5", f"area relative to the reference at 0 %: {rel} (the three gaits' contours on one "
                                  "axis below).")
    L += [f"![Region of attraction at phase 0 %]({figs['roa_q2plus']})", ""]

    changes = sorted({r["hip_mass_change"] for r in mj["results"]})
    L += ["## Fig. 6: hip mass of the plant -30 % to +30 %", "",
          "Steady-state speed minus the nominal speed (mm/s), the controller keeping the nominal model.", "",
          "| hip mass change | " + " | ".join(names) + f" | {pub} |", "|---|" + "---|" * (len(names) + 1)]
    cell = {(r["gait"], r["hip_mass_change"]): r for r in mj["results"]}
    for c in changes:
        cells = []
        for n in names:
            r = cell.get((n, c))
            cells.append("-" if r is None else "falls" if r["fell"] else f"{1e3 * r['speed_error']:+.2f}")
        L.append(f"| {c:+g} % | " + " | ".join(cells) + f" | {NOT_STATED} |")
    walks = []
    for n in names:
        ok = [c for c in changes if (n, c) in cell and not cell[(n, c)]["fell"]]
        span = max((abs(1e3 * cell[(n, c)]["speed_error"]) for c in ok), default=float("nan"))
        walks.append(f"{n} walks at {len(ok)} of {len(changes)} changes, largest |speed error| {span:.1f} mm/s")
    L += _direction_lines("fig6", "; ".join(walks) + ".")
    L += [f"![Speed error against the hip-mass change]({figs['mass']})", ""]
    return L


def relaxed_section(rj: dict[str, Any] | None) -> list[str]:
    """Markdown: the three objectives solved under the relaxed preset at 0.75 m/s beside Table III."""
    if rj is None:
        return ["## Table III at 0.75 m/s under the relaxed preset `relaxed-torque-65`", "",
                "Not run with `--quick` (the three solves take a few minutes): the full report has it.", ""]
    p = rj["preset"]
    if rj.get("error"):
        return [f"## Table III at {rj['speed']:g} m/s under the relaxed preset `{p}`", "",
                f"The solve under `{p}` failed, so no gait is shown: {rj['error']}", ""]
    pub = f"published at {PUB_SPEED} m/s"
    L = [f"## Table III at {rj['speed']:g} m/s under the relaxed preset `{p}`", "",
         f"`{p}`: {rj['description']} These gaits are **not** under Table II; every name carries the preset. "
         f"Solved {'with' if rj['hzd'] else 'without'} the virtual constraint in the NLP; the files are in "
         f"`{rj['directory']}/`.", "",
         f"| gait ({p}) | preset | D (m) | {pub} | T (s) | {pub} | SCOT optimiser | {pub} | J_coup | fit error (rad) "
         "| closed loop |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for g in rj["gaits"]:
        cl = g["closed_loop"]
        why = str(cl.get("message", "")).split(" Try ")[0]
        closed = (f"limit cycle: D {_f(cl['step_length'], '.3f')} m, T {_f(cl['step_period'], '.3f')} s, SCOT "
                  f"{_f(cl['scot'])}, largest multiplier {_f(cl['floquet_max'], '.3f')}" if cl["ok"]
                  else f"no limit cycle ({why})")
        L.append(f"| {g['name']} | {g['preset']} | {_f(g['step_length'], '.3f')} | "
                 f"{published(g['name'], 'step_length')} | "
                 f"{_f(g['step_period'], '.3f')} | {NOT_STATED} | {_f(g['scot'])} | {published(g['name'], 'scot')} | "
                 f"{_f(g['j_coup'], '.5f')} | {_f(g['fit_error'], '.1e')} | {closed} |")
    L += _direction_lines("table3", f"(`{p}`) " + _table3_verdict(rj["gaits"]))
    return L
