"""A safe, compact JSON form of SymPy expressions, for the on-disk cache.

Expressions are stored as a table of nodes (a DAG: a shared subexpression is stored once) built
only from a fixed list of node types; loading never evaluates text (no ``eval``, no pickle,
no ``sympify`` of strings), and anything outside the list is refused.
"""

from __future__ import annotations

from typing import Any

import sympy as sp

__all__ = ["ExpressionTable", "FormatError"]


class FormatError(ValueError):
    """A cache or data file that does not have the expected form."""


_FUNCS: dict[str, Any] = {"Add": sp.Add, "Mul": sp.Mul, "Pow": sp.Pow, "sin": sp.sin, "cos": sp.cos,
                          "tan": sp.tan}


class ExpressionTable:
    """Collects expressions into a node table (``dump``) and rebuilds them (``load``)."""

    def __init__(self) -> None:
        self.nodes: list[list[Any]] = []
        self._ids: dict[sp.Basic, int] = {}

    def add(self, expr: sp.Basic) -> int:
        """The node id of ``expr``, adding it (and its arguments) to the table as needed."""
        stack: list[tuple[sp.Basic, bool]] = [(expr, False)]
        while stack:
            node, ready = stack.pop()
            if node in self._ids:
                continue
            if not ready and node.args and not node.is_Atom:
                stack.append((node, True))
                stack.extend((a, False) for a in node.args if a not in self._ids)
                continue
            self._ids[node] = len(self.nodes)
            self.nodes.append(self._encode(node))
        return self._ids[expr]

    def _encode(self, node: sp.Basic) -> list[Any]:
        if isinstance(node, sp.Symbol):
            return ["S", node.name, node.is_real is True]
        if isinstance(node, sp.Integer):
            return ["I", str(int(node))]
        if isinstance(node, sp.Rational):
            return ["Q", str(node.p), str(node.q)]
        if isinstance(node, sp.Float):
            return ["F", repr(float(node))]
        name = type(node).__name__
        if name not in _FUNCS:
            raise FormatError(f"cannot store a {name} node")
        return [name] + [self._ids[a] for a in node.args]

    @staticmethod
    def load(nodes: list[list[Any]]) -> list[sp.Basic]:
        """Rebuild every node of a stored table (validated, never evaluated as text)."""
        if not isinstance(nodes, list):
            raise FormatError("expression table must be a list")
        out: list[sp.Basic] = []
        for i, node in enumerate(nodes):
            if not isinstance(node, list) or not node or not isinstance(node[0], str):
                raise FormatError(f"node {i} is malformed")
            kind, rest = node[0], node[1:]
            try:
                if kind == "S":
                    out.append(sp.Symbol(str(rest[0]), real=True) if rest[1] is True
                               else sp.Symbol(str(rest[0])))
                elif kind == "I":
                    out.append(sp.Integer(int(rest[0])))
                elif kind == "Q":
                    out.append(sp.Rational(int(rest[0]), int(rest[1])))
                elif kind == "F":
                    out.append(sp.Float(float(rest[0])))
                elif kind in _FUNCS:
                    if not all(isinstance(a, int) and 0 <= a < i for a in rest):
                        raise FormatError(f"node {i} refers to a node that is not before it")
                    out.append(_FUNCS[kind](*[out[a] for a in rest]))
                else:
                    raise FormatError(f"node {i} has unknown kind {kind!r}")
            except (IndexError, ValueError, TypeError) as exc:
                if isinstance(exc, FormatError):
                    raise
                raise FormatError(f"node {i} is malformed: {exc}") from None
        return out
