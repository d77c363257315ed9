"""Passive walking down a slope: the limit cycle by Newton's method on the Poincare map.

The Poincare section is just after impact; ``P(x)`` is one step of :func:`.hybrid.reference_step`
with ``u = 0`` followed by the impact map. The fixed point solves ``P(x*) = x*``; the Floquet
multipliers are the eigenvalues of the finite-difference Jacobian of ``P`` at ``x*`` (one of them
is near zero: perturbing a configuration moves the state off the section).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .hybrid import reference_step
from .model import ModelError, NumericModel, load_model

if TYPE_CHECKING:
    from .gait import Gait

__all__ = ["PassiveGait", "passive_limit_cycle", "poincare_map", "DEFAULT_GUESS"]

Array = NDArray[np.float64]

# Post-impact state of the classic compass gait (Goswami et al. 1998, 3 degree slope) in the
# coordinates of docs/conventions.md [q1, q2, dq1, dq2]; a starting point from which the map is iterated.
DEFAULT_GUESS = np.array([-0.5421, -0.2187, 0.7146, 1.0918])


@dataclass(frozen=True)
class PassiveGait:
    ok: bool
    message: str
    fixed_point: Array
    step_length: float
    step_period: float
    floquet_multipliers: NDArray[np.complex128]
    residual: float
    iterations: int


def poincare_map(model: NumericModel, p: Array, x: Array) -> tuple[Array, float, float]:
    """``(P(x), step duration, step length)``; raises ``ModelError`` if the step fails."""
    r = reference_step(model, p, x)
    if not r.ok or r.impact is None:
        raise ModelError(f"the step from {np.round(x, 5).tolist()} failed: {r.reason}")
    return r.impact.x_plus, r.duration, r.step_length


def _jacobian(model: NumericModel, p: Array, x: Array, h: float) -> Array:
    n = len(x)
    J = np.empty((n, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = h
        J[:, i] = (poincare_map(model, p, x + e)[0] - poincare_map(model, p, x - e)[0]) / (2 * h)
    return J


def passive_limit_cycle(slope: float, *, params: Mapping[str, float] | None = None, guess: Array | None = None,
                        model_name: str = "two-link", warmup_steps: int = 30, tol: float = 1e-11,
                        max_newton: int = 12, fd_step: float = 1e-6) -> PassiveGait:
    """The passive limit cycle on a slope of ``slope`` rad (downhill forward).

    Iterates the map from ``guess`` (default :data:`DEFAULT_GUESS`) for up to ``warmup_steps``
    steps, then polishes with Newton's method using a central-difference Jacobian.
    """
    if not np.isfinite(slope) or not 0.0 < slope < 0.5:
        raise ModelError(f"slope {slope!r} rad is outside (0, 0.5): passive walking needs a downhill slope")
    model = load_model(model_name)
    p = model.parameters({**(params or {}), "gamma": slope})
    x = np.array(DEFAULT_GUESS if guess is None else guess, dtype=float)
    empty = np.full(len(x), np.nan)
    try:
        for _ in range(warmup_steps):
            x_next = poincare_map(model, p, x)[0]
            if np.max(np.abs(x_next - x)) < 1e-6:
                x = x_next
                break
            x = x_next
        iterations = 0
        for iterations in range(1, max_newton + 1):  # noqa: B007 (reported below)
            Px, _, _ = poincare_map(model, p, x)
            F = Px - x
            if np.max(np.abs(F)) < tol:
                break
            J = _jacobian(model, p, x, fd_step)
            x = x - np.linalg.solve(J - np.eye(len(x)), F)
        Px, period, length = poincare_map(model, p, x)
        residual = float(np.max(np.abs(Px - x)))
        mult = np.linalg.eigvals(_jacobian(model, p, x, fd_step)).astype(np.complex128)
    except (ModelError, np.linalg.LinAlgError) as exc:
        return PassiveGait(False, f"no passive gait found: {exc}. Try another slope or a guess closer to the "
                           "limit cycle.", empty, float("nan"), float("nan"), empty.astype(np.complex128),
                           float("nan"), 0)
    mult = mult[np.argsort(-np.abs(mult))]
    ok = residual < 1e-8
    stable = bool(np.max(np.abs(mult)) < 1.0)
    msg = ("passive limit cycle found; " + ("stable" if stable else "unstable")
           + f" (largest |Floquet multiplier| {np.max(np.abs(mult)):.4f}; one multiplier is near zero because "
           "perturbing a configuration moves the state off the post-impact section)")
    if not ok:
        msg = f"Newton did not converge (residual {residual:.2e}); the result is not a limit cycle"
    return PassiveGait(ok, msg, x, length, period, mult, residual, iterations)


def passive_gait(slope: float, *, params: Mapping[str, float] | None = None, samples: int = 200) -> Gait:
    """The passive limit cycle on ``slope`` as a :class:`~explorer.gait.Gait` (``u = 0`` along it):
    a teaching gait whose fitted virtual constraint makes the HZD controller walk the same slope
    with (nearly) no torque."""
    from .gait import GaitError, gait_from_trajectory

    cycle = passive_limit_cycle(slope, params=params)
    if not cycle.ok:
        raise GaitError(cycle.message)
    model = load_model("two-link")
    p = model.parameters({**(params or {}), "gamma": slope})
    from scipy.integrate import solve_ivp

    from .hybrid import flow, guard

    zero = np.zeros(1)
    t = np.linspace(0.0, cycle.step_period, samples)
    sol = solve_ivp(lambda _t, x: flow(model, p, x, zero), (0.0, cycle.step_period), cycle.fixed_point,
                    method="DOP853", rtol=1e-11, atol=1e-12, t_eval=t)
    X = sol.y.T
    assert abs(guard(model, p, X[-1])[0]) < 1e-6
    solver = {"status": "passive limit cycle (Newton on the Poincare map)", "success": True,
              "iterations": cycle.iterations, "residual": cycle.residual,
              "floquet_multipliers": [abs(complex(z)) for z in cycle.floquet_multipliers]}
    return gait_from_trajectory(f"passive-{slope:g}", "two-link", {k: float(v) for k, v in
                                                                    zip(model.parameter_names, p)},
                                t, X, np.zeros(len(t)), objective={"name": "passive", "regularizer": 0.0,
                                                                  "coupling": None},
                                constraints={"preset": "passive", "slope": slope}, solver=solver,
                                notes="passive limit cycle on a downhill slope (u = 0)")
