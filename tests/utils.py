"""One tolerance helper for every test: rejects NaN and infinities, reports the worst entry."""

from __future__ import annotations

from typing import Any

import numpy as np


def assert_close(actual: Any, expected: Any, *, rtol: float = 1e-10, atol: float = 1e-12, what: str = "") -> None:
    a = np.asarray(actual, dtype=float)
    b = np.asarray(expected, dtype=float)
    assert a.shape == b.shape, f"{what}: shape {a.shape} != {b.shape}"
    assert np.all(np.isfinite(a)), f"{what}: non-finite values in actual: {a}"
    assert np.all(np.isfinite(b)), f"{what}: non-finite values in expected: {b}"
    err = np.abs(a - b)
    tol = atol + rtol * np.abs(b)
    if not np.all(err <= tol):
        i = np.unravel_index(np.argmax(err - tol), err.shape)
        raise AssertionError(f"{what}: worst entry {i}: {a[i]!r} vs {b[i]!r} (|diff| {err[i]:.3e}, "
                             f"tolerance {tol[i]:.3e})")


def random_state(rng: np.random.Generator, n: int, scale: float = 0.6) -> tuple[np.ndarray, np.ndarray]:
    return rng.uniform(-scale, scale, n), rng.uniform(-2.0, 2.0, n)


def random_parameters(rng: np.random.Generator, module: Any) -> np.ndarray:
    """Defaults scaled by random factors in [0.7, 1.3] that respect the model's relations."""
    while True:
        p = np.array(module.DEFAULTS, dtype=float) * rng.uniform(0.7, 1.3, len(module.DEFAULTS))
        values = dict(zip(module.PARAMETERS, p))
        if "gamma" in values:
            values["gamma"] = 0.0
            p[module.PARAMETERS.index("gamma")] = 0.0
        if all((values[a] <= values[b]) for a, _, b, _ in module.RELATIONS):
            return p


def evaluate_dag(exprs: list[Any], values: dict[Any, float]) -> np.ndarray:
    """Evaluate SymPy expressions numerically by walking their DAG once (each shared node once).

    An independent reference for the generated code: no printing, no common-subexpression
    elimination, no lambdify; plain floating-point arithmetic on the expression tree.
    """
    import math

    import sympy as sp

    memo: dict[Any, float] = {}

    def ev(root: Any) -> float:
        stack = [root]
        while stack:
            node = stack[-1]
            if node in memo:
                stack.pop()
                continue
            if node.is_Symbol:
                memo[node] = float(values[node])
                stack.pop()
                continue
            if node.is_Number:
                memo[node] = float(node)
                stack.pop()
                continue
            pending = [a for a in node.args if a not in memo]
            if pending:
                stack.extend(pending)
                continue
            args = [memo[a] for a in node.args]
            if isinstance(node, sp.Add):
                val = math.fsum(args)
            elif isinstance(node, sp.Mul):
                val = math.prod(args)
            elif isinstance(node, sp.Pow):
                val = args[0] ** args[1]
            elif isinstance(node, sp.sin):
                val = math.sin(args[0])
            elif isinstance(node, sp.cos):
                val = math.cos(args[0])
            elif isinstance(node, sp.tan):
                val = math.tan(args[0])
            else:
                raise TypeError(f"cannot evaluate {type(node).__name__}")
            memo[node] = val
            stack.pop()
        return memo[root]

    return np.array([ev(sp.sympify(e)) for e in exprs], dtype=float)


def boundary_probes(lower: np.ndarray, upper: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """Starts either side of every finite RoA boundary: column ``j`` and offset pairs (2 tolerances inside,
    about 2 tolerances outside), inside first, for checking a fast boundary against the walker."""
    js: list[int] = []
    dd: list[float] = []
    for j in range(len(lower)):
        for b, out in ((lower[j], -1), (upper[j], 1)):
            if np.isfinite(b):
                js += [j, j]
                dd += [b - out * 2 * tolerance, b + out * tolerance * 2.01]
    return np.array(js), np.array(dd)


def compiled_signatures(dispatcher: Any) -> set[str]:
    """The signatures a numba dispatcher is compiled for: those it holds in this process and those its cache index
    lists (a kernel loaded from numba's cache links its callees' code in, and their dispatchers then hold none)."""
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    cached = cache_file._load_index() if cache_file is not None else {}
    return {str(sig) for sig in dispatcher.signatures} | {str(key[0]) for key in cached}


def literal_signatures(*modules: Any) -> list[str]:
    """The compiled signatures (:func:`compiled_signatures`) with a literal argument type among the numba dispatchers
    defined in ``modules``: a kernel called with a literal (``f(x, 1)``, a module-level int) is compiled again for it,
    besides the compile for its variables' types; a walk should leave none."""
    from numba.core.registry import CPUDispatcher

    found = []
    for mod in modules:
        for name, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher):
                found += [f"{mod.__name__}.{name}{sig}" for sig in compiled_signatures(obj) if "Literal" in sig]
    return found
