"""The generated array-form kernels of the n-DOF walkers (three-link, five-link), behind one dispatch on the model.

The kernels of :mod:`explorer.generated.three_link_walker` and :mod:`explorer.generated.five_link_walker` (the
``*_into`` functions: sines and cosines of the coordinates in ``T``, results into ``out``) are compiled here; each
function below branches once on the model's code (:data:`THREE_LINK`, :data:`FIVE_LINK`), so one compiled walker
(:mod:`explorer.kernel.multi_step`) serves both models with every function a plain module-level one (numba caches
those; closures over the model functions are recompiled in every process).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

import explorer.generated.five_link_walker as g5
import explorer.generated.three_link_walker as g3

from .jit import inline, jit
from .trig import sincos

__all__ = ["THREE_LINK", "FIVE_LINK", "MODEL_CODES", "GENERATED", "trig", "phase_index", "single_support", "swing_foot",
           "ground_reaction", "landmarks", "impact", "total_weight", "mass_solve",
           "small_solve", "THREE_LINK_N", "THREE_LINK_ACTUATED", "FIVE_LINK_N", "FIVE_LINK_ACTUATED",
           "support_three_link", "support_five_link"]

Array = NDArray[np.float64]

THREE_LINK, FIVE_LINK = 0, 1
MODEL_CODES = {"three-link": THREE_LINK, "five-link": FIVE_LINK}
GENERATED = {"three-link": g3, "five-link": g5}
#: each model's size and actuated coordinates as module-level constants (numba freezes them: the walker's stage loop
#: passes them where the loops over the coordinates are to unroll)
THREE_LINK_N, THREE_LINK_ACTUATED = g3.N, g3.ACTUATED
FIVE_LINK_N, FIVE_LINK_ACTUATED = g5.N, g5.ACTUATED

_ss3, _ss5 = inline(g3.single_support_into), inline(g5.single_support_into)
_st3, _st5 = inline(g3.single_support), inline(g5.single_support)
_sw3, _sw5 = jit(g3.swing_foot_into), jit(g5.swing_foot_into)
_gr3, _gr5 = jit(g3.ground_reaction_into), jit(g5.ground_reaction_into)
_pt3, _pt5 = jit(g3.points_into), jit(g5.points_into)
_im3, _im5 = jit(g3.impact_matrices_into), jit(g5.impact_matrices_into)
_ix3, _ix5 = jit(g3.impact), jit(g5.impact)
_tw3, _tw5 = jit(g3.total_weight), jit(g5.total_weight)
_ms3, _ms5 = jit(g3.mass_solve_into), jit(g5.mass_solve_into)
_sm3, _sm5 = jit(g3.small_solve_into), jit(g5.small_solve_into)


@inline
def trig(q: Array, n: int, T: Array) -> None:
    """``T[2k], T[2k + 1] = sin q_k, cos q_k``."""
    for k in range(n):
        s, c = sincos(q[k])
        T[2 * k] = s
        T[2 * k + 1] = c


@inline
def phase_index(model: int) -> int:
    """The unactuated coordinate (the generated ``PHASE``)."""
    if model == THREE_LINK:
        return g3.PHASE
    return g5.PHASE


@inline
def single_support(model: int, T: Array, dq: Array, p: Array, out: Array) -> None:
    """The upper triangle of ``M`` (row by row), ``r = -C dq - G`` and the coupling into ``out``."""
    if model == THREE_LINK:
        _ss3(T, dq, p, out)
    else:
        _ss5(T, dq, p, out)


@inline
def support_three_link(x: Array, p: Array) -> tuple[float, ...]:
    """The three-link's :func:`single_support` at the state ``x`` (``[q, dq, ...]``) as the generated scalar
    function's tuple (the sines and cosines computed here and shared, no arrays in between)."""
    s1, c1 = sincos(x[0])
    s2, c2 = sincos(x[1])
    s3, c3 = sincos(x[2])
    return _st3(s1, c1, s2, c2, s3, c3, x[3], x[4], x[5], p)


@inline
def support_five_link(x: Array, p: Array) -> tuple[float, ...]:
    """:func:`support_three_link` of the five-link."""
    s1, c1 = sincos(x[0])
    s2, c2 = sincos(x[1])
    s3, c3 = sincos(x[2])
    s4, c4 = sincos(x[3])
    s5, c5 = sincos(x[4])
    return _st5(s1, c1, s2, c2, s3, c3, s4, c4, s5, c5, x[5], x[6], x[7], x[8], x[9], p)


@inline
def mass_solve(model: int, mr: Array, A: Array) -> None:
    """``M^-1 [r, B]`` into the columns ``n .. n + m`` of ``A`` from the single-support terms ``mr`` (the generated
    unrolled Cholesky solve)."""
    if model == THREE_LINK:
        _ms3(mr, A)
    else:
        _ms5(mr, A)


@inline
def small_solve(model: int, D: Array) -> None:
    """Solve ``D[:, :m] x = D[:, m]`` in place, ``x`` into ``D[:, m]`` (the generated unrolled elimination with
    partial pivoting)."""
    if model == THREE_LINK:
        _sm3(D)
    else:
        _sm5(D)


@inline
def swing_foot(model: int, T: Array, dq: Array, p: Array, out: Array) -> None:
    """The swing foot ``(x, y, vx, vy, height)`` into ``out`` (level ground)."""
    if model == THREE_LINK:
        _sw3(T, dq, p, 0.0, out)
    else:
        _sw5(T, dq, p, 0.0, out)


@inline
def ground_reaction(model: int, T: Array, dq: Array, ddq: Array, p: Array, out: Array) -> None:
    """The ground reaction ``(Ft, Fn)`` on the stance foot into ``out``."""
    if model == THREE_LINK:
        _gr3(T, dq, ddq, p, out)
    else:
        _gr5(T, dq, ddq, p, out)


@jit
def landmarks(model: int, T: Array, p: Array, out: Array) -> None:
    """The landmarks' positions (x, y of each, the generated ``POINTS`` order) into ``out``."""
    if model == THREE_LINK:
        _pt3(T, p, out)
    else:
        _pt5(T, p, out)


@jit
def impact(model: int, x: Array, p: Array, T: Array, a: Array, W: Array, out: Array) -> None:
    """The impact and leg swap at the pre-impact state ``x`` into ``out`` (layout ``IMPACT_*`` of the generated
    module); ``a`` holds the impact matrices, ``W`` is the elimination workspace (``IMPACT_WORKSPACE``)."""
    n = T.shape[0] // 2
    for k in range(n):
        T[2 * k] = np.sin(x[k])
        T[2 * k + 1] = np.cos(x[k])
    if model == THREE_LINK:
        _im3(T, p, a)
        _ix3(a, x, W, out)
    else:
        _im5(T, p, a)
        _ix5(a, x, W, out)


@jit
def total_weight(model: int, p: Array) -> float:
    """``M_tot g`` (N)."""
    if model == THREE_LINK:
        return _tw3(p)
    return _tw5(p)
