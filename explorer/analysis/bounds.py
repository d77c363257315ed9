"""Why the published 0.75 m/s gaits cannot exist: two identities of periodic flat-ground walking,
evaluated on gaits, the bounds they give, the passive gait as a reference, and what lifting each
limit alone does at 0.75 m/s.

1. **Momentum identity.** For a point-foot biped with only internal torques, the angular momentum
   about the stance foot changes only by gravity, ``dH/dt = -M_tot g x_cm``; at heel strike it is
   conserved about the new foot, which is ``D`` ahead, so ``H+ = H- - D M_tot v_cm,y(T-)``.
   Periodicity (``H(0+) = H+``) gives ``M_tot g int_0^T x_cm dt = D M_tot |v_cm,y(T-)|``: the centre
   of mass leads the stance foot on average by ``D |v_cm,y(T-)| / (g T)``.
2. **Work and impact loss.** On flat ground the potential energy at ``0+`` and ``T-`` is the same
   (the configurations are mirror images), so the hip's net work over a step,
   ``int u dq1 dt``, equals the kinetic energy lost at heel strike, and
   ``SCOT M_tot g D = int |u dq1| dt >= int u dq1 dt = loss``: the smallest loss of any periodic gait
   at ``(v, D)`` bounds its SCOT from below.

Integrals over a gait use the collocation quadrature of the optimiser (Radau, 30 elements), so the
identities hold to the solver's accuracy on an optimised gait. Numbers only (NumPy, and IPOPT
through :func:`explorer.optimize.optimize_gait` for the bounds); run
``python3 -m explorer.analysis.bounds [--json]`` for the tables of ``docs/feasibility.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..gait import Gait

__all__ = ["com", "angular_momentum", "MomentumCheck", "momentum_identity", "WorkCheck", "work_identity", "LossFloor",
           "impact_loss_floor", "PassiveReference", "passive_reference", "Relaxation", "relaxations",
           "PUBLISHED", "RELAXATIONS", "main"]

Array = NDArray[np.float64]

PUBLISHED = {"speed": 0.75, "step_length": 0.595, "scot": 0.013}  # the published SCOT gait (T = D / v)
IDENTITY_TOL = 1e-2  # the identities hold to 4.4e-3 or better on the built-in gaits
PASSIVE_SLOPES = (2.0, 3.0, 3.25, 3.5)  # degrees; period-one limit cycles from the default guess (4 deg: unstable)
RELAXATIONS = (("none (spec)", "spec"), ("torque bound", "relaxed-torque-free"),
               ("torque slew", "relaxed-slew-free"), ("swing-foot speed", "relaxed-swing-speed-free"),
               ("friction", "relaxed-friction-free"), ("period bounds", "relaxed-period-free"))


def _params(gait: Gait) -> dict[str, float]:
    return {k: float(gait.parameters[k]) for k in ("L", "Lc", "m", "mH", "I", "g", "gamma")}


def com(X: Array, par: dict[str, float]) -> tuple[Array, Array, Array, Array]:
    """Centre of mass ``(x, y, vx, vy)`` of the two-link biped at states ``X`` (rows ``[q1, q2, dq1, dq2]``),
    stance foot at the origin: hip mass at ``L (sin q2, cos q2)``, stance-leg CoM at
    ``(L - Lc) (sin q2, cos q2)``, swing-leg CoM at ``hip - Lc (sin(q2 - q1), cos(q2 - q1))``."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    q1, q2, dq1, dq2 = X.T
    L, Lc, m, mH = par["L"], par["Lc"], par["m"], par["mH"]
    M = mH + 2 * m
    a, da = q2 - q1, dq2 - dq1
    kx = (mH * L + m * (L - Lc) + m * L) / M  # coefficient of (sin q2, cos q2)
    ks = m * Lc / M  # coefficient of -(sin a, cos a)
    x = kx * np.sin(q2) - ks * np.sin(a)
    y = kx * np.cos(q2) - ks * np.cos(a)
    vx = kx * np.cos(q2) * dq2 - ks * np.cos(a) * da
    vy = -kx * np.sin(q2) * dq2 + ks * np.sin(a) * da
    return x, y, vx, vy


