"""The shipped reproduction reports (docs/reproduction/full: full settings; docs/reproduction: quick) against
what ``coupling-explorer reproduce`` regenerates: the Markdown is rendered from the shipped JSON alone, a few
rows of that JSON are recomputed here by the studies (and the terrain row by the walker directly), published
values are only those the project states, and the direction verdicts follow the numbers."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

from explorer.analysis.published import verdicts
from explorer.analysis.report import RELAXED_PRESET, render_report
from explorer.builtin import NOT_STATED, PUBLISHED_075

ROOT = Path(__file__).resolve().parent.parent
FULL = ROOT / "docs" / "reproduction" / "full"
QUICK = ROOT / "docs" / "reproduction"


def _json(d: Path, name: str):
    return json.loads((d / name).read_text())


# The shipped figures against a recomputation: 1e-6 relative. The walker integrates at rtol 1e-8 with its integrals
# (SCOT, J_coup) riding along without error control, so a change of its step-size rule moves closed-loop figures by
# about 1e-8 relative (measured 4e-9 on scot-0.40's SCOT when the step control changed); 1e-9 pinned the step
# sequence rather than the physics. Counts (steps, falls) stay exact.
REL = 1e-6


def _close(a, b, rel=REL, what=""):
    assert a is not None and b is not None and math.isclose(a, b, rel_tol=rel, abs_tol=1e-12), f"{what}: {a} != {b}"


@pytest.mark.parametrize("d", [FULL, QUICK], ids=["full", "quick"])
def test_shipped_report_is_rendered_from_the_shipped_results(d):
    assert render_report(d) == (d / "report.md").read_text()
    meta = _json(d, "meta.json")
    for fig in meta["figures"].values():
        assert (d / fig).stat().st_size > 0, fig


def test_full_report_has_the_papers_settings():
    meta = _json(FULL, "meta.json")
    assert meta["command"] == "coupling-explorer reproduce --out docs/reproduction/full --seed 0"
    assert not meta["quick"] and meta["seed"] == 0
    s = meta["settings"]
    assert (s["terrains"], s["steps"], s["speed_steps"], s["roa_intervals"]) == (200, 5000, 250, 100)
    assert s["sigmas_cm"] == pytest.approx([0.06 + 0.02 * k for k in range(8)])
    assert s["mass_changes"] == list(range(-30, 31, 2))
    text = (FULL / "report.md").read_text()
    for title in ("Table III", "Table IV", "Table V", "Fig. 3", "Fig. 4", "Fig. 5", "Fig. 6", RELAXED_PRESET):
        assert f"## {title}" in text or title in text, title


def _tables(text: str):
    """(header cells, rows of cells) of every Markdown table of ``text``."""
    out, block = [], []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            block.append([c.strip() for c in line.strip().strip("|").split("|")])
        elif block:
            out.append((block[0], block[2:]))
            block = []
    return out


@pytest.mark.parametrize("d", [FULL, QUICK], ids=["full", "quick"])
def test_published_cells_hold_only_the_values_the_project_states(d):
    """Every cell under a 'published' heading is 'not stated here', except the SCOT gait's D and SCOT."""
    stated = {f"{v:g}" for v in PUBLISHED_075["scot"].values()}
    seen = set()
    tables = [t for t in _tables((d / "report.md").read_text()) if any("published" in h for h in t[0])]
    assert len(tables) >= 7
    for header, rows in tables:
        cols = [k for k, h in enumerate(header) if "published" in h]
        assert all("0.75 m/s" in header[k] for k in cols), header
        for row in rows:
            for k in cols:
                if row[k] != NOT_STATED:
                    assert row[k] in stated and row[0].startswith("scot-"), (header[k], row)
                    seen.add(row[k])
    assert seen == stated


def test_the_relaxed_preset_is_named_in_every_output():
    rj = _json(FULL, "relaxed.json")
    assert rj["preset"] == RELAXED_PRESET and rj["speed"] == 0.75 and len(rj["gaits"]) == 3
    section = (FULL / "report.md").read_text().split(f"under the relaxed preset `{RELAXED_PRESET}`")[1]
    for row in rj["gaits"]:
        assert RELAXED_PRESET in row["name"] and row["preset"] == RELAXED_PRESET
        gait = json.loads((FULL / rj["directory"] / f"{row['name']}.json").read_text())
        assert gait["name"] == row["name"] and gait["constraints"]["preset"] == RELAXED_PRESET
        assert gait["constraints"]["torque"] == 65.0
        for key in ("step_length", "step_period", "scot", "j_coup"):
            assert gait["figures"][key] == row[key], key  # the table's rows are the shipped gait files
        assert f"| {row['name']} | {RELAXED_PRESET} |" in section


