"""Numba scalar back end: the walker's kernels of one model, written from its derivation.

For a walker with one degree of underactuation (``n`` coordinates, ``n - 1`` inputs, a constant input
matrix), :func:`walker_module` writes a Python module of scalar functions that a compiled (numba) walker
inlines into its Runge-Kutta stages:

- ``single_support``: the upper triangle of ``M``, ``r = -C dq - G`` (``M ddq = r + B u``) and the coupling
  (the coupling terms of ``ds/dt``), from the sines and cosines of the coordinates and the rates;
- ``ground_reaction`` ``(Ft, Fn)``, ``swing_foot`` ``(x, y, vx, vy, height)``, ``points`` (the landmarks),
  ``outputs`` ``(s, w, B1..B5)`` and ``total_weight``;
- ``impact``: the extended-coordinates impact and the leg swap, by Gaussian elimination in place (no
  allocation, no LAPACK call).

The trigonometric functions of the state are arguments: the caller computes ``sin q_i, cos q_i`` once (the
walker's inlined polynomial ``sincos``) and every function shares them; the sines and cosines of sums and
differences of coordinates are formed from them by the angle-addition identities, multiples of one
coordinate are expanded. Each output is arranged as a polynomial in the state (its coefficients products
of parameters) or factored when it is not one, and common subexpressions are eliminated across the
outputs of each function. Powers are printed as products and square roots (no ``pow`` call).

Every position in the arrays that cross the walker's kernel boundary is a named module-level integer
constant (numba folds them): parameters ``P_*``, controller settings ``CTL_*``, per-step records ``REC_*``,
dense-output nodes ``NODE_*``, the state with the field's by-products ``XQ_*`` and the rows of the
outputs ``OUT_*``.
"""

from __future__ import annotations

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from ..derive import Derivation
from .common import header_lines, identifier
from .routines import routines

__all__ = ["walker_module", "walker_file_name", "WalkerCodegenError", "PLAIN_CSE_ABOVE"]

#: models with more coordinates than this are written by common-subexpression elimination alone: the
#: polynomial arrangement expands every output in the state and factors its coefficients, which grows with
#: the number of trigonometric products (three-link: over ten minutes in SymPy), while CSE alone is seconds
PLAIN_CSE_ABOVE = 2


class WalkerCodegenError(ValueError):
    """The model is not one the walker back end handles (and what it would need)."""


def walker_file_name(d: Derivation) -> str:
    return f"{identifier(d.model.name)}_walker.py"


class _Scalar(PythonCodePrinter):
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


class _Trig:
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


class _Coefficients:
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


def _arrange(e: sp.Expr, state: list[sp.Symbol], coefs: _Coefficients) -> sp.Expr:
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
                out.append(sp.Pow(_arrange(a.base, state, coefs), a.exp))
            elif a.free_symbols & set(state) and not isinstance(a, sp.Pow) and a != f:
                out.append(_arrange(a, state, coefs))
            else:
                out.append(a)
        return sp.Mul(*out)
    terms = []
    for monom, coef in poly.terms():
        m = sp.Mul(*[s**k for s, k in zip(state, monom)])
        terms.append(coefs.symbol(coef) * m)
    return sp.Add(*terms)


