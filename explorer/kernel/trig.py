"""``sin`` and ``cos`` together, inlined: fdlibm's kernel polynomials on ``[-pi/4, pi/4]``."""

from __future__ import annotations

import numpy as np

from .jit import inline

__all__ = ["sincos"]

# fdlibm's __kernel_sin / __kernel_cos minimax coefficients on [-pi/4, pi/4] (Sun Microsystems, freely
# redistributable): errors below one ulp there
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04


_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10


_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05


_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@inline
def sincos(x: float) -> tuple[float, float]:
    """``(sin x, cos x)``: for ``|x| <= pi/4`` (the angles of a walking step, but for ``q1`` near the end of steps
    longer than about ``0.77 L``) fdlibm's kernel polynomials, evaluated by Estrin's scheme and inlined (a dependent
    chain of the two calls to the C library took 14 ns, this 9 ns); the C library's ``sin`` and ``cos`` beyond."""
    if abs(x) > 0.7853981633974483:
        return np.sin(x), np.cos(x)
    z = x * x
    z2 = z * z
    rs = (_S1 + z * _S2) + z2 * ((_S3 + z * _S4) + z2 * (_S5 + z * _S6))
    rc = (_C1 + z * _C2) + z2 * ((_C3 + z * _C4) + z2 * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return x + x * z * rs, w + (((1.0 - w) - hz) + z2 * rc)
