"""The whole derivation of a model as a classroom walkthrough, in LaTeX, Markdown or JSON.

Contract:

- :func:`steps` ``(d) -> list[Step]``: the ordered steps. A :class:`Step` has an ``id``, a ``title``,
  a one- or two-sentence ``text`` for students (inline math between single dollars: ``$M(q)$``), its
  display ``equations`` (LaTeX math strings, without delimiters) and optional ``tables`` (cells use
  the same ``$...$`` markup). Step ids, in order: ``coordinates``, ``kinematics``, ``energy``,
  ``lagrangian``, ``inertia-matrix``, ``coriolis-matrix``, ``gravity-vector``, ``input-matrix``,
  ``christoffel``, ``input-fields``, ``Y``, ``Yp``, ``w``, ``s``, ``ds-dt``, ``B1`` .. ``B5``,
  ``dw-dt``, then ``impact`` (models with contact) and ``reduction`` (one input, one unactuated
  direction and ``B1 = B2 = B4 = 0``, as for the two-link biped: ``ds/dt = - s w B3 - B5``).
- :func:`equations` ``(d) -> list[str]``: every LaTeX math string of the walkthrough (display
  equations, inline math of the texts, math cells of the tables). Each is meant to be valid both for
  KaTeX (display mode) and for amsmath/amssymb under pdflatex; the tests check both.
- :func:`render` ``(d, fmt) -> str`` with ``fmt`` in :data:`FORMATS`: ``"latex"`` (a standalone
  article), ``"markdown"`` (a heading per step, ``$$ ... $$`` display equations) or ``"json"``
  (``{"model", "title", "steps": [{"id", "title", "text", "equations", "tables"}]}``).

Expressions are printed by ``sympy.latex`` with the model's symbol names
(:meth:`PlanarModel.latex_names`, plus subscripted parameter names such as ``L_{c}``), so the text
cannot drift from the code. An expression with more than :data:`MAX_OPS` operations
(``sympy.count_ops``) is replaced by a boxed placeholder naming its array entry, and the step says it
is too large to print; see the exported code (many such entries of one quantity share a placeholder).
Long sums are broken over several lines. For models with two coordinates and one input, the
display-only symbols ``M_{11}, M_{12}, M_{22}, \\det M, G_i`` give compact closed forms of ``M^-1 F, Y,
Yp, w, s, B3, B5``; each is checked numerically against the derived expression before it is shown,
and the expanded form always follows.
"""

from __future__ import annotations

import json
import random
import re
import weakref
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from itertools import product

import sympy as sp

from .derive import Derivation
from .simplify import tidy

__all__ = ["FORMATS", "MAX_OPS", "TOO_LARGE", "Step", "Table", "equations", "render", "steps"]

FORMATS = ("latex", "markdown", "json")
MAX_OPS = 400  # larger expressions are not printed
TOO_LARGE = "too large to print; see the exported code"
_MAX_NODES = 2500  # a bounded tree walk rejects huge expressions before count_ops would crawl them
_MAX_MATRIX_OPS = 120  # a matrix is printed whole only below this total size
_MAX_SINGLE_LARGE = 4  # more large entries than this in one quantity share one placeholder
_LINE = 160  # longer sums (LaTeX source characters) are broken over several lines
_MATH = re.compile(r"\$([^$]+)\$")


@dataclass(frozen=True)
class Table:
    """A small table; cells are text with ``$...$`` inline math. ``wide`` columns may wrap."""

    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    wide: tuple[int, ...] = ()


@dataclass(frozen=True)
class Step:
    """One step of the walkthrough (see the module docstring)."""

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


# --- the steps ------------------------------------------------------------------------------------
def _range(low: float, high: float, lo_incl: bool, hi_incl: bool) -> str:
    def num(x: float) -> str:
        return r"\infty" if x == float("inf") else (r"-\infty" if x == float("-inf") else f"{x:g}")
    return ("[" if lo_incl else "(") + f"{num(low)}, {num(high)}" + ("]" if hi_incl else ")")


def _point(pr: _Printer, name: str, pos: Sequence[sp.Expr]) -> list[str]:
    """A position as one vector, or as its two components when that would be too wide."""
    vec = pr.tex(sp.Matrix(list(pos)))
    if len(vec) <= 2 * _LINE:
        return [f"p_{{{name}}} = {vec}"]
    return [pr.equation(f"{axis}_{{{name}}}", e) for axis, e in zip("xy", pos, strict=True)]


