"""The derivation panel: the current model's equations as MathML (rendered natively by the browser;
nothing is fetched), and the generated code of each language as downloadable files.

SymPy is not thread-safe (two tabs deriving at once on an empty cache died with ``RecursionError``
inside ``expand``): every SymPy call of the app goes through :data:`SYMPY_LOCK`, and the server
builds the panel once, in the background (:mod:`.warmup`), not on a client's thread."""

from __future__ import annotations

import html
import io
import threading
import zipfile
from functools import lru_cache
from typing import Any

__all__ = ["derivation_html", "code_archive", "LANGS", "SYMPY_LOCK", "derivation_cached", "remember_derivation",
           "MODELS", "too_large", "MARK", "value_mark", "CSS"]

LANGS = ("numpy", "c", "casadi", "octave")
MODELS = ("two-link", "acrobot", "three-link", "five-link", "five-link-passive-knees")  # the shipped models
SYMPY_LOCK = threading.RLock()


@lru_cache(maxsize=8)
def _derivation(model_name: str) -> Any:
    from derivations import derive, get_model

    return derive(get_model(model_name))


_GREEK = {"alpha", "beta", "gamma", "delta", "theta", "lambda", "mu", "rho", "sigma", "tau", "phi", "omega"}


def _display_name(name: str) -> str:
    """Classroom notation for a symbol's name: ``Lc -> L_c``, ``mH -> m_H``, ``dq1 -> q-dot_1``
    (MathML renders the part after ``_`` as a subscript; a bare product ``L Lc m`` reads ``LLcm``)."""
    if name.startswith("dq") and name[2:].isdigit():
        return "q\u0307_" + name[2:]
    if len(name) > 1 and name not in _GREEK and not name[1:].isdigit() and "_" not in name:
        return f"{name[0]}_{name[1:]}"
    return name


MAX_NODES = 2500  # an expression of more nodes is not printed (a bounded walk; count_ops would crawl it)
LONG = 60  # characters of SymPy's text beyond which a sum is printed term by term, free to wrap
SHORT = 80  # the expanded form beside a compact one is shown only up to this many characters (else it is wide)
CSS = ("<style>.ce-der{font-size:0.8em;overflow-wrap:anywhere}.ce-eq{display:flex;flex-wrap:wrap;"
       "align-items:baseline;column-gap:0.35em;max-width:100%;overflow-x:auto;margin:0.3em 0}"
       ".ce-der h4{margin:0.8em 0 0.2em}.ce-note{color:#666}</style>")
_DET = "<msub><mi>M</mi><mi>det</mi></msub>"
_DET_NAME = "<mrow><mi>det</mi><mo>&#8289;</mo><mi>M</mi></mrow>"


def _mathml(expr: Any) -> str:
    import sympy as sp
    from sympy.printing.mathml import mathml

    free: set[Any] = getattr(expr, "free_symbols", set())
    renamed = {s: sp.Symbol(_display_name(s.name), **s.assumptions0) for s in free if _display_name(s.name) != s.name}
    text = str(mathml(expr.xreplace(renamed) if renamed else expr, printer="presentation"))
    return text.replace(_DET, _DET_NAME)


def too_large(expr: Any) -> bool:
    """Whether ``expr`` is too large to print (the walkthrough's policy: its ``MAX_OPS``)."""
    import sympy as sp

    from derivations.walkthrough import MAX_OPS

    for count, _node in enumerate(sp.preorder_traversal(expr)):
        if count > MAX_NODES:
            return True
    return bool(sp.count_ops(expr) > MAX_OPS)


def _lhs(name: str) -> str:
    """``B3`` -> B subscript 3, ``det M``, ``ds/dt``, ``Yp``: the docs' names, as MathML."""
    if name == "det M":
        return _DET_NAME
    head, _, index = name.partition("_")
    if len(head) > 1 and head[0] in "BGM" and head[1:].isdigit():  # B3, B2_121: B subscript 2, entry [1,2,1]
        sub = f"<msub><mi>{head[0]}</mi><mn>{head[1:]}</mn></msub>"
        return sub + (f"<mo>[</mo><mn>{','.join(index)}</mn><mo>]</mo>" if index else "")
    if head in ("M", "G", "Y", "Yp", "w", "s") and index.isdigit():  # M_12, Y_21, w_1: entries by subscript
        return f"<msub><mi>{head}</mi><mn>{index}</mn></msub>"
    return f"<mi>{html.escape(name)}</mi>"


