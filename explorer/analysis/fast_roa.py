"""The fast RoA oracle: a start's whole fate from a few table look-ups, and the search compiled around it.

On the zero-dynamics manifold a start ``(q2_0, dq2)`` of an RoA column (``q2_0`` fixed, ``dq2`` searched) has
the energy ``zeta0 = (I(q2_0) dq2)^2 / 2`` and walks ``zeta(q2) = e + W(q2)`` with ``e = zeta0 - W(q2_0)``
(:mod:`explorer.analysis.zero_dynamics`). Every failure condition of the first step is then a threshold on
the one number ``e``, taken over the grid points between the start and the guard point:

- falls back: ``e + W_i <= 0`` at some point, i.e. ``e <= -min W`` (a range minimum);
- normal force: ``F0_i + F1_i 2 (e + W_i) / I_i^2 < 0``, a lower bound on ``e`` where ``F1_i > 0`` and an
  upper bound where ``F1_i < 0`` (range maximum and minimum of the per-point bounds);
- no heel strike within ``3 T``: the step time ``t(e) = sum w_i I_i / sqrt(2 (e + W_i))`` falls with ``e``.
  It is bounded, in order, by one term (the whole step at its smallest ``W``), by a parabola under ``W``
  around mid-stance summed in closed form, and by blocks of :data:`BLOCK` points (``1 / sqrt(2 (e + W))`` is
  convex in ``W``: Jensen's inequality at the block's ``I``-weighted mean below, the chord between its
  extremes above), the block with the widest bracket summed exactly until the bounds clear ``3 T``; the
  step kernel's own sum decides only within a relative 1e-9 of it. On these gaits the rule binds the
  lower boundary (a start that nearly stalls at mid-stance takes longer than ``3 T`` before it would fall
  back), so the refinement is where the remaining time goes.

The range extremes come from suffix tables ending at the column's guard point, built once per gait and guard
(:class:`FastTables`). After the first step the restricted map ``zeta+ -> lam (zeta+ + W(q2-) - W(q2+))`` is
affine and contracts monotonically towards its fixed point, so the walk is inside when the first
post-impact energy is in the full-step interval; the convergence budget is then walked on the scalar map as
the step-by-step oracle does. A start costs O(1) instead of O(grid points) (about 2e4 per step).

The same decisions as the step-by-step oracle (``explorer.analysis.roa._stepwise_oracle``, the previous fast
path) up to rounding in the normal-force bound (``F0 + F1 2 z / I^2 < 0`` against ``z < -F0 I^2 / (2 F1)``,
a relative 1e-16 apart); the tests check both on scattered starts and against the compiled walker.

:func:`search_columns` runs the RoA's grow-then-bisect search of :func:`explorer.analysis.roa._search` for
every column and direction in compiled code, one key after the other (each key's search is independent, so
the order of the evaluations does not change any result).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

import explorer.generated.two_link as _tl

from ..generated.two_link_walker import X_DQ2, X_Q2
from .zero_dynamics import _M_PA, _M_PP, ON_GUARD, ZeroDynamics, _flat, _phi

__all__ = ["FastTables", "fast_tables", "columns", "inside_batch", "search_columns", "BLOCK"]

Array = NDArray[np.float64]

BLOCK = 128  # grid points per block of the step-time bounds
APEX_BLOCKS = 8  # blocks either side of mid-stance bounded by the parabola (see _time_ok)
_TIME_MARGIN = 1e-9  # relative: the bounds decide only when they are this far from 3 T
# column record fields
(_C_OK, _C_Q0, _C_DQ, _C_IX, _C_I0, _C_W0, _C_IS, _C_F0S, _C_F1S, _C_C, _C_IG, _C_WIG, _C_PART, _C_IC, _C_F0C,
 _C_F1C, _C_MINW, _C_FLO, _C_FHI, _C_BAD, _C_MISMATCH, _C_SUMI, _NCOL) = range(23)


@dataclass
class FastTables:
    """Per-gait tables of the fast oracle: block sums and extremes, and suffix tables per guard index."""

    zd: ZeroDynamics
    block_I: Array  # sum of I over each block of BLOCK grid points
    block_Wmin: Array
    block_Wmax: Array
    block_Wmean: Array  # the I-weighted mean of W over each block
    zF: Array  # per grid point: the zeta at which Fn = 0 (bound on zeta; direction by the sign of F1)
    cum_I: Array  # cum_I[i] = sum of I[:i]
    apex: Array  # (i*, first block, end block, a_lo, I_max, R) of the window around the apex (min of W)
    suffix: dict[int, tuple[Array, Array, Array, Array]] = field(default_factory=dict)

    def suffix_tables(self, ig: int) -> tuple[Array, Array, Array, Array]:
        """For every ``i <= ig``: the minimum of ``W``, the largest lower and the smallest upper normal-force
        bound on ``e`` over ``[i, ig]``, and whether a point there has ``Fn < 0`` whatever ``e``."""
        if ig not in self.suffix:
            zd = self.zd
            W = zd.W[:ig + 1]
            F1 = zd.F1[:ig + 1]
            lo = np.where(F1 > 0, self.zF[:ig + 1] - W, -np.inf)
            hi = np.where(F1 < 0, self.zF[:ig + 1] - W, np.inf)
            bad = ((F1 == 0) & (zd.F0[:ig + 1] < 0)).astype(np.float64)
            self.suffix[ig] = (np.minimum.accumulate(W[::-1])[::-1].copy(),
                               np.maximum.accumulate(lo[::-1])[::-1].copy(),
                               np.minimum.accumulate(hi[::-1])[::-1].copy(),
                               np.maximum.accumulate(bad[::-1])[::-1].copy())
        return self.suffix[ig]


def fast_tables(zd: ZeroDynamics) -> FastTables:
    n = len(zd.q)
    nb = (n + BLOCK - 1) // BLOCK
    pad = nb * BLOCK - n
    Ip = np.concatenate([zd.I, np.zeros(pad)]).reshape(nb, BLOCK)
    Wlo = np.concatenate([zd.W, np.full(pad, np.inf)]).reshape(nb, BLOCK)
    Whi = np.concatenate([zd.W, np.full(pad, -np.inf)]).reshape(nb, BLOCK)
    with np.errstate(divide="ignore", invalid="ignore"):
        zF = np.where(zd.F1 != 0, -zd.F0 * zd.I**2 / (2.0 * zd.F1), 0.0)
    Wz = np.concatenate([zd.W, np.zeros(pad)]).reshape(nb, BLOCK)
    return FastTables(zd, Ip.sum(axis=1), Wlo.min(axis=1), Whi.max(axis=1), (Ip * Wz).sum(axis=1) / Ip.sum(axis=1), zF,
                      np.concatenate([[0.0], np.cumsum(zd.I)]), _apex_window(zd, nb))


def _apex_window(zd: ZeroDynamics, nb: int) -> Array:
    """The blocks within :data:`APEX_BLOCKS` of the step's smallest ``W`` (mid-stance) and the bound
    ``W_i >= W_* + a_lo (q_i - q_*)^2`` there; ``a_lo <= 0`` (or no interior minimum) disables it."""
    q, W = zd.q, zd.W
    h = q[1] - q[0]
    lo = int(np.searchsorted(q, zd.q2_plus))
    hi = int(np.searchsorted(q, zd.q2_minus))
    if hi - lo < 3:
        return np.array([0.0, 0.0, 0.0, -1.0, 0.0, 0.0])
    i_star = lo + int(np.argmin(W[lo:hi]))
    k = i_star // BLOCK
    k0, k1 = max(0, k - APEX_BLOCKS), min(nb, k + APEX_BLOCKS + 1)
    idx = np.arange(k0 * BLOCK, min(k1 * BLOCK, len(q)))
    x = (idx - i_star) * h
    far = idx != i_star
    a_lo = float(np.min((W[idx[far]] - W[i_star]) / x[far] ** 2)) if far.any() else -1.0
    R = float(max(i_star - idx[0], idx[-1] - i_star))
    return np.array([float(i_star), float(k0), float(k1), a_lo, float(np.max(zd.I[idx])), R])


def columns(tab: FastTables, q2c: Array, dq2c: Array) -> Array:
    """The per-column record of :func:`inside_batch` (one row per RoA column, fields ``_C_*``), vectorised."""
    zd = tab.zd
    q, W, dW, I, F0, F1 = zd.q, zd.W, zd.dW, zd.I, zd.F0, zd.F1
    n, h = len(q), q[1] - q[0]
    q2c = np.asarray(q2c, dtype=np.float64)
    m = len(q2c)
    b, s, _ = _phi(zd.vc, q2c)
    mm = _flat(_tl.single_support_flat, (b, q2c), (s, np.ones(m)), zd.p, n=m)
    col = np.zeros((m, _NCOL))
    col[:, _C_Q0], col[:, _C_DQ], col[:, _C_IX] = q2c, dq2c, mm[_M_PA] * s + mm[_M_PP]
    # the guard (ZeroDynamics.guard_for): the first crossing ahead, or the start itself when it is on one
    c = np.full(m, np.nan)
    for x in zd.crossings[::-1]:
        c = np.where(x >= q2c - ON_GUARD, np.maximum(x, q2c), c)
    i0 = np.floor((q2c - q[0]) / h).astype(np.int64)
    ig = np.floor(np.nan_to_num(c - q[0], nan=-h) / h).astype(np.int64)
    ok = np.isfinite(c) & (i0 >= 0) & (ig < n - 1) & (c >= q2c)
    col[:, _C_OK] = ok
    if not ok.any():
        return col
    i0, ig, c, x0 = i0[ok], ig[ok], c[ok], q2c[ok]
    th = (x0 - q[i0]) / h
    dW0 = dW[i0] + th * (dW[i0 + 1] - dW[i0])
    thc = (c - q[ig]) / h
    dWc = dW[ig] + thc * (dW[ig + 1] - dW[ig])
    rec = col[ok]
    rec[:, _C_I0], rec[:, _C_IG], rec[:, _C_C] = i0, ig, c
    rec[:, _C_W0] = W[i0] + 0.5 * (x0 - q[i0]) * (dW[i0] + dW0)
    rec[:, _C_IS] = I[i0] + th * (I[i0 + 1] - I[i0])
    rec[:, _C_F0S] = F0[i0] + th * (F0[i0 + 1] - F0[i0])
    rec[:, _C_F1S] = F1[i0] + th * (F1[i0 + 1] - F1[i0])
    rec[:, _C_WIG] = W[ig]
    rec[:, _C_PART] = 0.5 * (c - q[ig]) * (dW[ig] + dWc)
    rec[:, _C_IC] = I[ig] + thc * (I[ig + 1] - I[ig])
    rec[:, _C_F0C] = F0[ig] + thc * (F0[ig + 1] - F0[ig])
    rec[:, _C_F1C] = F1[ig] + thc * (F1[ig + 1] - F1[ig])
    rec[:, _C_MISMATCH] = np.abs(c - zd.q2_minus) > 1e-9
    rec[:, _C_MINW], rec[:, _C_FLO], rec[:, _C_FHI] = np.inf, -np.inf, np.inf
    rec[:, _C_SUMI] = 0.0
    for g in np.unique(ig):
        sel = (ig == g) & (i0 + 1 <= g)
        if sel.any():
            wmin, flo, fhi, bad = tab.suffix_tables(int(g))
            a = i0[sel] + 1
            rec[sel, _C_MINW], rec[sel, _C_FLO], rec[sel, _C_FHI], rec[sel, _C_BAD] = wmin[a], flo[a], fhi[a], bad[a]
            rec[sel, _C_SUMI] = tab.cum_I[g + 1] - tab.cum_I[a]
    col[ok] = rec
    return col


@numba.njit(cache=True)
def _time_exact(e: float, zeta0: float, rec: Array, q: Array, W: Array, I: Array) -> float:
    """The step kernel's trapezoidal step time, term by term."""
    i0 = int(rec[_C_I0])
    ig = int(rec[_C_IG])
    c = rec[_C_C]
    zc = (e + rec[_C_WIG]) + rec[_C_PART]
    fc = rec[_C_IC] / math.sqrt(2.0 * zc)
    t = 0.0
    prev_q = rec[_C_Q0]
    prev_f = rec[_C_IS] / math.sqrt(2.0 * zeta0)
    for i in range(i0 + 1, ig + 1):
        f = I[i] / math.sqrt(2.0 * (e + W[i]))
        t += 0.5 * (q[i] - prev_q) * (prev_f + f)
        prev_q = q[i]
        prev_f = f
    return t + 0.5 * (c - prev_q) * (prev_f + fc)


