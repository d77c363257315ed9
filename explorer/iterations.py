"""An IPOPT iteration callback for CasADi's ``nlpsol`` (its ``iteration_callback`` option), for progress
reports of long solves (:func:`explorer.optimize.optimize_gait`'s ``progress``).

A CasADi callback is part of the solver it is built into, so the solver cannot be shared with solves
that want no callback; it costs a Python call per iteration.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca

__all__ = ["IterationCallback"]


class IterationCallback(ca.Callback):
    """Hands ``(iteration, objective)`` of the solve in progress to ``report`` (when set) after each
    IPOPT iteration. ``nx`` and ``ng`` are the sizes of the NLP's decision vector and constraints."""

    def __init__(self, name: str, nx: int, ng: int) -> None:
        ca.Callback.__init__(self)
        self.nx, self.ng, self.iteration = nx, ng, 0
        self.report: Callable[[int, float], None] | None = None
        self.construct(name, {})

    def get_n_in(self) -> int:
        return int(ca.nlpsol_n_out())

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return str(ca.nlpsol_out(i))

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> Any:
        n = ca.nlpsol_out(i)
        if n == "f":
            return ca.Sparsity.scalar()
        if n in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if n in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg: Any) -> list[int]:
        self.iteration += 1
        if self.report is not None:
            self.report(self.iteration, float(arg[1]))
        return [0]
