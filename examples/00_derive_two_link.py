r"""Derive the two-link biped.

The whole derivation of the paper's model in a few lines: the inertia matrix $M(q)$, the
$M$-orthonormal frames $Y$ (controlled) and $Y^{\perp}$ (uncontrolled), and the coupling
coefficients. For this model $B_1 = B_2 = B_4 = 0$, so the uncontrolled velocity obeys
$\dot s = -\, s\, w\, B_3 - B_5$; the script checks it symbolically.
"""

# %%
import sympy as sp

from derivations import derive, get_model

d = derive(get_model("two-link"))  # cached on disk after the first run
q1, q2 = (c.symbol for c in d.model.coordinates)
print("coordinates:", [f"{c.symbol} ({c.description})" for c in d.model.coordinates])
print("M(q) =", d.mech.M)

# %%
# The frames: Y spans the input direction M^-1 F, Yp its M-orthogonal complement.
M, Y, Yp = d.mech.M, d.frame.Y, d.frame.Yp
gram = sp.simplify(sp.Matrix.hstack(Y, Yp).T * M * sp.Matrix.hstack(Y, Yp))
assert gram == sp.eye(2), gram
print("Yp =", sp.simplify(Yp.T), " (= [0, 1] / sqrt(M22))")
assert sp.simplify(Yp[1] - 1 / sp.sqrt(M[1, 1])) == 0

# %%
# The coupling coefficients: only B3 (and the gravity term B5) survive.
cp = d.coupling
for name in ("B1", "B2", "B4"):
    assert all(e == 0 for plane in getattr(cp, name) for row in plane for e in row), name
B3, B5 = cp.B3[0][0][0], cp.B5[0]
print("B3 =", B3)
print("B5 =", B5)
print("ds/dt = -s w B3 - B5: B3 depends only on", sorted(map(str, B3.free_symbols & {q1, q2})))