def _relations_text(d: Derivation, pr: _Printer) -> str:
    rel = getattr(d.model, "relations", ())
    if not isinstance(rel, tuple) or not rel:
        return ""
    syms = {p.name: pr.tex(p.symbol) for p in d.model.parameters}
    ops = {"<=": r"\le", "<": "<"}
    parts = [f"${syms.get(lhs, lhs)} {ops.get(op, op)} {syms.get(rhs, rhs)}$ ({why})"
             for lhs, op, rhs, why in rel]
    return " The parameters must also satisfy " + "; ".join(parts) + "."


def _intro(d: Derivation, pr: _Printer) -> list[Step]:
    model = d.model
    n, m = model.n, model.m
    coords = Table(("Symbol", "Rate", "Meaning", "Unit", "Actuated"), tuple(
        (f"${c.latex}$", f"$\\dot{{{c.latex}}}$", c.description, f"${_unit(c.unit)}$" if c.unit else "",
         "yes" if c.actuated else "no") for c in model.coordinates), wide=(2,))
    params = Table(("Symbol", "Default", "Unit", "Meaning", "Valid range"), tuple(
        (f"${pr.tex(p.symbol)}$", f"${p.default:g}$", f"${_unit(p.unit)}$" if p.unit else "",
         p.description, f"${_range(p.low, p.high, p.low_inclusive, p.high_inclusive)}$")
        for p in model.parameters), wide=(3,))
    q = ", ".join(c.latex for c in model.coordinates)
    s1 = Step("coordinates", "Coordinates and parameters",
              f"{model.title}: {model.description} The configuration is $q = ({q})$ with $n = {n}$ "
              f"coordinates, of which $m = {m}$ are actuated, so the system is underactuated by "
              f"$n - m = {n - m}$; the parameters stay symbols throughout." + _relations_text(d, pr),
              (f"q = {_vec(c.latex for c in model.coordinates)}",
               r"\dot q = " + _vec(r"\dot{" + c.latex + "}" for c in model.coordinates),
               f"u = {_vec(pr.tex(x) for x in model.u)}"), (coords, params))
    rows: list[tuple[str, ...]] = []
    eqs: list[str] = []
    for b in model.bodies:
        rows.append((b.name, f"${pr.tex(b.mass)}$", f"${pr.tex(b.inertia)}$", f"${pr.tex(b.angle)}$"))
        eqs += _point(pr, _text(b.name), b.com)
    for pm in model.point_masses:
        rows.append((pm.name + " (point mass)", f"${pr.tex(pm.mass)}$", "$0$", "--"))
        eqs += _point(pr, _text(pm.name), pm.position)
    s2 = Step("kinematics", "Kinematics",
              "Each rigid link is described by its mass, its inertia about its own centre of mass, the "
              "position $p_i(q)$ of that centre of mass and its absolute angle $\\theta_i(q)$ (point "
              "masses only translate); velocities follow from the chain rule, "
              "$\\dot p_i = \\frac{\\partial p_i}{\\partial q}\\dot q$.",
              tuple(eqs), (Table(("Body", "Mass", "Inertia", "Absolute angle"), tuple(rows)),))
    before = pr.large_count
    eqs = [r"T = \sum_i \tfrac{1}{2} m_i \|\dot p_i\|^2 + \tfrac{1}{2} I_i \dot\theta_i^2",
           pr.equation("T", d.mech.kinetic, "T"), rf"V = {pr.tex(model.gravity)} \sum_i m_i\, y_i",
           pr.equation("V", d.mech.potential, "V")]
    s3 = Step("energy", "Kinetic and potential energy",
              "The kinetic energy adds the translational energy of every mass and the rotational energy "
              "of every link; the potential energy is that of gravity acting along $-y$."
              + _size_note(before, pr, "the exported mass matrix gives $T = \\tfrac12 \\dot q^T M \\dot q$"),
              tuple(eqs))
    before = pr.large_count
    eqs = [r"\mathcal{L} = T - V", pr.equation(r"\mathcal{L}", d.mech.lagrangian, "T - V"),
           r"\frac{d}{dt}\frac{\partial \mathcal{L}}{\partial \dot q} - \frac{\partial \mathcal{L}}"
           r"{\partial q} = B u", r"M(q)\,\ddot q + C(q, \dot q)\,\dot q + G(q) = B u"]
    s4 = Step("lagrangian", "Lagrangian and equations of motion",
              "The Lagrangian is $\\mathcal{L} = T - V$; the Euler-Lagrange equations, with the input "
              "forces on the right-hand side, take the standard manipulator form."
              + _size_note(before, pr, "see the energies above"), tuple(eqs))
    return [s1, s2, s3, s4]


