"""The reduced region of attraction of an n-DOF gait (``three-link``, ``five-link``) at a phase of its step, by the
fast path on the hybrid zero dynamics or by brute force on the compiled walker (docs/models-robustness.md).

The two-link's definition (docs/methods.md#region-of-attraction) with the phase variable ``theta`` for ``q2``: at
the time fraction ``phase`` percent of the closed-loop cycle's step, the starts on the zero-dynamics manifold with
``theta = theta*(p) + d_theta`` (``intervals + 1`` even values in ``[-range_, range_]`` rad) and ``dtheta =
dtheta*(p) + d_dtheta``; a start is inside when the walk never falls and ends within 1e-4 of the fixed point after
the convergence budget (:func:`explorer.model_roa.convergence_steps`). Per ``d_theta`` the lower (<= 0) and upper
(>= 0) ``d_dtheta`` boundaries; a column whose ``d_dtheta = 0`` start is outside is empty (NaN).

- ``brute``: every start walked (:func:`explorer.model_roa.dtheta_bounds`: expanding search 0.01, 0.02, 0.04 ...
  rad/s, then bisection to 1e-4 rad/s; the boundary reported is the last start found inside).
- ``fast``: the tables of :mod:`explorer.analysis.model_zero_dynamics`. For a start at ``theta0`` the walk's first
  step is decided by the one number ``e = zeta0 - W(theta0)`` (``zeta = e + W`` along the step): it falls back
  unless ``e > -min W`` over ``[theta0, theta-]``; the normal force bounds ``e`` below where ``F1 > 0`` and above
  where ``F1 < 0`` (``F0 + F1 2 (e + W) / I^2 >= 0`` at every grid point); the step time ``int I / sqrt(2 (e +
  W))`` falls with ``e``, so heel strike within three nominal periods is a lower bound on ``e`` (Newton from the
  left on the convex time); a geometric failure (hip low, ``|theta| > pi/2``, the five-link's swing foot below the
  ground behind the stance foot) empties the column. After the impact ``zeta+ = lam (e + W(theta-))``, and the
  affine restricted map contracts monotonically towards its fixed point, so the walk is inside when ``zeta+`` lies
  in the full-step interval (the same bounds for a start at ``theta+``) and converges within the budget (walked on
  the scalar map). The boundaries are then exact in ``e`` (no search), converted to ``d_dtheta`` with
  ``dtheta = sqrt(2 (e + W(theta0))) / I(theta0)``, and capped at +-10 rad/s as the brute force's search is.

The fast path assumes the walker's defaults (plant = controller model, no torque limit, level ground, starts on the
manifold). The walker checks the normal force and the geometric conditions at its accepted integration steps, the
fast path at every grid point (2e-4 rad apart): the two can differ where a condition holds only between two of
the walker's steps. A start at 100 % (on the guard) is the impact itself in the fast path; a start beyond the
guard is outside (its swing foot is below the ground).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numba
import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

from ..jsonio import json_safe
from ..model_roa import convergence_steps, dtheta_bounds, roa_setup
from ..model_walk import GaitLike, ModelWalkError
from .columns import BoundaryColumns
from .constants import METHODS
from .model_zero_dynamics import ON_GUARD, ModelZeroDynamics, model_zero_dynamics

__all__ = ["ModelRoAResult", "model_region_of_attraction", "fast_bounds", "first_step_bounds", "fast_inside", "nominal",
           "LIMIT", "CONVERGED"]

Array = NDArray[np.float64]

LIMIT = 10.0  # rad/s: the boundaries are capped here (the brute force's search stops here)
CONVERGED = 1e-4  # the post-impact distance (max norm of the state) to the fixed point that counts as converged
_TIME_RTOL = 1e-12


@dataclass(frozen=True)
class ModelRoAResult(BoundaryColumns):
    """The region at one phase: per ``d_theta`` offset (rad) the lower and upper ``d_dtheta`` boundaries (rad/s,
    NaN for an empty column), the cycle's ``(theta, dtheta)`` there, the oracle's evaluations and the seconds."""

    OFFSETS: ClassVar[str] = "dtheta_offsets"
    gait: str
    model: str
    phase: float
    method: str
    dtheta_offsets: Array
    lower: Array
    upper: Array
    nominal_theta: float
    nominal_dtheta: float
    evaluations: int
    seconds: float

    def to_json(self) -> dict[str, Any]:
        """The region as strict JSON (NaN and infinity as ``null``)."""
        return json_safe({"gait": self.gait, "model": self.model, "phase": self.phase, "method": self.method,
                          "dtheta_offsets": self.dtheta_offsets, "lower": self.lower, "upper": self.upper,
                          "tightest_bound": self.tightest_bound, "tightest_lower": self.tightest_lower,
                          "tightest_upper": self.tightest_upper, "area": self.area,
                          "nominal": {"theta": self.nominal_theta, "dtheta": self.nominal_dtheta},
                          "evaluations": self.evaluations, "seconds": self.seconds})


@numba.njit(cache=True)
def _time(e: float, th0: float, W0: float, I0: float, theta: Array, W: Array, I: Array, i0: int, ig: int,
          thm: float, Wm: float, Im: float) -> float:
    """The step time from ``theta0`` to ``theta-`` with ``zeta = e + W`` (trapezoidal rule on the start, the grid
    points between and the guard point); ``inf`` where ``zeta <= 0``."""
    t = 0.0
    xp, zp = th0, e + W0
    if zp <= 0.0:
        return np.inf
    fp = I0 / math.sqrt(2.0 * zp)
    for k in range(i0, ig + 2):
        if k <= ig:
            x, z, ii = theta[k], e + W[k], I[k]
        else:
            x, z, ii = thm, e + Wm, Im
        if z <= 0.0:
            return np.inf
        f = ii / math.sqrt(2.0 * z)
        t += 0.5 * (x - xp) * (f + fp)
        xp, fp = x, f
    return t


def _time_bound(e_lo: float, t_max: float, th0: float, W0: float, I0: float, theta: Array, W: Array, I: Array,
                i0: int, ig: int, thm: float, Wm: float, Im: float) -> float:
    """The smallest ``e`` above ``e_lo`` whose step time is at most ``t_max`` (``e_lo`` when the time is below it
    just above ``e_lo``), to a relative 1e-12. The time falls with ``e`` and is singular at ``e_lo``: the root is
    bracketed in ``u = log(e - e_lo)`` and found by Brent's method on ``log(t / t_max)``, smooth in ``u``."""
    scale = max(1.0, abs(e_lo))

    def f(u: float) -> float:
        t = _time(e_lo + math.exp(u), th0, W0, I0, theta, W, I, i0, ig, thm, Wm, Im)
        return math.log(t / t_max) if math.isfinite(t) else math.inf

    ua, ub = math.log(1e-12 * scale), math.log(scale)
    fa = f(ua)
    if fa <= 0.0:
        return e_lo
    fb = f(ub)
    while fb > 0.0:
        ua, fa, ub = ub, fb, ub + math.log(2.0)
        fb = f(ub)
    while not math.isfinite(fa):  # the left end of the bracket must have a finite time
        um = 0.5 * (ua + ub)
        fm = f(um)
        ua, fa, ub, fb = (um, fm, ub, fb) if fm > 0.0 else (ua, fa, um, fm)
    u = brentq(f, ua, ub, xtol=1e-13, rtol=1e-13)
    e = e_lo + math.exp(u)
    return e if f(u) <= 0.0 else e_lo + math.exp(u + 1e-12)


