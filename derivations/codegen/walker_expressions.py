"""Scalar expressions of the walker's numba kernels: how one output of a derivation becomes cheap scalar code.

The trigonometric functions of the state are symbols (:class:`Trig`): the caller computes ``sin q_i, cos q_i``
once (the walker's inlined polynomial ``sincos``) and every kernel shares them; the sines and cosines of sums and
differences of coordinates are formed from them by the angle-addition identities, multiples of one coordinate are
expanded. Each output is arranged as a polynomial in the state, its coefficients named products of parameters
(:func:`arrange`, :class:`Coefficients`), or factored when it is not one. :class:`ScalarPrinter` prints powers as
products and square roots (no ``pow`` call).
"""

from __future__ import annotations

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

__all__ = ["ScalarPrinter", "Trig", "Coefficients", "arrange"]


class ScalarPrinter(PythonCodePrinter):
    """Scalar numba-friendly Python: ``numpy.sqrt``, integer powers as products, half-integer powers with one
    square root, names from ``rename``."""

    def __init__(self, rename: dict[sp.Symbol, str], order: str | None = None) -> None:
        super().__init__({"fully_qualified_modules": False, "order": order})
        self.rename = rename

    def _print_Symbol(self, expr: sp.Symbol) -> str:
        return self.rename.get(expr, expr.name)

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        b, e = expr.base, expr.exp
        base = self.parenthesize(b, 100)
        if e.is_Integer and 0 < int(e) <= 4:
            return "*".join([base] * int(e))
        if e.is_Integer and -4 <= int(e) < 0:
            return f"(1.0/({'*'.join([base] * -int(e))}))"
        if e.is_Rational and e.q == 2 and abs(e.p) <= 5:
            k = (abs(e.p) - 1) // 2
            body = "*".join([f"np.sqrt({self._print(b)})"] + [base] * k)
            return f"({body})" if e.p > 0 else f"(1.0/({body}))"
        return f"{base}**{self.parenthesize(e, 100)}"

    def _print_sqrt(self, expr: sp.Expr) -> str:
        return f"np.sqrt({self._print(expr.args[0])})"

    def _print_Function(self, expr: sp.Function) -> str:
        return f"np.{type(expr).__name__}({', '.join(self._print(a) for a in expr.args)})"

    _print_sin = _print_cos = _print_tan = _print_Function

    def _print_Rational(self, expr: sp.Rational) -> str:
        return f"{float(expr)!r}"

    def _print_Integer(self, expr: sp.Integer) -> str:
        return f"{float(expr)!r}"

    def _print_Float(self, expr: sp.Float) -> str:
        return repr(float(expr))


class Trig:
    """The sines and cosines of the coordinates as symbols, and of their integer combinations."""

    def __init__(self, q: list[sp.Symbol], names: list[str]) -> None:
        self.q = q
        self.sin = [sp.Symbol(f"sin_{n}", real=True) for n in names]
        self.cos = [sp.Symbol(f"cos_{n}", real=True) for n in names]
        self.names = names
        self.compound: dict[sp.Symbol, sp.Expr] = {}  # symbol -> its identity in the base sines and cosines

    def _coefficients(self, arg: sp.Expr) -> list[int] | None:
        poly = sp.Poly(arg, *self.q)
        if poly.total_degree() > 1 or poly.coeff_monomial(1) != 0:
            return None
        out = [poly.coeff_monomial(qi) for qi in self.q]
        return [int(c) for c in out] if all(c.is_Integer for c in out) else None

    def _name(self, fn: str, coefs: list[int]) -> str:
        parts: list[str] = []
        for c, n in zip(coefs, self.names):
            if c:
                sign = "m" if c < 0 else ("p" if parts else "")
                parts.append(f"{sign}{abs(c) if abs(c) != 1 else ''}{n}")
        return f"{fn}_{'_'.join(parts)}"

    def rewrite(self, e: sp.Expr) -> sp.Expr:
        """``e`` with every ``sin``/``cos`` of a coordinate combination replaced by a symbol."""
        subs: dict[sp.Expr, sp.Expr] = {}
        for f in e.atoms(sp.sin, sp.cos):
            coefs = self._coefficients(f.args[0])
            if coefs is None:
                continue  # a function of the parameters only (left to the printer)
            nz = [i for i, c in enumerate(coefs) if c]
            if len(nz) == 1 and abs(coefs[nz[0]]) == 1:
                i = nz[0]
                s, c = self.sin[i], self.cos[i]
                subs[f] = (c if isinstance(f, sp.cos) else coefs[i] * s)
                continue
            if len(nz) == 1:  # a multiple of one coordinate: expanded
                expanded = sp.expand_trig(f)
                subs[f] = self.rewrite(expanded)
                continue
            sym = sp.Symbol(self._name("sin" if isinstance(f, sp.sin) else "cos", coefs), real=True)
            ident = sp.expand_trig(sp.expand(f.func(sum(c * qi for c, qi in zip(coefs, self.q)))))
            self.compound[sym] = sp.expand(self.rewrite(ident))
            subs[f] = sym
        return e.xreplace(subs)


class Coefficients:
    """Products of parameters met as polynomial coefficients, each named once (``k0, k1, ...``): computed
    before the state-dependent arithmetic and off its critical path."""

    def __init__(self) -> None:
        self.names: dict[sp.Expr, sp.Symbol] = {}

    def symbol(self, coef: sp.Expr) -> sp.Expr:
        coef = sp.factor(coef)
        if coef.is_Number:
            return coef
        if (-coef) in self.names:
            return -self.names[-coef]
        if coef not in self.names:
            self.names[coef] = sp.Symbol(f"k{len(self.names)}", real=True)
        return self.names[coef]


def arrange(e: sp.Expr, state: list[sp.Symbol], coefs: Coefficients) -> sp.Expr:
    """A polynomial in ``state`` as a sum of monomials with named parameter coefficients; anything else
    factored."""
    e = sp.sympify(e)
    if e == 0:
        return sp.Integer(0)
    try:
        poly = sp.Poly(sp.expand(e), *state)
        polynomial = not any(c.free_symbols & set(state) for c in poly.coeffs())
    except sp.PolynomialError:
        polynomial = False
    if not polynomial:  # factored, each polynomial factor (and base of a power) arranged in turn
        f = sp.factor(e)
        parts = f.args if isinstance(f, sp.Mul) else (f,)
        out = []
        for a in parts:
            if isinstance(a, sp.Pow) and a.base.free_symbols & set(state):
                out.append(sp.Pow(arrange(a.base, state, coefs), a.exp))
            elif a.free_symbols & set(state) and not isinstance(a, sp.Pow) and a != f:
                out.append(arrange(a, state, coefs))
            else:
                out.append(a)
        return sp.Mul(*out)
    terms = []
    for monom, coef in poly.terms():
        m = sp.Mul(*[s**k for s, k in zip(state, monom)])
        terms.append(coefs.symbol(coef) * m)
    return sp.Add(*terms)