@numba.njit(cache=True)
def _time_ok(e: float, zeta0: float, rec: Array, q: Array, W: Array, I: Array, bI: Array, bWmin: Array,
             bWmax: Array, bWmean: Array, apex: Array, t_max: float) -> bool:
    """Whether the step time :func:`_time_exact` is below ``t_max``, from the bounds of the module docstring
    where they are :data:`_TIME_MARGIN` clear of it; within the margin the step kernel's sum decides."""
    i0 = int(rec[_C_I0])
    ig = int(rec[_C_IG])
    a, b = i0 + 1, ig
    kb0 = (a + BLOCK) // BLOCK  # the first block entirely inside [a + 1, b - 1]
    kb1 = b // BLOCK  # one past the last such block
    if kb0 >= kb1:  # too short for blocks: the exact sum
        return _time_exact(e, zeta0, rec, q, W, I) < t_max
    c = rec[_C_C]
    q0 = rec[_C_Q0]
    zc = (e + rec[_C_WIG]) + rec[_C_PART]
    fs = rec[_C_IS] / math.sqrt(2.0 * zeta0)
    fc = rec[_C_IC] / math.sqrt(2.0 * zc)
    h = q[1] - q[0]
    fa = I[a] / math.sqrt(2.0 * (e + W[a]))
    fb = I[b] / math.sqrt(2.0 * (e + W[b]))
    # the end half-cells, then points a and b with half a cell inside, interior points with a whole one
    t = 0.5 * (q[a] - q0) * (fs + fa) + 0.5 * (c - q[b]) * (fb + fc) + 0.5 * h * (fa + fb)
    # first the whole step at its smallest W (one term): decides every start that is far from a stall
    if t + h * rec[_C_SUMI] / math.sqrt(2.0 * (e + rec[_C_MINW])) < t_max * (1.0 - _TIME_MARGIN):
        return True
    s = 0.0
    for i in range(a + 1, kb0 * BLOCK):
        s += I[i] / math.sqrt(2.0 * (e + W[i]))
    for i in range(kb1 * BLOCK, b):
        s += I[i] / math.sqrt(2.0 * (e + W[i]))
    # then the apex window by a parabola (its points summed in closed form: 1 / sqrt(2 delta) for the apex and
    # an asinh for the rest), the other blocks at their smallest W: decides all but an all-but-stalled start
    i_star, kw0, kw1, a_lo, imax, R = int(apex[0]), int(apex[1]), int(apex[2]), apex[3], apex[4], apex[5]
    delta = e + W[i_star]
    if a_lo > 0.0 and delta > 0.0:
        hi = s + imax * (1.0 / math.sqrt(2.0 * delta)
                         + 2.0 / (h * math.sqrt(2.0 * a_lo)) * math.asinh(R * h * math.sqrt(a_lo / delta)))
        for k in range(kb0, kb1):
            if k < kw0 or k >= kw1:
                hi += bI[k] / math.sqrt(2.0 * (e + bWmin[k]))
        if t + h * hi < t_max * (1.0 - _TIME_MARGIN):
            return True
    nb = kb1 - kb0
    ub = np.empty(nb)
    lb = np.empty(nb)
    for k in range(nb):
        # 1 / sqrt(2 (e + W)) is convex in W: Jensen below (at the block's I-weighted mean of W), the chord
        # between the block's extremes above
        kk = kb0 + k
        f_lo = 1.0 / math.sqrt(2.0 * (e + bWmin[kk]))
        f_hi = 1.0 / math.sqrt(2.0 * (e + bWmax[kk]))
        span = bWmax[kk] - bWmin[kk]
        chord = f_lo + (bWmean[kk] - bWmin[kk]) * (f_hi - f_lo) / span if span > 0.0 else f_lo
        ub[k] = bI[kk] * min(f_lo, chord * (1.0 + 1e-12))
        lb[k] = bI[kk] / math.sqrt(2.0 * (e + bWmean[kk])) * (1.0 - 1e-12)
    hi = t + h * (s + ub.sum())
    lo = t + h * (s + lb.sum())
    for _ in range(nb):
        if hi < t_max * (1.0 - _TIME_MARGIN):
            return True
        if lo > t_max * (1.0 + _TIME_MARGIN):
            return False
        k = int(np.argmax(ub - lb))
        if ub[k] - lb[k] <= 0.0:
            break
        ex = 0.0
        for i in range((kb0 + k) * BLOCK, (kb0 + k + 1) * BLOCK):
            ex += I[i] / math.sqrt(2.0 * (e + W[i]))
        hi += h * (ex - ub[k])
        lo += h * (ex - lb[k])
        ub[k] = ex
        lb[k] = ex
    if hi < t_max * (1.0 - _TIME_MARGIN):
        return True
    if lo > t_max * (1.0 + _TIME_MARGIN):
        return False
    return _time_exact(e, zeta0, rec, q, W, I) < t_max


