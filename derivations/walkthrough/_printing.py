"""Printing for the walkthrough: the LaTeX printer and its size policy, the :class:`Step` and
:class:`Table` records, helpers for entries, blocks, matrices and tensors, and the compact closed
forms for two coordinates and one input (display only, checked numerically)."""

from __future__ import annotations

import random
import re
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from itertools import product

import sympy as sp

from ..derive import Derivation
from ..simplify import tidy

MAX_OPS = 400  # larger expressions are not printed
TOO_LARGE = "too large to print; see the exported code"
_MAX_NODES = 2500  # a bounded tree walk rejects huge expressions before count_ops would crawl them
_MAX_MATRIX_OPS = 120  # a matrix is printed whole only below this total size
_MAX_SINGLE_LARGE = 4  # more large entries than this in one quantity share one placeholder
_LINE = 160  # longer sums (LaTeX source characters) are broken over several lines


@dataclass(frozen=True)
class Table:
    """A small table; cells are text with ``$...$`` inline math. ``wide`` columns may wrap."""

    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    wide: tuple[int, ...] = ()


@dataclass(frozen=True)
class Step:
    """One step of the walkthrough (see the :mod:`derivations.walkthrough` docstring)."""

    id: str
    title: str
    text: str
    equations: tuple[str, ...]
    tables: tuple[Table, ...] = ()


# --- printing -------------------------------------------------------------------------------------
def _parameter_tex(name: str) -> str | None:
    """``Lc -> L_{c}``, ``mH -> m_{H}``, ``lc1 -> l_{c1}``; ``None`` where SymPy's default is right."""
    match = re.fullmatch(r"([A-Za-z])([A-Za-z]*)(\d*)", name)
    if match is None or not (match.group(2) or match.group(3)):
        return None
    letters = match.group(1) + match.group(2)
    if sp.latex(sp.Symbol(letters)) != letters:  # a Greek letter: SymPy prints it well
        return None
    return f"{match.group(1)}_{{{match.group(2)}{match.group(3)}}}"


class _Printer:
    """LaTeX of expressions with the model's names, and the size policy."""

    def __init__(self, d: Derivation, extra: dict[sp.Symbol, str]) -> None:
        model = d.model
        self.names: dict[sp.Symbol, str] = {}
        for p in model.parameters:
            tex = _parameter_tex(p.name)
            if tex is not None:
                self.names[p.symbol] = tex
        self.names.update(model.latex_names())
        for c in model.coordinates:
            self.names[sp.Symbol("dd" + c.symbol.name, real=True)] = r"\ddot{" + c.latex + "}"
        self.names.update(extra)
        self.large_count = 0

    def is_large(self, expr: sp.Basic) -> bool:
        count = 0
        for _node in sp.preorder_traversal(expr):
            count += 1
            if count > _MAX_NODES:
                return True
        return bool(sp.count_ops(expr) > MAX_OPS)

    def tex(self, expr: sp.Basic) -> str:
        return str(sp.latex(expr, symbol_names=self.names))

    def placeholder(self, code: str, count: int = 1) -> str:
        """A boxed name standing for ``count`` expressions too large to print."""
        self.large_count += 1
        many = f"{count} entries, " if count > 1 else ""
        return r"\boxed{\texttt{" + code.replace("_", r"\_") + r"}}\quad\text{(" + many + TOO_LARGE + ")}"

    def lines(self, expr: sp.Basic) -> list[str]:
        """The LaTeX of ``expr``, a long sum broken into lines (each but the first starts with a sign)."""
        tex = self.tex(expr)
        if len(tex) <= _LINE:
            return [tex]
        if isinstance(expr, sp.Mul) and sp.fraction(expr)[1] == 1:  # split a long factor inside ( )
            sums = [f for f in expr.args if isinstance(f, sp.Add)]
            if not sums:
                return [tex]
            big = max(sums, key=lambda f: len(self.tex(f)))
            inner = self.lines(big)
            rest = sp.Mul(*[f for f in expr.args if f is not big])
            if len(inner) > 1:
                lead = "-" if rest == -1 else ("" if rest == 1 else self.tex(rest))
                return [lead + r" \Big(" + inner[0], *inner[1:-1], inner[-1] + r" \Big)"]
        if not isinstance(expr, sp.Add):
            return [tex]
        out: list[str] = []
        for i, term in enumerate(expr.as_ordered_terms()):
            sign = "" if i == 0 else "+ "
            if i > 0 and term.could_extract_minus_sign():
                sign, term = "- ", -term
            part = sign + self.tex(term)
            if out and len(out[-1]) + len(part) <= _LINE:
                out[-1] += " " + part
            else:
                out.append(part)
        return out

    def equation(self, lhs: str, expr: sp.Basic, code: str | None = None) -> str:
        """``lhs = expr``: a placeholder when too large (if ``code`` names it); long sums over lines,
        long fractions as ``N / D`` with numerator and denominator below."""
        if code is not None and self.is_large(expr):
            return f"{lhs} = {self.placeholder(code)}"
        rows = [(lhs, self.lines(expr))]
        num, den = sp.fraction(sp.sympify(expr))
        if len(rows[0][1]) == 1 and len(rows[0][1][0]) > _LINE and den != 1:
            parts = self.lines(num), self.lines(den)
            if max(len(p) for p in parts) > 1:
                rows = [(lhs, [r"\frac{\mathcal{N}}{\mathcal{D}}, \quad \text{with}"]),
                        (r"\mathcal{N}", parts[0]), (r"\mathcal{D}", parts[1])]
        if len(rows) == 1 and len(rows[0][1]) == 1:
            return f"{lhs} = {rows[0][1][0]}"
        body = r" \\ ".join(f"{name} &= " + r" \\ &\quad ".join(parts) for name, parts in rows)
        return r"\begin{aligned} " + body + r" \end{aligned}"