def _dynamics(d: Derivation, pr: _Printer, cp: _Compact | None) -> list[Step]:
    mech, model, n = d.mech, d.model, d.model.n
    out: list[Step] = []
    before = pr.large_count
    blk = _matrix(pr, "M", mech.M, "M", symmetric=True)
    eqs = [r"T = \tfrac{1}{2}\,\dot q^{T} M(q)\, \dot q",
           r"M_{ij} = \frac{\partial^2 T}{\partial \dot q_i\, \partial \dot q_j}", *blk.equations]
    extra = ""
    if cp is not None:
        eqs += [r"M = \begin{bmatrix} M_{11} & M_{12} \\ M_{12} & M_{22} \end{bmatrix}, \qquad "
                r"\det M = M_{11} M_{22} - M_{12}^{2}", pr.equation(r"\det M", cp.back[cp.det])]
        extra = " Later steps use the entries $M_{ij}$ and $\\det M$ as shorthand."
    out.append(Step("inertia-matrix", "Inertia matrix M(q)",
                    "The kinetic energy is a quadratic form in the velocities; its matrix $M(q)$ is "
                    "symmetric and positive definite and defines the inner product "
                    "$\\langle a, b\\rangle_M = a^T M b$ used from here on." + extra
                    + _zeros_note(blk, "$M$") + _size_note(before, pr, "routine mass_matrix"), tuple(eqs)))
    before = pr.large_count
    blk = _matrix(pr, "C", mech.C, "C")
    eqs = [r"\Gamma_{l,ij} = \tfrac{1}{2}\left(\partial_j M_{li} + \partial_i M_{lj} - \partial_l M_{ij}"
           r"\right)",
           r"C_{kj} = \sum_i \Gamma_{k,ij}\, \dot q_i", *blk.equations]
    out.append(Step("coriolis-matrix", "Coriolis matrix C(q, dq)",
                    "The Christoffel symbols of the first kind, built from derivatives of $M$, give the "
                    "Coriolis and centrifugal terms; this choice makes $\\dot M - 2C$ skew-symmetric."
                    + _zeros_note(blk, "$C$") + _size_note(before, pr, "routine coriolis_matrix"),
                    tuple(eqs)))
    before = pr.large_count
    blk = _matrix(pr, "G", mech.G, "G", entry=lambda i, j: f"G_{{{_idx(i)}}}", group=("G_i", "i,0"))
    out.append(Step("gravity-vector", "Gravity vector G(q)",
                    "The generalised gravity forces are the gradient of the potential energy."
                    + _size_note(before, pr, "routine gravity_vector"),
                    (r"G(q) = \frac{\partial V}{\partial q}", *blk.equations)))
    cols = " & ".join(f"F_{{{a + 1}}}" for a in range(model.m))
    out.append(Step("input-matrix", "Input matrix B",
                    f"Each input $u_a$ enters as the generalised force $F_a u_a$; the columns of $B = F$ "
                    f"are the input covectors ${cols.replace(' &', ',')}$.",
                    (r"B = F = \begin{bmatrix} " + cols + r" \end{bmatrix}", f"B = {pr.tex(mech.B)}")))
    before = pr.large_count
    entries = [_Entry(f"\\Gamma^{{{_idx(k)}}}_{{{_idx(i, j)}}}", d.gamma2[k][i, j], f"Gamma[{k},{i},{j}]")
               for k in range(n) for i in range(n) for j in range(i, n)]
    blk = _listing(pr, entries, r"\Gamma^{k}_{ij}", "Gamma[k,i,j]")
    nz = blk.total - blk.zeros
    out.append(Step("christoffel", "Christoffel symbols",
                    "The Christoffel symbols of the second kind are the Levi-Civita connection of the "
                    "kinetic-energy metric $M$; they are symmetric in $i, j$, so only $i \\le j$ is shown. "
                    f"{'All ' if nz == blk.total else ''}{nz} of the {blk.total} symbols with $i \\le j$ are "
                    "nonzero" + ("." if nz == blk.total else "; the others vanish.")
                    + _size_note(before, pr, "routine christoffel, array Gamma[k, i, j]"),
                    (r"\Gamma^{k}_{ij} = \tfrac{1}{2} M^{kl}\left(\partial_j M_{li} + \partial_i M_{lj}"
                     r" - \partial_l M_{ij}\right)", *blk.equations)))
    return out


