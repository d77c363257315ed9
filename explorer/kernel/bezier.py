"""The virtual constraint ``q_a = b(tau)``, ``tau = (phase - phase_start) / (phase_end - phase_start)``: a Bezier
polynomial in ``[0, 1]`` and its C1 linear extension outside, evaluated from its Taylor form about ``tau = 1/2``
(:func:`bezier_coefficients`) by Estrin's scheme.

The controller settings ``ctl`` are laid out as the ``CTL_*`` constants of the generated walker module.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..generated.two_link_walker import CTL_ON, CTL_PHASE_END, CTL_PHASE_START
from .jit import inline, jit

__all__ = ["ESTRIN", "ESTRIN_SHORT", "bezier_coefficients", "short_coefficients", "bezier", "bezier16",
           "bezier_short", "constraint", "bezier_piece"]

Array = NDArray[np.float64]


ESTRIN = 16  # coefficients per block for constraints of degree < 16 (evaluated by Estrin's scheme)
ESTRIN_SHORT = 8  # coefficients per block of :func:`short_coefficients` (degree < 8)


@jit
def bezier_coefficients(alpha: Array) -> Array:
    """The Bezier ``alpha`` (degree ``M``) in Taylor form about ``tau = 1/2``, for :func:`bezier`: three blocks of
    ``nb`` coefficients (zero-padded; ``nb = 16`` for ``M < 16``, else ``2 (M // 2 + 1)``), of ``b``, ``db/dtau`` and
    ``d2b/dtau2`` as polynomials in ``v = tau - 1/2``, then the two linear extensions ``[b(0), b'(0), b(1), b'(1)]``.
    The Taylor coefficients ``c_k = C(M, k) sum_i (Delta^k alpha)_i B_(i, M-k)(1/2)`` (forward differences, de
    Casteljau at 1/2); about the midpoint, ``|v| <= 1/2`` keeps the evaluation as well conditioned as de
    Casteljau."""
    M = alpha.shape[0] - 1
    nb = ESTRIN if M < ESTRIN else 2 * (M // 2 + 1)
    c = np.zeros(M + 1)
    d = alpha.copy()
    w = np.empty(M + 1)
    binom = 1.0  # C(M, k)
    for k in range(M + 1):
        m = M - k
        for i in range(m + 1):
            w[i] = d[i]
        for r in range(m):
            for i in range(m - r):
                w[i] = 0.5 * (w[i] + w[i + 1])
        c[k] = binom * w[0]
        binom = binom * (M - k) / (k + 1)
        for i in range(m):
            d[i] = d[i + 1] - d[i]
    out = np.zeros(3 * nb + 4)
    for k in range(M + 1):
        out[k] = c[k]
        if k >= 1:
            out[nb + k - 1] = k * c[k]
        if k >= 2:
            out[2 * nb + k - 2] = k * (k - 1) * c[k]
    out[3 * nb] = alpha[0]
    out[3 * nb + 1] = M * (alpha[1] - alpha[0])
    out[3 * nb + 2] = alpha[M]
    out[3 * nb + 3] = M * (alpha[M] - alpha[M - 1])
    return out


def short_coefficients(coef: Array) -> Array:
    """:func:`bezier_coefficients` (one constraint, or one a row) in blocks of :data:`ESTRIN_SHORT` when all of
    them are of a degree below 8 (the first 8 of each block of 16, the rest being zeros), for
    :func:`bezier_short`; else ``coef`` as it is."""
    nb = (coef.shape[-1] - 4) // 3
    if nb != ESTRIN or any(coef[..., k * nb + ESTRIN_SHORT:(k + 1) * nb].any() for k in range(3)):
        return coef
    return np.concatenate([coef[..., k * nb:k * nb + ESTRIN_SHORT] for k in range(3)] + [coef[..., 3 * nb:]],
                          axis=-1)


@inline
def _estrin8(c: Array, o: int, v: float, v2: float, v4: float) -> float:
    """``sum_k c[o + k] v^k`` over 8 coefficients by Estrin's scheme (:func:`_estrin`'s first half: over the
    coefficients of a degree below 8 the two agree to the last bit, the other half being zeros)."""
    p0 = c[o] + c[o + 1] * v
    p1 = c[o + 2] + c[o + 3] * v
    p2 = c[o + 4] + c[o + 5] * v
    p3 = c[o + 6] + c[o + 7] * v
    return (p0 + p1 * v2) + (p2 + p3 * v2) * v4


@inline
def _estrin(c: Array, o: int, v: float, v2: float, v4: float, v8: float) -> float:
    """``sum_k c[o + k] v^k`` over 16 coefficients by Estrin's scheme: four levels deep instead of Horner's 15."""
    p0 = c[o] + c[o + 1] * v
    p1 = c[o + 2] + c[o + 3] * v
    p2 = c[o + 4] + c[o + 5] * v
    p3 = c[o + 6] + c[o + 7] * v
    p4 = c[o + 8] + c[o + 9] * v
    p5 = c[o + 10] + c[o + 11] * v
    p6 = c[o + 12] + c[o + 13] * v
    p7 = c[o + 14] + c[o + 15] * v
    return ((p0 + p1 * v2) + (p2 + p3 * v2) * v4) + ((p4 + p5 * v2) + (p6 + p7 * v2) * v4) * v8


@inline
def bezier16(coef: Array, tau: float, mode: int) -> tuple[float, float, float]:
    """:func:`bezier` for a constraint of degree < 16 (``coef`` of :data:`ESTRIN` coefficients a block), without
    the test on the layout: the walker's stage loop (a branch there costs more than the arithmetic)."""
    if mode < 0:
        return coef[3 * ESTRIN] + coef[3 * ESTRIN + 1] * tau, coef[3 * ESTRIN + 1], 0.0
    if mode > 0:
        return coef[3 * ESTRIN + 2] + coef[3 * ESTRIN + 3] * (tau - 1.0), coef[3 * ESTRIN + 3], 0.0
    v = tau - 0.5
    w = v * v
    w2 = w * w
    w4 = w2 * w2
    return (_estrin(coef, 0, v, w, w2, w4), _estrin(coef, ESTRIN, v, w, w2, w4),
            _estrin(coef, 2 * ESTRIN, v, w, w2, w4))


@inline
def bezier_short(coef: Array, tau: float, mode: int) -> tuple[float, float, float]:
    """:func:`bezier` on the layout of :func:`short_coefficients` (degree < 8, blocks of :data:`ESTRIN_SHORT`):
    half the loads and multiplications of :func:`bezier16`, one level less deep."""
    e = 3 * ESTRIN_SHORT
    if mode < 0:
        return coef[e] + coef[e + 1] * tau, coef[e + 1], 0.0
    if mode > 0:
        return coef[e + 2] + coef[e + 3] * (tau - 1.0), coef[e + 3], 0.0
    v = tau - 0.5
    w = v * v
    w2 = w * w
    return (_estrin8(coef, 0, v, w, w2), _estrin8(coef, ESTRIN_SHORT, v, w, w2),
            _estrin8(coef, 2 * ESTRIN_SHORT, v, w, w2))


@inline
def bezier(coef: Array, tau: float, mode: int) -> tuple[float, float, float]:
    """``(b, db/dtau, d2b/dtau2)`` from :func:`bezier_coefficients`. ``mode`` picks the piece: 0 the polynomial
    (also slightly outside ``[0, 1]``, inside an integration step that the walker cuts at the boundary), -1 / 1
    the linear (C1) extension below 0 / above 1.

    The right-hand side waits on this latency at every stage (``q1 = y + b`` comes before the sines), so the three
    polynomials are evaluated by Estrin's scheme (degree < 16), or else each split into its even and odd parts in
    ``v^2`` (six independent Horner chains of length ``M / 2``)."""
    e = coef.shape[0] - 4
    if mode < 0:
        return coef[e] + coef[e + 1] * tau, coef[e + 1], 0.0
    if mode > 0:
        return coef[e + 2] + coef[e + 3] * (tau - 1.0), coef[e + 3], 0.0
    n2 = e // 3  # coefficients per block
    v = tau - 0.5
    w = v * v
    if n2 == ESTRIN:
        w2 = w * w
        w4 = w2 * w2
        return (_estrin(coef, 0, v, w, w2, w4), _estrin(coef, n2, v, w, w2, w4),
                _estrin(coef, 2 * n2, v, w, w2, w4))
    be = 0.0
    bo = 0.0
    de = 0.0
    do = 0.0
    ee = 0.0
    eo = 0.0
    for i in range(n2 - 2, -1, -2):
        be = be * w + coef[i]
        bo = bo * w + coef[i + 1]
        de = de * w + coef[n2 + i]
        do = do * w + coef[n2 + i + 1]
        ee = ee * w + coef[2 * n2 + i]
        eo = eo * w + coef[2 * n2 + i + 1]
    return be + v * bo, de + v * do, ee + v * eo


@inline
def constraint(coef: Array, q2: float, mode: int, ctl: Array, estrin: bool) -> tuple[float, float, float]:
    """The virtual constraint at the phase variable ``q2`` (the stance angle) on the piece ``mode``: ``(b, db/dq2,
    d2b/dq2^2)``, with ``tau = (q2 - q2s) / (q2e - q2s)`` from ``ctl``; ``estrin``: ``coef`` is of a degree below 16
    (:func:`bezier16`, no test on the layout; a constant where the walker's stage loops inline it)."""
    ispan = 1.0 / (ctl[CTL_PHASE_END] - ctl[CTL_PHASE_START])
    if estrin:
        b, d1, d2 = bezier16(coef, (q2 - ctl[CTL_PHASE_START]) * ispan, mode)
    else:
        b, d1, d2 = bezier(coef, (q2 - ctl[CTL_PHASE_START]) * ispan, mode)
    return b, d1 * ispan, d2 * ispan * ispan


@inline
def bezier_piece(q2: float, ctl: Array) -> int:
    """The Bezier piece for the phase ``tau(q2)``: -1 below 0, 0 in ``[0, 1]``, 1 above 1 (0 without control)."""
    if ctl[CTL_ON] <= 0.5:
        return 0
    span = ctl[CTL_PHASE_END] - ctl[CTL_PHASE_START]
    if (q2 - ctl[CTL_PHASE_START]) * span < 0.0:  # tau < 0, without a division
        return -1
    if (q2 - ctl[CTL_PHASE_END]) * span > 0.0:  # tau > 1
        return 1
    return 0