@numba.njit(cache=True)
def _inside(rec: Array, ddq: float, q: Array, W: Array, I: Array, bI: Array, bWmin: Array, bWmax: Array,
            bWmean: Array, apex: Array, t_max: float, lam_zd: float, impact_valid: bool, z_lo: float, z_hi: float,
            dWstep: float, dq_dist: float, I_plus: float, dq2_star: float, lam: float) -> tuple[bool, bool]:
    """``(inside, guard mismatch)`` of the start ``dq2 = dq2* + ddq`` in the column ``rec``."""
    dq2 = rec[_C_DQ] + ddq
    if dq2 <= 0.0 or rec[_C_OK] == 0.0:
        return False, False
    zeta0 = 0.5 * (rec[_C_IX] * dq2) ** 2
    if zeta0 <= 0.0:
        return False, False
    if rec[_C_F0S] + rec[_C_F1S] * 2.0 * zeta0 / (rec[_C_IS] * rec[_C_IS]) < 0.0:
        return False, False
    e = zeta0 - rec[_C_W0]
    if e + rec[_C_MINW] <= 0.0 or rec[_C_BAD] > 0.0 or e < rec[_C_FLO] or e > rec[_C_FHI]:
        return False, False
    zc = (e + rec[_C_WIG]) + rec[_C_PART]
    if zc <= 0.0 or rec[_C_F0C] + rec[_C_F1C] * 2.0 * zc / (rec[_C_IC] * rec[_C_IC]) < 0.0:
        return False, False
    if not _time_ok(e, zeta0, rec, q, W, I, bI, bWmin, bWmax, bWmean, apex, t_max):
        return False, False
    if rec[_C_MISMATCH] > 0.0:
        return False, True
    if not impact_valid:
        return False, False
    z = lam_zd * zc
    d1 = max(dq_dist, abs(math.sqrt(2 * z) / I_plus - dq2_star))
    for _ in range(_budget(d1, lam)):
        if not (z_lo < z <= z_hi):
            return False, False
        z = lam_zd * (z + dWstep)
    return max(dq_dist, abs(math.sqrt(2 * z) / I_plus - dq2_star)) < 1e-4, False


