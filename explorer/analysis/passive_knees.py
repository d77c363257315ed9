"""Passive knees: the coupling coefficients ``B2`` and ``B4`` of ``five-link-passive-knees`` (hips actuated, knees
and stance shin free: n = 5, m = 2, three uncontrolled directions) along the configuration trajectory of the
five-link SCOT built-in gait (same coordinates ``q``; the gait was optimised for the fully actuated five-link
model, it is not walked here).

In the uncontrolled velocity's equation (docs/methods.md),
``ds_b/dt = -w_a w_p B1[a,p,b] - w_a s_r B2[a,r,b] - s_r w_p B3[r,p,b] - s_r s_k B4[r,k,b] - B5[b]``,
``B2`` and ``B4`` couple the uncontrolled directions among themselves: how the M-orthonormal complement ``Yp``
turns as the robot moves along a controlled direction (``B2``) or an uncontrolled one (``B4``). Since ``Yp`` is
orthonormal both are antisymmetric in ``(r, b)`` (``B2``) and ``(k, b)`` (``B4``), so with one uncontrolled
direction (n - m = 1: the five-link with actuated knees, the three-link, the two-link) they vanish identically;
with passive knees they do not, and the uncontrolled velocities exchange energy among themselves.

Regenerate the figure: ``python -m explorer.analysis.passive_knees docs/passive-knees.png``.
"""

from __future__ import annotations

import argparse
import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..model import load_model

__all__ = ["PassiveKneeCoupling", "passive_knee_coupling", "plot", "main", "PASSIVE", "ACTIVE", "GAIT"]

Array = NDArray[np.float64]

PASSIVE, ACTIVE = "five-link-passive-knees", "five-link"
GAIT = "scot-0.50"  # the five-link SCOT built-in gait


@dataclass(frozen=True)
class PassiveKneeCoupling:
    """Per node ``t`` of the gait: ``B2`` (K, m, n-m, n-m) and ``B4`` (K, n-m, n-m, n-m) of the passive-knee model,
    the same of the actuated-knee model (``B2_active``, ``B4_active``, which vanish), and the passive-knee model's
    terms of ``ds_b/dt`` they make with the gait's velocities, ``-w_a s_r B2`` and ``-s_r s_k B4`` (K, n-m)."""

    gait: str
    t: Array
    B2: Array
    B4: Array
    B2_active: Array
    B4_active: Array
    term2: Array
    term4: Array


def passive_knee_coupling(gait_name: str = GAIT) -> PassiveKneeCoupling:
    """Evaluate ``B2`` and ``B4`` of both five-link models (generated ``coupling_coefficients``) at the built-in
    five-link gait's nodes ``q``, and the passive-knee terms with its ``dq`` (generated ``velocities``)."""
    from ..model_gait import load_model_gait

    gait = load_model_gait(gait_name, ACTIVE)
    passive, active = load_model(PASSIVE), load_model(ACTIVE)
    pp, pa = passive.parameters(dict(gait.parameters)), active.parameters(dict(gait.parameters))
    B2: list[Array] = []
    B4: list[Array] = []
    B2a: list[Array] = []
    B4a: list[Array] = []
    t2: list[Array] = []
    t4: list[Array] = []
    for q, dq in zip(gait.q, gait.dq):
        _, b2, _, b4, _ = passive.module.coupling_coefficients(q, pp)
        _, b2a, _, b4a, _ = active.module.coupling_coefficients(q, pa)
        w, s = passive.module.velocities(q, dq, pp)
        for acc, v in ((B2, b2), (B4, b4), (B2a, b2a), (B4a, b4a)):
            acc.append(v)
        t2.append(-np.einsum("a,r,arb->b", w, s, b2))
        t4.append(-np.einsum("r,k,rkb->b", s, s, b4))
    arr = [np.asarray(x, dtype=float) for x in (B2, B4, B2a, B4a, t2, t4)]
    return PassiveKneeCoupling(gait.name, np.asarray(gait.t, dtype=float), *arr)


def plot(result: PassiveKneeCoupling, path: str | Path) -> Path:
    """The figure: B2's and B4's independent entries (upper triangle in the antisymmetric pair) along the gait,
    the actuated-knee model's (zero) dashed, and the terms of ds_b/dt; written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..files import save_figure

    passive = load_model(PASSIVE).module
    free = [c for c, a in zip(passive.COORDINATES, passive.ACTUATED) if not a]
    t = result.t
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 8.5), sharex=True)
    nr = result.B2.shape[2]
    for a, r, b in itertools.product(range(result.B2.shape[1]), range(nr), range(nr)):
        if r < b:
            axes[0].plot(t, result.B2[:, a, r, b], label=f"B2[{a + 1},{r + 1},{b + 1}]")
    axes[0].plot(t, np.abs(result.B2_active).reshape(len(t), -1).max(axis=1), "k--", label="five-link max |B2| (0)")
    for r, k, b in itertools.product(range(nr), range(nr), range(nr)):
        if k < b:
            axes[1].plot(t, result.B4[:, r, k, b], label=f"B4[{r + 1},{k + 1},{b + 1}]")
    axes[1].plot(t, np.abs(result.B4_active).reshape(len(t), -1).max(axis=1), "k--", label="five-link max |B4| (0)")
    for b in range(nr):
        axes[2].plot(t, result.term2[:, b], label=f"-w s B2 on s{b + 1}")
        axes[2].plot(t, result.term4[:, b], ":", label=f"-s s B4 on s{b + 1}")
    axes[0].set_ylabel("B2 (1/(√kg·m))")
    axes[1].set_ylabel("B4 (1/(√kg·m))")
    axes[2].set_ylabel("terms of ds/dt (√kg·m/s²)")
    axes[2].set_xlabel("t (s) along the five-link SCOT gait " + result.gait)
    axes[0].set_title(f"{PASSIVE} ({', '.join(free)} free): B2, B4 along the gait")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=3, loc="upper right")
    fig.tight_layout()
    out = Path(path)
    save_figure(fig, out)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m explorer.analysis.passive_knees", description=__doc__.splitlines()[0])
    ap.add_argument("output", nargs="?", default="docs/passive-knees.png", help="the PNG to write")
    ap.add_argument("--gait", default=GAIT, help="a five-link built-in gait (default %(default)s)")
    args = ap.parse_args(argv)
    result = passive_knee_coupling(args.gait)
    out = plot(result, args.output)
    print(f"wrote {out}: max |B2| {np.abs(result.B2).max():.3g}, max |B4| {np.abs(result.B4).max():.3g} "
          f"(five-link: {np.abs(result.B2_active).max():.1g}, {np.abs(result.B4_active).max():.1g})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