def _idx(*indices: int) -> str:
    """1-based index string: ``12`` (``1,12`` when an index has two digits)."""
    parts = [str(i + 1) for i in indices]
    return ("," if any(len(p) > 1 for p in parts) else "").join(parts)


def _text(s: str) -> str:
    """Plain text inside math (``\\text{...}``), escaped for KaTeX and LaTeX."""
    return r"\text{" + re.sub(r"([&%$#_{}])", r"\\\1", s) + "}"


def _unit(unit: str) -> str:
    """``kg m^2 -> \\mathrm{kg}\\,\\mathrm{m}^{2}``, ``m/s^2 -> \\mathrm{m}/\\mathrm{s}^{2}``."""
    def one(tok: str) -> str:
        base, _, power = tok.partition("^")
        return r"\mathrm{" + base + "}" + (f"^{{{power}}}" if power else "")
    return r"\,".join("/".join(one(t) for t in f.split("/")) for f in unit.split())


def _vec(items: Iterable[str]) -> str:
    return r"\begin{bmatrix} " + r" \\ ".join(items) + r" \end{bmatrix}"


@dataclass
class _Entry:
    lhs: str
    expr: sp.Expr
    code: str


@dataclass
class _Block:
    equations: list[str]
    total: int = 0
    zeros: int = 0

    @property
    def vanishes(self) -> bool:
        return self.zeros == self.total


def _listing(pr: _Printer, entries: Sequence[_Entry], group_lhs: str, group_code: str) -> _Block:
    """One equation per nonzero entry; many large entries share one placeholder."""
    nonzero = [e for e in entries if e.expr != 0]
    large = {id(e) for e in nonzero if pr.is_large(e.expr)}
    block = _Block([], len(entries), len(entries) - len(nonzero))
    grouped = len(large) > _MAX_SINGLE_LARGE
    for e in nonzero:
        if id(e) not in large:
            block.equations.append(pr.equation(e.lhs, e.expr))
        elif not grouped:
            block.equations.append(f"{e.lhs} = {pr.placeholder(e.code)}")
    if grouped:
        block.equations.append(f"{group_lhs} = {pr.placeholder(group_code, len(large))}")
    return block