def _frame(d: Derivation, pr: _Printer, cp: _Compact | None) -> list[Step]:
    model, fr = d.model, d.frame
    m, k = model.m, model.n - model.m
    out: list[Step] = []

    def col(sym: str) -> Callable[[int, int], str]:
        return lambda i, j: f"{sym}_{{{_idx(i, j)}}}"

    before = pr.large_count
    eqs = [r"Z_a = M^{-1} F_a"]
    if cp is not None:
        eqs.append(r"M^{-1} = \frac{1}{\det M}\begin{bmatrix} M_{22} & -M_{12} \\ -M_{12} & M_{11}"
                   r" \end{bmatrix}")
        shown = cp.scaled(pr, 1 / cp.det, cp.adj * cp.F, fr.Z)
        eqs += [f"Z = M^{{-1}} F = {shown}"] if shown else []
    blk = _matrix(pr, "Z", fr.Z, "Z", entry=col("Z"), group=("Z_{ia}", "i,a"))
    eqs += blk.equations
    out.append(Step("input-fields", "Input vector fields M^-1 F",
                    "An input can only accelerate the system along the vector fields $Z_a = M^{-1} F_a$; "
                    "$Z_{ia}$ is the $i$-th component of $Z_a$." + _zeros_note(blk, "$Z$")
                    + _size_note(before, pr, "built from routine mass_matrix"), tuple(eqs)))
    before = pr.large_count
    if m == 1:
        eqs = [r"Y_1 = \frac{M^{-1} F_1}{\| M^{-1} F_1 \|_M}, \qquad \|v\|_M = \sqrt{v^{T} M v}"]
        how = "normalising $M^{-1} F$ by its $M$-norm (not its square)"
    else:
        eqs = [r"Y = Z\, T, \qquad Z^{T} M Z = F^{T} M^{-1} F = R^{T} R, \qquad T = R^{-1}"]
        how = "Gram-Schmidt orthonormalisation of the $Z_a$ in the $M$ inner product (Cholesky factor $R$)"
    eqs.append(r"\langle Y_a, Y_b \rangle_M = \delta_{ab}")
    if cp is not None:
        shown = cp.scaled(pr, 1 / sp.sqrt(cp.det * (cp.F.T * cp.adj * cp.F)[0, 0]), cp.adj * cp.F, fr.Y)
        eqs += [f"Y = {shown}"] if shown else []
    blk = _matrix(pr, "Y", fr.Y, "Y", entry=col("Y"), group=("Y_{ia}", "i,a"))
    eqs += blk.equations
    out.append(Step("Y", "Input frame Y",
                    f"An $M$-orthonormal basis $Y$ of the input directions comes from {how}; $Y_{{ia}}$ is "
                    "the $i$-th component of $Y_a$." + _zeros_note(blk, "$Y$")
                    + _size_note(before, pr, "routine frame, array Y"), tuple(eqs)))
    before = pr.large_count
    eqs = [r"\langle Y^{\perp}_b, Y_a \rangle_M = F_a^{T} Y^{\perp}_b = 0, \qquad "
           r"\langle Y^{\perp}_b, Y^{\perp}_c \rangle_M = \delta_{bc}",
           r"Y^{\perp} = N\, T^{\perp}, \qquad F^{T} N = 0, \qquad N^{T} M N = (R^{\perp})^{T} R^{\perp},"
           r" \qquad T^{\perp} = (R^{\perp})^{-1}", f"N = {pr.tex(fr.N)}"]
    if cp is not None:
        e_u = sp.Matrix([1 if i == cp.u else 0 for i in range(2)])
        shown = cp.scaled(pr, 1 / sp.sqrt(cp.Muu), e_u, fr.Yp)
        eqs += [rf"Y^{{\perp}} = {shown}"] if shown else []
    blk = _matrix(pr, r"Y^{\perp}", fr.Yp, "Yp", entry=lambda i, j: rf"Y^{{\perp}}_{{{_idx(i, j)}}}",
                  group=(r"Y^{\perp}_{ib}", "i,b"))
    eqs += blk.equations
    unact = ", ".join(f"${model.coordinates[i].latex}$" for i in model.unactuated_indices)
    out.append(Step("Yp", "Complementary frame Yp",
                    "Because $\\langle v, M^{-1} F_a\\rangle_M = F_a^T v$, the $M$-orthogonal complement of "
                    "the input directions is the null space of $F^T$; Gram-Schmidt in $M$ makes it "
                    "orthonormal, each $Y^{\\perp}_b$ having a positive component along its unactuated "
                    f"coordinate ({unact})." + _zeros_note(blk, "$Y^{\\perp}$")
                    + _size_note(before, pr, "routine frame, array Yp"), tuple(eqs)))
    for sym, vec, what, idx, inner, count in (
            ("w", fr.w, "controlled", "a", r"\langle \dot q, Y_a \rangle_M = Y_a^{T} M \dot q", m),
            ("s", fr.s, "uncontrolled", "b", r"\langle \dot q, Y^{\perp}_b \rangle_M = (Y^{\perp}_b)^{T} M"
             r" \dot q", k)):
        before = pr.large_count
        eqs = [r"\dot q = \sum_a w_a Y_a + \sum_b s_b Y^{\perp}_b", f"{sym}_{idx} = {inner}"]
        if cp is not None:
            disp = cp.w if sym == "w" else cp.s
            eqs += [f"{sym} = {pr.tex(disp)}"] if cp.check(disp, vec[0]) else []
        entries = [_Entry(f"{sym}_{{{_idx(i)}}}", vec[i], f"{sym}[{i}]") for i in range(vec.rows)]
        blk = _listing(pr, entries, f"{sym}_{idx}", f"{sym}[{idx}]")
        eqs += blk.equations
        out.append(Step(sym, f"{what.capitalize()} velocities {sym}",
                        f"The velocity splits uniquely along the two frames; ${sym}$ collects the {what} "
                        f"velocities (${count}$ of them), measured in the $M$ inner product."
                        + _zeros_note(blk, f"${sym}$")
                        + _size_note(before, pr, f"routine velocities, array {sym}"), tuple(eqs)))
    return out