@numba.njit(cache=True)
def _budget(d1: float, lam: float) -> int:
    if d1 <= 1e-4 or not (0.0 < lam < 1.0):
        return 20
    return int(math.ceil(math.log(1e-4 / d1) / math.log(lam))) + 20


def _gait_args(tab: FastTables, xstar: Array, lam: float) -> tuple[Any, ...]:
    zd = tab.zd
    z_lo, z_hi = zd.full_step_interval
    return (zd.q, zd.W, zd.I, tab.block_I, tab.block_Wmin, tab.block_Wmax, tab.block_Wmean, tab.apex,
            float(zd.t_max), float(zd.lam),
            bool(zd.impact_valid), float(z_lo), float(z_hi), float(zd.W_at(zd.q2_minus) - zd.W_at(zd.q2_plus)),
            float(abs(zd.q2_plus - xstar[X_Q2])), float(zd.inertia(zd.q2_plus)), float(xstar[X_DQ2]), float(lam))


@numba.njit(cache=True)
def _inside_batch(col: Array, js: NDArray[np.int64], dds: Array, q: Array, W: Array, I: Array, bI: Array,
                  bWmin: Array, bWmax: Array, bWmean: Array, apex: Array, t_max: float, lam_zd: float,
                  impact_valid: bool, z_lo: float, z_hi: float, dWstep: float, dq_dist: float, I_plus: float,
                  dq2_star: float, lam: float) -> tuple[Any, bool]:
    out = np.zeros(js.shape[0], dtype=np.bool_)
    mismatch = False
    for k in range(js.shape[0]):
        ins, mis = _inside(col[js[k]], dds[k], q, W, I, bI, bWmin, bWmax, bWmean, apex, t_max, lam_zd, impact_valid,
                           z_lo, z_hi, dWstep, dq_dist, I_plus, dq2_star, lam)
        out[k] = ins
        mismatch = mismatch or mis
    return out, mismatch


