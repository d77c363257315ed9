"""Initial guesses of the gait NLP: symmetric swings, a gait rescaled to another period, and the
swing-clearance weights a solve starts from (and adds to, after an early heel strike)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

import explorer.generated.two_link as _np_model

from ..gait import Gait
from .collocation import points, times
from .presets import LIMITS

__all__ = ["Guess", "guess_swing", "swing_guesses", "guess_from_gait", "initial_clearance_weights",
           "clearance_weights"]

Array = NDArray[np.float64]
Guess = tuple[str, float, Array, Array]
"""``(label, T, X (4 x points), U)``."""


def guess_swing(T: float, D: float, L: float, shape: str = "cosine") -> tuple[Array, Array]:
    """A symmetric swing with ``D = 2 L sin a``: ``q2`` linear from ``-a`` to ``a``, and ``q1`` from
    ``-2a`` to ``2a`` as ``-2a cos(pi s)`` (``shape="cosine"``) or ``2a (2 S(s) - 1)`` with the
    smoothstep ``S = 3 s^2 - 2 s^3`` (``"smoothstep"``), ``s = t / T``; zero torque."""
    a = math.asin(min(0.95, D / (2 * L)))
    s = times()
    q2 = -a + 2 * a * s
    dq2 = np.full_like(s, 2 * a / T)
    if shape == "cosine":
        q1 = -2 * a * np.cos(np.pi * s)
        dq1 = 2 * a * np.pi / T * np.sin(np.pi * s)
    else:
        q1 = 2 * a * (2 * (3 * s**2 - 2 * s**3) - 1)
        dq1 = 2 * a * 2 * (6 * s - 6 * s**2) / T
    return np.vstack([q1, q2, dq1, dq2]), np.zeros(len(s))


def swing_guesses(speed: float, step_length: float | None, preset: str, L: float) -> list[Guess]:
    """The heuristic initial guesses ``(label, T, X, U)``: four symmetric swings (cosine and
    smoothstep shapes; with ``D`` free at the periods 0.75, 0.6, 0.9 and 0.5 s)."""
    lim = LIMITS[preset]
    out: list[Guess] = []
    for frac, shape in ((0.75, "cosine"), (0.6, "smoothstep"), (0.9, "cosine"), (0.5, "smoothstep")):
        T_g = step_length / speed if step_length is not None else frac
        D_g = step_length if step_length is not None else speed * T_g
        D_g = min(max(D_g, lim["D_min"]), lim["D_max"])
        label = f"symmetric {shape} swing (T = {T_g:.2f} s, D = {D_g:.2f} m)"
        if all(g[0] != label for g in out):
            out.append((label, T_g, *guess_swing(T_g, D_g, L, shape)))
    return out


def guess_from_gait(gait: Gait, T: float) -> tuple[Array, Array]:
    """A gait's trajectory at the points of a step of period ``T`` (velocities rescaled)."""
    tr = gait.trajectory
    s_old = tr["t"] / tr["t"][-1]
    s = times()
    scale = tr["t"][-1] / T
    X = np.vstack([np.interp(s, s_old, tr["q1"]), np.interp(s, s_old, tr["q2"]),
                   np.interp(s, s_old, tr["dq1"]) * scale, np.interp(s, s_old, tr["dq2"]) * scale])
    return X, np.interp(s, s_old, tr["u"])


def initial_clearance_weights() -> Array:
    """The swing-clearance weights every solve starts from: 1 over the last 40 % of the step. A
    solve only ever adds points to them (:func:`clearance_weights`, after an early heel strike)."""
    W = np.zeros(points())
    W[times() >= 0.6] = 1.0
    return W


def clearance_weights(X: Array, p: Array) -> Array:
    """1 at the points after the swing foot, ahead of the stance foot, first rises above the ground."""
    from ..hybrid import AHEAD_MARGIN

    W = np.zeros(points())
    above = False
    for i in range(points() - 1):
        pos, _vel, height = _np_model.swing_foot(X[:2, i], X[2:, i], p)
        if pos[0] > AHEAD_MARGIN and height[0] > 0:
            above = True
        W[i] = 1.0 if above else 0.0
    return W