def _matrix(pr: _Printer, name: str, mat: sp.Matrix, code: str, *, symmetric: bool = False,
            entry: Callable[[int, int], str] | None = None, group: tuple[str, str] | None = None) -> _Block:
    """The whole matrix when small, else its nonzero entries (upper triangle if symmetric).

    ``group`` is the (LaTeX, code) pair naming a generic entry, e.g. ``("Y_{ia}", "i,a")``.
    """
    sizes = [0 if e == 0 else (_MAX_NODES if pr.is_large(e) else int(sp.count_ops(e))) for e in mat]
    if sum(sizes) <= _MAX_MATRIX_OPS and mat.cols <= 4 and mat.rows <= 7 and all(
            sum(len(pr.tex(e)) for e in mat.row(i)) <= _LINE for i in range(mat.rows)):
        return _Block([f"{name} = {pr.tex(mat)}"], len(mat), sum(1 for e in mat if e == 0))
    lhs = entry or (lambda i, j: f"{name}_{{{_idx(i, j)}}}")
    entries = [_Entry(lhs(i, j), mat[i, j], f"{code}[{i},{j}]") for i in range(mat.rows)
               for j in range(mat.cols) if not symmetric or j >= i]
    g_lhs, g_code = group or (f"{name}_{{ij}}", "i,j")
    return _listing(pr, entries, g_lhs, f"{code}[{g_code}]")


def _tensor(pr: _Printer, t: Sequence[Sequence[Sequence[sp.Expr]]], sym: str, code: str, idx: str) -> _Block:
    """The entries ``(sym)^{xy}_{z} = t[x][y][z]``; ``idx`` names the three generic indices."""
    dims = (len(t), len(t[0]) if t else 0, len(t[0][0]) if t and t[0] else 0)
    entries = [_Entry(f"({sym})^{{{_idx(x, y)}}}_{{{_idx(z)}}}", t[x][y][z], f"{code}[{x},{y},{z}]")
               for x, y, z in product(*(range(n) for n in dims))]
    return _listing(pr, entries, f"({sym})^{{{idx[:2]}}}_{{{idx[2]}}}", f"{code}[{','.join(idx)}]")


def _count(nonzero: int, total: int) -> str:
    if total == 1:
        return "a single entry, nonzero"
    return f"all {total} entries nonzero" if nonzero == total else f"{nonzero} of {total} entries nonzero"


def _ranges(letters: str, count: int) -> str:
    values = {1: "1", 2: "1, 2"}.get(count, f"1, \\dots, {count}")
    return f"${letters} = {values}$"


def _zeros_note(block: _Block, what: str) -> str:
    if block.zeros == 0:
        return ""
    if block.vanishes:
        return f" All entries of {what} vanish."
    return f" Entries of {what} not listed are zero ({block.zeros} of {block.total})."


def _size_note(before: int, pr: _Printer, where: str) -> str:
    k = pr.large_count - before
    if k == 0:
        return ""
    return (f" Boxed entries ({k} placeholder{'s' if k > 1 else ''}) are {TOO_LARGE} ({where}; "
            "array indices there start at 0).")


# --- closed forms for two coordinates and one input (display only, checked numerically) -----------
def _agrees(a: sp.Expr, b: sp.Expr, trials: int = 3) -> bool:
    """``a == b`` at random positive values of all their symbols (relative 1e-9)."""
    rng = random.Random(20240601)
    free = sorted(sp.Tuple(a, b).free_symbols, key=str)
    for _ in range(trials):
        values = {s: sp.Float(rng.uniform(0.3, 1.3), 30) for s in free}
        try:
            va = complex(sp.sympify(a).xreplace(values).evalf(30))
            vb = complex(sp.sympify(b).xreplace(values).evalf(30))
        except TypeError:
            return False
        if abs(va - vb) > 1e-9 * (1.0 + abs(vb)):
            return False
    return True