def inside_batch(tab: FastTables, col: Array, xstar: Array, lam: float, js: NDArray[Any],
                 dds: Array) -> tuple[NDArray[np.bool_], bool]:
    """Inside or not for each start ``(column js[k], ddq2_off dds[k])``; and whether a step met a guard point
    other than the impact-invariant one (then the fast path does not apply)."""
    out, mis = _inside_batch(col, np.asarray(js, dtype=np.int64), np.asarray(dds, dtype=np.float64),
                             *_gait_args(tab, xstar, lam))
    return out, bool(mis)


@numba.njit(cache=True)
def _search_kernel(col: Array, lo_cap: Array, first: float, tol: float, cap_hi: float, q: Array, W: Array,
                   I: Array, bI: Array, bWmin: Array, bWmax: Array, bWmean: Array, apex: Array, t_max: float,
                   lam_zd: float, impact_valid: bool, z_lo: float, z_hi: float, dWstep: float, dq_dist: float,
                   I_plus: float, dq2_star: float, lam: float) -> tuple[Any, Any, Any, int, bool]:
    m = col.shape[0]
    lower = np.full(m, np.nan)
    upper = np.full(m, np.nan)
    capped = np.zeros(m, dtype=np.bool_)
    evals = m
    mismatch = False
    for j in range(m):
        ok0, mis = _inside(col[j], 0.0, q, W, I, bI, bWmin, bWmax, bWmean, apex, t_max, lam_zd, impact_valid, z_lo,
                           z_hi, dWstep, dq_dist, I_plus, dq2_star, lam)
        mismatch = mismatch or mis
        if not ok0:
            continue
        for d in (-1.0, 1.0):
            a = 0.0
            b = np.nan
            h = first
            cp = False
            while True:
                if math.isnan(b):
                    if cp:
                        break
                    cand = a + d * h
                    cap = lo_cap[j] if d < 0 else cap_hi
                    if (d < 0 and cand <= cap) or (d > 0 and cand >= cap):
                        if d < 0:
                            b = cap
                            if abs(b - a) <= tol:
                                break
                            cand = 0.5 * (a + b)
                        else:
                            cand = cap
                elif abs(b - a) > tol:
                    cand = 0.5 * (a + b)
                else:
                    break
                ins, mis = _inside(col[j], cand, q, W, I, bI, bWmin, bWmax, bWmean, apex, t_max, lam_zd,
                                   impact_valid, z_lo, z_hi, dWstep, dq_dist, I_plus, dq2_star, lam)
                mismatch = mismatch or mis
                evals += 1
                if math.isnan(b):
                    if ins:
                        a = cand
                        h *= 2.0
                        if d > 0 and cand >= cap_hi:
                            cp = True
                    else:
                        b = cand
                elif ins:
                    a = cand
                else:
                    b = cand
            if d < 0:
                lower[j] = a
            else:
                upper[j] = a
                capped[j] = cp
    return lower, upper, capped, evals, mismatch


def search_columns(tab: FastTables, col: Array, xstar: Array, lam: float, lo_cap: Array, first: float, tol: float,
                   cap_hi: float) -> tuple[Array, Array, list[bool], int, bool]:
    """The RoA search (grow from ``first``, bisect to ``tol``, upper cap ``cap_hi``) for every column, compiled:
    ``(lower, upper, capped, evaluations, guard mismatch)``."""
    lower, upper, capped, evals, mis = _search_kernel(col, np.asarray(lo_cap, dtype=np.float64), first, tol, cap_hi,
                                                      *_gait_args(tab, xstar, lam))
    return lower, upper, [bool(c) for c in capped], int(evals), bool(mis)