def angular_momentum(X: Array, par: dict[str, float]) -> Array:
    """Angular momentum about the stance foot (z, counter-clockwise positive; walking forward makes it
    negative) at states ``X``: the hip and the legs' centres of mass, plus each leg's spin ``I omega``
    (link rates ``-dq2`` and ``-(dq2 - dq1)``)."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    q1, q2, dq1, dq2 = X.T
    L, Lc, m, mH, inertia = par["L"], par["Lc"], par["m"], par["mH"], par["I"]
    a, da = q2 - q1, dq2 - dq1
    hip = (L * np.sin(q2), L * np.cos(q2), L * np.cos(q2) * dq2, -L * np.sin(q2) * dq2)
    st = tuple((L - Lc) / L * c for c in hip)
    sw = (hip[0] - Lc * np.sin(a), hip[1] - Lc * np.cos(a), hip[2] - Lc * np.cos(a) * da, hip[3] + Lc * np.sin(a) * da)
    H = sum(mass * (x * vy - y * vx) for mass, (x, y, vx, vy) in ((mH, hip), (m, st), (m, sw)))
    return np.asarray(H - inertia * dq2 - inertia * da, dtype=float)


def _collocation(gait: Gait) -> tuple[float, Array, Array]:
    c = gait.extra.get("collocation") if gait.extra else None
    if not c:
        raise ValueError(f"gait {gait.name!r} has no collocation solution (only optimised gaits carry one)")
    return float(c["T"]), np.asarray(c["X"], dtype=float), np.asarray(c["U"], dtype=float)


def _integral(values: Array, T: float) -> float:
    """``int_0^T f dt`` by the optimiser's quadrature from ``f`` at its points (element starts + Radau points)."""
    from ..optimize import DEGREE, ELEMENTS, QUAD

    h = T / ELEMENTS
    idx = np.array([[k * DEGREE + r for r in range(1, DEGREE + 1)] for k in range(ELEMENTS)])
    return float(h * np.sum(values[idx] * QUAD[1:]))


@dataclass(frozen=True)
class MomentumCheck:
    gait: str
    lhs: float  # M_tot g int_0^T x_cm dt (N m s)
    rhs: float  # D M_tot |v_cm,y(T-)| (N m s)
    mean_lead: float  # int x_cm dt / T (m)
    vy_minus: float  # v_cm,y(T-) (m/s)
    step_length: float
    step_period: float

    @property
    def relative_error(self) -> float:
        return abs(self.lhs - self.rhs) / max(abs(self.rhs), 1e-300)


def momentum_identity(gait: Gait) -> MomentumCheck:
    """Both sides of ``M_tot g int_0^T x_cm dt = D M_tot |v_cm,y(T-)|`` on an optimised flat-ground gait."""
    par = _params(gait)
    T, X, _U = _collocation(gait)
    M = par["mH"] + 2 * par["m"]
    x, _y, _vx, vy = com(X, par)
    D = float(gait.figures["step_length"])
    lhs = M * par["g"] * _integral(x, T)
    return MomentumCheck(gait.name, lhs, D * M * abs(float(vy[-1])), _integral(x, T) / T, float(vy[-1]), D, T)


def published_momentum(par: dict[str, float], speed: float = PUBLISHED["speed"],
                       step_length: float = PUBLISHED["step_length"]) -> dict[str, float]:
    """What the momentum identity asks of a gait at ``(speed, step_length)``: the mean lead of ``x_cm``
    is ``D |v_cm,y(T-)| / (g T) = v |v_cm,y(T-)| / g``; against it, ``x_cm`` at the heel-strike
    configuration (it runs from minus that value to that value over the step), and the lead an
    inverted pendulum would need (``|v_y| = v tan(alpha)``, the CoM moving at ``v`` on the stance
    leg's circle, ``sin(alpha) = D / 2L``)."""
    alpha = math.asin(step_length / (2 * par["L"]))
    x_impact = float(com(np.array([2 * alpha, alpha, 0.0, 0.0]), par)[0][0])
    vy = speed * math.tan(alpha)
    return {"speed": speed, "step_length": step_length, "step_period": step_length / speed,
            "lead_per_vy_s": speed / par["g"], "x_cm_at_impact": x_impact, "pendulum_vy": vy,
            "pendulum_lead": speed * vy / par["g"]}