class _Writer:
    def __init__(self, d: Derivation) -> None:
        model = d.model
        self.d = d
        self.model = model
        self.q = list(model.q)
        self.dq = list(model.dq)
        self.qnames = [c.symbol.name for c in model.coordinates]
        self.trig = _Trig(self.q, self.qnames)
        self.ddq = list(d.contact.ddq) if d.contact is not None else []
        self.params = list(model.parameter_symbols)
        upper = [identifier(p.name).upper() for p in model.parameters]
        # upper case unless two names differ only in case (five-link: lT and lt, cT and ct, ...), which keep theirs
        self.pnames = [f"P_{u}" if upper.count(u) == 1 else f"P_{identifier(p.name)}"
                       for u, p in zip(upper, model.parameters)]
        self.tan_slope = sp.Symbol("tan_slope", real=True)
        self.printer = _Scalar({})
        self.lines: list[str] = []
        # larger models take the plain route: common subexpressions only, no polynomial arrangement or
        # factoring (see PLAIN_CSE_ABOVE)
        self.plain = model.n > PLAIN_CSE_ABOVE

    # --- printing ---------------------------------------------------------------------------------------
    def rewrite(self, e: sp.Expr) -> sp.Expr:
        slope = self.model.contact.slope if self.model.contact is not None else None
        e = sp.sympify(e)
        if slope is not None:
            e = e.xreplace({sp.tan(slope): self.tan_slope})
        return self.trig.rewrite(e)

    def function(self, name: str, args: list[str], doc: str, exprs: list[sp.Expr], state: list[sp.Symbol],
                 returns: str, hoist: bool = False) -> None:
        self.trig.compound = {}
        rewritten = [self.rewrite(e) for e in exprs]
        coefs = _Coefficients()
        if self.plain:
            arranged = rewritten
        else:
            arranged = [_arrange(e, state + list(self.trig.compound), coefs) for e in rewritten]
        ksyms = list(coefs.names.values())
        kdefs = list(coefs.names.keys())
        ktemps, kreduced = sp.cse(kdefs, symbols=sp.numbered_symbols("c"), optimizations=None, order="none")
        temps, reduced = sp.cse(arranged, symbols=sp.numbered_symbols("t"), optimizations=None, order="none")
        temps = list(ktemps) + list(zip(ksyms, kreduced)) + list(temps)
        free: set[sp.Basic] = set()
        for _, e in temps:
            free |= e.free_symbols
        for e in reduced:
            free |= e.free_symbols
        needed = {s for s in self.trig.compound if s in free}
        for s in needed:
            free |= self.trig.compound[s].free_symbols
        body = [f"def {name}({', '.join(args)}):", f'    """{doc}\n\n    Returns {returns}."""']
        for psym, pname in zip(self.params, self.pnames):
            if psym in free:
                body.append(f"    {psym.name}_ = p[{pname}]")
        for s in sorted(needed, key=lambda s: s.name):
            body.append(f"    {s.name} = {self.printer.doprint(self.trig.compound[s])}")
        for sym, e in temps:
            body.append(f"    {sym.name} = {self.printer.doprint(e)}")
        results = [self.printer.doprint(e) for e in reduced]
        body.append(f"    return ({', '.join(results)},)")
        self.lines += ["", "", *body]
        if self.plain:
            self.lines += ["", "", *self._into(name, args, body, results)]
        if hoist:
            self._hoisted(name, args, returns, temps, list(reduced), needed)

    def _hoisted(self, name: str, args: list[str], returns: str, temps: list[tuple[sp.Symbol, sp.Expr]],
                 reduced: list[sp.Expr], needed: set[sp.Symbol]) -> None:
        """``name`` split in two: ``{name}_coefficients(p)``, the tuple of its parameter-only values (the named
        coefficients and the parameter-only factors and terms of the state-dependent arithmetic), computed once
        per walk, and ``{name}_hoisted(..., k)``, the rest, with that tuple ``k`` in place of ``p``. The same
        operations in the same order as ``name``, so the same results bit for bit."""
        params = set(self.params)
        fixed: set[sp.Basic] = set(params)  # parameter-only symbols: the parameters, then temporaries of them
        ptemps: list[tuple[sp.Symbol, sp.Expr]] = []
        stemps: list[tuple[sp.Symbol, sp.Expr]] = []
        for sym, e in temps:
            if e.free_symbols <= fixed:
                fixed.add(sym)
                ptemps.append((sym, e))
            else:
                stemps.append((sym, e))
        lifted: dict[sp.Expr, sp.Symbol] = {}

        def constant(a: sp.Expr) -> bool:
            return not a.is_Number and bool(a.free_symbols) and a.free_symbols <= fixed

        def lift(e: sp.Expr) -> sp.Expr:
            # a product's (sum's) leading run of parameter-only factors (terms) of more than one becomes one
            # value: leading, so that the evaluation order (left to right, as printed) stays the same
            if isinstance(e, sp.Mul | sp.Add):
                ordered = list(e.as_ordered_factors() if isinstance(e, sp.Mul) else e.as_ordered_terms())
                lead = 1 if ordered and ordered[0].is_Number else 0
                run = lead
                while run < len(ordered) and constant(ordered[run]):
                    run += 1
                if run - lead > 1 and run < len(ordered):
                    part = e.func(*ordered[lead:run])
                    if part not in lifted:
                        lifted[part] = sp.Symbol(f"h{len(lifted)}", real=True)
                    return e.func(*ordered[:lead], lifted[part], *[lift(a) for a in ordered[run:]], evaluate=False)
                return e.func(*[lift(a) for a in ordered], evaluate=False)
            if e.args and not e.is_Atom:
                return e.func(*[lift(a) for a in e.args], evaluate=False)
            return e

        stemps = [(sym, lift(e)) for sym, e in stemps]
        reduced = [lift(e) for e in reduced]
        used: set[sp.Basic] = set()
        for _, e in stemps:
            used |= e.free_symbols
        for e in reduced:
            used |= e.free_symbols
        for s in needed:
            used |= self.trig.compound[s].free_symbols
        pname = dict(zip(self.params, self.pnames))
        # printed in the order of the arguments as arranged above (the default printer's order, the lifted values
        # in place of their runs)
        pr = _Scalar(self.printer.rename, order="none")
        hoisted = [s for s in self.params if s in used] + [s for s, _ in ptemps if s in used] + list(lifted.values())
        code = {s: (f"{s.name}_" if s in params else s.name) for s in hoisted}
        out = ", ".join(code[s] for s in hoisted)
        head = [f"def {name}_coefficients(p):",
                f'    """The parameter-only values of {name} at p, the tuple k of {name}_hoisted."""']
        pfree: set[sp.Basic] = set()
        for _, e in ptemps:
            pfree |= e.free_symbols
        pfree |= {a for part in lifted for a in part.free_symbols} | set(hoisted)
        head += [f"    {s.name}_ = p[{pname[s]}]" for s in self.params if s in pfree]
        head += [f"    {sym.name} = {self.printer.doprint(e)}" for sym, e in ptemps]
        head += [f"    {sym.name} = {self.printer.doprint(part)}" for part, sym in lifted.items()]
        head.append(f"    return ({out},)")
        rest = [a for a in args if a != "p"] + ["k"]
        body = [f"def {name}_hoisted({', '.join(rest)}):",
                f'    """{name} with the tuple k = {name}_coefficients(p) in place of p.\n\n    Returns {returns}."""']
        body += [f"    {code[s]} = k[{i}]" for i, s in enumerate(hoisted)]
        body += [f"    {s.name} = {self.printer.doprint(self.trig.compound[s])}"
                 for s in sorted(needed, key=lambda s: s.name)]
        body += [f"    {sym.name} = {pr.doprint(e)}" for sym, e in stemps]
        body.append(f"    return ({', '.join(pr.doprint(e) for e in reduced)},)")
        self.lines += ["", "", *head, "", "", *body]

    def _into(self, name: str, args: list[str], body: list[str], results: list[str]) -> list[str]:
        """``name`` in array form (the plain route's models): the sines and cosines from ``T`` (sin, cos of each
        coordinate in turn), the rates from ``dq``, the accelerations from ``ddq``, the results into ``out``."""
        groups = {"T": [a for a in args if a.startswith(("sin_", "cos_"))],
                  "dq": [a for a in args if a in [f"d{x}" for x in self.qnames]],
                  "ddq": [a for a in args if a in [f"dd{x}" for x in self.qnames]]}
        rest = [a for a in args if not any(a in g for g in groups.values())]
        arrays = [g for g in ("T", "dq", "ddq") if groups[g]]
        head = [f"def {name}_into({', '.join(arrays + rest + ['out'])}):",
                f'    """{name} with the sines and cosines in T, the rates in dq, the accelerations in ddq, the '
                f'results\n    into out (in the order of {name}\'s)."""']
        head += [f"    {a} = {g}[{k}]" for g in arrays for k, a in enumerate(groups[g])]
        tail = [f"    out[{k}] = {r}" for k, r in enumerate(results)]
        return head + body[2:-1] + tail

