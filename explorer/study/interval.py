"""The interval rule of a grid study: at a fixed speed, stop solving step lengths past the band of gaits.

At each speed of the feasible grid (docs/correlation.md) the step lengths with a gait form one
interval, which starts at the shortest step length of the grid and ends where the peak torque needed
exceeds the limit; every longer step length fails the per-point feasibility screen
(``screened-infeasible``), first with a smallest peak torque above the limit, then, further out, with no
gait at any torque, which IPOPT needs hundreds of iterations to declare. The rule: once a speed has a
gait at ``D_g`` and the :data:`CONFIRM` step lengths of the grid just after ``D_g`` (at that speed) are
both ``screened-infeasible``, the longer step lengths at that speed are not solved; they are stored as
failed attempts with status :data:`INTERVAL_STATUS` and a message naming the evidence. The second of the
confirming points is the re-test of the boundary: one infeasible point alone does not end a speed.

The rule is evidence, not proof (like the feasibility screen it relies on): it assumes the set of
step lengths with a gait is an interval at each speed, which holds at every one of the 55 speeds of
the feasible grid for both objectives. It is on by default (``run_grid(interval_rule=True)``) and
``study grid --no-interval-rule`` solves every point. A speed with no gait yet is never cut, nor is
anything below its last gait; a failure of another kind (a solve that did not converge) is not
evidence and breaks the confirming run. The decisions depend only on the stored outcomes, not on
the order in which results arrive: a point is held back (another point is solved meanwhile) while a
result in flight could still rule it out.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

__all__ = ["INTERVAL_STATUS", "CONFIRM", "EVIDENCE_STATUSES", "IntervalRule"]

INTERVAL_STATUS = "beyond-feasible-interval"
CONFIRM = 2  # consecutive screened-infeasible step lengths after a speed's last gait
EVIDENCE_STATUSES = frozenset({"screened-infeasible"})  # the per-point feasibility screen's verdict

_GAIT, _INFEASIBLE, _OTHER = "gait", "infeasible", "other"


@dataclass
class IntervalRule:
    """The rule over the step lengths ``lengths[iv]`` (sorted lattice indices ``iD``) of each speed.

    :meth:`observe` records an outcome; :meth:`cut` says whether a point is ruled out (with the reason)
    on the outcomes known; :meth:`held` whether it may be once the results in flight are known."""

    lengths: Mapping[int, list[int]]
    confirm: int = CONFIRM
    outcomes: dict[tuple[int, int], str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.confirm < 1:
            raise ValueError(f"confirm = {self.confirm} must be >= 1")
        self._pos = {iv: {iD: k for k, iD in enumerate(ids)} for iv, ids in self.lengths.items()}

    @classmethod
    def for_points(cls, points: Iterable[tuple[int, int]], confirm: int = CONFIRM) -> IntervalRule:
        lengths: dict[int, list[int]] = {}
        for iv, iD in points:
            lengths.setdefault(iv, []).append(iD)
        return cls({iv: sorted(ids) for iv, ids in lengths.items()}, confirm)

    def observe(self, iv: int, iD: int, ok: bool, status: str) -> None:
        """Record the outcome of a point (a gait, the screen's infeasibility verdict, or anything else)."""
        if status == INTERVAL_STATUS:
            return  # a point the rule cut is no evidence of its own
        self.outcomes[(iv, iD)] = _GAIT if ok else _INFEASIBLE if status in EVIDENCE_STATUSES else _OTHER

    def _boundary(self, iv: int, iD: int, outcomes: Mapping[tuple[int, int], str]) -> tuple[int, list[int]] | None:
        """``(D_g, confirming step lengths)`` if ``outcomes`` rule out ``(iv, iD)``, else None."""
        ids = self.lengths.get(iv)
        if ids is None or iD not in self._pos[iv]:
            return None
        k = self._pos[iv][iD]
        gaits = [j for j in range(k) if outcomes.get((iv, ids[j])) == _GAIT]
        if not gaits:
            return None
        g = gaits[-1]
        after = ids[g + 1:g + 1 + self.confirm]
        if len(after) < self.confirm or g + self.confirm >= k:
            return None
        if all(outcomes.get((iv, j)) == _INFEASIBLE for j in after):
            return ids[g], after
        return None

    def cut(self, iv: int, iD: int) -> tuple[int, list[int]] | None:
        """``(iD of the last gait, the confirming iDs)`` when the known outcomes rule ``(iv, iD)`` out."""
        return self._boundary(iv, iD, self.outcomes)

    def held(self, iv: int, iD: int, in_flight: Iterable[tuple[int, int]]) -> bool:
        """Whether ``(iv, iD)`` is not ruled out now but would be if the results in flight at its speed
        (below it) were infeasible, after an infeasible result is already known past the speed's last
        gait: solving it now could be wasted, so another point is solved first."""
        if self.cut(iv, iD) is not None:
            return False
        below = [(a, b) for a, b in in_flight if a == iv and b < iD]
        if not below:
            return False
        ids = self.lengths.get(iv, [])
        known_gaits = [j for j in ids if j < iD and self.outcomes.get((iv, j)) == _GAIT]
        last = known_gaits[-1] if known_gaits else None
        if last is None or not any(self.outcomes.get((iv, j)) == _INFEASIBLE for j in ids if last < j < iD):
            return False
        assumed = dict(self.outcomes)
        assumed.update({pt: _INFEASIBLE for pt in below})
        return self._boundary(iv, iD, assumed) is not None

    def reason(self, iv: int, iD: int, speed: float, dD: float) -> str:
        """The stored message of a point the rule cut."""
        found = self.cut(iv, iD)
        assert found is not None
        g, after = found
        shown = ", ".join(f"{j * dD:g} m" for j in after)
        return (f"not solved (interval rule): at {speed:g} m/s the gaits end at D = {g * dD:g} m and the next "
                f"{len(after)} step lengths ({shown}) failed the feasibility screen; the step lengths with a gait "
                "at a fixed speed form an interval, so longer ones are taken as infeasible (evidence, not proof: "
                "study grid --no-interval-rule solves every point)")
