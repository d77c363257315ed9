"""Comparison of gaits (docs/methods.md, "Comparison of gaits"): the built-in gaits side by side.

The paper compares the SCOT-optimal, coupling-maximising and coupling-minimising gaits at 0.75 m/s, the
mid-point of its speed range. Under the constraints of its Table II the model walks only from 0.25 to
about 0.52 m/s (``coupling-explorer feasibility``, :mod:`explorer.builtin`), so this compares the three
built-in gaits at the mid-point of the feasible range, **0.40 m/s**, and every output says so.

Per gait: step length and period (optimiser's and closed-loop), SCOT (optimiser's and closed-loop), the
largest Floquet multiplier, the tightest RoA bound at the six phases (fast path) with its change relative
to the SCOT gait, ``change_vs_scot = 100 (|r| - |r_scot|) / |r_scot|`` percent (positive: a wider margin
than the SCOT gait), and, when given, the terrain, speed and mass results.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..gait import Gait
from ..jsonio import json_number as num  # NaN and infinities as null
from .floquet import FloquetResult, floquet
from .mass import MassResult
from .roa import PHASES, RoAResult, region_of_attraction, roa_context
from .speed import SpeedResult
from .terrain import TerrainResult

__all__ = ["CompareResult", "compare_gaits", "SPEED_NOTE", "plot_compare", "plot_roa_overlay"]

SPEED_NOTE = ("The paper compares gaits at 0.75 m/s, the mid-point of its speed range; under its Table II the model "
              "walks only from 0.25 to about 0.52 m/s (see `coupling-explorer feasibility`), so the built-in gaits "
              "are compared at the mid-point of the feasible range, 0.40 m/s.")


def _pct(v: float, ref: float) -> float | None:
    if not (math.isfinite(v) and math.isfinite(ref)) or ref == 0:
        return None
    return 100.0 * (abs(v) - abs(ref)) / abs(ref)


@dataclass(frozen=True)
class CompareResult:
    gaits: list[Gait]
    floquet: list[FloquetResult]
    roa: list[list[RoAResult]]  # per gait, per phase
    reference: str
    terrain: TerrainResult | None
    speed: SpeedResult | None
    mass: MassResult | None

    def to_json(self) -> dict[str, Any]:
        ref = self.gaits.index(next(g for g in self.gaits if g.name == self.reference))
        out = []
        for g, f, rs in zip(self.gaits, self.floquet, self.roa):
            roa = [{"phase": r.phase, "tightest_bound": num(r.tightest_bound), "tightest_lower": num(r.tightest_lower),
                    "tightest_upper": num(r.tightest_upper), "area": r.area,
                    "change_vs_scot": _pct(r.tightest_bound, self.roa[ref][k].tightest_bound),
                    "area_change_vs_scot": _pct(r.area, self.roa[ref][k].area)} for k, r in enumerate(rs)]
            row: dict[str, Any] = {
                "name": g.name, "speed": num(f.closed_loop["speed"]),
                "step_length": num(f.closed_loop["step_length"]), "step_period": num(f.closed_loop["step_period"]),
                "scot": num(f.closed_loop["scot"]), "scot_optimiser": g.figures["scot"],
                "step_length_optimiser": g.figures["step_length"], "step_period_optimiser": g.figures["step_period"],
                "j_coup": g.figures["j_coup"], "floquet_max": num(f.largest),
                "multipliers": [abs(complex(z)) for z in f.multipliers], "roa": roa}
            if self.terrain is not None:
                row["terrain"] = [r.to_json() for r in self.terrain.rows if r.gait == g.name]
            if self.speed is not None:
                row["speed_regulation"] = [r.to_json(records=False) for r in self.speed.rows if r.gait == g.name]
            if self.mass is not None:
                row["mass"] = [r.to_json() for r in self.mass.rows if r.gait == g.name]
            out.append(row)
        return {"gaits": out, "reference": self.reference, "note": SPEED_NOTE,
                "scot_note": "scot is the closed-loop value (simulated under the HZD controller); scot_optimiser is "
                             "the collocation value", "roa_method": "fast"}


def compare_gaits(gaits: Sequence[Gait], *, intervals: int = 100, terrain: TerrainResult | None = None,
                  speed: SpeedResult | None = None, mass: MassResult | None = None,
                  progress: bool = False) -> CompareResult:
    """Floquet and RoA (six phases, fast path) of every gait, with the given study results attached.
    The reference is the first gait whose name starts with ``scot`` (else the first gait)."""
    if not gaits:
        raise ValueError("no gaits to compare")
    ref = next((g.name for g in gaits if g.name.startswith("scot")), gaits[0].name)
    fl, roas = [], []
    for g in gaits:
        f = floquet(g)
        fl.append(f)
        if not f.ok:
            raise ValueError(f"gait {g.name}: {f.message}")
        ctx = roa_context(g)
        if progress:
            print(f"RoA of {g.name} at {len(PHASES)} phases", file=sys.stderr)
        roas.append([region_of_attraction(g, ph, intervals=intervals, context=ctx) for ph in PHASES])
    return CompareResult(list(gaits), fl, roas, ref, terrain, speed, mass)


def plot_compare(result: CompareResult, path: str) -> None:
    """Tightest RoA bound (lower and upper) per phase, one line per gait."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..files import save_figure

    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for g, rs in zip(result.gaits, result.roa):
        ph = [r.phase for r in rs]
        line, = ax.plot(ph, [r.tightest_lower for r in rs], "o-", label=f"{g.name} lower")
        ax.plot(ph, [r.tightest_upper for r in rs], "s--", color=line.get_color(), label=f"{g.name} upper")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("phase of the step (%)")
    ax.set_ylabel("tightest RoA bound ddq2_off (rad/s)")
    ax.set_title("RoA margins of the built-in gaits (0.40 m/s, not 0.75: see the note)", fontsize=9)
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def plot_roa_overlay(results: Sequence[RoAResult], path: str) -> None:
    """The regions of attraction of several gaits at one phase on one axis (the paper's RoA contour at q2+ when
    the phase is 0 %): each gait's lower and upper boundary against ``dq2_off``, the region between them shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..files import save_figure

    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for r in results:
        line, = ax.plot(r.dq2_offsets, r.lower, lw=1.3, label=f"{r.gait}: tightest {r.tightest_bound:+.4f} rad/s")
        ax.plot(r.dq2_offsets, r.upper, lw=1.3, color=line.get_color())
        ax.fill_between(r.dq2_offsets, r.lower, r.upper, color=line.get_color(), alpha=0.12)
        if not np.any(np.isfinite(r.lower)):
            line.set_label(f"{r.gait}: empty (the nominal start does not converge)")
    ax.axhline(0, color="k", lw=0.5)
    ax.axvline(0, color="k", lw=0.5)
    phases = sorted({r.phase for r in results})
    ax.xaxis.set_major_locator(plt.MaxNLocator(5))
    ax.set_xlabel("dq2_off (rad)")
    ax.set_ylabel("ddq2_off (rad/s)")
    ax.set_title(f"Region of attraction at phase {', '.join(f'{p:g}' for p in phases)} % "
                 f"({results[0].method if results else ''} method)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
