r"""Export the dynamics as C and call them.

Export the two-link biped's generated C (`derivations.codegen.export_files`), compile it with a
small C program that prints $M$, $B_3$ and $\dot s$ at one state, and compare with the NumPy
export. Needs `gcc` (or `$CC`); without one it says so and stops.
"""

# %%
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from derivations import derive, get_model
from derivations.codegen import export_files
from explorer import load_model

files = export_files(derive(get_model("two-link")), "c")
print("exported:", ", ".join(files))

MAIN = r"""
#include <stdio.h>
#include "two_link.h"
int main(void) {
    double p[TWO_LINK_NP] = {1.0, 0.5, 3.0, 10.0, 0.02, 9.81, 0.0};  /* L, Lc, m, mH, I, g, gamma */
    double q[2] = {0.4, 0.2}, dq[2] = {-1.0, 1.0}, u[1] = {0.0};
    double M[4], B1[1], B2[1], B3[1], B4[1], B5[1], c[1], ds[1], dw[1];
    two_link_mass_matrix(q, p, M);
    two_link_coupling_coefficients(q, p, B1, B2, B3, B4, B5);
    two_link_rates(q, dq, u, p, c, ds, dw);
    printf("%.17g %.17g %.17g %.17g %.17g %.17g\n", M[0], M[1], M[3], B3[0], c[0], ds[0]);
    return 0;
}
"""

# %%
cc = os.environ.get("CC", "gcc")
if shutil.which(cc) is None:
    print(f"no C compiler ({cc}) found: install gcc to run the compiled part")
else:
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        for name, text in files.items():
            (d / name).write_text(text)
        (d / "main.c").write_text(MAIN)
        subprocess.run([cc, "-O2", "-std=c99", "-o", str(d / "demo"), str(d / "main.c"), str(d / "two_link.c"), "-lm"],
                       check=True)
        out = np.array(subprocess.run([str(d / "demo")], check=True, capture_output=True, text=True).stdout.split(),
                       dtype=float)
    ev = load_model("two-link").evaluate([0.4, 0.2], [-1.0, 1.0])
    ref = np.array([ev["M"][0][0], ev["M"][0][1], ev["M"][1][1], ev["B3"][0][0][0], ev["coupling"][0], ev["ds_dt"][0]])
    print("C:    ", out)
    print("NumPy:", ref)
    assert np.allclose(out, ref, rtol=1e-12, atol=1e-12)
    print("C and NumPy agree to 1e-12")
