r"""Closed-loop walking under HZD control.

The optimiser's trajectory is a single open-loop step; the HZD controller makes it a stable
limit cycle. Walk the built-in SCOT-optimal gait for 30 steps, find the closed-loop fixed point
by Newton's method on the Poincare map (it differs slightly from the optimiser's), and compare
the closed-loop SCOT with the optimiser's. Then walk with a plant whose hip mass is 20 % heavier
than the controller believes: the gait still walks, at a different speed.
"""

# %%
import numpy as np

from explorer.gait import load_gait
from explorer.simulate import WalkOptions, limit_cycle, walk

gait = load_gait("scot-0.40")
run = walk(gait, 30)
print(f"{run.steps_completed} steps, fell: {run.fell}; mean speed {run.mean_step_velocity:.4f} m/s")
print(f"SCOT: optimiser {gait.figures['scot']:.4f}, closed loop {run.mean_scot:.4f}")

# %%
lc = limit_cycle(gait)
print(lc.message)
print("fixed point", np.round(lc.fixed_point, 5), f"(max |x* - x+_opt| = {lc.distance_to_optimised:.1e})")
print("|Floquet multipliers|:", np.round(np.abs(lc.multipliers), 4))
assert lc.ok and np.max(np.abs(lc.multipliers)) < 1.0

# %%
mH = gait.parameters.get("mH", 10.0)
heavy = walk(gait, 60, options=WalkOptions(plant={"mH": 1.2 * mH}))
tail = heavy.steps[-10:]
print(f"hip mass +20 %: fell {heavy.fell}, steady speed {np.mean([s.velocity for s in tail]):.4f} m/s "
      f"(nominal {run.mean_step_velocity:.4f})")
