"""Dormand-Prince 8(5,3) (Hairer's DOP853) building blocks for compiled (numba) integrators.

An explicit Runge-Kutta pair of order 8 with 12 stages plus the first-same-as-last evaluation
(``K[12] = f(x + h sum_j B_j K_j)``), a fifth-order error estimate blended with a third-order one
(Hairer, Norsett, Wanner, *Solving ODEs I*, section II.10), and a continuous extension of order 7
built from three more stages (``K[13..15]``). The coefficients are Hairer's (the same as scipy's
``dop853_coefficients``).

The right-hand side is the caller's: these routines only form stage inputs, the new state, the error
norm and the dense output from the stage derivatives ``K`` (rows = stages, columns = state components),
so any compiled loop can drive them without passing functions around::

    K[0] = f(x)
    for s in range(1, 12): stage_input(x, h, K, s, xs); K[s] = f(xs)
    advance(x, h, K, xn); K[12] = f(xn)
    err = error_norm(x, xn, h, K, rtol, atol, n)   # accept when err <= 1
    for s in (13, 14, 15): stage_input(x, h, K, s, xs); K[s] = f(xs)   # only for dense output
    dense_coefficients(x, xn, h, K, F); dense_eval(x, F, theta, out)
"""

from __future__ import annotations

from pathlib import Path

import numba
import numpy as np
from numpy.typing import NDArray

from .jsonio import loads_strict

__all__ = ["N_STAGES", "N_STAGES_DENSE", "ORDER", "A", "B", "stage_input", "advance", "error_norm",
           "dense_coefficients", "dense_eval", "step_factor", "dense_component", "SAFETY", "FAC_MIN",
           "FAC_MAX", "NZ_START", "NZ_COL", "NZ_VAL"]

Array = NDArray[np.float64]

N_STAGES = 12  # evaluations per step (with first-same-as-last)
N_STAGES_DENSE = 16  # rows of K with the dense-output stages
ORDER = 8
# N_STAGES as a NumPy integer: numba types a module-level int as a literal, and stage_input was compiled once for
# advance's Literal[int](12) and once for the callers' int64 stage index
_LAST_STAGE: int = np.int64(N_STAGES)  # type: ignore[assignment]
# the nonzero entries of the extended tableau (rows 0-11: the 12 stages; row 12: the weights B; 13-15: the three extra
# stages of the dense output), of the error weights and of the dense output's D, from Hairer's DOP853 (as in scipy's
# dop853_coefficients), in the data file next to this module
_TABLEAU = loads_strict((Path(__file__).parent / "dop853_tableau.json").read_text(), source="the DOP853 tableau")

A = np.zeros((N_STAGES_DENSE, N_STAGES_DENSE))
for _i, _j, _v in _TABLEAU["A"]:
    A[_i, _j] = _v
B = A[N_STAGES, :N_STAGES].copy()
# the nonzero entries of A row by row (compressed sparse rows: row s is NZ_COL/NZ_VAL[NZ_START[s]:NZ_START[s + 1]]):
# a loop over a row of A testing each entry for zero costs a mispredicted branch per zero (a third of the
# walker's time when it did)
NZ_START = np.zeros(N_STAGES_DENSE + 1, dtype=np.int64)
for _i in range(N_STAGES_DENSE):
    NZ_START[_i + 1] = NZ_START[_i] + np.count_nonzero(A[_i])
NZ_COL = np.concatenate([np.flatnonzero(A[_i]) for _i in range(N_STAGES_DENSE)]).astype(np.int64)
NZ_VAL = np.concatenate([A[_i][A[_i] != 0.0] for _i in range(N_STAGES_DENSE)])
E5 = np.zeros(N_STAGES + 1)
for _i, _v in _TABLEAU["E5"]:
    E5[_i] = _v
E3 = np.zeros(N_STAGES + 1)
E3[:N_STAGES] = B
for _i, _v in _TABLEAU["B_minus_E3"]:  # E3 = B - (the third-order weights, nonzero at stages 0, 8, 11)
    E3[_i] -= _v
D = np.zeros((4, N_STAGES_DENSE))
for _i, _j, _v in _TABLEAU["D"]:
    D[_i, _j] = _v

_jit = numba.njit(cache=True, fastmath=False)


@_jit
def stage_input(x: Array, h: float, K: Array, s: int, out: Array) -> None:
    """``out = x + h sum_{j < s} A[s, j] K[j]`` (the state at which stage ``s`` is evaluated)."""
    n = out.shape[0]
    for i in range(n):
        out[i] = x[i]
    for k in range(NZ_START[s], NZ_START[s + 1]):
        j = NZ_COL[k]
        ha = h * NZ_VAL[k]
        for i in range(n):
            out[i] += ha * K[j, i]