@dataclass(frozen=True)
class WorkCheck:
    gait: str
    hip_work: float  # int_0^T u dq1 dt (J)
    impact_loss: float  # KE(T-) - KE(0+) (J)
    scot_energy: float  # SCOT M_tot g D = int |u dq1| dt (J)

    @property
    def relative_error(self) -> float:
        return abs(self.hip_work - self.impact_loss) / max(abs(self.impact_loss), 1e-300)


def _kinetic(X: Array, p: Array) -> Array:
    from ..generated import two_link as mod

    return np.array([float(mod.energy(x[:2], x[2:], p)[0][0]) for x in np.atleast_2d(X)])


def work_identity(gait: Gait) -> WorkCheck:
    """The hip's net work over the step against the kinetic energy lost at heel strike (impact map
    applied to the gait's pre-impact state)."""
    from ..generated import two_link as mod
    from ..model import load_model

    par = _params(gait)
    p = load_model("two-link").parameters(par)
    T, X, U = _collocation(gait)
    q_plus, dq_plus, _imp, _foot = mod.impact_map(X[-1, :2], X[-1, 2:], p)
    loss = float(_kinetic(X[-1], p)[0] - _kinetic(np.concatenate([q_plus, dq_plus]), p)[0])
    M = par["mH"] + 2 * par["m"]
    return WorkCheck(gait.name, _integral(U * X[:, 2], T), loss,
                     float(gait.figures["scot"]) * M * par["g"] * float(gait.figures["step_length"]))


@dataclass(frozen=True)
class LossFloor:
    speed: float
    step_length: float
    preset: str
    found: bool
    status: str
    loss: float  # J (smallest heel-strike loss found)
    scot_floor: float  # loss / (M_tot g D)
    mean_lead: float  # the momentum identity on that gait (m)
    vy_minus: float
    peak_torque: float
    binding: list[str]
    smallest_violation: float
    momentum_error: float  # relative error of the two identities on the gait found: a solution that
    work_error: float  # breaks them exploits the discretisation and is not a physical gait

    @property
    def physical(self) -> bool:
        return self.found and max(self.momentum_error, self.work_error) < IDENTITY_TOL


def impact_loss_floor(speed: float, step_length: float, preset: str,
                      warm_slopes: Sequence[float] = (3.0,)) -> LossFloor:
    """The smallest heel-strike loss IPOPT finds over periodic gaits at ``(speed, step_length)`` under
    ``preset`` (objective ``min-impact-loss``): the optimiser's heuristic guesses, then the passive
    gait of each slope in ``warm_slopes`` (degrees) as a warm start, the smallest loss kept. A local
    optimum, so an upper bound on the true minimum; a preset with fewer limits only lowers it."""
    from ..optimize import optimize_gait
    from ..passive import passive_gait

    r = optimize_gait(speed=speed, step_length=step_length, objective="min-impact-loss", preset=preset)
    for slope_deg in warm_slopes:  # the passive gait of a slope as one more start
        w = optimize_gait(speed=speed, step_length=step_length, objective="min-impact-loss", preset=preset,
                          warm_start=passive_gait(math.radians(slope_deg)), max_attempts=1)
        if w.success and w.gait is not None and (r.gait is None or work_identity(w.gait).impact_loss
                                                 < work_identity(r.gait).impact_loss):
            r = w
    if not r.success or r.gait is None:
        return LossFloor(speed, step_length, preset, False, r.status, math.nan, math.nan, math.nan, math.nan,
                         math.nan, list(r.active), _violation(r), math.nan, math.nan)
    wc = work_identity(r.gait)
    mc = momentum_identity(r.gait)
    par = _params(r.gait)
    weight = (par["mH"] + 2 * par["m"]) * par["g"]
    return LossFloor(speed, step_length, preset, True, r.status, wc.impact_loss,
                     wc.impact_loss / (weight * step_length), mc.mean_lead, mc.vy_minus,
                     float(np.max(np.abs(_collocation(r.gait)[2]))), list(r.active), 0.0, mc.relative_error,
                     wc.relative_error)