def _layout(prefix: str, names: list[str]) -> list[str]:
    return [f"{prefix}{identifier(n).upper()} = {i}" for i, n in enumerate(names)]


def walker_module(d: Derivation) -> str:
    """The walker's kernels of ``d`` as the text of a Python module (see the module docstring)."""
    model = d.model
    n, m = model.n, model.m
    if d.contact is None:
        raise WalkerCodegenError(f"{model.name}: the walker needs a contact (swing foot, relabelling)")
    if n - m != 1:
        raise WalkerCodegenError(f"{model.name}: the walker back end handles one degree of underactuation, "
                                 f"this model has {n - m}")
    B = sp.Matrix(d.mech.B)
    if any(sp.sympify(e).free_symbols for e in B):
        raise WalkerCodegenError(f"{model.name}: the walker back end needs a constant input matrix")
    (phase,) = model.unactuated_indices
    if any(B[phase, a] != 0 for a in range(m)):
        raise WalkerCodegenError(f"{model.name}: the unactuated coordinate must take no input")
    w = _Writer(d)
    ct = d.contact
    mech = d.mech
    qn = w.qnames
    # the printer names every model symbol by its code name (parameters get a trailing underscore so that
    # they never clash with the layout constants or the temporaries)
    rename: dict[sp.Symbol, str] = {p: f"{p.name}_" for p in w.params}
    for qi, dqi, ddqi in zip(w.q, w.dq, w.ddq):
        rename[dqi] = f"d{qi.name}"
        rename[ddqi] = f"dd{qi.name}"
    w.printer.rename = rename
    trig_args = [a for i in range(n) for a in (f"sin_{qn[i]}", f"cos_{qn[i]}")]
    trig_syms = [s for i in range(n) for s in (w.trig.sin[i], w.trig.cos[i])]
    rates = [f"d{x}" for x in qn]
    accels = [f"dd{x}" for x in qn]

    rs = {r.name: r for r in routines(d)}
    Mx = mech.M
    upper = [(i, j) for i in range(n) for j in range(i, n)]
    r_vec = -(sp.Matrix(mech.C) * sp.Matrix(w.dq)) - sp.Matrix(mech.G)
    coupling = list(rs["rates"].outputs[0].exprs)
    grf = list(ct.grf)
    swing = [ct.swing_foot[0], ct.swing_foot[1], ct.swing_foot_velocity[0], ct.swing_foot_velocity[1],
             ct.swing_height]
    points = [e for _, pos in model.points for e in pos]
    vel = {o.name: list(o.exprs) for o in rs["velocities"].outputs}
    cc = rs["coupling_coefficients"]
    ccoef = [(o.name, list(o.exprs)) for o in cc.outputs]
    total_weight = sp.sympify(ct.total_mass) * model.gravity

    mass_names = [f"M{i + 1}{j + 1}" for i, j in upper]
    out_names = ["u", "Fn", "Ft", *[f"s{b + 1}" if n - m > 1 else "s" for b in range(n - m)],
                 *[f"w{a + 1}" if m > 1 else "w" for a in range(m)]]
    coef_names = [f"{name}_{k}" if len(exprs) > 1 else name for name, exprs in ccoef for k in range(len(exprs))]
    out_names += coef_names
    point_names = [f"{identifier(pn)}_{ax}" for pn, _ in model.points for ax in "xy"]
    out_names += point_names

    header = ['"""' + "\n".join(header_lines(d)).replace("`coupling-explorer export`",
                                                         "`python -m derivations.regenerate`"),
              "",
              "The compiled walker's scalar kernels (numba back end): every function takes the sines and cosines "
              "of the",
              "coordinates, the rates (and accelerations) as scalars and the parameter vector p, and returns a "
              "tuple of",
              "floats. The layouts of the arrays that cross the walker's kernel boundary are the integer "
              "constants below.",
              '"""',
              "",
              "import numpy as np",
              ""]
    lay = [f"MODEL = {model.name!r}",
           f"COORDINATES = {tuple(qn)!r}",
           f"PARAMETERS = {tuple(p.name for p in model.parameters)!r}",
           f"N = {n}  # coordinates",
           f"NX = {2 * n}  # state [q, dq]",
           f"PHASE = {phase}  # the unactuated coordinate, the phase variable of the virtual constraints",
           f"ACTUATED = {model.actuated_indices!r}",
           "",
           "# the parameter vector p (the order of PARAMETERS)",
           *[f"{pn} = {i}  # {p.name}: {p.description} ({p.unit})"
             for i, (pn, p) in enumerate(zip(w.pnames, model.parameters))],
           f"NP = {len(model.parameters)}",
           "",
           "# the state x = [q, dq]",
           *_layout("X_", qn + [f"d{x}" for x in qn]),
           "",
           "# the upper triangle of M(q), row by row, as single_support returns it",
           f"MASS_ENTRIES = {tuple(mass_names)!r}",
           "",
           "# the controller settings: on (1) or off (0), the phase interval of the constraint (values of the "
           "phase",
           "# variable at tau = 0 and 1), the output gains and the torque limit (N m, <= 0: none)",
           *_layout("CTL_", ["on", "phase_start", "phase_end", "kp", "kd", "torque_limit"]),
           "NCTL = 6",
           "",
           "# one row per completed step: its duration, length along the ground, int |u dq| dt, int coupling dt, "
           "the",
           "# swing foot's position at heel strike; then the post-impact state it began from, the pre-impact "
           "and the",
           "# post-impact (relabelled) states, NX columns each starting at REC_X_START, REC_X_MINUS, REC_X_PLUS",
           f"REC_COLUMNS = {tuple(['duration', 'length', 'work', 'j_coup', 'foot_x', 'foot_y'] + [f'{s}_{c}' for s in ('start', 'minus', 'plus') for c in qn + [f'd{x}' for x in qn]])!r}",  # noqa: E501
           *_layout("REC_", ["duration", "length", "work", "j_coup", "foot_x", "foot_y"]),
           "REC_X_START = 6",
           f"REC_X_MINUS = {6 + 2 * n}",
           f"REC_X_PLUS = {6 + 4 * n}",
           f"NREC = {6 + 6 * n}",
           "",
           "# one row per dense-output node: the step index, the time since the step began, the state x, its "
           "time",
           "# derivative [dq, ddq] (the rates repeated: the integrator's derivative of x), the output y = q_a - "
           "b(phase)",
           "# of the virtual constraint and its first two time derivatives",
           f"NODE_COLUMNS = {tuple(['step', 't'] + qn + [f'd{x}' for x in qn] + [f'{x}_dot' for x in qn] + [f'dd{x}' for x in qn] + ['y', 'dy', 'ddy'])!r}",  # noqa: E501
           "NODE_STEP = 0",
           "NODE_T = 1",
           "NODE_X = 2  # NX columns",
           f"NODE_F = {2 + 2 * n}  # NX columns",
           f"NODE_Y = {2 + 4 * n}",
           f"NODE_DY = {3 + 4 * n}",
           f"NODE_DDY = {4 + 4 * n}",
           f"NNODE = {5 + 4 * n}",
           "",
           "# a state with what the field computed there: q, dq, ddq, then sin and cos of each coordinate",
           f"XQ_COLUMNS = {tuple(qn + [f'd{x}' for x in qn] + [f'dd{x}' for x in qn] + [a for x in qn for a in (f'sin_{x}', f'cos_{x}')])!r}",  # noqa: E501
           "XQ_Q = 0  # N columns, then dq and ddq",
           f"XQ_DQ = {n}",
           f"XQ_DDQ = {2 * n}",
           f"XQ_TRIG = {3 * n}  # sin, cos of each coordinate in turn",
           f"NXQ = {5 * n}",
           "",
           "# the rows of the walker's outputs at sampled states: the input, the ground reaction, s, w, the "
           "coupling",
           "# coefficients (B1..B5, flattened) and the landmarks' positions in the stance frame",
           f"OUT_COLUMNS = {tuple(out_names)!r}",
           *_layout("OUT_", out_names),
           f"OUT_POINTS = {out_names.index(point_names[0])}  # the landmarks, x and y of each in turn",
           f"NOUT = {len(out_names)}",
           "",
           "# the impact's output: the post-impact state (relabelled), the ground impulse on the new stance foot "
           "and the",
           "# old stance foot's velocity just after",
           "IMPACT_X_PLUS = 0",
           f"IMPACT_IMPULSE = {2 * n}",
           f"IMPACT_FOOT_VELOCITY = {2 * n + 2}",
           f"NIMPACT = {2 * n + 4}",
           f"IMPACT_WORKSPACE = ({n + 4}, {n + 5})  # the shape of the impact's workspace W",
           f"INPUT_MATRIX = {tuple(tuple(float(B[i, a]) for a in range(m)) for i in range(n))!r}"]
    w.lines = header + lay

    if w.plain:  # the n-DOF walker needs M and r only; the coupling's expression is large (five-link: its
        # trigonometric rewrite alone ran for minutes), it is evaluated from the NumPy module where needed
        w.function("single_support", [*trig_args, *rates, "p"],
                   "The single-support dynamics: the upper triangle of M (MASS_ENTRIES) and r = -C dq - G (so "
                   "that M ddq = r + B u).",
                   [Mx[i, j] for i, j in upper] + list(r_vec),
                   trig_syms + w.dq, f"({', '.join(mass_names)}, {', '.join(f'r{i + 1}' for i in range(n))})")
    else:
        w.function("single_support", [*trig_args, *rates, "p"],
                   "The single-support dynamics: the upper triangle of M (MASS_ENTRIES), r = -C dq - G (so that "
                   "M ddq = r + B u)\n    and the coupling of each uncontrolled direction (w_a w_p B1 + w_a s_r B2 + "
                   "s_r w_p B3).",
                   [Mx[i, j] for i, j in upper] + list(r_vec) + coupling,
                   trig_syms + w.dq, f"({', '.join(mass_names)}, {', '.join(f'r{i + 1}' for i in range(n))}, "
                   "coupling)", hoist=True)
    w.function("ground_reaction", [*trig_args, *rates, *accels, "p"],
               "The ground reaction on the stance foot in single support (flat-ground axes).", grf,
               trig_syms + w.dq + w.ddq, "(Ft, Fn)")
    w.function("swing_foot", [*trig_args, *rates, "p", "tan_slope"],
               "The swing foot: position, velocity and height above the ground line through the stance foot "
               "(tan_slope\n    the tangent of the ground slope).", swing, trig_syms + w.dq + [w.tan_slope],
               "(x, y, vx, vy, height)")
    w.function("points", [*trig_args, "p"], "The landmarks' positions in the stance frame.", points, trig_syms,
               f"({', '.join(point_names)})")
    if not w.plain:  # s, w and B1..B5 of the larger models: from the NumPy module (their expressions are large)
        w.function("outputs", [*trig_args, *rates, "p"],
                   "The uncontrolled and controlled velocities s, w and the coupling coefficients B1..B5 "
                   "(flattened).", vel["s"] + vel["w"] + [e for _, exprs in ccoef for e in exprs], trig_syms + w.dq,
                   f"({', '.join(out_names[3:3 + (n - m) + m] + coef_names)})")
    if w.plain:  # the n-DOF walker's mass-matrix solve, unrolled for this model (no loops, no array handling)
        w.lines += ["", "", *_mass_solve(n, model.actuated_indices, [Mx[i, j] == 0 for i, j in upper])]
        w.lines += ["", "", *_small_solve(m)]
    tw = total_weight.xreplace({psym: sp.Symbol(f"p[{pname}]") for psym, pname in zip(w.params, w.pnames)})
    w.lines += ["", "", "def total_weight(p):", '    """The weight of the whole walker, M_tot g (N)."""',
                f"    return {_Scalar({}).doprint(tw)}"]
    _impact(w, d, trig_args, trig_syms)
    return "\n".join(w.lines) + "\n"


