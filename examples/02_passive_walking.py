r"""Passive walking down a slope.

With no torque at all, the two-link biped walks down a shallow slope: McGeer's passive limit cycle.
Newton's method on the post-impact Poincare map finds the fixed point; the eigenvalues of its
Jacobian (the Floquet multipliers) say whether it is stable. With Goswami's compass-gait
parameters ($m = 5$ kg, $I = 0$) at 3 degrees this reproduces the published fixed point. One
multiplier is near zero: perturbing a configuration moves the state off the section.
"""

# %%
import numpy as np

from explorer.passive import passive_limit_cycle

slope = 0.0524  # rad, about 3 degrees
cycle = passive_limit_cycle(slope, params={"m": 5.0, "I": 0.0})
print(cycle.message)
assert cycle.ok

# %%
q1, q2, dq1, dq2 = cycle.fixed_point
print(f"post-impact fixed point: q1 = {q1:.4f}, q2 = {q2:.4f} rad, dq1 = {dq1:.4f}, dq2 = {dq2:.4f} rad/s")
print(f"step length {cycle.step_length:.4f} m along the slope, period {cycle.step_period:.4f} s, "
      f"speed {cycle.step_length / cycle.step_period:.3f} m/s")
print("|Floquet multipliers|:", np.round(np.abs(cycle.floquet_multipliers), 4))
