r"""The coupling along one step.

Walk one step of the built-in SCOT-optimal gait (0.40 m/s) and follow the coupling
$c(t) = s(t)\, w(t)\, B_3(q(t))$ along it, evaluated with the generated NumPy code of the model.
Its integral over the step is $J_{\text{coup}}$, which the simulator also integrates inside the
compiled step; the two agree. A figure of $s$, $w$, $B_3$ and $c$ is written to
`example-output/01_coupling.png` (or `$COUPLING_EXAMPLES_OUT`).
"""

# %%
import os
from pathlib import Path

import numpy as np
from scipy.integrate import trapezoid

from explorer.gait import load_gait
from explorer.simulate import walk

gait = load_gait("scot-0.40")
run = walk(gait, 1, dense=True, samples_per_step=400)
tr = run.trajectory
print(f"one step: {run.steps[0].duration:.3f} s, {run.steps[0].length:.3f} m, J_coup = {run.steps[0].j_coup:.5f}")

# %%
# s, w and B3 at every sample, from the model's generated code.
model = gait.numeric_model
p = gait.p
t = np.asarray(tr.t)
s = np.empty(len(t))
w = np.empty(len(t))
B3 = np.empty(len(t))
for k, (q, dq) in enumerate(zip(tr.q, tr.dq, strict=True)):
    wk, sk = model.module.velocities(q, dq, p)
    w[k], s[k] = wk[0], sk[0]
    B3[k] = model.module.coupling_coefficients(q, p)[2][0, 0, 0]
c = s * w * B3
assert np.allclose(c, tr.coupling, rtol=1e-9, atol=1e-12)  # the simulator's own samples of s w B3
J = trapezoid(c, t)
print(f"J_coup from the samples: {J:.5f} (integrated in the compiled step: {run.steps[0].j_coup:.5f})")
assert abs(J - run.steps[0].j_coup) < 1e-4

# %%
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

out = Path(os.environ.get("COUPLING_EXAMPLES_OUT", "example-output"))
out.mkdir(parents=True, exist_ok=True)
fig, axes = plt.subplots(4, 1, sharex=True, figsize=(6, 6))
for ax, y, label in zip(axes, (s, w, B3, c), ("$s$", "$w$", "$B_3$", "$c = s w B_3$"), strict=True):
    ax.plot(t, y)
    ax.set_ylabel(label)
axes[-1].set_xlabel("t (s)")
fig.tight_layout()
fig.savefig(out / "01_coupling.png")
print("wrote", out / "01_coupling.png")
