"""The walker's dense-output records: one row of ``NODE_COLUMNS`` (layout ``NODE_*`` of the generated walker
module) per node, and the three nodes inside a long step."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import dop853 as dp
from ..generated.two_link_walker import (
    NODE_DDY,
    NODE_DY,
    NODE_F,
    NODE_STEP,
    NODE_T,
    NODE_X,
    NODE_Y,
    XQ_DDQ,
    XQ_DQ,
    XQ_Q,
)
from ..generated.two_link_walker import NX as NSTATE
from .jit import jit
from .mechanics import rhs
from .stages import Z_DY, Z_Y

__all__ = ["record_node", "record_inside"]

Array = NDArray[np.float64]


@jit
def record_node(nodes: Array, n: int, k: int, t: float, xq: Array, z: Array, f: Array) -> int:
    """A row of :data:`NODE_COLUMNS` from :data:`XQ_COLUMNS` and the output coordinates ``z`` with their rates
    ``f``."""
    if n >= nodes.shape[0]:
        return n + 1
    nodes[n, NODE_Y] = z[Z_Y]
    nodes[n, NODE_DY] = z[Z_DY]
    nodes[n, NODE_DDY] = f[Z_DY]
    nodes[n, NODE_STEP] = k
    nodes[n, NODE_T] = t
    for i in range(NSTATE):
        nodes[n, NODE_X + i] = xq[XQ_Q + i]
    for i in range(NSTATE // 2):
        nodes[n, NODE_F + i] = xq[XQ_DQ + i]
        nodes[n, NODE_F + NSTATE // 2 + i] = xq[XQ_DDQ + i]
    return n + 1


@jit
def record_inside(nodes: Array, nn: int, k: int, t: float, h: float, frac: float, z: Array, F: Array, zi: Array,
                   fi: Array, xq: Array, mode: int, exact: bool, p: Array, pc: Array, ctl: Array,
                   coef: Array) -> int:
    """Nodes inside a step (dense output ``F`` of ``[t, t + h]``) at ``t + j frac h / 4``, ``j = 1, 2, 3``, so
    that the cubic Hermite resampling of :func:`explorer.simulate.walk` stays accurate over long steps."""
    for j in range(1, 4):
        th = 0.25 * j * frac
        dp.dense_eval(z, F, th, zi)
        rhs(zi, mode, exact, p, pc, ctl, coef, fi, xq)
        nn = record_node(nodes, nn, k, t + th * h, xq, zi, fi)
    return nn
