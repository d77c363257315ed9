r"""Stability and the region of attraction.

Floquet multipliers of the three built-in gaits (docs/methods.md#stability: each post-impact coordinate perturbed
by $-0.001$, one step simulated, finite-difference Jacobian), then the reduced region of
attraction just after impact (`explorer.analysis.roa.region_of_attraction`, the hybrid zero
dynamics' fast path, three offsets of $q_2$, boundaries to $10^{-4}$ rad/s): how much the post-impact
$\dot q_2$ may be slowed (lower bound) or sped up (upper bound) before the walk fails to return to
the limit cycle. The full analyses, with the
fine grids of the paper, are the `reproduce` command's.
"""

# %%
import numpy as np

from explorer.analysis.roa import region_of_attraction
from explorer.gait import load_gait
from explorer.simulate import limit_cycle

for name in ("scot-0.40", "max-coupling-0.40", "min-coupling-0.40"):
    gait = load_gait(name)
    lc = limit_cycle(gait)
    mult = np.abs(lc.multipliers)
    print(f"{name:18s} |lambda| = {np.round(mult, 4)}  {'stable' if mult.max() < 1 else 'UNSTABLE'};"
          f" J_coup of the gait {gait.figures.get('j_coup', float('nan')):+.4f}")

# %%
for name in ("scot-0.40", "max-coupling-0.40", "min-coupling-0.40"):
    r = region_of_attraction(load_gait(name), 0.0, intervals=2)
    print(f"{name:18s} phase 0 %: tightest lower {r.tightest_lower:+.3f}, upper {r.tightest_upper:+.3f} rad/s")