_B_DEF = {  # definition, generic indices, velocities it multiplies, what it couples
    "B1": (r"(B_{1})^{ap}_{b} = \langle \nabla_{Y_a} Y_p, Y^{\perp}_b \rangle_M", "apb", "w_a w_p",
           "two controlled velocities: the input directions turning into the uncontrolled ones"),
    "B2": (r"(B_{2})^{ar}_{b} = \langle \nabla_{Y_a} Y^{\perp}_r, Y^{\perp}_b \rangle_M", "arb", "w_a s_r",
           "a controlled and an uncontrolled velocity, the uncontrolled frame turning along $Y_a$"),
    "B3": (r"(B_{3})^{rp}_{b} = \langle \nabla_{Y^{\perp}_r} Y_p, Y^{\perp}_b \rangle_M", "rpb", "s_r w_p",
           "an uncontrolled and a controlled velocity, the input frame turning along $Y^{\\perp}_r$"),
    "B4": (r"(B_{4})^{rk}_{b} = \langle \nabla_{Y^{\perp}_r} Y^{\perp}_k, Y^{\perp}_b \rangle_M", "rkb",
           "s_r s_k", "two uncontrolled velocities (no coupling with the inputs)"),
}
_B5_DEF = r"(B_{5})_b = \frac{\partial V}{\partial q_l}\,(Y^{\perp}_b)^{l}"


def _coupling(d: Derivation, pr: _Printer, cp: _Compact | None) -> tuple[list[Step], dict[str, bool]]:
    model, c = d.model, d.coupling
    m, k = model.m, model.n - model.m
    gen = (r"\dot s_b = -\sum_{a,p} (B_{1})^{ap}_{b}\, w_a w_p - \sum_{a,r} (B_{2})^{ar}_{b}\, w_a s_r"
           r" - \sum_{r,p} (B_{3})^{rp}_{b}\, s_r w_p - \sum_{r,k} (B_{4})^{rk}_{b}\, s_r s_k - (B_{5})_b")
    out = [Step("ds-dt", "Rate of the uncontrolled velocities",
                "Differentiating $s_b = \\langle \\dot q, Y^{\\perp}_b\\rangle_M$ along the equations of "
                "motion gives a quadratic form in $w, s$ plus gravity, with no input term since the inputs "
                f"act only along $Y$ (here {_ranges('a, p', m)} and {_ranges('b, r, k', k)}); the first "
                "three terms are the dynamic coupling between controlled and uncontrolled velocities.",
                (gen, r"(\nabla_X Z)^k = \frac{\partial Z^k}{\partial q_i} X^i + \Gamma^{k}_{ij} X^i Z^j",
                 *(v[0] for v in _B_DEF.values()), _B5_DEF))]
    vanish: dict[str, bool] = {}
    for name, t in (("B1", c.B1), ("B2", c.B2), ("B3", c.B3), ("B4", c.B4)):
        definition, idx, vel, meaning = _B_DEF[name]
        before = pr.large_count
        sym = f"B_{{{name[1]}}}"
        blk = _tensor(pr, t, sym, name, idx)
        vanish[name] = blk.vanishes
        eqs = [definition]
        if cp is not None and name == "B3":
            b3 = cp.b3_equation(pr, d)
            eqs += [b3] if b3 else []
        if blk.vanishes:
            eqs.append(rf"{sym} \equiv 0")
            which = "its only entry is" if blk.total == 1 else f"all {blk.total} of its entries are"
            text = (f"The coefficient of ${vel}$ couples {meaning}. For this model ${sym}$ vanishes "
                    f"identically: {which} zero.")
        else:
            eqs += blk.equations
            text = (f"The coefficient of ${vel}$ couples {meaning}. It has "
                    f"{_count(blk.total - blk.zeros, blk.total)}"
                    + (f"; the other {blk.zeros} vanish." if blk.zeros else "."))
        out.append(Step(name, f"Coupling coefficient B{name[1]}", text
                        + _size_note(before, pr, f"routine coupling_coefficients, array {name}"), tuple(eqs)))
    before = pr.large_count
    entries = [_Entry(f"(B_{{5}})_{{{_idx(b)}}}", c.B5[b], f"B5[{b}]") for b in range(k)]
    blk = _listing(pr, entries, "(B_{5})_b", "B5[b]")
    vanish["B5"] = blk.vanishes
    eqs = [_B5_DEF]
    if cp is not None and cp.check(cp.B5, c.B5[0]):
        eqs.append(f"B_{{5}} = {pr.tex(cp.B5)}")
    eqs += [r"B_{5} \equiv 0"] if blk.vanishes else blk.equations
    out.append(Step("B5", "Gravity term B5",
                    "Gravity pushes the uncontrolled velocities through the component of $G$ along each "
                    "$Y^{\\perp}_b$." + (" It vanishes identically for this model." if blk.vanishes else "")
                    + _size_note(before, pr, "routine coupling_coefficients, array B5"), tuple(eqs)))
    return out, vanish


