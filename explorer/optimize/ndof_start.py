"""The start of an HZD-consistent n-DOF solve from a free one, and the BLAS threads of the solve.

:func:`project_start`: the free solve's trajectory projected onto the virtual constraints its Bezier fit gives
(docs/methods.md#gait-optimisation-of-the-n-dof-models): the unactuated coordinate and its rate kept at every
point, the phase ``tau`` solved for there (the phase may contain actuated coordinates, as the five-link's), the
actuated coordinates and rates set on the constraints, and the torques and accelerations at the points (and
halfway between them, :func:`closed_loop_between`) the closed loop's (:func:`.ndof_constraints.closed_loop`), so
that the ``virtual-constraint``, ``impact-invariance`` and ``virtual-constraint-between`` rows start at rounding
instead of at the free solve's hundreds of rad/s^2.

:func:`one_blas_thread`: the OpenBLAS that CasADi's IPOPT and MUMPS call limited to one thread while a solve runs
and restored after it (the BLAS of NumPy is another library and keeps its threads).
"""

from __future__ import annotations

import ctypes
import os
from collections.abc import Iterator
from contextlib import contextmanager
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .collocation import ELEMENTS, MIDPOINTS, basis, element_points
from .hzd import bezier
from .ndof_constraints import closed_loop
from .ndof_models import ModelSpec

__all__ = ["project_start", "closed_loop_between", "one_blas_thread"]

Array = NDArray[np.float64]
_NEWTON_STEPS = 50


def _phase_at(spec: ModelSpec, A: Array, q_u: float, th0: float, span: float, tau: float) -> float:
    """The phase ``tau`` in [0, 1] at which ``c . q = th0 + tau span`` with ``q_a = h_a(tau)`` and ``q_u`` given
    (Newton's method from ``tau``; the map is increasing where ``dq_u/dtheta > 0``)."""
    c, iu = np.asarray(spec.phase), spec.unactuated
    acts = [(j, a) for j, a in enumerate(spec.actuated) if c[a]]
    for _ in range(_NEWTON_STEPS):
        val = c[iu] * q_u - th0 - tau * span
        slope = -span
        for j, a in acts:
            b, d1, _d2 = bezier(list(A[j]), tau)
            val += c[a] * b
            slope += c[a] * d1
        step = val / slope if slope else 0.0
        tau = float(np.clip(tau - step, 0.0, 1.0))
        if abs(step) < 1e-15:
            break
    return tau


def project_start(spec: ModelSpec, X: Array, A: Array, p: Array) -> tuple[Array, Array]:
    """``(X, U)`` on the virtual constraints of the Bezier coefficients ``A`` (``m x (M+1)``): ``q_u`` and ``dq_u``
    of ``X`` kept, ``q_a = h_a(tau)`` and ``dq_a = h_a'(tau) dtheta / span`` at every point, ``U`` the closed loop's
    torques there (every ``ddy = 0``). The ends are ``tau = 0`` and ``1``, which fixes ``theta(0)`` and the span."""
    n, npt = spec.n, X.shape[1]
    c, iu = np.asarray(spec.phase), spec.unactuated
    th = c @ X[:n]
    tau0 = (th - th[0]) / (th[-1] - th[0])
    th0 = c[iu] * X[iu, 0] + sum(c[a] * A[j, 0] for j, a in enumerate(spec.actuated))
    span = c[iu] * X[iu, -1] + sum(c[a] * A[j, -1] for j, a in enumerate(spec.actuated)) - th0
    Xp = X.copy()
    U = np.zeros((spec.m, npt))
    for i in range(npt):
        tau = 0.0 if i == 0 else 1.0 if i == npt - 1 else _phase_at(spec, A, X[iu, i], th0, span, float(tau0[i]))
        h = [bezier(list(A[j]), tau) for j in range(spec.m)]
        # dtheta = c_u dq_u + sum_a c_a h_a' dtheta / span
        dth = c[iu] * X[n + iu, i] / (1.0 - sum(c[a] * h[j][1] for j, a in enumerate(spec.actuated)) / span)
        for j, a in enumerate(spec.actuated):
            Xp[a, i], Xp[n + a, i] = h[j][0], h[j][1] / span * dth
        U[:, i] = closed_loop(spec, Xp[:, i], A, th0, span, p)[0]
    return Xp, U


def closed_loop_between(spec: ModelSpec, X: Array, A: Array, p: Array, implicit: bool) -> list[Array]:
    """The closed loop's torques (and, ``implicit``, accelerations) halfway between consecutive points on the
    polynomials of ``X``: the NLP's ``W`` columns in the order of :func:`.ndof_constraints.midpoint_state`."""
    c = np.asarray(spec.phase)
    th0 = float(c @ X[:spec.n, 0])
    span = float(c @ X[:spec.n, -1]) - th0
    B = basis(MIDPOINTS)
    cols = []
    for k in range(ELEMENTS):
        idx = element_points(k)
        for xm in (X[:, idx] @ B.T).T:
            um, am = closed_loop(spec, xm, A, th0, span, p)
            cols.append(np.concatenate([um, am]) if implicit else um)
    return cols


@cache
def _casadi_openblas() -> Any:
    """CasADi's own OpenBLAS (the library its IPOPT and MUMPS are linked to, by its soname: the wheel's
    ``libcasadi-tp-openblas.so`` is a copy of it, another library when loaded), or ``None``."""
    import casadi as ca

    path = os.path.join(os.path.dirname(ca.__file__), "libcasadi-tp-openblas.so.0")
    if not os.path.exists(path):
        return None
    try:
        lib = ctypes.CDLL(path)
        lib.openblas_get_num_threads.restype = ctypes.c_int
        lib.openblas_set_num_threads.argtypes = [ctypes.c_int]
    except (OSError, AttributeError):
        return None
    return lib


@contextmanager
def one_blas_thread(enabled: bool = True) -> Iterator[None]:
    """CasADi's OpenBLAS at one thread inside the block, its previous count restored after it."""
    lib = _casadi_openblas() if enabled else None
    if lib is None:
        yield
        return
    before = int(lib.openblas_get_num_threads())
    lib.openblas_set_num_threads(1)
    try:
        yield
    finally:
        lib.openblas_set_num_threads(before)
