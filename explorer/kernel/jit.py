"""Numba compilation options of the walker's kernels, and a view of an array without reference counting."""

from __future__ import annotations

from typing import Any

import numba
from numba.core import cgutils, types
from numba.extending import intrinsic

__all__ = ["jit", "inline", "borrow"]

#: compiled, cached, FMA contraction and NumPy's error model (no zero-division checks)
jit = numba.njit(cache=True, fastmath={"contract"}, error_model="numpy")
#: :data:`jit`, inlined at numba IR level into its callers: the per-stage right-hand side is called ~400 times
#: per walking step, and a call with array arguments costs more than the arithmetic
inline = numba.njit(cache=True, fastmath={"contract"}, error_model="numpy", inline="always")


def _borrow_typer(typingctx: Any, arr: Any) -> Any:
    """A view of ``arr`` without a reference count (null meminfo): the caller keeps ``arr`` alive.

    Numba counts references to every array variable, also inside inlined functions, with atomic
    instructions; in the integration loop, where each stage's inlined right-hand side passes four arrays on,
    those atomics took 35-40 % of the time (``perf``: ``lock inc`` / ``lock dec`` in ``NRT_incref``/``NRT_decref``)
    and serialise the pipeline. On a view with a null meminfo they are skipped."""
    if not isinstance(arr, types.Array):
        return None

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        src = context.make_array(arr)(context, builder, value=args[0])
        out = context.make_array(arr)(context, builder)
        for name in ("nitems", "itemsize", "data", "shape", "strides"):
            setattr(out, name, getattr(src, name))
        out.meminfo = cgutils.get_null_value(out.meminfo.type)
        out.parent = cgutils.get_null_value(out.parent.type)
        return out._getvalue()

    return arr(arr), codegen


borrow: Any = intrinsic(_borrow_typer)