class _Compact:
    """Display symbols ``M_11, M_12, M_22, det M, G_1, G_2`` for ``n = 2, m = 1, F = e_a``.

    Every form is built from the textbook formulas in these symbols and shown only if it equals
    the derived expression once the symbols are replaced by what they stand for.
    """

    def __init__(self, d: Derivation, a: int, u: int) -> None:
        M, G = d.mech.M, d.mech.G
        M11, M22 = sp.Symbol("M_11", positive=True), sp.Symbol("M_22", positive=True)
        M12, self.det = sp.Symbol("M_12", real=True), sp.Symbol("M_det", positive=True)
        self.G = [sp.Symbol(f"G_{i + 1}", real=True) for i in range(2)]
        self.names = {M11: "M_{11}", M12: "M_{12}", M22: "M_{22}", self.det: r"\det M",
                      self.G[0]: "G_{1}", self.G[1]: "G_{2}"}
        self.back = {M11: M[0, 0], M12: M[0, 1], M22: M[1, 1], self.det: tidy(M.det(method="berkowitz")),
                     self.G[0]: G[0], self.G[1]: G[1]}
        self.M = sp.Matrix([[M11, M12], [M12, M22]])
        self.adj = sp.Matrix([[M22, -M12], [-M12, M11]])
        self.a, self.u = a, u
        self.F = sp.Matrix([1 if i == a else 0 for i in range(2)])
        self.Muu = self.M[u, u]
        dq = list(d.model.dq)
        self.w = sp.sqrt(self.det / self.Muu) * dq[a]
        self.s = (self.M[u, 0] * dq[0] + self.M[u, 1] * dq[1]) / sp.sqrt(self.Muu)
        self.B3 = sp.diff(self.back[self.Muu], d.model.q[a]) / (2 * sp.sqrt(self.Muu * self.det))
        self.B5 = self.G[u] / sp.sqrt(self.Muu)

    def check(self, display: sp.Expr, derived: sp.Expr) -> bool:
        return _agrees(sp.sympify(display).xreplace(self.back), derived)

    def scaled(self, pr: _Printer, scalar: sp.Expr, vec: sp.Matrix, derived: sp.Matrix) -> str | None:
        """``scalar * vec`` printed as a factor times a vector, if it equals ``derived``."""
        if all(self.check(scalar * vec[i], derived[i]) for i in range(vec.rows)):
            return f"{pr.tex(scalar)} {pr.tex(vec)}"
        return None

    def b3_equation(self, pr: _Printer, d: Derivation) -> str | None:
        uu, qa = _idx(self.u, self.u), d.model.coordinates[self.a].latex
        if not self.check(self.B3, d.coupling.B3[0][0][0]):
            return None
        return (rf"B_{{3}} = \frac{{1}}{{2\sqrt{{M_{{{uu}}} \det M}}}}\,\frac{{\partial M_{{{uu}}}}}"
                rf"{{\partial {qa}}} = {pr.tex(self.B3)}")


def _compact(d: Derivation) -> _Compact | None:
    model = d.model
    if model.n != 2 or model.m != 1:
        return None
    a, u = model.actuated_indices[0], model.unactuated_indices[0]
    if list(sp.Matrix(model.inputs)) != [1 if i == a else 0 for i in range(2)]:
        return None
    return _Compact(d, a, u)


def compact_forms(d: Derivation) -> tuple[dict[str, tuple[sp.Symbol, sp.Expr]], dict[str, sp.Expr]] | None:
    """For two coordinates and one input: the named subexpressions (``"M_11"``, ``"M_12"``, ``"M_22"``,
    ``"det M"``, ``"G_1"``, ``"G_2"``: display symbol and what it stands for) and the compact forms of
    ``Y, Yp, w, s, B3, B5`` in them, each kept only where it equals the derived expression (checked at
    random values, as the walkthrough's). ``None`` for other models."""
    cp = _compact(d)
    if cp is None:
        return None
    names = {"M_11": "M_11", "M_12": "M_12", "M_22": "M_22", "M_det": "det M", "G_1": "G_1", "G_2": "G_2"}
    symbols = {names[sym.name]: (sym, expr) for sym, expr in cp.back.items()}
    a, u = cp.a, cp.u
    root = sp.sqrt(cp.det * cp.Muu)
    candidates: dict[str, tuple[sp.Expr, sp.Matrix]] = {
        "Y": (sp.Matrix(cp.adj[:, a]) / root, d.frame.Y),
        "Yp": (sp.Matrix([1 if i == u else 0 for i in range(2)]) / sp.sqrt(cp.Muu), d.frame.Yp),
        "w": (sp.Matrix([cp.w]), d.frame.w),
        "s": (sp.Matrix([cp.s]), d.frame.s),
        "B3": (sp.Matrix([cp.B3]), sp.Matrix([d.coupling.B3[0][0][0]])),
        "B5": (sp.Matrix([cp.B5]), sp.Matrix([d.coupling.B5[0]])),
    }
    forms: dict[str, sp.Expr] = {}
    for name, (display, derived) in candidates.items():
        if all(cp.check(display[i], derived[i]) for i in range(display.rows)):
            forms[name] = display
    return symbols, forms