@dataclass(frozen=True)
class _Suffix:
    """For every grid index ``i`` up to the last before the guard: over ``[i, ig]`` the minimum of ``W``, the
    largest lower and smallest upper normal-force bound on ``e``, and whether a geometric failure occurs."""

    ig: int
    minW: Array
    fn_lo: Array
    fn_hi: Array
    bad: NDArray[np.bool_]


def _fn_bounds(F0: Array, F1: Array, I: Array, W: Array) -> tuple[Array, Array]:
    """Per point the bound on ``e`` from ``F0 + F1 2 (e + W) / I^2 >= 0`` (lower where ``F1 > 0``, upper where
    ``F1 < 0``; ``+inf`` lower where ``F1 = 0`` and ``F0 < 0``)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(F1 != 0.0, -F0 * I**2 / (2.0 * F1), 0.0) - W
    lo = np.where(F1 > 0.0, z, np.where((F1 == 0.0) & (F0 < 0.0), np.inf, -np.inf))
    hi = np.where(F1 < 0.0, z, np.inf)
    return lo, hi


def _suffix(zd: ModelZeroDynamics) -> _Suffix:
    ig = int(np.searchsorted(zd.theta, zd.theta_minus, side="left")) - 1
    lo, hi = _fn_bounds(zd.F0[:ig + 1], zd.F1[:ig + 1], zd.I[:ig + 1], zd.W[:ig + 1])
    W = zd.W[:ig + 1]
    bad = zd.bad[:ig + 1]
    return _Suffix(ig, np.minimum.accumulate(W[::-1])[::-1].copy(), np.maximum.accumulate(lo[::-1])[::-1].copy(),
                   np.minimum.accumulate(hi[::-1])[::-1].copy(), np.maximum.accumulate(bad[::-1])[::-1].copy())


def first_step_bounds(zd: ModelZeroDynamics, theta0: Array, *, suffix: Any = None) -> tuple[Array, Array, Array,
                                                                                             Array]:
    """For starts at the phases ``theta0``: the open-closed interval ``(lo, hi]`` of ``e = zeta0 - W(theta0)`` whose
    first step reaches the guard point (``lo = inf`` when none), and ``W(theta0)``, ``I(theta0)``."""
    sx = _suffix(zd) if suffix is None else suffix
    th0 = np.asarray(theta0, dtype=np.float64).ravel()
    tab = zd.at(th0)
    W0 = np.array([zd.W_at(x) for x in th0])
    I0 = tab.I
    lo0, hi0 = _fn_bounds(tab.F0, tab.F1, I0, W0)
    atm = zd.at(zd.theta_minus)
    Wm = zd.W_at(zd.theta_minus)
    lom, him = _fn_bounds(atm.F0, atm.F1, atm.I, np.array([Wm]))
    lo = np.full(th0.shape, np.inf)
    hi = np.full(th0.shape, -np.inf)
    for k, x in enumerate(th0):
        if x > zd.theta_minus + ON_GUARD or tab.bad[k]:
            continue
        if x >= zd.theta_minus - ON_GUARD:  # on the guard: the step is the impact
            lo[k], hi[k] = max(-W0[k], lo0[k]), hi0[k]
            continue
        i0 = int(np.searchsorted(zd.theta, x, side="right"))
        if i0 > sx.ig:
            minW, flo, fhi, bad = min(W0[k], Wm), max(lo0[k], lom[0]), min(hi0[k], him[0]), bool(atm.bad[0])
        else:
            minW = min(W0[k], Wm, float(sx.minW[i0]))
            flo, fhi = max(lo0[k], lom[0], float(sx.fn_lo[i0])), min(hi0[k], him[0], float(sx.fn_hi[i0]))
            bad = bool(sx.bad[i0] or atm.bad[0])
        if bad:
            continue
        e_lo = max(-minW, flo)
        if not math.isfinite(e_lo) or e_lo >= fhi:
            continue
        e_t = _time_bound(e_lo, zd.t_max, float(x), float(W0[k]), float(I0[k]), zd.theta, zd.W, zd.I, i0, sx.ig,
                          zd.theta_minus, Wm, float(atm.I[0]))
        lo[k], hi[k] = max(e_lo, e_t), fhi
    return lo, hi, W0, I0


@dataclass(frozen=True)
class _Map:
    """The restricted map after the first step: the full-step interval of ``zeta+`` and the fixed point."""

    zlo: float
    zhi: float
    zstar: float
    I_plus: float
    W_step: float

    def converges(self, zd: ModelZeroDynamics, zeta1: float) -> bool:
        """Whether the walk from the first post-impact energy ``zeta1`` stays in the full-step interval and ends
        within :data:`CONVERGED` of the fixed point after the convergence budget (walked on the scalar map)."""
        if not self.zlo < zeta1 <= self.zhi:
            return False

        def dist(z: float) -> float:
            return zd.speed_scale * abs(math.sqrt(2.0 * z) - math.sqrt(2.0 * self.zstar)) / self.I_plus

        k = convergence_steps(dist(zeta1), zd.lam)
        return dist(self.zstar + zd.lam**k * (zeta1 - self.zstar)) < CONVERGED  # the affine map, k times


def _restricted_map(zd: ModelZeroDynamics, suffix: _Suffix) -> _Map | None:
    if not (zd.lam < 1.0 and zd.impact_valid and zd.zeta_star > 0):
        return None
    lo, hi, W0, I0 = first_step_bounds(zd, np.array([zd.theta_plus]), suffix=suffix)
    zlo, zhi = float(lo[0] + W0[0]), float(hi[0] + W0[0])
    m = _Map(zlo, zhi, zd.zeta_star, float(I0[0]), zd.W_at(zd.theta_minus) - zd.W_at(zd.theta_plus))
    return m if zlo < zd.zeta_star <= zhi else None


def nominal(zd: ModelZeroDynamics, phase: float) -> tuple[float, float]:
    """The limit cycle's ``(theta, dtheta)`` at ``phase`` percent of its step (from the zero dynamics)."""
    x, t = zd.cycle_time()
    th = float(np.interp(phase / 100.0 * t[-1], t, x))
    zeta = zd.zeta_star + zd.W_at(th) - zd.W_at(zd.theta_plus)
    return th, math.sqrt(2.0 * max(zeta, 0.0)) / float(zd.at(th).I[0])


