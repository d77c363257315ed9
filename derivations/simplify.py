"""Where simplification pays, and how much.

Naively simplifying every derived expression takes minutes even for the two-link model. The
policy here: entries that only involve ``M`` and its derivatives (sums of trigonometric terms in
the coordinates) get :func:`tidy`, a trigonometric simplification that is cheap on such terms;
expressions that involve ``M^-1`` are written with ``adj(M) / det(M)`` and only collected
(:func:`polish`) for small models; for large ones they are left as they are, and
common-subexpression elimination handles them in the generated code.
"""

from __future__ import annotations

import sympy as sp
from sympy.simplify.fu import TR8

__all__ = ["tidy", "polish"]


def _is_trig_polynomial(expr: sp.Expr) -> bool:
    """A polynomial in symbols and sin/cos of anything (no roots, no division by non-numbers)."""
    for node in sp.preorder_traversal(expr):
        if isinstance(node, sp.Pow) and not (node.exp.is_Integer and node.exp > 0):
            return False
        if isinstance(node, sp.Function) and not isinstance(node, (sp.sin, sp.cos)):
            return False
    return True


def tidy(expr: sp.Expr) -> sp.Expr:
    """Canonical form of a trigonometric polynomial (entries of ``M``, ``dM``, ``det M``).

    Products of sines and cosines become sums of sines and cosines of sums of angles (the
    product-to-sum rules), then like terms are collected: exact, and fast even for the five-link
    model, where :func:`sympy.trigsimp` takes minutes. Anything else is returned unchanged.
    """
    expr = sp.sympify(expr)
    if expr.is_number or expr.is_Symbol or not _is_trig_polynomial(expr):
        return expr
    return sp.expand(TR8(sp.expand(expr)))


def polish(expr: sp.Expr) -> sp.Expr:
    """Collect over a common denominator and pull out common factors; roots stay unexpanded."""
    expr = sp.sympify(expr)
    if expr.is_number or expr.is_Symbol:
        return expr
    return sp.factor_terms(sp.together(expr))