@dataclass(frozen=True)
class PassiveReference:
    slope_deg: float
    found: bool
    speed: float
    step_length: float
    step_period: float
    scot_equivalent: float  # M g D sin(gamma) / (M g D)
    largest_multiplier: float


def passive_reference(slope_deg: float) -> PassiveReference:
    """The passive limit cycle of the same model on a slope of ``slope_deg`` degrees: gravity supplies
    ``M g D sin(gamma)`` per step, so its SCOT equivalent is ``sin(gamma)``."""
    from ..passive import passive_limit_cycle

    gamma = math.radians(slope_deg)
    c = passive_limit_cycle(gamma)
    if not c.ok:
        return PassiveReference(slope_deg, False, math.nan, math.nan, math.nan, math.sin(gamma), math.nan)
    return PassiveReference(slope_deg, True, c.step_length / c.step_period, c.step_length, c.step_period,
                            math.sin(gamma), float(np.max(np.abs(c.floquet_multipliers))))


@dataclass(frozen=True)
class Relaxation:
    lifted: str
    preset: str
    found: bool
    status: str
    step_length: float
    step_period: float
    scot: float
    peak_torque: float
    binding: list[str]
    smallest_violation: float  # 0 where a gait was found; else the smallest over the attempts


def _violation(r: Any) -> float:
    return 0.0 if r.success else min((float(a["max_violation"]) for a in r.attempts), default=math.inf)


def relaxations(speed: float = 0.75, which: Sequence[tuple[str, str]] = RELAXATIONS,
                progress: Callable[[str], None] | None = None) -> list[Relaxation]:
    """The SCOT problem at ``speed`` (step length free) with one limit of Table II lifted at a time."""
    from ..optimize import optimize_gait

    out = []
    for lifted, preset in which:
        if progress:
            progress(f"SCOT at {speed:g} m/s, lifted: {lifted} (preset {preset})")
        r = optimize_gait(speed=speed, objective="scot", preset=preset)
        if r.success and r.gait is not None:
            f = r.gait.figures
            out.append(Relaxation(lifted, preset, True, r.status, f["step_length"], f["step_period"], f["scot"],
                                  float(np.max(np.abs(_collocation(r.gait)[2]))), list(r.active), 0.0))
        else:
            out.append(Relaxation(lifted, preset, False, r.status, math.nan, math.nan, math.nan, math.nan,
                                  list(r.active), _violation(r)))
    return out


# --------------------------------------------------------------------------------------------------
# Command line: python3 -m explorer.analysis.bounds [--json]

def _num(x: float, fmt: str) -> str:
    return format(x, fmt) if math.isfinite(x) else "--"


def _clean(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_clean(v) for v in obj]
    return obj


