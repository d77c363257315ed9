"""The objectives of the gait NLP, one registry: what each integrates, with which slack variables,
and which terms are added to it.

Every objective carries ``RATE_WEIGHT * int (du/dt)^2 dt`` (except ``min-impact-loss``, whose value
must be the loss alone), which damps the ringing of the degree-3 torque polynomials at the torque
bound without changing the optimum visibly; the coupling objectives add ``REGULARIZER * int u^2 dt``.
Both weights are recorded in the gait. The reported SCOT and ``J_coup`` are recomputed from the
solution's polynomials, never taken from the slacks.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

__all__ = ["Slack", "Objective", "OBJECTIVE_REGISTRY", "OBJECTIVES", "RATE_WEIGHT", "REGULARIZER", "objective",
           "objective_help"]

RATE_WEIGHT = 1e-8  # weight of int (du/dt)^2 dt added to every objective (recorded)
REGULARIZER = 1e-4  # weight of int u^2 dt added to the coupling objectives (recorded in the gait)


class Slack(Enum):
    """The slack variables an objective adds to the NLP (``S`` in the decision vector)."""

    NONE = "none"
    POWER = "power"  # sigma_i >= +-u dq1 at every point (SCOT: int |u dq1| dt)
    ABS_COUPLING = "abs-coupling"  # sigma_i >= +-s w B3 at every point
    SPLIT = "split"  # c = c+ - c-, c+ c- <= 0 at every point (maximise int |c| dt)
    PEAK = "peak"  # one sigma >= +-u_i (the peak torque)


@dataclass(frozen=True)
class Objective:
    """One objective of the NLP. ``integrand`` is what the objective integrates (or minimises);
    ``regularized``: ``REGULARIZER * int u^2 dt`` is added; ``coupling``: ``"signed"``, ``"absolute"``
    or ``None``; ``torque_limited``: the preset's torque bound holds (not for the peak-torque problem,
    whose objective that bound is)."""

    name: str
    description: str
    integrand: str
    slack: Slack = Slack.NONE
    regularized: bool = False
    coupling: str | None = None
    torque_limited: bool = True
    rate_term: bool = True

    @property
    def regularizer(self) -> float:
        return REGULARIZER if self.regularized else 0.0

    @property
    def rate_weight(self) -> float:
        return RATE_WEIGHT if self.rate_term else 0.0


OBJECTIVE_REGISTRY: dict[str, Objective] = {o.name: o for o in (
    Objective("scot", "specific cost of transport", "1/(M_tot g D) int |u dq1| dt", Slack.POWER),
    Objective("torque2", "squared hip torque", "int u^2 dt"),
    Objective("max-coupling", "maximise the signed coupling", "-J_coup = -int s w B3 dt", regularized=True,
              coupling="signed"),
    Objective("min-coupling", "minimise the signed coupling", "J_coup = int s w B3 dt", regularized=True,
              coupling="signed"),
    Objective("max-abs-coupling", "maximise the absolute coupling", "-int |s w B3| dt", Slack.SPLIT,
              regularized=True, coupling="absolute"),
    Objective("min-abs-coupling", "minimise the absolute coupling", "int |s w B3| dt", Slack.ABS_COUPLING,
              regularized=True, coupling="absolute"),
    Objective("min-peak-torque", "the smallest torque bound admitting a gait (feasibility)", "max |u|",
              Slack.PEAK, torque_limited=False),
    Objective("min-impact-loss", "the heel-strike loss per M_tot g D (a SCOT floor)",
              "(E(T-) - E(0+)) / (M_tot g D)", rate_term=False),
)}
OBJECTIVES = tuple(OBJECTIVE_REGISTRY)


def objective(name: str) -> Objective:
    """The registered objective ``name``; ``ValueError`` naming the known ones otherwise."""
    try:
        return OBJECTIVE_REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown objective {name!r} (known: {', '.join(OBJECTIVES)})") from None


def objective_help() -> str:
    """``name (description)`` for every objective, for a command line's help."""
    return ", ".join(f"{o.name} ({o.description})" for o in OBJECTIVE_REGISTRY.values())
