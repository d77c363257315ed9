"""Events inside a walking step: roots on the dense output (heel strike, the constraint's phase boundary) by the
Illinois method, the guard from a state record, and the work integral split at the hip power's sign changes."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import dop853 as dp
from .jit import inline, jit
from .mechanics import foot_xq, guard_at
from .stages import Z_PHASE, Z_WORK

__all__ = ["GUARD_EVENT", "PHASE_EVENT", "POWER_GRID", "ROOT_ITERATIONS", "ROOT_TOL", "illinois", "illinois_root",
           "power_turns", "abs_work_dense", "event_root", "guard_xq"]

Array = NDArray[np.float64]


@inline
def guard_xq(xq: Array, p: Array, tg: float, step_height: float) -> tuple[float, float, float]:
    """The guard at a state record ``xq``: ``(swing foot x, e = height - step_height, de/dt = vy + vx tan(gamma))``
    (no trigonometric call)."""
    px, _py, vx, vy, height = foot_xq(xq, p, tg)
    return px, height - step_height, vy + vx * tg


@inline
def illinois(a: float, fa: float, b: float, fb: float, c: float, fc: float,
              side: int) -> tuple[float, float, float, float, int]:
    """One Illinois (modified regula falsi) update of the bracket ``[a, b]`` (values ``fa``, ``fb`` of opposite
    signs) by the point ``c`` with value ``fc``: the end that stays twice running has its value halved."""
    if (fc > 0.0) == (fa > 0.0):
        a, fa = c, fc
        if side == -1:
            fb *= 0.5
        side = -1
    else:
        b, fb = c, fc
        if side == 1:
            fa *= 0.5
        side = 1
    return a, fa, b, fb, side


# which event a root is of: the guard (heel strike) or the phase boundary. NumPy integers, not Python ints: numba types
# a module-level int as a literal, and the compiled root functions (:func:`event_root`, the n-DOF walker's) were
# compiled again for each literal argument
GUARD_EVENT, PHASE_EVENT = np.int64(0), np.int64(1)
ROOT_ITERATIONS = 60  # at most this many Illinois iterations for an event's root on the dense output
ROOT_TOL = 1e-14  # the root in th (the fraction of the step) is taken once two iterates are this close


@inline
def illinois_root(event: Any, args: Any, z: Array, F: Array, zi: Array, e0: float, e1: float) -> float:
    """Root ``th`` in ``(0, 1]`` of an event function on the dense output ``F`` of the bracketing step from ``z``
    (Illinois regula falsi, :func:`illinois`, from the values ``e0``, ``e1`` at the ends, of opposite signs): each
    iteration's regula falsi point goes into ``zi`` (the dense output there), whose value is ``event(zi, args)``
    (an inlined function, ``args`` its tuple of settings). Every walker's event root: :func:`event_root`,
    :func:`explorer.kernel.multi_step.step`'s."""
    a, fa, b, fb = 0.0, e0, 1.0, e1
    side = 0
    c = 1.0
    for _ in range(ROOT_ITERATIONS):
        c_old = c
        c = (a * fb - b * fa) / (fb - fa)
        dp.dense_eval(z, F, c, zi)
        fc = event(zi, args)
        if fc == 0.0 or abs(c - c_old) < ROOT_TOL:
            break
        a, fa, b, fb, side = illinois(a, fa, b, fb, c, fc, side)
    return c


POWER_GRID = 8  # dense-output intervals searched for the power's sign changes inside a step


@inline
def power_turns(K: Array) -> bool:
    """Whether the hip power ``P = dE/dt`` (column :data:`Z_WORK`) changes sign within a DOP853 step: any stage
    value of another sign than the first (twelve points inside the step, already computed; the two ends alone miss a
    lobe that starts and ends inside a step)."""
    p0 = K[0, Z_WORK] > 0.0
    for s in range(1, dp.N_STAGES + 1):
        if (K[s, Z_WORK] > 0.0) != p0:
            return True
    return False