def _mass_solve(n: int, act: tuple[int, ...], zero: list[bool]) -> list[str]:
    """``mass_solve_into(mr, A)``: ``M^-1 [r, B]`` by the Cholesky factorisation ``M = L L^T`` as straight-line code
    (``zero``: which entries of the upper triangle are identically zero, skipped), ``mr`` in ``single_support``'s
    order (the upper triangle, then ``r``), the results into the columns ``n .. n + m`` of ``A`` (column ``n``:
    ``M^-1 r``, column ``n + 1 + j``: ``M^-1 B e_j``, ``B e_j`` the unit vector of the ``j``-th actuated coordinate)."""
    upper = [(i, j) for i in range(n) for j in range(i, n)]
    mnz = {(i, j): not zero[k] for k, (i, j) in enumerate(upper)}
    mnz.update({(j, i): v for (i, j), v in list(mnz.items())})
    body = ["def mass_solve_into(mr, A):",
            f'    """M^-1 [r, B] (n = {n}, actuated {act}) by the Cholesky factorisation of M, unrolled: mr is '
            "single_support's\n    output (the upper triangle of M, then r), the results into A[:, "
            f'{n}:{n + 1 + len(act)}] (M^-1 r, then M^-1 B e_j)."""']
    body += [f"    M{i + 1}{j + 1} = mr[{k}]" for k, (i, j) in enumerate(upper) if mnz[(i, j)]]
    nzl: dict[tuple[int, int], bool] = {}
    for j in range(n):
        terms = [f" - L{j + 1}{k + 1}*L{j + 1}{k + 1}" for k in range(j) if nzl[(j, k)]]
        body.append(f"    L{j + 1}{j + 1} = np.sqrt(M{j + 1}{j + 1}{''.join(terms)})")
        body.append(f"    i{j + 1} = 1.0/L{j + 1}{j + 1}")
        for i in range(j + 1, n):
            terms = [f" - L{i + 1}{k + 1}*L{j + 1}{k + 1}" for k in range(j) if nzl[(i, k)] and nzl[(j, k)]]
            nzl[(i, j)] = mnz[(i, j)] or bool(terms)
            if nzl[(i, j)]:
                lead = f"M{min(i, j) + 1}{max(i, j) + 1}" if mnz[(i, j)] else "0.0"
                body.append(f"    L{i + 1}{j + 1} = ({lead}{''.join(terms)})*i{j + 1}")
    k0 = n * (n + 1) // 2
    rhs: list[tuple[str, list[str | None]]] = [("r", [f"mr[{k0 + i}]" for i in range(n)])]
    rhs += [(f"b{c + 1}", ["1.0" if i == a else None for i in range(n)]) for c, a in enumerate(act)]
    for col, (tag, b) in enumerate(rhs):
        y: list[str | None] = []
        for i in range(n):
            terms = [f" - L{i + 1}{k + 1}*{y[k]}" for k in range(i) if y[k] is not None and nzl[(i, k)]]
            if b[i] is None and not terms:
                y.append(None)
                continue
            body.append(f"    y{tag}{i + 1} = ({b[i] or '0.0'}{''.join(terms)})*i{i + 1}")
            y.append(f"y{tag}{i + 1}")
        for i in range(n - 1, -1, -1):
            terms = [f" - L{k + 1}{i + 1}*x{tag}{k + 1}" for k in range(i + 1, n) if nzl[(k, i)]]
            body.append(f"    x{tag}{i + 1} = ({y[i] or '0.0'}{''.join(terms)})*i{i + 1}")
        body += [f"    A[{i}, {n + col}] = x{tag}{i + 1}" for i in range(n)]
    return body