@_jit
def advance(x: Array, h: float, K: Array, xn: Array) -> None:
    """The eighth-order solution ``xn = x + h sum_j B_j K_j``."""
    stage_input(x, h, K, _LAST_STAGE, xn)


# the stages in the error estimates (the other entries of E5 and E3 are zero)
_EJ = (0, 5, 6, 7, 8, 9, 10, 11)
assert tuple(np.flatnonzero(E5)) == _EJ and tuple(np.flatnonzero(E3)) == _EJ


@numba.njit(cache=True, fastmath={"contract"}, inline="always")
def _estimate(E: Array, K: Array, i: int) -> float:
    """``sum_j E[j] K[j, i]`` over the nonzero ``E[j]`` (:data:`_EJ`), as two independent sums."""
    a = E[0] * K[0, i] + E[5] * K[5, i] + E[6] * K[6, i] + E[7] * K[7, i]
    b = E[8] * K[8, i] + E[9] * K[9, i] + E[10] * K[10, i] + E[11] * K[11, i]
    return a + b


@numba.njit(cache=True, fastmath={"contract"}, inline="always")  # once per step, in the callers' loop
def error_norm(x: Array, xn: Array, h: float, K: Array, rtol: float, atol: float, n: int) -> float:
    """Hairer's blended RMS error norm over the first ``n`` components (``K[12] = f(xn)`` needed):
    ``|h| e5^2 / sqrt((e5^2 + 0.01 e3^2) n)``, each ``e`` scaled by ``atol + rtol max(|x|, |xn|)``.

    The next step waits on this (the step size comes from it), so the estimates' sums are short and skip the
    zero weights."""
    e5 = 0.0
    e3 = 0.0
    for i in range(n):
        isc = 1.0 / (atol + rtol * max(abs(x[i]), abs(xn[i])))
        a5 = _estimate(E5, K, i) * isc
        a3 = _estimate(E3, K, i) * isc
        e5 += a5 * a5
        e3 += a3 * a3
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / np.sqrt((e5 + 0.01 * e3) * n)


SAFETY = 0.9  # Hairer's
FAC_MIN = 0.2
# at most doubling: the blended estimate is erratic on the walking gaits (it can pass near zero), and a larger growth
# was often rejected next (with 0.8 and 3 before: 479 instead of 407 evaluations a walking step on scot-0.50)
FAC_MAX = 2.0


@numba.njit(cache=True, inline="always")
def step_factor(err: float, rejected: bool) -> float:
    """Step-size factor ``SAFETY err^(-1/8)`` in ``[FAC_MIN, FAC_MAX]`` (at most 1 right after a rejection); the
    eighth root by three square roots (shorter than ``pow`` on the path to the next step). Inlined into the callers'
    loop: compiled on its own it was compiled once per type of ``rejected`` a caller passed (the literal ``True``
    after a rejection, a boolean variable after an accepted step)."""
    top = 1.0 if rejected else FAC_MAX
    if err == 0.0:
        return top
    return max(FAC_MIN, min(top, SAFETY / np.sqrt(np.sqrt(np.sqrt(err)))))


@_jit
def dense_coefficients(x: Array, xn: Array, h: float, K: Array, F: Array) -> None:
    """Coefficients ``F`` (7 rows) of the order-7 continuous extension on ``[t, t + h]``; ``K[13..15]``
    must hold the three dense-output stages and ``K[12] = f(xn)``."""
    n = x.shape[0]
    for i in range(n):
        dx = xn[i] - x[i]
        F[0, i] = dx
        F[1, i] = h * K[0, i] - dx
        F[2, i] = 2.0 * dx - h * (K[N_STAGES, i] + K[0, i])
        for r in range(4):
            acc = 0.0
            for j in range(N_STAGES_DENSE):
                d = D[r, j]
                if d != 0.0:
                    acc += d * K[j, i]
            F[3 + r, i] = h * acc


@_jit
def dense_eval(x: Array, F: Array, th: float, out: Array) -> None:
    """The continuous extension at ``t + th h`` (``th`` in ``[0, 1]``), written into ``out``."""
    n = out.shape[0]
    s = 1.0 - th
    for i in range(n):
        y = 0.0
        for r in range(6, -1, -1):
            y += F[r, i]
            y *= th if (6 - r) % 2 == 0 else s
        out[i] = x[i] + y


@_jit
def dense_component(x: Array, F: Array, th: float, i: int) -> tuple[float, float]:
    """Component ``i`` of the continuous extension at ``th`` and its derivative with respect to ``th``
    (divide by ``h`` for the time derivative)."""
    s = 1.0 - th
    y = 0.0
    dy = 0.0
    for r in range(6, -1, -1):
        y += F[r, i]
        if (6 - r) % 2 == 0:
            dy = dy * th + y
            y *= th
        else:
            dy = dy * s - y
            y *= s
    return x[i] + y, dy