def _pieces(e: Any) -> list[str]:
    """``e`` as MathML pieces the browser can wrap between (each piece one ``<math>``): a long sum term by
    term, a long quotient as its numerator's pieces, ``/``, its denominator's, a long product factor by
    factor, a long square root as ``√(`` its radicand's pieces ``)``; anything short (or indivisible) whole."""
    import sympy as sp

    if len(str(e)) <= LONG or not isinstance(e, sp.Basic) or e.is_Atom:  # a matrix is printed whole
        return [_mathml(e)]
    open_, close = "<mo>(</mo>", "<mo>)</mo>"
    if isinstance(e, sp.Add):
        out: list[str] = []
        for i, term in enumerate(sp.Add.make_args(e)):
            neg = term.could_extract_minus_sign()
            sign = "" if i == 0 and not neg else ("<mo>-</mo>" if neg else "<mo>+</mo>")
            inner = _pieces(-term if neg else term)
            out += [sign + inner[0], *inner[1:]]
        return out
    if isinstance(e, sp.Mul | sp.Pow):
        num, den = sp.fraction(e)
        if den != 1:
            top, bottom = _pieces(num), _pieces(den)
            if isinstance(num, sp.Add):
                top = [open_ + top[0], *top[1:-1], top[-1] + close] if len(top) > 1 else [open_ + top[0] + close]
            if isinstance(den, sp.Add | sp.Mul):
                bottom = [open_ + bottom[0], *bottom[1:-1], bottom[-1] + close] if len(bottom) > 1 \
                    else [open_ + bottom[0] + close]
            return [*top[:-1], top[-1] + "<mo>/</mo>", *bottom]
    if isinstance(e, sp.Mul):
        out = []
        for factor in sp.Mul.make_args(e):
            inner = _pieces(factor)
            if isinstance(factor, sp.Add):
                inner = [open_ + inner[0], *inner[1:-1], inner[-1] + close] if len(inner) > 1 \
                    else [open_ + inner[0] + close]
            out += inner
        return out
    if isinstance(e, sp.Pow) and e.exp == sp.Rational(1, 2):
        inner = _pieces(e.base)
        return ["<mo>√</mo>" + open_ + inner[0], *inner[1:-1], inner[-1] + close] if len(inner) > 1 \
            else [f"<msqrt>{inner[0]}</msqrt>"]
    return [_mathml(e)]


def _eq(lhs: str, expr: Any, *, also: Any = None) -> str:
    """``lhs = expr`` (and ``= also``, the expanded form, where it is short), in pieces the browser can wrap
    between (:func:`_pieces`); an expression too large to print says so."""
    from derivations.walkthrough import TOO_LARGE

    head = f"<math><mrow>{_lhs(lhs)}<mo>=</mo></mrow></math>"
    chunks: list[str] = []
    shown = [expr] if also is None or too_large(also) or len(str(also)) > SHORT else [expr, also]
    for k, e in enumerate(shown):
        if k:
            chunks.append("<math><mo>=</mo></math>")
        if too_large(e):
            chunks.append(f"<span class='ce-note'><i>{TOO_LARGE}</i></span>")
            continue
        chunks += [f"<math><mrow>{c}</mrow></math>" for c in _pieces(e)]
    return f'<div class="ce-eq">{head}{"".join(chunks)}</div>'


def _quantity(name: str, mat: Any, *, compact: Any = None, entry: str = "") -> list[str]:
    """A matrix whole where it prints in one piece, else entry by entry (``M_12 = ...``; zeros left out)."""
    import sympy as sp

    mat = sp.Matrix(mat)
    expanded = None if compact is None or too_large(mat) else mat
    if compact is not None:
        return [_eq(name, compact if compact.shape != (1, 1) else compact[0],
                    also=None if expanded is None else (expanded if expanded.shape != (1, 1) else expanded[0]))]
    if mat.shape == (1, 1):
        return [_eq(name, mat[0])]
    if not too_large(mat) and len(str(mat)) <= 2 * LONG:
        return [_eq(name, mat)]
    out = []
    for i in range(mat.rows):
        for j in range(mat.cols):
            if mat[i, j] != 0:
                label = f"{entry or name}_{i + 1}{j + 1}" if mat.cols > 1 else f"{entry or name}_{i + 1}"
                out.append(_eq(label, mat[i, j]))
    return out or [_eq(name, sp.zeros(*mat.shape))]


def derivation_html(model_name: str = "two-link") -> str:
    """HTML (MathML inside) of ``M, Y, Yp, w, s, ds/dt`` and the ``B`` coefficients of the model
    (built once per model and process, one thread at a time, or handed over by :func:`remember_derivation`)."""
    with SYMPY_LOCK:
        if model_name not in _BUILT:
            _BUILT[model_name] = _derivation_html(model_name)
        return _BUILT[model_name]


def derivation_cached(model_name: str = "two-link") -> bool:
    """Whether :func:`derivation_html` of this model is built already (it returns at once)."""
    return model_name in _BUILT


def remember_derivation(model_name: str, text: str) -> None:
    """Keep the panel's HTML of ``model_name`` built elsewhere (the server's preparing process)."""
    _BUILT[model_name] = text