def _small_solve(m: int) -> list[str]:
    """``small_solve_into(D)``: solve ``D[:, :m] x = D[:, m]`` (the decoupling matrix and ``v - Lf2h``), ``x`` into
    ``D[:, m]``, as straight-line Gaussian elimination with partial pivoting (each candidate row is compared with the
    current pivot row and swapped when larger, which leaves the largest at the pivot)."""
    body = ["def small_solve_into(D):",
            f'    """Solve D[:, :{m}] x = D[:, {m}] in place (x into D[:, {m}]): Gaussian elimination with partial '
            'pivoting,\n    unrolled."""']
    body += [f"    d{i}{j} = D[{i}, {j}]" for i in range(m) for j in range(m + 1)]
    for c in range(m):
        for r in range(c + 1, m):
            cols = range(c, m + 1)
            body.append(f"    if abs(d{r}{c}) > abs(d{c}{c}):")
            body.append(f"        {', '.join(f'd{c}{j}, d{r}{j}' for j in cols)} = "
                        f"{', '.join(f'd{r}{j}, d{c}{j}' for j in cols)}")
        body.append(f"    p{c} = 1.0/d{c}{c}")
        for r in range(c + 1, m):
            body.append(f"    f = d{r}{c}*p{c}")
            body += [f"    d{r}{j} -= f*d{c}{j}" for j in range(c + 1, m + 1)]
    for c in range(m - 1, -1, -1):
        terms = "".join(f" - d{c}{j}*x{j}" for j in range(c + 1, m))
        body.append(f"    x{c} = (d{c}{m}{terms})*p{c}")
    body += [f"    D[{i}, {m}] = x{i}" for i in range(m)]
    return body