def _w_rate(d: Derivation, pr: _Printer) -> Step:
    c, m, k = d.coupling, d.model.m, d.model.n - d.model.m
    before = pr.large_count
    eqs = [r"\dot w_a = -\sum_{b,c} (A_{1})^{bc}_{a}\, s_b s_c - \sum_{b,r} (A_{2})^{br}_{a}\, s_b w_r"
           r" - \sum_{r,b} (A_{3})^{rb}_{a}\, w_r s_b - \sum_{r,k} (A_{4})^{rk}_{a}\, w_r w_k - (A_{5})_a"
           r" + \langle M^{-1} F u, Y_a \rangle_M",
           r"(A_{1})^{bc}_{a} = \langle \nabla_{Y^{\perp}_b} Y^{\perp}_c, Y_a \rangle_M, \quad "
           r"(A_{2})^{br}_{a} = \langle \nabla_{Y^{\perp}_b} Y_r, Y_a \rangle_M",
           r"(A_{3})^{rb}_{a} = \langle \nabla_{Y_r} Y^{\perp}_b, Y_a \rangle_M, \quad "
           r"(A_{4})^{rk}_{a} = \langle \nabla_{Y_r} Y_k, Y_a \rangle_M, \quad "
           r"(A_{5})_a = \frac{\partial V}{\partial q_l}\,(Y_a)^{l}"]
    summary: list[str] = []
    for name, t, idx in (("A1", c.A1, "bca"), ("A2", c.A2, "bra"), ("A3", c.A3, "rba"), ("A4", c.A4, "rka")):
        sym = f"A_{{{name[1]}}}"
        blk = _tensor(pr, t, sym, name, idx)
        if blk.vanishes:
            eqs.append(rf"{sym} \equiv 0")
            summary.append(f"${sym}$ vanishes")
        else:
            eqs += blk.equations
            summary.append(f"${sym}$ has {_count(blk.total - blk.zeros, blk.total)}")
    eqs += _listing(pr, [_Entry(f"(A_{{5}})_{{{_idx(a)}}}", c.A5[a], f"A5[{a}]") for a in range(m)],
                    "(A_{5})_a", "A5[a]").equations
    eqs += _listing(pr, [_Entry(rf"\langle M^{{-1}} F u, Y_{{{_idx(a)}}} \rangle_M", c.input_term[a],
                                f"input_term[{a}]") for a in range(m)],
                    r"\langle M^{-1} F u, Y_a \rangle_M", "input_term[a]").equations
    return Step("dw-dt", "Rate of the controlled velocities (A terms)",
                "Swapping the roles of $Y$ and $Y^{\\perp}$ gives the rates of the controlled velocities, "
                "now with the input term; " + ", ".join(summary) + f" (here {_ranges('a, r, k', m)}, "
                f"{_ranges('b, c', k)})." + _size_note(before, pr, "routine rate_coefficients"), tuple(eqs))