def compute(say: Callable[[str], None], quick: bool = False) -> dict[str, Any]:
    """Every table's numbers; ``quick=True``: the identities on the built-in gaits only (no IPOPT)."""
    from ..builtin import BUILTIN_OBJECTIVES, BUILTIN_SPEED
    from ..gait import load_gait

    t0 = time.perf_counter()

    def step(msg: str) -> None:
        say(f"[{time.perf_counter() - t0:5.0f} s] {msg}")

    names = [f"{o}-{BUILTIN_SPEED:.2f}" for o in BUILTIN_OBJECTIVES]
    gaits = [load_gait(n) for n in names]
    out: dict[str, Any] = {"published": PUBLISHED}
    out["momentum"] = [asdict(momentum_identity(g)) for g in gaits]
    out["published_momentum"] = published_momentum(_params(gaits[0]))
    out["work"] = [asdict(work_identity(g)) for g in gaits]
    if quick:
        return _clean(out)
    v, D = PUBLISHED["speed"], PUBLISHED["step_length"]
    floors = []
    for speed, length, preset in ((BUILTIN_SPEED, gaits[0].figures["step_length"], "spec"),
                                  (v, D, "relaxed-actuator-free"), (v, D, "relaxed-limits-free"),
                                  (v, 0.375, "relaxed-torque-free")):
        step(f"smallest heel-strike loss at {speed:g} m/s, D = {length:.3f} m, preset {preset} (IPOPT)")
        fl = impact_loss_floor(speed, round(float(length), 6), preset)
        floors.append({**asdict(fl), "physical": fl.physical})
    out["loss_floor"] = floors
    step("passive limit cycles on slopes (Newton on the Poincare map)")
    out["passive"] = [asdict(passive_reference(s)) for s in PASSIVE_SLOPES]
    out["relaxations"] = [asdict(r) for r in relaxations(v, progress=step)]
    step("done")
    return _clean(out)


def tables(res: dict[str, Any]) -> str:
    """The results of :func:`compute` as Markdown tables (the sections present in ``res``)."""
    pub = res["published"]
    lines: list[str] = []
    if "momentum" in res:
        lines += _momentum_lines(res)
    if "work" in res:
        lines += _work_lines(res)
    if "loss_floor" in res:
        lines += _floor_lines(res, pub)
    if "passive" in res:
        lines += _passive_lines(res)
    if "relaxations" in res:
        lines += _relaxation_lines(res, pub)
    return "\n".join(lines).strip("\n")


