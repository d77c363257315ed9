"""Across gaits: does a gait's coupling predict its robustness? Rank and linear correlations, heat maps, scatters.

Input: the per-gait figure rows of :mod:`explorer.analysis.gait_figures` (one dict per gait, with its
``objective``). For every coupling figure x robustness figure pair, over the gaits of each objective and over
all of them pooled: Spearman's and Pearson's coefficients with their two-sided p-values
(:func:`scipy.stats.spearmanr`, :func:`scipy.stats.pearsonr`), over the gaits where both figures are finite.
Also the per-gait ``rho`` summaries (mean, minimum, share significant at p < 0.01) for the main setting and
each variant (``K = 20``, other RoA half-widths), magnitude and signed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy.stats import pearsonr, spearmanr

from .correlation import SIGNIFICANCE
from .gait_figures import COUPLING_FIGURES, ROBUSTNESS_FIGURES

__all__ = ["across_table", "rho_summary", "plot_rho_maps", "plot_scatter", "rho_variants", "POOLED"]

POOLED = "all"
Row = Mapping[str, Any]


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def across_table(rows: Sequence[Row]) -> list[dict[str, Any]]:
    """One entry per (gait set, coupling figure, robustness figure): ``n``, Pearson and Spearman with p."""
    sets = sorted({str(r["objective"]) for r in rows})
    out = []
    for name in [*sets, POOLED] if len(sets) > 1 else sets:
        sub = [r for r in rows if name == POOLED or r["objective"] == name]
        for x in COUPLING_FIGURES:
            for y in ROBUSTNESS_FIGURES:
                pts = [(float(r[x]), float(r[y])) for r in sub if _finite(r.get(x)) and _finite(r.get(y))]
                e: dict[str, Any] = {"gaits": name, "coupling": x, "robustness": y, "n": len(pts),
                                     "pearson": None, "pearson_p": None, "spearman": None, "spearman_p": None}
                if len(pts) >= 3:
                    a, b = np.array(pts).T
                    if np.std(a) > 0 and np.std(b) > 0:
                        pr, sr = pearsonr(a, b), spearmanr(a, b)
                        e.update(pearson=float(pr.statistic), pearson_p=float(pr.pvalue),
                                 spearman=float(sr.statistic), spearman_p=float(sr.pvalue))
                out.append(e)
    return out


def rho_variants(row: Row) -> list[str]:
    """The names of the per-gait rho columns in a row: ``rho`` and its variants (``rho_k20``, ``rho_r0.005``...)."""
    return ["rho", *sorted(k for k in row if k.startswith("rho_") and not k.startswith("rho_signed"))]


def rho_summary(rows: Sequence[Row]) -> list[dict[str, Any]]:
    """Per objective and rho column (magnitude and signed): gaits, mean, minimum, maximum, share with
    ``p < 0.01``, and the share of gaits whose sign differs from the main setting's."""
    out = []
    names = rho_variants(rows[0]) if rows else []
    for obj in sorted({str(r["objective"]) for r in rows}):
        sub = [r for r in rows if r["objective"] == obj]
        for col in names:
            for signed in (False, True):
                c = col.replace("rho", "rho_signed", 1) if signed else col
                pc = c.replace("rho", "p", 1)
                main = "rho_signed" if signed else "rho"
                vals: list[tuple[float, Any, Any]] = [(float(r[c]), r.get(pc), r.get(main)) for r in sub
                                                      if _finite(r.get(c))]
                v = np.array([a for a, _, _ in vals])
                sig = len([p for _a, p, _m in vals if _finite(p) and p < SIGNIFICANCE])
                flips = len([a for a, _p, m in vals if _finite(m) and np.sign(a) != np.sign(m)])
                out.append({"objective": obj, "rho": c, "signed": signed, "gaits": len(vals),
                            "mean": float(np.mean(v)) if len(v) else None,
                            "min": float(np.min(v)) if len(v) else None,
                            "max": float(np.max(v)) if len(v) else None,
                            "significant": sig, "share_significant": sig / len(vals) if vals else None,
                            "sign_differs_from_main": flips})
    return out