@inline
def _work_dense(x: Array, F: Array, th: float) -> tuple[float, float, float]:
    """``E``, ``dE/dth`` and ``d2E/dth2`` on the dense output ``F`` at ``th`` (the form of
    :func:`explorer.dop853.dense_component`, with the second derivative carried along)."""
    s = 1.0 - th
    y = 0.0
    dy = 0.0
    d2 = 0.0
    for r in range(6, -1, -1):
        y += F[r, Z_WORK]
        if (6 - r) % 2 == 0:
            d2 = d2 * th + 2.0 * dy
            dy = dy * th + y
            y *= th
        else:
            d2 = d2 * s - 2.0 * dy
            dy = dy * s - y
            y *= s
    return x[Z_WORK] + y, dy, d2


@jit
def abs_work_dense(x: Array, F: Array, th_end: float, w1: float) -> float:
    """``int |P| dt`` over ``[t, t + th_end h]`` (``w1`` is ``E`` at its end) where the power ``P = dE/dt`` changes
    sign: split at each of its zeros, bracketed on :data:`POWER_GRID` intervals of the order-7 dense output ``F`` of
    ``E`` (component :data:`Z_WORK`) and found by Newton's method on ``dE/dth`` inside the bracket (a step leaving it
    is a bisection instead) to ``1e-10`` in ``th``: ``E`` is stationary at the zero, so an error ``d`` in ``th``
    moves ``E`` by ``O(h^2 d^2)``, far below rounding. (Illinois' method to 1e-15 took twice the time, about half of
    it in the iterations.)"""
    total = 0.0
    e_prev = x[Z_WORK]
    a = 0.0
    _e, fa, _d2 = _work_dense(x, F, a)
    for g in range(1, POWER_GRID + 1):
        b = th_end * g / POWER_GRID
        _e, fb, _d2 = _work_dense(x, F, b)
        if fa != 0.0 and fb != 0.0 and (fa > 0.0) != (fb > 0.0):
            lo, flo, hi = a, fa, b
            c = (a * fb - b * fa) / (fb - fa)  # the secant's point to start from
            ec, fc, d2 = _work_dense(x, F, c)
            for _ in range(60):
                if fc == 0.0:
                    break
                if (fc > 0.0) == (flo > 0.0):
                    lo, flo = c, fc
                else:
                    hi = c
                c_new = c - fc / d2 if d2 != 0.0 else lo
                if not lo < c_new < hi:
                    c_new = 0.5 * (lo + hi)
                done = abs(c_new - c) < 1e-10
                c = c_new
                ec, fc, d2 = _work_dense(x, F, c)
                if done:
                    break
            total += abs(ec - e_prev)
            e_prev = ec
        a, fa = b, fb
    return total + abs(w1 - e_prev)


@inline
def _event(zi: Array, args: Any) -> float:
    """:func:`event_root`'s event at the dense output ``zi``: the guard or the phase boundary (``which``)."""
    which, q2b, mode, ctl, coef, p, tg, step_height = args
    if which == GUARD_EVENT:
        return guard_at(zi, mode, ctl, coef, p, tg, step_height)
    return zi[Z_PHASE] - q2b


@jit
def event_root(z: Array, F: Array, zi: Array, which: np.int64, q2b: float, mode: int, ctl: Array, coef: Array,
                p: Array, tg: float, step_height: float, e0: float, e1: float) -> float:
    """Root ``th`` in ``(0, 1]`` of an event function on the dense output ``F`` of the bracketing step
    (:func:`illinois_root`, ``e0``, ``e1`` its values at the ends, of opposite signs): ``which`` :data:`GUARD_EVENT`
    is the guard ``height - step_height``, :data:`PHASE_EVENT` the phase boundary ``q2 - q2b``."""
    return illinois_root(_event, (which, q2b, mode, ctl, coef, p, tg, step_height), z, F, zi, e0, e1)
