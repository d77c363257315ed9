r"""Optimise a gait.

Direct collocation (30 elements, Radau IIA degree 3, CasADi + IPOPT) of one step of the two-link
biped at 0.50 m/s with a 0.40 m step, minimising the specific cost of transport under the
constraints of Table II. The solution is re-checked in NumPy (every named constraint) and saved
as a gait file with the fitted HZD virtual constraint. Asking for 0.75 m/s instead returns an
infeasible result, not a gait: see the feasibility page.
"""

# %%
import os
from pathlib import Path

from explorer.gait import save_gait
from explorer.optimize import optimize_gait

res = optimize_gait(speed=0.50, step_length=0.40, objective="scot")
print(res.status, "-", res.message)
assert res.success and res.gait is not None
print(f"T = {res.step_period:.3f} s, D = {res.step_length:.3f} m, SCOT = {res.scot:.4f}, "
      f"J_coup = {res.j_coup:.4f}, {res.iterations} IPOPT iterations in {res.solve_time_s:.2f} s")
print("binding constraints:", ", ".join(res.active) or "none")
print(f"max collocation defect {res.max_defect:.1e}; Bezier fit error {res.gait.fit_error:.1e} rad")

# %%
out = Path(os.environ.get("COUPLING_EXAMPLES_OUT", "example-output"))
out.mkdir(parents=True, exist_ok=True)
save_gait(res.gait, out / "scot-0.50-0.40.json")
print("wrote", out / "scot-0.50-0.40.json", "(walk it: coupling-explorer simulate --gait FILE --steps 20)")