def _impact(d: Derivation, pr: _Printer) -> Step | None:
    ct = d.contact
    if ct is None:
        return None
    before = pr.large_count
    me = _matrix(pr, "M_e", ct.Me, "Me", symmetric=True, entry=lambda i, j: f"(M_e)_{{{_idx(i, j)}}}",
                 group=("(M_e)_{ij}", "i,j"))
    E = _matrix(pr, "E", ct.E, "E")
    foot = _text("swing foot")
    eqs = [r"q_e = " + _vec([*(c.latex for c in d.model.coordinates), "x_s", "y_s"]),
           *_point(pr, foot, tuple(ct.swing_foot)), pr.equation("h(q)", ct.swing_height, "height"),
           *me.equations, rf"E = \frac{{\partial p_{{{foot}}}}}{{\partial q_e}}", *E.equations,
           r"\begin{bmatrix} M_e & -E^{T} \\ E & 0 \end{bmatrix} \begin{bmatrix} \dot q_e' \\ \Lambda "
           r"\end{bmatrix} = \begin{bmatrix} M_e\, \dot q_e^{-} \\ 0 \end{bmatrix}, \qquad \dot q_e^{-} = "
           r"\begin{bmatrix} \dot q^{-} \\ 0 \\ 0 \end{bmatrix}",
           rf"S = {pr.tex(ct.relabel)}, \qquad q^{{+}} = S\, q^{{-}}, \qquad "
           rf"\dot q^{{+}} = S\, \dot q'_{{1..{d.model.n}}}",
           r"\Lambda_y > 0, \qquad \dot y_s' \ge 0"]
    return Step("impact", "Impact map (extended coordinates)",
                "At heel strike the stance-foot position $(x_s, y_s)$ is added to the coordinates; a "
                "plastic, non-slipping impact gives a linear system for the post-impact velocities "
                "$\\dot q_e'$ and the ground impulse $\\Lambda$, after which the legs swap roles through the "
                "relabelling matrix $S$. The impact is valid only if the impulse pushes up and the old "
                "stance foot lifts off ($h$ is the swing foot's height above the ground line)."
                + _zeros_note(me, "$M_e$")
                + _size_note(before, pr, "routines extended_mass_matrix, foot_jacobian, swing_foot"),
                tuple(eqs))


def _reduction(d: Derivation, pr: _Printer, cp: _Compact | None, vanish: dict[str, bool]) -> Step | None:
    model, c, fr = d.model, d.coupling, d.frame
    if not (model.m == 1 and model.n == 2 and vanish["B1"] and vanish["B2"] and vanish["B4"]):
        return None
    eqs = [r"\dot s = -\, s\, w\, B_{3} - B_{5}", r"c(t) = s(t)\, w(t)\, B_{3}(q(t))"]
    if cp is not None:
        b3 = cp.b3_equation(pr, d)
        eqs += [b3] if b3 else []
        eqs += [f"B_{{5}} = {pr.tex(cp.B5)}"] if cp.check(cp.B5, c.B5[0]) else []
        coupling = sp.factor_terms(cp.s * cp.w * cp.B3)
        if cp.check(coupling, fr.s[0] * fr.w[0] * c.B3[0][0][0]):
            eqs.append(rf"s\, w\, B_{{3}} = {pr.tex(coupling)}")
    eqs += [pr.equation("B_{3}", c.B3[0][0][0], "B3[0,0,0]"), pr.equation("B_{5}", c.B5[0], "B5[0]")]
    return Step("reduction", "Reduction: only B3 and B5 survive",
                "With $B_1 = B_2 = B_4 = 0$ the uncontrolled velocity changes only through the bilinear "
                "coupling $s\\, w\\, B_3$ and through gravity; $c(t) = s\\, w\\, B_3$ is the coupling "
                "followed along a gait.", tuple(eqs))


def _build(d: Derivation) -> tuple[Step, ...]:
    cp = _compact(d)
    pr = _Printer(d, cp.names if cp is not None else {})
    out = _intro(d, pr) + _dynamics(d, pr, cp) + _frame(d, pr, cp)
    coupling_steps, vanish = _coupling(d, pr, cp)
    out += [*coupling_steps, _w_rate(d, pr)]
    out += [s for s in (_impact(d, pr), _reduction(d, pr, cp, vanish)) if s is not None]
    return tuple(out)


_CACHE: dict[int, tuple[Step, ...]] = {}


def steps(d: Derivation) -> list[Step]:
    """The ordered steps of the walkthrough of ``d`` (memoised while ``d`` is alive)."""
    key = id(d)
    hit = _CACHE.get(key)
    if hit is None:
        hit = _build(d)
        _CACHE[key] = hit
        weakref.finalize(d, _CACHE.pop, key, None)
    return list(hit)


