r"""Walking on rough terrain.

Before each step the height of the next foothold changes by a draw from $N(0, \sigma)$. Many
seeded terrains walk in one compiled, parallel loop (`walk_many`); the same seeds give the same
terrains for every gait, so the three built-in gaits are compared on identical ground. This is a
small version of the terrain study (there: 200 terrains of 5,000 steps per level, $\sigma$ from 0.06 to
0.20 cm).
"""

# %%
import numpy as np

from explorer.gait import load_gait
from explorer.simulate import walk_many

seeds = list(range(16))
steps = 100
for sigma_cm in (0.1, 0.2):
    for name in ("scot-0.40", "max-coupling-0.40", "min-coupling-0.40"):
        res = walk_many(load_gait(name), steps, terrain_sigma=sigma_cm / 100, seeds=seeds)
        n = res.steps_completed
        print(f"sigma {sigma_cm:.1f} cm  {name:18s} steps before failure {np.mean(n):6.1f} +- {np.std(n):5.1f}"
              f"  ({int(np.sum(~res.fell))} of {len(seeds)} walked all {steps})")