def fast_inside(zd: ModelZeroDynamics, theta0: float, dtheta0: float) -> bool:
    """Whether the start on the manifold at ``(theta0, dtheta0)`` walks to the fixed point (the fast path)."""
    sx = _suffix(zd)
    mp = _restricted_map(zd, sx)
    if mp is None or not dtheta0 > 0:
        return False
    lo, hi, W0, I0 = first_step_bounds(zd, np.array([theta0]), suffix=sx)
    e = 0.5 * (float(I0[0]) * dtheta0) ** 2 - float(W0[0])
    if not lo[0] < e <= hi[0]:
        return False
    return mp.converges(zd, zd.lam * (e + zd.W_at(zd.theta_minus)))


def _edge(ok: Any, inside: float, outside: float) -> float:
    """Bisect in ``e`` between an inside and an outside end to a relative 1e-13; the inside end."""
    for _ in range(200):
        if abs(outside - inside) <= 1e-13 * max(1.0, abs(inside)):
            break
        m = 0.5 * (inside + outside)
        if ok(m):
            inside = m
        else:
            outside = m
    return inside


def _fast_columns(zd: ModelZeroDynamics, th0: Array, dth_nom: float) -> tuple[Array, Array, int]:
    sx = _suffix(zd)
    mp = _restricted_map(zd, sx)
    n = th0.shape[0]
    lower, upper = np.full(n, np.nan), np.full(n, np.nan)
    if mp is None:
        return lower, upper, n
    lo, hi, W0, I0 = first_step_bounds(zd, th0, suffix=sx)
    Wm = zd.W_at(zd.theta_minus)
    # the full-step interval of zeta+ = lam (e + Wm), as a bound on e
    elo_map, ehi_map = mp.zlo / zd.lam - Wm, mp.zhi / zd.lam - Wm
    for k in range(n):
        a, b = max(lo[k], elo_map), min(hi[k], ehi_map)
        e_nom = 0.5 * (I0[k] * dth_nom) ** 2 - W0[k]
        if not a < e_nom <= b:
            continue

        def ok(e: float) -> bool:
            return mp.converges(zd, zd.lam * (e + Wm))

        if not ok(e_nom):
            continue
        ea = a if ok(a + 1e-13 * max(1.0, abs(a))) else _edge(ok, e_nom, a)
        eb = b if (math.isinf(b) or ok(b)) else _edge(ok, e_nom, b)

        def rate(e: float) -> float:
            return math.sqrt(2.0 * max(e + W0[k], 0.0)) / I0[k]

        lower[k] = max(rate(ea) - dth_nom, -LIMIT)
        upper[k] = min(rate(eb) - dth_nom, LIMIT) if math.isfinite(eb) else LIMIT
    return lower, upper, n


