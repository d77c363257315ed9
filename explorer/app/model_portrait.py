"""The phase portrait of an n-DOF walk (``three-link``, ``five-link``) in its phase variable: ``(theta, dtheta)``,
``theta = c . q`` the quantity that increases monotonically over the step (docs/methods.md), with the walk's
closed-loop limit cycle under the same settings and its Floquet multipliers (the eigenvalues of the Poincare
map's Jacobian at the fixed point: the walk is stable when all are inside the unit circle); a compared walk and
its cycle are drawn in orange. The cycles are found in a background thread (a Newton solve of walks: a fraction of
a second once the walker is compiled) and kept per gait and settings; the drawing is
:func:`.portrait.portrait_svg`'s."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..model_trajectory import ModelTrajectory
from .portrait import CyclePortrait, portrait_svg

__all__ = ["CycleCurve", "cycle_curve", "phase_of", "ModelPortrait", "multipliers_text"]

Array = NDArray[np.float64]
B_COLOR = "#ff7f0e"


@dataclass(frozen=True)
class CycleCurve:
    """One step of a gait's closed-loop limit cycle in ``(theta, dtheta)`` and its Floquet multipliers (largest
    magnitude first)."""

    theta: Array
    dtheta: Array
    multipliers: NDArray[np.complex128]


def _cvec(gait: Any, options: Any) -> Array:
    from ..model_walk import ModelWalkProblem

    return np.asarray(ModelWalkProblem.build(gait, options).cvec, dtype=float)


def phase_of(traj: ModelTrajectory, cvec: Array) -> tuple[Array, Array]:
    """``(theta, dtheta)`` along the walk ``traj``."""
    return traj.q @ cvec, traj.dq @ cvec


def cycle_curve(gait: Any, options: Any) -> CycleCurve:
    """The closed-loop limit cycle of ``gait`` under ``options`` (:func:`explorer.model_cycle.closed_loop_cycle`)
    and one step of it, walked from its fixed point; :class:`explorer.model_walk.ModelWalkError` when the gait
    has no cycle under these settings (it falls)."""
    from ..model_cycle import closed_loop_cycle
    from ..model_walk import ModelWalkProblem, walk

    cyc = closed_loop_cycle(gait, options=options)
    pr = ModelWalkProblem.build(gait, options)
    w = walk(gait, 1, problem=pr, x0=cyc.cycle.x_star, record=True)
    X = w.node_states()
    n, c = pr.n, np.asarray(pr.cvec, dtype=float)
    mult = np.asarray(cyc.cycle.multipliers)
    return CycleCurve(X[:, :n] @ c, X[:, n:] @ c, mult[np.argsort(-np.abs(mult), kind="stable")])


def multipliers_text(curve: CycleCurve, shown: int = 3) -> str:
    """``|lambda| = 0.775, 0.035, 0.035 (stable)``: the largest magnitudes."""
    mags = np.abs(curve.multipliers)
    verdict = "stable" if mags.size and mags[0] < 1.0 else "unstable"
    return f"|λ| = {', '.join(f'{v:.3g}' for v in mags[:shown])} ({verdict})"


class ModelPortrait(CyclePortrait):
    """One client's n-DOF phase portrait (an HTML element made in the current GUI container, hidden until a
    walk is shown)."""

    def __init__(self, gui: Any, gone: Callable[[], bool]) -> None:
        super().__init__(gui, gone, visible=False)
        self._walks: list[tuple[ModelTrajectory, Any, Any, Any]] = []  # (walk, gait, options, key) A then B
        self._cvec: dict[str, Array] = {}  # per model: theta = cvec . q

    def update(self, walks: list[tuple[ModelTrajectory, Any, Any, Any]], k: int) -> None:
        """New walks ``(trajectory, gait, walk options, cache key)``: drawn now, their cycles found if not known."""
        self._walks, self._k = walks, k
        for _, gait, options, key in walks:
            self._find_once(key, partial(cycle_curve, gait, options), str)
        self.redraw()

    def _shows(self, key: Any) -> bool:
        return any(key == w[3] for w in self._walks)

    def cycle(self, key: Any) -> CycleCurve | str | None:
        """The cycle of ``key``, why there is none, or ``None`` while it is being found."""
        with self._lock:
            found: CycleCurve | str | None = self._cycles.get(key)
            return found

    def _draw(self) -> None:
        walks = self._walks
        if not walks:
            return
        parts: list[str] = []
        curves: list[CycleCurve | None] = []
        for i, (traj, _gait, _options, key) in enumerate(walks):
            found = self.cycle(key)
            label = "A" if i == 0 else "B"
            if isinstance(found, CycleCurve):
                curves.append(found)
                parts.append(f"{label} {traj.gait_name}: Floquet multipliers {multipliers_text(found)}")
            else:
                curves.append(None)
                parts.append(f"{label} {traj.gait_name}: " + ("finding the limit cycle..." if found is None
                                                             else f"no limit cycle ({found})"))
        model = walks[0][0].model
        if model not in self._cvec:
            self._cvec[model] = _cvec(walks[0][1], walks[0][2])
        cvec = self._cvec[model]
        theta, dtheta = phase_of(walks[0][0], cvec)
        extra: list[tuple[Array, Array, str, bool]] = []
        if len(walks) > 1:
            bt, bd = phase_of(walks[1][0], cvec)
            for v in np.unique(walks[1][0].step):  # one line per step, as the first walk's
                idx = walks[1][0].step == v
                extra.append((bt[idx], bd[idx], B_COLOR, False))
            b = curves[1]
            if b is not None:
                extra.append((b.theta, b.dtheta, B_COLOR, True))
        a = curves[0]
        cyc = (a.theta, a.dtheta) if a is not None else None
        legend = ("<span style='color:#1f77b4'>━</span> walk A &nbsp; <span style='color:#555'>╍</span> its limit "
                  "cycle" + (f" &nbsp; <span style='color:{B_COLOR}'>━ ╍</span> walk B, its cycle" if len(walks) > 1
                             else "") + " &nbsp; <span style='color:#d62728'>●</span> cursor")
        text = portrait_svg(theta, dtheta, cyc, self._k, note="<br>".join(parts), axes=("θ (rad)", "dθ/dt (rad/s)"),
                            title=f"Phase portrait of {walks[0][0].model} (θ, dθ/dt), θ = c·q", legend=legend,
                            extra=extra, steps=walks[0][0].step)
        if self.html.content != text:
            self.html.content = text
