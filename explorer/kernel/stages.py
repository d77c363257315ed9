"""The Runge-Kutta stages of the walker's step: DOP853 steps with the closed-loop field inlined (one variant per kind
of field, so that no branch sits in the stage loop) and the Heun step to an event closer than :data:`SNAP`.

The integrated state (augmented, ``NX`` components) is the output coordinates ``z = [y, q2, dy, dq2]`` then the
integrals ``E`` (:data:`Z_WORK`) and ``J`` (:data:`Z_COUPLING`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import dop853 as dp
from ..generated.two_link_walker import NX as NSTATE
from ..generated.two_link_walker import X_DQ1, X_DQ2, X_Q1, X_Q2
from .jit import inline, jit
from .mechanics import field, rhs, set_xq

__all__ = ["NX", "Z_Y", "Z_PHASE", "Z_DY", "Z_DPHASE", "Z_WORK", "Z_COUPLING", "SNAP", "stage_state", "set_stage",
           "dp8_any", "dense_output", "heun"]

Array = NDArray[np.float64]

NX = NSTATE + 2  # the integrated state: the output coordinates z (or x), then the integrals E and J
Z_Y = X_Q1  # y = q1 - b(tau(q2)), where the state has q1
Z_PHASE = X_Q2  # q2, the phase variable
Z_DY = X_DQ1  # dy = dq1 - db/dq2 dq2
Z_DPHASE = X_DQ2  # dq2
Z_WORK = NSTATE  # E = int u dq1 dt (signed)
Z_COUPLING = NSTATE + 1  # J = int coupling dt

_NZ_START, _NZ_COL, _NZ_VAL = dp.NZ_START, dp.NZ_COL, dp.NZ_VAL  # module-level constants: frozen into the code
_D = dp.D
assert not _D[:, 1:5].any()  # dense_output skips these


@inline
def stage_state(z: Array, h: float, K: Array, s: int) -> tuple[float, float, float, float, float, float]:
    """The input of stage ``s`` of a DOP853 step ``h`` from ``z``, ``z + h sum_(j < s) A[s, j] K[j]`` (over the nonzero
    ``A[s, j]``, no test on zeros), in scalars."""
    y0 = z[0]
    y1 = z[1]
    y2 = z[2]
    y3 = z[3]
    y4 = z[4]
    y5 = z[5]
    for e in range(_NZ_START[s], _NZ_START[s + 1]):
        j = _NZ_COL[e]
        ha = h * _NZ_VAL[e]
        y0 += ha * K[j, 0]
        y1 += ha * K[j, 1]
        y2 += ha * K[j, 2]
        y3 += ha * K[j, 3]
        y4 += ha * K[j, 4]
        y5 += ha * K[j, 5]
    return y0, y1, y2, y3, y4, y5


@inline
def set_stage(K: Array, s: int, dy: float, dq2: float, ddy: float, ddq2: float, pw: float, cp: float) -> None:
    """Stage ``s``'s derivative into ``K[s]``: ``[dy, dq2, ddy, ddq2, P, coupling]`` (the field's at the stage
    state, whose rates are its own components 2 and 3)."""
    K[s, 0] = dy
    K[s, 1] = dq2
    K[s, 2] = ddy
    K[s, 3] = ddq2
    K[s, 4] = pw
    K[s, 5] = cp


@inline
def _dp8(z: Array, h: float, K: Array, zn: Array, xqn: Array, mode: int, exact: bool, estrin: bool, p: Array,
         kp: Any, pc: Array, ctl: Array, coef: Array) -> None:
    """DOP853 step ``h`` from ``z`` (``K[0] = f(z)``): ``zn``, ``K[1..12]`` (``K[12] = f(zn)``) and ``xqn`` (the
    end state in the original coordinates, from the last stage's field).

    The stage inputs are formed in scalars (:func:`stage_state`) and the right-hand side
    (:func:`~explorer.kernel.mechanics.field`) is inlined: one call per step instead of one per stage (a compiled call
    with array arguments costs more than the stage's arithmetic)."""
    for s in range(1, dp.N_STAGES + 1):
        y0, y1, y2, y3, y4, y5 = stage_state(z, h, K, s)
        ddy, ddq2, pw, cp, q1, dq1, ddq1, s1, c1, s2, c2 = field(y0, y1, y2, y3, mode, exact, estrin, p, kp, pc, ctl,
                                                                   coef)
        set_stage(K, s, y2, y3, ddy, ddq2, pw, cp)
        if s == dp.N_STAGES:
            zn[0] = y0
            zn[1] = y1
            zn[2] = y2
            zn[3] = y3
            zn[4] = y4
            zn[5] = y5
            set_xq(xqn, q1, y1, dq1, y3, ddq1, ddq2, s1, c1, s2, c2)


def _variant(exact: bool, estrin: bool, doc: str) -> Any:
    """:func:`_dp8` compiled with ``exact`` and ``estrin`` frozen (closure variables are constants to numba), so
    that its stage loop has no branch on them."""

    def dp8(z: Array, h: float, K: Array, zn: Array, xqn: Array, mode: int, p: Array, kp: Any, pc: Array,
            ctl: Array, coef: Array) -> None:
        _dp8(z, h, K, zn, xqn, mode, exact, estrin, p, kp, pc, ctl, coef)

    dp8.__doc__ = doc
    return jit(dp8)


_dp8_x16 = _variant(True, True, "DOP853 step with the exact output dynamics and a constraint of degree < 16.")
_dp8_g16 = _variant(False, True, "DOP853 step with the general closed loop and a constraint of degree < 16.")
_dp8_g = _variant(False, False, "DOP853 step with the general closed loop and a constraint of any degree.")


@inline
def dp8_any(kind: int, z: Array, h: float, K: Array, zn: Array, xqn: Array, mode: int, p: Array, kp: Any,
            pc: Array, ctl: Array, coef: Array) -> None:
    """The DOP853 step of the walk's ``kind`` (2 :func:`_dp8_x16`, 1 :func:`_dp8_g16`, 0 :func:`_dp8_g`): one branch
    per step, none in the stage loop. ``kp``: :func:`~explorer.kernel.mechanics.single_support_coefficients` of
    ``p``."""
    if kind == 2:
        _dp8_x16(z, h, K, zn, xqn, mode, p, kp, pc, ctl, coef)
    elif kind == 1:
        _dp8_g16(z, h, K, zn, xqn, mode, p, kp, pc, ctl, coef)
    else:
        _dp8_g(z, h, K, zn, xqn, mode, p, kp, pc, ctl, coef)


@jit
def dense_output(z: Array, zn: Array, h: float, K: Array, F: Array, mode: int, exact: bool, p: Array, kp: Any,
                 pc: Array, ctl: Array, coef: Array, only_work: bool) -> None:
    """The order-7 dense output of the accepted DOP853 step ``h`` from ``z`` to ``zn`` (``K[0..12]`` its stages): the
    three extra stages ``K[13..15]`` (the field inlined, as in :func:`_dp8`) and the coefficients ``F``
    (:func:`explorer.dop853.dense_coefficients`, over the nonzero weights only). One compiled call where the
    general routines took seven (``stage_input`` and ``rhs`` per stage, then ``dense_coefficients``, which tested each
    of its 64 weights for zero): those were a fifth of the walker's time on ``scot-0.40``, where the hip power
    changes sign inside several steps of every walking step. ``only_work``: ``F`` of the work integral ``E``
    (column :data:`Z_WORK`) alone, all that splitting ``int |u dq1| dt`` at the power's zeros reads."""
    for s in range(dp.N_STAGES + 1, dp.N_STAGES_DENSE):
        y0, y1, y2, y3, _y4, _y5 = stage_state(z, h, K, s)
        ddy, ddq2, pw, cp, _q1, _dq1, _ddq1, _s1, _c1, _s2, _c2 = field(y0, y1, y2, y3, mode, exact, False, p, kp,
                                                                         pc, ctl, coef)
        set_stage(K, s, y2, y3, ddy, ddq2, pw, cp)
    lo, hi = (Z_WORK, Z_WORK + 1) if only_work else (0, NX)
    for i in range(lo, hi):
        dx = zn[i] - z[i]
        F[0, i] = dx
        F[1, i] = h * K[0, i] - dx
        F[2, i] = 2.0 * dx - h * (K[dp.N_STAGES, i] + K[0, i])
        for r in range(4):  # D[r, j] is zero for j = 1..4
            acc = _D[r, 0] * K[0, i]
            for j in range(5, dp.N_STAGES_DENSE):
                acc += _D[r, j] * K[j, i]
            F[3 + r, i] = h * acc


SNAP = 1e-6  # s: an event this close is reached by one Heun step instead of a DOP853 step + dense output


@jit
def heun(z: Array, dt: float, K: Array, zs: Array, xq: Array, mode: int, exact: bool, p: Array, pc: Array,
          ctl: Array, coef: Array) -> float:
    """Advance ``z`` in place by ``dt`` (``<= SNAP``) with Heun's method (``K[0] = f(z)``, ``K[1]`` and ``xq`` are
    overwritten; local error ``O(dt^3)``, far below the tolerances for ``dt <= 1e-6`` s); returns ``|E(t + dt) -
    E(t)|``."""
    for i in range(NX):
        zs[i] = z[i] + dt * K[0, i]
    rhs(zs, mode, exact, p, pc, ctl, coef, K[1], xq)
    e0 = z[Z_WORK]
    for i in range(NX):
        z[i] += 0.5 * dt * (K[0, i] + K[1, i])
    return abs(z[Z_WORK] - e0)
