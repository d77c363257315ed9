"""What both gait NLPs (:mod:`.nlp`, two-link; :mod:`.ndof_nlp`, three-link and five-link) share in putting
their problem together: the constraint vector collected row by row with its bounds and names, the IPOPT
options and the record of a built NLP (:class:`BuiltNLP`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

__all__ = ["ConstraintRows", "BuiltNLP", "ipopt_options", "numel"]

Array = NDArray[np.float64]


@dataclass
class ConstraintRows:
    """``lo <= expr <= hi`` rows added one named block at a time (:meth:`add`), then the NLP's ``g`` with its
    element-wise bounds and one name per element (:meth:`assemble`)."""

    exprs: list[Any] = field(default_factory=list)
    lo: list[float] = field(default_factory=list)
    hi: list[float] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    size: int = 0  # the elements added so far (the next row's first index in ``g``)

    def add(self, name: str, expr: Any, lo: float, hi: float) -> None:
        self.exprs.append(expr)
        self.lo.append(lo)
        self.hi.append(hi)
        self.names.append(name)
        self.size += numel(expr)

    def assemble(self) -> tuple[Any, Array, Array, list[str]]:
        """``(g, lbg, ubg, g_names)``, every block's bounds repeated over its elements."""
        sizes = [numel(e) for e in self.exprs]
        g_names = [nm for nm, size in zip(self.names, sizes) for _ in range(size)]
        lbg = np.concatenate([np.full(size, lo) for lo, size in zip(self.lo, sizes)])
        ubg = np.concatenate([np.full(size, hi) for hi, size in zip(self.hi, sizes)])
        return ca.vertcat(*self.exprs), lbg, ubg, g_names


@dataclass(frozen=True)
class BuiltNLP:
    """An NLP built once for one problem structure and its IPOPT solver: ``solver(x0=, p=, lbx=lbz, ubx=ubz,
    lbg=lbg, ubg=ubg)``. ``index``: where each block of the decision vector starts (``"npt"``: the points);
    ``g_names`` and ``z_names``: the constraint each row of ``g`` and each variable's bounds are (``""``: none);
    ``hzd``: the Bezier degree of the virtual constraints inside the NLP (0: not HZD-consistent)."""

    objective: str
    preset: str
    hzd: int
    solver: Any
    n_z: int
    lbz: Array
    ubz: Array
    lbg: Array
    ubg: Array
    index: dict[str, Any]
    g_names: list[str]
    z_names: tuple[str, ...]
    build_time_s: float


def numel(expr: Any) -> int:
    """The elements of a row's expression (a CasADi matrix, or a scalar)."""
    return int(expr.numel()) if hasattr(expr, "numel") else 1


def ipopt_options(max_iter: int, **extra: Any) -> dict[str, Any]:
    """The IPOPT options of the gait NLPs (silent, MUMPS, adaptive barrier, tolerance 1e-9, acceptable 1e-6),
    with ``extra`` CasADi / IPOPT options added."""
    return {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": max_iter,
            "ipopt.tol": 1e-9, "ipopt.acceptable_tol": 1e-6, "ipopt.linear_solver": "mumps",
            "ipopt.mu_strategy": "adaptive", **extra}
