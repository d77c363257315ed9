"""Strict JSON in and out: what every file reader and every ``--json`` output of explorer goes through.

Reading (:func:`loads_strict`) refuses what the standard library would let through or turn into a
traceback: ``NaN``/``Infinity`` (not JSON), integers of more than :data:`MAX_INT_DIGITS` digits (no
finite float has more), numbers beyond the float range (``1e999``), nesting deeper than
:data:`MAX_DEPTH`, and text that is not JSON; each raises :class:`JSONInputError` with the source
and the reason. Writing (:func:`dumps_strict`)
emits strict JSON only: non-finite floats become ``null`` (:func:`json_safe`), so that a reader in
any language can parse the output.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

__all__ = ["JSONInputError", "MAX_DEPTH", "MAX_INT_DIGITS", "dumps_strict", "json_number", "json_safe", "loads_strict"]

MAX_DEPTH = 64  # containers inside containers; a gait file needs 3
MAX_INT_DIGITS = 400  # the largest finite float, 1.8e308, has 309 digits


class JSONInputError(ValueError):
    """Text that is not strict JSON within the limits; the message names the source and the reason."""


def _constant(name: str) -> Any:
    raise JSONInputError(f"{name} is not JSON (write a finite number or null)")


def _integer(text: str) -> int:
    digits = len(text.lstrip("-"))
    if digits > MAX_INT_DIGITS:
        raise JSONInputError(f"an integer of {digits} digits is too large (limit {MAX_INT_DIGITS} digits)")
    return int(text)


def _float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise JSONInputError(f"the number {text[:40]} is too large for a float")
    return value


def _depth_ok(value: Any) -> bool:
    """Whether ``value`` nests at most :data:`MAX_DEPTH` containers deep (iterative: no recursion limit)."""
    level = [value]
    for _ in range(MAX_DEPTH):
        nxt: list[Any] = []
        for v in level:
            if isinstance(v, dict):
                nxt.extend(x for x in v.values() if isinstance(x, dict | list))
            elif isinstance(v, list):
                nxt.extend(x for x in v if isinstance(x, dict | list))
        if not nxt:
            return True
        level = nxt
    return False


def loads_strict(text: str | bytes, *, source: str = "input") -> Any:
    """Parse strict JSON; raises :class:`JSONInputError` naming ``source`` and what is wrong."""
    try:
        data = json.loads(text, parse_constant=_constant, parse_int=_integer, parse_float=_float)
    except JSONInputError as exc:
        raise JSONInputError(f"{source}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise JSONInputError(f"{source}: not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})") \
            from None
    except RecursionError:
        raise JSONInputError(f"{source}: nested too deeply to be read (limit {MAX_DEPTH} levels)") from None
    except UnicodeDecodeError as exc:
        raise JSONInputError(f"{source}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except ValueError as exc:  # e.g. the interpreter's limit on integer digits
        raise JSONInputError(f"{source}: not usable JSON ({exc})") from None
    if not _depth_ok(data):
        raise JSONInputError(f"{source}: nested too deeply (limit {MAX_DEPTH} levels)")
    return data


def json_number(v: float) -> float | None:
    """``v`` as a float of strict JSON: ``None`` for NaN and infinities."""
    return float(v) if math.isfinite(v) else None


def json_safe(obj: Any) -> Any:
    """``obj`` with non-finite floats replaced by ``None``, tuples and arrays by lists (strict JSON)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Mapping):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if obj is None or isinstance(obj, str | int | bool):
        return obj
    if hasattr(obj, "tolist"):  # NumPy arrays and scalars
        return json_safe(obj.tolist())
    try:
        return json_safe(float(obj))
    except (TypeError, ValueError):
        return str(obj)


def dumps_strict(obj: Any, **kwargs: Any) -> str:
    """``json.dumps`` of :func:`json_safe` ``(obj)``, never ``NaN`` or ``Infinity``."""
    return json.dumps(json_safe(obj), allow_nan=False, **kwargs)