_BUILT: dict[str, str] = {}
MARK = "<!--ce-value:{}-->"  # where the value at the cursor of the quantity just printed goes (see .panel)


def value_mark(name: str) -> str:
    return MARK.format(name)


def _derivation_html(model_name: str) -> str:
    import sympy as sp

    from derivations.walkthrough import compact_forms

    d = _derivation(model_name)
    fr, cp = d.frame, d.coupling
    forms = compact_forms(d)
    named, compact = forms if forms is not None else ({}, {})
    parts = [CSS, f"<div class='ce-der'><b>Model {html.escape(model_name)}</b>: "
             "M(q) ddq + C(q, dq) dq + G(q) = B u"]
    if named:
        parts.append("<h4>Named subexpressions</h4>")
        parts += [_eq(name, expr) for name, (_sym, expr) in named.items()]
        parts.append("<h4>Mass matrix, frame, velocities</h4>")
        parts.append(_eq("M", sp.Matrix([[named["M_11"][0], named["M_12"][0]], [named["M_12"][0], named["M_22"][0]]])))
    else:
        parts.append("<h4>Mass matrix, frame, velocities</h4>")
        parts += _quantity("M", d.mech.M)
    parts.append(value_mark("M"))
    for name in ("Y", "Yp", "w", "s"):  # the docs' names: Yp, ds/dt
        parts += [*_quantity(name, getattr(fr, name), compact=compact.get(name)), value_mark(name)]
    parts.append("<h4>Coupling coefficients</h4>")
    nb = len(cp.B5)
    for name in ("B1", "B2", "B3", "B4"):
        tensor = getattr(cp, name)
        shown = 0
        for b in range(nb):
            for i in range(len(tensor)):
                for j in range(len(tensor[i])):
                    value = tensor[i][j][b]
                    if value == 0:
                        continue
                    shown += 1
                    single = len(tensor) == len(tensor[i]) == nb == 1
                    label = name if single else f"{name}_{i + 1}{j + 1}{b + 1}"
                    parts.append(_eq(label, compact[name][0] if single and name in compact else value,
                                     also=value if single and name in compact and not too_large(value) else None))
        if not shown:
            parts.append(f"<div class='ce-eq'><math>{_lhs(name)}<mo>=</mo><mn>0</mn></math>"
                         "<span class='ce-note'>(every entry)</span></div>")
        parts.append(value_mark(name))
    for b in range(nb):
        label = "B5" if nb == 1 else f"B5_{b + 1}"
        if nb == 1 and "B5" in compact:
            parts.append(_eq(label, compact["B5"][0], also=None if too_large(cp.B5[b]) else cp.B5[b]))
        else:
            parts.append(_eq(label, cp.B5[b]))
    parts.append(value_mark("B5"))
    # ds_b/dt = - w_a w_p B1 - w_a s_r B2 - s_r w_p B3 - s_r s_k B4 - B5, written with the symbols
    w = sp.symbols(f"w1:{len(fr.w) + 1}") if len(fr.w) > 1 else (sp.Symbol("w"),)
    s = sp.symbols(f"s1:{len(fr.s) + 1}") if len(fr.s) > 1 else (sp.Symbol("s"),)
    for b in range(nb):
        rhs = sp.Integer(0)
        for name, left, right in (("B1", w, w), ("B2", w, s), ("B3", s, w), ("B4", s, s)):
            tensor = getattr(cp, name)
            for i in range(len(tensor)):
                for j in range(len(tensor[i])):
                    if tensor[i][j][b] != 0:
                        single = len(tensor) == len(tensor[i]) == nb == 1
                        sym = sp.Symbol(name[0] + "_" + (name[1] if single else f"{name[1]}{i + 1}{j + 1}{b + 1}"))
                        rhs -= left[i] * right[j] * sym
        rhs -= sp.Symbol("B_5" if nb == 1 else f"B_5{b + 1}")
        parts.append(_eq("ds/dt" if nb == 1 else f"ds{b + 1}/dt", rhs))
    parts.append(value_mark("ds/dt"))
    parts.append("<p>Coupling: the bilinear term s w B3 (terms with a zero coefficient are left out).</p></div>")
    return "".join(parts)


@lru_cache(maxsize=16)
def code_archive(model_name: str, lang: str) -> bytes:
    """A zip of the generated code of the model in ``lang`` (``numpy``, ``c``, ``casadi``, ``octave``)."""
    if lang not in LANGS:
        raise ValueError(f"unknown language {lang!r}; one of {', '.join(LANGS)}")
    from derivations.codegen import export_files

    with SYMPY_LOCK:
        files = export_files(_derivation(model_name), lang)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(files):
            zf.writestr(name, files[name])
    return buf.getvalue()