def _table_head(title: str, *columns: str) -> list[str]:
    """A table's title and its Markdown header, each after a blank line."""
    return ["", title, "", "| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]


def _momentum_lines(res: dict[str, Any]) -> list[str]:
    lines = _table_head("Momentum identity on the built-in gaits: M g int x_cm dt = D M |v_cm,y(T-)|",
                        "gait", "D (m)", "T (s)", "M g int x_cm dt (N m s)", "D M abs(v_y(T-)) (N m s)",
                        "relative error", "mean lead of x_cm (m)")
    for m in res["momentum"]:
        err = abs(m["lhs"] - m["rhs"]) / abs(m["rhs"])
        lines.append(f"| {m['gait']} | {m['step_length']:.3f} | {m['step_period']:.3f} | {m['lhs']:.5f} "
                     f"| {m['rhs']:.5f} | {err:.1e} | {m['mean_lead']:.4f} |")
    pm = res["published_momentum"]
    lines += ["", f"What it asks of the published gait (v = {pm['speed']} m/s, D = {pm['step_length']} m, "
              f"T = D / v = {pm['step_period']:.3f} s): mean lead = {pm['lead_per_vy_s']:.4f} s x abs(v_y(T-)); "
              f"x_cm runs from {-pm['x_cm_at_impact']:.4f} to {pm['x_cm_at_impact']:.4f} m over the step; an "
              f"inverted pendulum at v (abs(v_y) = {pm['pendulum_vy']:.3f} m/s) needs a lead of "
              f"{pm['pendulum_lead']:.4f} m"]
    return lines


def _work_lines(res: dict[str, Any]) -> list[str]:
    lines = _table_head("Hip work against heel-strike loss on the built-in gaits", "gait", "int u dq1 dt (J)",
                        "KE(T-) - KE(0+) (J)", "relative error", "SCOT M g D = int abs(u dq1) dt (J)")
    for w in res["work"]:
        err = abs(w["hip_work"] - w["impact_loss"]) / abs(w["impact_loss"])
        lines.append(f"| {w['gait']} | {w['hip_work']:.5f} | {w['impact_loss']:.5f} | {err:.1e} "
                     f"| {w['scot_energy']:.5f} |")
    return lines


def _floor_lines(res: dict[str, Any], pub: dict[str, Any]) -> list[str]:
    def n(f: dict[str, Any], key: str, fmt: str) -> str:
        return _num(f[key] if f[key] is not None else math.nan, fmt)

    lines = _table_head(f"Impact-loss floor (objective min-impact-loss; published SCOT {pub['scot']} at "
                        f"{pub['speed']} m/s, D = {pub['step_length']} m; a floor counts only where both identities "
                        f"hold to {IDENTITY_TOL:g} on the gait found)",
                        "speed (m/s)", "D (m)", "preset", "status", "smallest loss (J)", "SCOT floor",
                        "identity errors (momentum, work)", "mean lead of x_cm (m)", "v_y(T-) (m/s)",
                        "peak torque (N m)", "binding")
    for f in res["loss_floor"]:
        viol = f["smallest_violation"] if f["smallest_violation"] is not None else math.nan
        errors = (f"{n(f, 'momentum_error', '.1e')}, {n(f, 'work_error', '.1e')}"
                  + ("" if f["physical"] or not f["found"] else ": not a physical gait"))
        lines.append(f"| {f['speed']:g} | {f['step_length']:.3f} | {f['preset']} | {f['status']} "
                     f"| {n(f, 'loss', '.3f')} | {n(f, 'scot_floor', '.4f')} | {errors} | {n(f, 'mean_lead', '.4f')} "
                     f"| {n(f, 'vy_minus', '.3f')} | {n(f, 'peak_torque', '.1f')} "
                     f"| {', '.join(f['binding']) if f['found'] else f'smallest violation {viol:.1e}'} |")
    return lines


def _passive_lines(res: dict[str, Any]) -> list[str]:
    lines = _table_head("Passive gait of the same model on a slope", "slope (deg)", "speed (m/s)", "D (m)", "T (s)",
                        "SCOT equivalent sin(gamma)", "largest abs(multiplier)")
    for p in res["passive"]:
        if p["found"]:
            lines.append(f"| {p['slope_deg']:g} | {p['speed']:.3f} | {p['step_length']:.3f} | {p['step_period']:.3f} "
                         f"| {p['scot_equivalent']:.4f} | {p['largest_multiplier']:.3f} |")
        else:
            lines.append(f"| {p['slope_deg']:g} | no limit cycle found | | | {p['scot_equivalent']:.4f} | |")
    return lines


def _relaxation_lines(res: dict[str, Any], pub: dict[str, Any]) -> list[str]:
    lines = _table_head(f"SCOT at {pub['speed']} m/s (D free) with one limit lifted at a time", "limit lifted",
                        "preset", "status", "smallest violation", "D (m)", "T (s)", "SCOT", "peak torque (N m)",
                        "binding")
    for r in res["relaxations"]:
        def n(key: str, fmt: str, r: dict[str, Any] = r) -> str:
            return _num(r[key] if r[key] is not None else math.nan, fmt)
        lines.append(f"| {r['lifted']} | {r['preset']} | {r['status']} | {n('smallest_violation', '.1e')} "
                     f"| {n('step_length', '.3f')} "
                     f"| {n('step_period', '.3f')} | {n('scot', '.4f')} | {n('peak_torque', '.1f')} "
                     f"| {', '.join(r['binding']) if r['found'] else '--'} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python3 -m explorer.analysis.bounds",
                                 description="Momentum and work identities on the built-in gaits, the impact-loss "
                                 "floor of SCOT at the published 0.75 m/s gait, the passive reference, and each "
                                 "limit of Table II lifted alone at 0.75 m/s (about 2-5 minutes).")
    ap.add_argument("--json", action="store_true", help="print the results as JSON instead of tables")
    args = ap.parse_args(argv)
    res = compute(lambda msg: print(msg, file=sys.stderr, flush=True))
    print(json.dumps(res, indent=1) if args.json else tables(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
