"""Figures of the n-DOF analyses (docs/models-robustness.md): the reduced RoA boundaries and the terrain study.

``python -m explorer.analysis.model_figures DIR`` writes the page's figures (``roa.png``: the regions of the
three-link gaits at 0 and 50 % and the five-link SCOT gait; ``terrain.png``: the three-link built-in gaits' terrain
study; ``five-link-roa.png``, ``five-link-terrain.png``: the three five-link built-in gaits' regions at 40 % and
their terrain study, 10 terrains a level as in ``study compare``) from the built-in gaits, seed 0.
"""

from __future__ import annotations

import io
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .model_region import ModelRoAResult

__all__ = ["plot_model_roa", "plot_model_terrain", "save_figure", "pyplot", "main"]


def save_figure(fig: Any, path: str | Path) -> None:
    """Write the figure atomically (a temporary file, then renamed), in the format of the path's suffix."""
    import matplotlib.pyplot as plt

    p = Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, format=p.suffix.lstrip(".") or "png", dpi=110)
    plt.close(fig)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_bytes(buf.getvalue())
    tmp.replace(p)


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_model_roa(results: Sequence[ModelRoAResult], path: str | Path) -> None:
    """The lower and upper boundaries (``d_dtheta`` against ``d_theta``) of each region, one colour each."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for r in results:
        (line,) = ax.plot(r.dtheta_offsets, r.upper, label=f"{r.model} {r.gait} at {r.phase:g} %")
        ax.plot(r.dtheta_offsets, r.lower, color=line.get_color())
        ax.fill_between(r.dtheta_offsets, r.lower, r.upper, color=line.get_color(), alpha=0.12)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("d theta (rad)")
    ax.set_ylabel("d dtheta (rad/s)")
    ax.set_title("Reduced region of attraction (fast path)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    save_figure(fig, path)


def plot_model_terrain(result: dict[str, Any], path: str | Path) -> None:
    """Mean steps before failure (log axis, standard deviation as bars) per gait against the noise level."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    names = list(dict.fromkeys((r["model"], r["gait"]) for r in result["rows"]))
    for model, gait in names:
        rows = [r for r in result["rows"] if r["gait"] == gait and r["model"] == model]
        ax.errorbar([r["sigma_cm"] for r in rows], [r["mean_steps"] for r in rows],
                    yerr=[r["std_steps"] for r in rows], marker="o", capsize=3, label=f"{model} {gait}")
    ax.set_yscale("log")
    ax.set_xlabel("foothold noise sigma (cm)")
    ax.set_ylabel(f"steps before failure (of {result['steps']}; {result['trials']} terrains)")
    ax.set_title(f"Uneven terrain, seed {result['seed']}")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    save_figure(fig, path)


def main(argv: list[str] | None = None) -> int:
    from ..model_gait import builtin_model_gaits, load_model_gait
    from .model_region import model_region_of_attraction
    from .model_terrain import model_terrain_study

    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m explorer.analysis.model_figures DIR", file=sys.stderr)
        return 2
    out = Path(args[0])
    out.mkdir(parents=True, exist_ok=True)
    three = [load_model_gait(n, "three-link") for n in builtin_model_gaits("three-link")]
    res = [model_region_of_attraction(g, ph) for g in three for ph in (0.0, 50.0)]
    res.append(model_region_of_attraction(load_model_gait("scot-0.50", "five-link"), 0.0))
    plot_model_roa(res, out / "roa.png")
    ter = model_terrain_study(three, sigmas_cm=(0.25, 0.5, 1.0, 2.0), trials=20, steps=300, seed=0)
    plot_model_terrain(ter, out / "terrain.png")
    print(np.round([r["mean_steps"] for r in ter["rows"]], 1).tolist())
    five = [load_model_gait(n, "five-link") for n in builtin_model_gaits("five-link")]
    plot_model_roa([model_region_of_attraction(g, 40.0) for g in five], out / "five-link-roa.png")
    ter5 = model_terrain_study(five, sigmas_cm=(0.25, 0.5, 0.75, 1.0), trials=10, steps=300, seed=0)
    plot_model_terrain(ter5, out / "five-link-terrain.png")
    print(np.round([r["mean_steps"] for r in ter5["rows"]], 1).tolist())
    return 0


if __name__ == "__main__":
    sys.exit(main())