def equations(d: Derivation) -> list[str]:
    """Every LaTeX math string: display equations, inline math of texts and of table cells."""
    out: list[str] = []
    for st in steps(d):
        out += _MATH.findall(st.text)
        for tb in st.tables:
            for cell in (*tb.header, *(c for row in tb.rows for c in row)):
                out += _MATH.findall(cell)
        out += st.equations
    return out


# --- renderers ------------------------------------------------------------------------------------
_TEX_ESCAPES = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
                "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
                "<": r"\textless{}", ">": r"\textgreater{}"}


def _tex_text(s: str) -> str:
    """Text with ``$...$`` math for LaTeX: the text parts escaped, the math kept."""
    return "".join(p if len(p) > 1 and p[0] == p[-1] == "$" else "".join(_TEX_ESCAPES.get(ch, ch) for ch in p)
                   for p in re.split(r"(\$[^$]+\$)", s))


def _latex(d: Derivation, sts: Sequence[Step]) -> str:
    model = d.model
    lines = [r"\documentclass[10pt]{article}", r"\usepackage[margin=2cm]{geometry}",
             r"\usepackage{amsmath}", r"\usepackage{amssymb}", r"\usepackage{graphicx}",
             r"\allowdisplaybreaks", "% an equation wider than the text is scaled down to fit",
             r"\newsavebox{\walkeq}", r"\newcommand{\fiteq}[1]{\sbox{\walkeq}{$\displaystyle #1$}%",
             r"  \ifdim\wd\walkeq>\linewidth\resizebox{\linewidth}{!}{\usebox{\walkeq}}"
             r"\else\usebox{\walkeq}\fi}",
             rf"\title{{Derivation walkthrough: {_tex_text(model.title)}}}",
             rf"\author{{coupling-explorer, model \texttt{{{_tex_text(model.name)}}}}}", r"\date{}",
             r"\begin{document}", r"\maketitle", ""]
    for st in sts:
        lines += [rf"\section{{{_tex_text(st.title)}}}", _tex_text(st.text), ""]
        for tb in st.tables:
            spec = " ".join(r"p{0.36\linewidth}" if i in tb.wide else "l" for i in range(len(tb.header)))
            lines += [r"\begin{center}", rf"\begin{{tabular}}{{{spec}}}", r"\hline",
                      " & ".join(_tex_text(h) for h in tb.header) + r" \\", r"\hline",
                      *(" & ".join(_tex_text(c) for c in row) + r" \\" for row in tb.rows),
                      r"\hline", r"\end{tabular}", r"\end{center}", ""]
        for eq in st.equations:
            lines += [r"\[ \fiteq{", eq, r"} \]"]
        lines.append("")
    lines.append(r"\end{document}")
    return "\n".join(lines) + "\n"


def _md_row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(c.replace("|", r"\|") for c in cells) + " |"


def _markdown(d: Derivation, sts: Sequence[Step]) -> str:
    model = d.model
    lines = [f"# Derivation walkthrough: {model.title}", "",
             f"Model `{model.name}`, generated by coupling-explorer from the SymPy derivation.", ""]
    for number, st in enumerate(sts, start=1):
        lines += [f"## {number}. {st.title}", "", st.text, ""]
        for tb in st.tables:
            lines += [_md_row(tb.header), "|" + "---|" * len(tb.header), *map(_md_row, tb.rows), ""]
        for eq in st.equations:
            lines += ["$$", eq, "$$", ""]
    return "\n".join(lines)


def _json(d: Derivation, sts: Sequence[Step]) -> str:
    doc = {"model": d.model.name, "title": d.model.title,
           "steps": [{"id": st.id, "title": st.title, "text": st.text, "equations": list(st.equations),
                      "tables": [{"header": list(tb.header), "rows": [list(r) for r in tb.rows]}
                                 for tb in st.tables]} for st in sts]}
    return json.dumps(doc, indent=2, ensure_ascii=False) + "\n"


_RENDERERS: dict[str, Callable[[Derivation, Sequence[Step]], str]] = {
    "latex": _latex, "markdown": _markdown, "json": _json}


def render(d: Derivation, fmt: str) -> str:
    """The walkthrough of ``d`` as ``"latex"`` (standalone document), ``"markdown"`` or ``"json"``."""
    try:
        renderer = _RENDERERS[fmt]
    except KeyError:
        raise ValueError(f"unknown walkthrough format {fmt!r}; valid formats: {', '.join(FORMATS)}") from None
    return renderer(d, steps(d))