def test_verdicts_follow_the_numbers():
    cj, tj, sj = _json(FULL, "compare.json"), _json(FULL, "terrain.json"), _json(FULL, "speed.json")
    v = verdicts(cj, tj, sj)
    assert v["table3"].startswith("agrees") and v["fig3"].startswith("agrees at all 8")
    flipped = copy.deepcopy(cj)
    m = next(g for g in flipped["gaits"] if g["name"].startswith("min-coupling"))
    m["step_length"] = 0.2
    assert verdicts(flipped, tj, sj)["table3"].startswith("does not agree (not a longer step")
    swapped = copy.deepcopy(tj)
    row = next(r for r in swapped["results"] if r["gait"].startswith("min-coupling") and r["sigma_cm"] == 0.12)
    row["mean_steps"] = 1e4
    assert verdicts(cj, swapped, sj)["fig3"].startswith("agrees at 7 of 8 noise levels; not at 0.12 cm")
    cheap = copy.deepcopy(sj)
    next(r for r in cheap["results"] if r["gait"].startswith("min-coupling"))["mean_scot"] = 0.0
    assert verdicts(cj, tj, cheap)["table4"].startswith("does not agree")


@pytest.fixture(scope="module")
def gaits():
    from explorer.gait import builtin_gaits, load_gait

    return {g.name: g for g in (load_gait(n) for n in builtin_gaits())}


def test_shipped_rows_match_a_recomputation(gaits):
    """Table III (closed-loop limit cycles), Table V and Fig. 5 at 0 % (100 intervals), Table IV (250 steps),
    Fig. 6 at -30 and +30 %, and one Fig. 3 row (200 terrains at 0.20 cm, by the walker directly)."""
    from explorer.analysis.floquet import floquet
    from explorer.analysis.mass import mass_study
    from explorer.analysis.roa import region_of_attraction
    from explorer.analysis.speed import speed_study
    from explorer.analysis.terrain import DEFAULT_RTOL, terrain_seeds
    from explorer.simulate import WalkOptions, limit_cycle, walk_many

    cj = {g["name"]: g for g in _json(FULL, "compare.json")["gaits"]}
    assert list(cj) == list(gaits)
    for name, g in gaits.items():
        f = floquet(g)
        for key in ("step_length", "step_period", "scot"):
            _close(f.closed_loop[key], cj[name][key], what=f"{name} {key}")
        _close(f.largest, cj[name]["floquet_max"], what=f"{name} Floquet")
        r0 = region_of_attraction(g, 0.0, intervals=100)
        for key in ("tightest_bound", "tightest_lower", "tightest_upper", "area"):
            _close(getattr(r0, key), cj[name]["roa"][0][key], what=f"{name} RoA 0 % {key}")

    sj = {r["gait"]: r for r in _json(FULL, "speed.json")["results"]}
    for r in speed_study(list(gaits.values()), sigma_cm=0.06, steps=250, seed=0).rows:
        assert r.fell == sj[r.gait]["fell"] and len(r.velocities) == sj[r.gait]["steps"]
        np.testing.assert_allclose(r.velocities, sj[r.gait]["velocities"], rtol=REL)
        _close(r.scot.mean, sj[r.gait]["mean_scot"], what=f"{r.gait} SCOT")

    name = next(n for n in gaits if n.startswith("min-coupling"))
    mj = {(r["gait"], r["hip_mass_change"]): r for r in _json(FULL, "mass.json")["results"]}
    for r in mass_study([gaits[name]], changes=[-30, 30]).rows:
        shipped = mj[(name, r.hip_mass_change)]
        assert r.fell == shipped["fell"]
        if not r.fell:
            _close(r.speed_error, shipped["speed_error"], rel=1e-7, what=f"mass {r.hip_mass_change}")

    tj = _json(FULL, "terrain.json")
    level = tj["sigmas_cm"].index(0.2)
    row = next(r for r in tj["results"] if r["gait"] == name and r["sigma_cm"] == 0.2)
    x0 = limit_cycle(gaits[name]).fixed_point
    res = walk_many(gaits[name], tj["steps"], x0s=np.array(x0)[None, :], terrain_sigma=0.002,
                    seeds=terrain_seeds(0, level, tj["trials"]),
                    options=WalkOptions(rtol=DEFAULT_RTOL, atol=DEFAULT_RTOL * 1e-2))
    steps = np.asarray(res.steps_completed, dtype=float)
    assert int(np.sum(res.fell)) == row["falls"]
    _close(float(np.mean(steps)), row["mean_steps"], what="terrain mean")
    _close(float(np.std(steps)), row["std_steps"], what="terrain std")


def test_a_failed_relaxed_solve_is_reported_and_stores_no_gait(tmp_path, monkeypatch):
    import explorer.builtin
    from explorer.analysis.published import relaxed_section
    from explorer.analysis.report import relaxed_comparison

    def fail(*args, **kwargs):
        raise RuntimeError("built-in gait scot-0.75-relaxed-torque-65 failed: Infeasible_Problem_Detected")

    monkeypatch.setattr(explorer.builtin, "generate", fail)
    rj = relaxed_comparison(tmp_path)
    assert rj["gaits"] == [] and "Infeasible_Problem_Detected" in rj["error"] and rj["preset"] == RELAXED_PRESET
    assert not (tmp_path / RELAXED_PRESET).exists()
    text = "\n".join(relaxed_section(rj))
    assert f"`{RELAXED_PRESET}` failed, so no gait is shown" in text and "| scot-" not in text