def _impact(w: _Writer, d: Derivation, trig_args: list[str], trig_syms: list[sp.Symbol]) -> None:
    """The impact function: the augmented system written into the workspace, eliminated in place."""
    model = d.model
    n = model.n
    ct = d.contact
    assert ct is not None
    ne = n + 2
    Me, E = sp.Matrix(ct.Me), sp.Matrix(ct.E)
    # W = [[Me, -E^T, Me[:, :n] dq], [E, 0, 0]]: only the blocks that depend on q are generated
    entries = [Me[i, j] for i in range(ne) for j in range(ne)] + [E[i, j] for i in range(2) for j in range(ne)]
    w.function("impact_matrices", [*trig_args, "p"],
               "The extended mass matrix Me (row by row) and the foot Jacobian E (row by row) of the impact.",
               entries, trig_syms, f"({ne * ne} entries of Me, {2 * ne} of E)")
    S = sp.Matrix(ct.relabel)
    fill = []
    for i in range(ne):
        for j in range(ne):
            fill.append(f"    W[{i}, {j}] = a[{i * ne + j}]")
    for i in range(2):
        for j in range(ne):
            fill.append(f"    W[{ne + i}, {j}] = a[{ne * ne + i * ne + j}]")
    relabel = []
    for i in range(n):
        qterm = " + ".join(f"{float(S[i, j])!r} * x[{j}]" for j in range(n) if S[i, j] != 0) or "0.0"
        vterm = " + ".join(f"{float(S[i, j])!r} * W[{j}, {ne + 2}]" for j in range(n) if S[i, j] != 0) or "0.0"
        relabel.append(f"    out[IMPACT_X_PLUS + {i}] = {qterm}")
        relabel.append(f"    out[IMPACT_X_PLUS + {n + i}] = {vterm}")
    body = [
        "", "",
        "def impact(a, x, W, out):",
        '    """Extended-coordinates impact and leg swap at the pre-impact state x into out (IMPACT_*), with a = '
        'impact_matrices(...)\n    at x; W is a workspace of shape IMPACT_WORKSPACE.',
        "",
        "    [[Me, -E^T], [E, 0]] [dqe+, F] = [Me dqe-, 0] by Gaussian elimination in place, without pivoting: "
        "the first\n    pivots are those of the positive definite Me, the last two those of the positive "
        "definite Schur complement\n    E Me^-1 E^T.\"\"\"",
        *fill,
        f"    for i in range({ne}):",
        f"        for j in range({ne}, {ne + 2}):",
        "            W[i, j] = -W[j, i]",
        "        acc = 0.0",
        f"        for j in range({n}):",
        f"            acc += W[i, j] * x[{n} + j]",
        f"        W[i, {ne + 2}] = acc",
        f"    for i in range({ne}, {ne + 2}):",
        f"        for j in range({ne}, {ne + 3}):",
        "            W[i, j] = 0.0",
        f"    for c in range({ne + 2}):",
        "        inv = 1.0 / W[c, c]",
        f"        for r in range(c + 1, {ne + 2}):",
        "            f = W[r, c] * inv",
        "            if f != 0.0:",
        f"                for j in range(c, {ne + 3}):",
        "                    W[r, j] -= f * W[c, j]",
        f"    for c in range({ne + 1}, -1, -1):",
        f"        acc = W[c, {ne + 2}]",
        f"        for j in range(c + 1, {ne + 2}):",
        f"            acc -= W[c, j] * W[j, {ne + 2}]",
        f"        W[c, {ne + 2}] = acc / W[c, c]",
        *relabel,
        "    for i in range(2):",
        f"        out[IMPACT_IMPULSE + i] = W[{ne} + i, {ne + 2}]",
        f"        out[IMPACT_FOOT_VELOCITY + i] = W[{n} + i, {ne + 2}]",
    ]
    w.lines += body