def _tables(gait: GaitLike, zd: ModelZeroDynamics | None) -> ModelZeroDynamics:
    """The zero-dynamics tables of ``gait``: ``zd`` (checked to be the gait's) or built."""
    z = model_zero_dynamics(gait) if zd is None else zd
    if z.gait_name != gait.name or z.model != gait.model:
        raise ModelWalkError(f"the zero-dynamics tables are of {z.model} {z.gait_name!r}, not of {gait.model} "
                             f"{gait.name!r}: pass zd=model_zero_dynamics(gait)")
    return z


def fast_bounds(gait: GaitLike, phase: float, d_thetas: Sequence[float] | Array, *,
                zd: ModelZeroDynamics | None = None) -> tuple[Array, Array, float, float]:
    """The fast path's columns at any ``d_theta`` offsets (rad) at ``phase`` percent of the step: the lower and upper
    ``d_dtheta`` boundaries (rad/s, NaN for an empty column) and the cycle's ``(theta, dtheta)`` there. The columns
    of :func:`model_region_of_attraction` (``method="fast"``) are these at its evenly spread offsets."""
    z = _tables(gait, zd)
    th, dth = nominal(z, float(phase))
    lower, upper, _n = _fast_columns(z, th + np.asarray(d_thetas, dtype=np.float64).ravel(), dth)
    return lower, upper, th, dth


