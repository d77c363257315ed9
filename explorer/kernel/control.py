"""The walker's step-size control after an accepted DOP853 step: the next step from the error constants of the last
two accepted steps.

The error constant ``C = err / h^8`` of a walking step's flow is far from constant: along ``scot-0.40``'s phase it
dips by up to three orders of magnitude for one step (the leading error term of the zero dynamics changing sign) and
grows tenfold within 0.02 s. Hairer's rule (``h_next = h SAFETY err^-1/8``, at most doubling) reads a dip as room to
grow and the next step is rejected (11 of 36 trial steps on ``scot-0.40``). Here the next step is also held to what
the previous accepted step's error constant allows, ``SAFETY C_prev^-1/8``, i.e. ``C`` is estimated as ``max(C,
C_prev)``: a one-step dip no longer doubles the step (31 trial steps, 6 rejected, at the same global error). The
walking steps after a walk's first replay the previous one's accepted sizes (:func:`explorer.kernel.step.step`), so on
a limit cycle these 6 are rejected once a walk.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import dop853 as dp
from .jit import inline
from .status import NO_IMPACT, OK, UNDERFLOW

__all__ = ["PLAN_STEPS", "next_step", "allowance", "trial_step", "plan_accepted"]

Array = NDArray[np.float64]

# accepted trial steps of a walking step whose sizes the next walking step replays (a plan's length - 1; the two-link
# walker takes ~30 a walking step, the three-link ~12)
PLAN_STEPS = 128


@inline
def next_step(h: float, err: float, rejected: bool, h_allow: float) -> tuple[float, float]:
    """``(h_next, allow)`` after an accepted step ``h`` with error ``err`` (``<= 1``): ``allow = h SAFETY err^-1/8``
    is the step this error constant allows (``inf`` for ``err = 0``), ``h_next = h`` times that factor held to
    ``h_allow / h`` (the previous accepted step's ``allow``; ``inf`` at a phase's first step), in ``[FAC_MIN,
    FAC_MAX]`` (at most 1 right after a rejection). The eighth root by three square roots."""
    f = dp.SAFETY / np.sqrt(np.sqrt(np.sqrt(err))) if err > 0.0 else np.inf
    top = 1.0 if rejected else dp.FAC_MAX
    return h * max(dp.FAC_MIN, min(top, f, h_allow / h)), h * f


@inline
def allowance(h: float, err: float) -> float:
    """The step an accepted step ``h`` with error ``err`` allows, ``h SAFETY err^-1/8`` (``inf`` for ``err = 0``):
    :func:`next_step`'s ``allow``, the same floats, for a caller that needs it only now and then."""
    f = dp.SAFETY / np.sqrt(np.sqrt(np.sqrt(err))) if err > 0.0 else np.inf
    return h * f


@inline
def trial_step(plan: Array, n_plan: int, n_acc: int, h: float, t: float, t_max: float) -> tuple[float, int]:
    """``(size, status)`` of the next trial step from ``t``: the previous walking step's ``n_acc``-th accepted size
    (``plan[1 + n_acc]``) while ``n_acc < n_plan``, else ``h``; cut to end at ``t_max`` (no step past it: a heel
    strike after it is not one within the time allowed). The status is :data:`~.status.OK`, or
    :data:`~.status.NO_IMPACT` when ``t_max`` is reached, :data:`~.status.UNDERFLOW` when the step is below 1e-12 s
    before it.

    A plan (``PLAN_STEPS + 1`` floats) carries step sizes from one walking step to the next: ``plan[0]`` is a count,
    ``plan[1:]`` the sizes of a walking step's accepted trial steps (before an event shortened them), which the next
    one proposes in turn until a trial is rejected (then the step-size control's sizes; the caller sets ``n_plan`` to
    0); it records its own in their place (:func:`plan_accepted`). On a limit cycle the next walking step so takes
    the same accepted steps without the rejected trials."""
    if n_acc < n_plan:
        h = plan[1 + n_acc]
    if t + h > t_max:
        h = t_max - t
        return h, NO_IMPACT if h < 1e-12 else OK
    return h, UNDERFLOW if h < 1e-12 else OK


@inline
def plan_accepted(plan: Array, n_acc: int, h: float) -> int:
    """Record the size ``h`` of a walking step's ``n_acc``-th accepted trial step in its ``plan`` (the first
    :data:`PLAN_STEPS`); returns ``n_acc + 1``."""
    if n_acc < PLAN_STEPS:
        plan[1 + n_acc] = h
        plan[0] = n_acc + 1
    return n_acc + 1