def plot_rho_maps(rows: Sequence[Row], path: str, *, dv: float = 0.005, dD: float = 0.01) -> None:
    """Fig. 2's equivalent: per objective, ``rho`` (|r|) and ``rho_signed`` over (speed, step length)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..files import save_figure

    objs = sorted({str(r["objective"]) for r in rows}) or ["(none)"]
    fig, axes = plt.subplots(len(objs), 2, figsize=(10, 3.8 * len(objs)), squeeze=False)
    for i, obj in enumerate(objs):
        sub = [r for r in rows if r["objective"] == obj]
        for k, col in enumerate(("rho", "rho_signed")):
            ax = axes[i, k]
            pts = [r for r in sub if _finite(r.get(col))]
            if not pts:
                ax.text(0.5, 0.5, "no gait with a finite rho", transform=ax.transAxes, ha="center")
                continue
            v = np.array([r["speed"] for r in pts])
            D = np.array([r["step_length"] for r in pts])
            iv, iD = np.rint(v / dv).astype(int), np.rint(D / dD).astype(int)
            img = np.full((iD.max() - iD.min() + 1, iv.max() - iv.min() + 1), np.nan)
            img[iD - iD.min(), iv - iv.min()] = [r[col] for r in pts]
            ext = ((iv.min() - 0.5) * dv, (iv.max() + 0.5) * dv, (iD.min() - 0.5) * dD, (iD.max() + 0.5) * dD)
            im = ax.imshow(img, origin="lower", extent=ext, aspect="auto", cmap="coolwarm", vmin=-1, vmax=1,
                           interpolation="nearest")
            fig.colorbar(im, ax=ax, label=col)
            vals = np.array([r[col] for r in pts])
            pc = col.replace("rho", "p", 1)
            sig = sum(1 for r in pts if _finite(r.get(pc)) and r[pc] < SIGNIFICANCE)
            ax.set_title(f"{obj}: {col} (c, {'|r|' if col == 'rho' else 'r signed'}), {len(pts)} gaits\n"
                         f"mean {np.mean(vals):+.3f}, min {np.min(vals):+.3f}, p < 0.01: {sig} "
                         f"({100 * sig / len(pts):.0f} %)", fontsize=9)
            ax.set_xlabel("speed (m/s)")
            ax.set_ylabel("step length (m)")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def plot_scatter(rows: Sequence[Row], marked: Sequence[Row], path: str,
                 robustness: Sequence[str] = ("terrain_mean_steps", "area_mean", "margin_min")) -> None:
    """Coupling figures (rows of panels) against robustness figures (columns), one colour per objective;
    ``marked`` gaits (the built-in ones) drawn as labelled stars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..files import save_figure

    objs = sorted({str(r["objective"]) for r in rows})
    fig, axes = plt.subplots(len(COUPLING_FIGURES), len(robustness),
                             figsize=(4.0 * len(robustness), 3.2 * len(COUPLING_FIGURES)), squeeze=False)
    for i, x in enumerate(COUPLING_FIGURES):
        for k, y in enumerate(robustness):
            ax = axes[i, k]
            for n, obj in enumerate(objs):
                pts = [(r[x], r[y]) for r in rows if r["objective"] == obj and _finite(r.get(x)) and _finite(r.get(y))]
                if pts:
                    a, b = np.array(pts).T
                    ax.scatter(a, b, s=6, alpha=0.5, color=f"C{n}", label=obj)
            for r in marked:
                if _finite(r.get(x)) and _finite(r.get(y)):
                    ax.plot(r[x], r[y], "k*", ms=10)
                    ax.annotate(str(r["gait"]), (r[x], r[y]), fontsize=6, xytext=(3, 3), textcoords="offset points")
            ax.set_xlabel(x)
            ax.set_ylabel(y)
            if i == 0 and k == 0 and objs:
                ax.legend(fontsize=7)
    fig.suptitle("Across gaits: coupling figures against robustness figures (stars: built-in gaits)", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