def model_region_of_attraction(gait: GaitLike, phase: float, *, range_: float = 0.01, intervals: int = 100,
                               method: str = "fast", zd: ModelZeroDynamics | None = None) -> ModelRoAResult:
    """The reduced region of attraction of the n-DOF ``gait`` at ``phase`` percent of its step (module docstring).
    ``zd`` reuses the zero-dynamics tables across phases (``fast``)."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if isinstance(phase, bool) or not (isinstance(phase, int | float) and 0.0 <= phase <= 100.0):
        raise ValueError(f"phase must be a percentage in [0, 100], got {phase!r}")
    if not (isinstance(range_, int | float) and math.isfinite(range_) and range_ > 0):
        raise ValueError(f"range_ must be a positive number of rad, got {range_!r}")
    if isinstance(intervals, bool) or not isinstance(intervals, int) or intervals < 1:
        raise ValueError(f"intervals must be a whole number >= 1, got {intervals!r}")
    t0 = time.perf_counter()
    offsets = np.linspace(-range_, range_, intervals + 1)
    if method == "fast":
        lower, upper, th, dth = fast_bounds(gait, float(phase), offsets, zd=zd)
        evals = len(offsets)
    else:
        setup = roa_setup(gait, float(phase) / 100.0)
        th, dth = setup.theta, setup.dtheta
        counter = [0]
        bounds = [dtheta_bounds(setup, float(d), limit=LIMIT, counter=counter) for d in offsets]
        lower, upper = np.array([b[0] for b in bounds]), np.array([b[1] for b in bounds])
        evals = counter[0]
    return ModelRoAResult(gait.name, gait.model, float(phase), method, offsets, lower, upper, float(th), float(dth),
                          int(evals), time.perf_counter() - t0)
