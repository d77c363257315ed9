"""The correlation study: rho recomputed independently for two gaits, the across-gait table against a plain
formula, the command's outputs, and the shipped tables against what their command regenerates."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.special import betainc

from explorer.analysis import roa
from explorer.analysis.across import across_table
from explorer.analysis.correlation import gait_correlation
from explorer.analysis.gait_figures import FigureSettings, gait_figures
from explorer.gait import builtin_gaits, load_gait
from explorer.simulate import walk
from explorer.study.correlation import read_csv_rows

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ROOT / "docs" / "correlation"
DATA = Path(__file__).resolve().parent / "data" / "correlation"


def _numpy_pearson(x, y):
    """Pearson's r by the textbook sums and its two-sided p-value from the t distribution (incomplete beta)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    dx, dy = x - x.mean(), y - y.mean()
    r = float(np.sum(dx * dy) / math.sqrt(np.sum(dx * dx) * np.sum(dy * dy)))
    df = len(x) - 2
    t2 = r * r * df / (1.0 - r * r)
    return r, float(betainc(df / 2.0, 0.5, df / (df + t2)))


@pytest.mark.parametrize("name", builtin_gaits()[:2])
def test_rho_recomputed_independently(name):
    """c(t_k) from s, w and B3 of a separate walk; each tightest bound by the Python search around the
    step-by-step zero-dynamics oracle (not the compiled search and its thresholds); rho and p by the plain
    formula."""
    g = load_gait(name)
    res = gait_correlation(g, instants=9, intervals=4)
    ctx = roa.roa_context(g)
    w = walk(g, 1, x0=ctx.cycle.fixed_point, dense=True, samples_per_step=2001)
    tr = w.trajectory
    c = np.interp(res.phases, tr.t / tr.t[-1] * 100, tr.s * tr.w * tr.B3)
    np.testing.assert_allclose(res.coupling, c, rtol=1e-9, atol=1e-12)
    bounds = []
    for ph in res.phases:
        q2n, dq2n = ctx.nominal(float(ph))
        off = np.linspace(-0.01, 0.01, 5)
        dq2c = np.full(5, dq2n)
        lo, hi, capped, n = roa._search(roa._stepwise_oracle(ctx, q2n + off, dq2c), 5, -dq2c)
        bounds.append(roa.RoAResult(name, float(ph), "fast", off, lo, hi, capped, q2n, dq2n, n, 0.0).tightest_bound)
    np.testing.assert_array_equal(res.bound, np.array(bounds))
    ok = np.isfinite(res.bound)
    r, p = _numpy_pearson(c[ok], np.abs(res.bound[ok]))
    rs, ps = _numpy_pearson(c[ok], res.bound[ok])
    assert res.rho == pytest.approx(r, abs=1e-12) and res.p_value == pytest.approx(p, rel=1e-6)
    assert res.rho_signed == pytest.approx(rs, abs=1e-12) and res.p_signed == pytest.approx(ps, rel=1e-6)


def test_across_table_against_plain_rank_and_linear_formulas():
    rng = np.random.default_rng(5)
    rows = [{"objective": "a" if i % 2 else "b", "j_coup": float(x), "c_mean": float(x + rng.normal()),
             "c_min": float(-x), "terrain_mean_steps": float(2 * x + rng.normal()), "area_mean": float(rng.normal())}
            for i, x in enumerate(rng.normal(size=40))]
    table = {(e["gaits"], e["coupling"], e["robustness"]): e for e in across_table(rows)}
    e = table[("all", "j_coup", "terrain_mean_steps")]
    x = np.array([r["j_coup"] for r in rows])
    y = np.array([r["terrain_mean_steps"] for r in rows])
    assert e["n"] == 40 and e["pearson"] == pytest.approx(_numpy_pearson(x, y)[0], abs=1e-12)
    rank = lambda v: np.argsort(np.argsort(v)).astype(float)  # noqa: E731 (no ties in continuous draws)
    assert e["spearman"] == pytest.approx(_numpy_pearson(rank(x), rank(y))[0], abs=1e-12)
    assert table[("a", "c_min", "terrain_mean_steps")]["n"] == 20
    assert table[("all", "c_min", "margin_min")]["n"] == 0 and table[("all", "c_min", "margin_min")]["pearson"] is None


def _shipped_settings():
    import json

    return FigureSettings.from_json(json.loads((SHIPPED / "summary.json").read_text())["settings"])


@pytest.mark.skipif(not (SHIPPED / "gaits.csv").is_file(), reason="no shipped correlation table")
def test_shipped_table_rows_match_their_regeneration():
    """Two gaits of the shipped grid study (their gait files are kept beside the test) measured again with the
    shipped settings give the shipped rows: the same terrain steps, and every other figure to 1e-6 relative. (The
    walker integrates at rtol 1e-8 and its integrals ride along without error control, so a change of its step-size
    rule moves the closed-loop figures by about 1e-8 relative and the p-values by 2e-7: measured when the step control
    changed; the region figures moved by 2e-9. Bit-identical agreement would pin the step sequence, not the physics.)"""
    from explorer.gait import parse_gait_text

    rows = {(r["objective"], int(r["iv"]), int(r["iD"])): r for r in read_csv_rows(SHIPPED / "gaits.csv")}
    files = sorted(DATA.glob("*.json"))
    assert len(files) == 2, files
    settings = _shipped_settings()
    for f in files:
        obj, iv, iD = f.stem.split("_")
        row = rows[(obj, int(iv), int(iD))]
        new = gait_figures(parse_gait_text(f.read_text()), settings)
        for k, v in new.items():
            if k in ("seconds", "gait") or v is None:
                continue
            assert row[k] == pytest.approx(v, rel=1e-6, abs=1e-12), k


def test_correlation_command_writes_every_table_and_figure(tmp_path, capsys):
    """A two-point store solved here, tiny settings: the command writes the tables, figures and summary."""
    from explorer.cli import main

    store = tmp_path / "g.sqlite"
    assert main(["study", "grid", "--objective", "scot", "--speed-range", "0.4:0.4", "--length-range", "0.4:0.41",
                 "--store", str(store), "--workers", "1", "--quiet", "--no-speed-screen"]) == 0
    out = tmp_path / "out"
    assert main(["study", "correlation", "--store", str(store), "--instants", "5", "--coarse-instants", "3",
                 "--intervals", "2", "--ranges", "0.02", "--terrains", "2", "--steps", "20", "--workers", "1",
                 "--out", str(out)]) == 0
    rows = read_csv_rows(out / "gaits.csv")
    assert len(rows) == 2 and {"rho", "rho_signed", "rho_k3", "rho_r0.02", "area_0", "terrain_mean_steps"} <= set(rows[0])
    assert len(read_csv_rows(out / "builtin.csv")) == len(builtin_gaits())
    for name in ("across.csv", "summary.json", "rho.png", "across.png"):
        assert (out / name).stat().st_size > 0, name
    assert "rho mean" in capsys.readouterr().out
    assert main(["study", "correlation", "--store", str(store), "--objective", "torque2"]) == 2
