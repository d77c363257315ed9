"""One kernel function of the walker's numba module, written from a list of expressions.

:class:`KernelWriter` holds a model's naming (coordinates, parameter constants ``P_*``) and appends to the module's
lines one function per call of :meth:`KernelWriter.function`: the parameters it reads, the compound sines and
cosines it needs, the common subexpressions across its outputs, and the tuple it returns. On request the same
function is also written split into its parameter-only part and the rest (``{name}_coefficients`` and
``{name}_hoisted``), and, for the models taking the plain route, in array form (``{name}_into``).
"""

from __future__ import annotations

import sympy as sp

from ..derive import Derivation
from .common import identifier
from .walker_expressions import Coefficients, ScalarPrinter, Trig, arrange

__all__ = ["KernelWriter", "PLAIN_CSE_ABOVE"]

#: models with more coordinates than this are written by common-subexpression elimination alone: the
#: polynomial arrangement expands every output in the state and factors its coefficients, which grows with
#: the number of trigonometric products (three-link: over ten minutes in SymPy), while CSE alone is seconds
PLAIN_CSE_ABOVE = 2


class KernelWriter:
    """The lines of one walker module and the model's naming, a kernel function added per :meth:`function`."""

    def __init__(self, d: Derivation) -> None:
        model = d.model
        self.d = d
        self.model = model
        self.q = list(model.q)
        self.dq = list(model.dq)
        self.qnames = [c.symbol.name for c in model.coordinates]
        self.trig = Trig(self.q, self.qnames)
        self.ddq = list(d.contact.ddq) if d.contact is not None else []
        self.params = list(model.parameter_symbols)
        upper = [identifier(p.name).upper() for p in model.parameters]
        # upper case unless two names differ only in case (five-link: lT and lt, cT and ct, ...), which keep theirs
        self.pnames = [f"P_{u}" if upper.count(u) == 1 else f"P_{identifier(p.name)}"
                       for u, p in zip(upper, model.parameters)]
        self.tan_slope = sp.Symbol("tan_slope", real=True)
        self.printer = ScalarPrinter({})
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
        coefs = Coefficients()
        if self.plain:
            arranged = rewritten
        else:
            arranged = [arrange(e, state + list(self.trig.compound), coefs) for e in rewritten]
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
        pr = ScalarPrinter(self.printer.rename, order="none")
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
