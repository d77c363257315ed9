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

__all__ = ["derivation_html", "code_archive", "LANGS", "SYMPY_LOCK", "derivation_cached", "remember_derivation"]

LANGS = ("numpy", "c", "casadi", "octave")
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


def _mathml(expr: Any) -> str:
    import sympy as sp
    from sympy.printing.mathml import mathml

    free: set[Any] = getattr(expr, "free_symbols", set())
    renamed = {s: sp.Symbol(_display_name(s.name), **s.assumptions0) for s in free if _display_name(s.name) != s.name}
    return str(mathml(expr.xreplace(renamed) if renamed else expr, printer="presentation"))


def _eq(lhs: str, expr: Any) -> str:
    body = _mathml(expr)
    return (f'<div class="ce-eq"><math display="block"><mrow><mi>{html.escape(lhs)}</mi><mo>=</mo>'
            f"{body}</mrow></math></div>")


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


def _derivation_html(model_name: str) -> str:
    import sympy as sp

    d = _derivation(model_name)
    fr, cp = d.frame, d.coupling
    parts = [f"<div style='font-size:0.8em;overflow-x:auto'><b>Model {html.escape(model_name)}</b>: "
             "M(q) ddq + C(q, dq) dq + G(q) = B u"]
    parts.append(_eq("M", d.mech.M))
    parts.append(_eq("Y", fr.Y))
    parts.append(_eq("Yp", fr.Yp))  # the docs' names: Yp, ds/dt
    parts.append(_eq("w", fr.w))
    parts.append(_eq("s", fr.s))
    nb = len(cp.B5)
    for name in ("B1", "B2", "B3", "B4"):
        tensor = getattr(cp, name)
        for b in range(nb):
            flat = sp.Matrix([[tensor[i][j][b] for j in range(len(tensor[i]))] for i in range(len(tensor))])
            parts.append(_eq(f"{name}[·,·,{b + 1}]", flat))
    parts.append(_eq("B5", sp.Matrix(cp.B5)))
    # ds_b/dt = - w_a w_p B1 - w_a s_r B2 - s_r w_p B3 - s_r s_k B4 - B5, written with the symbols
    w = sp.Matrix(sp.symbols(f"w1:{len(fr.w) + 1}"))
    s = sp.Matrix(sp.symbols(f"s1:{len(fr.s) + 1}"))
    B = {n: sp.Symbol(n) for n in ("B1", "B2", "B3", "B4", "B5")}
    for b in range(nb):
        rhs = sp.Integer(0)
        for a in range(len(w)):
            for q in range(len(w)):
                if cp.B1[a][q][b] != 0:
                    rhs -= w[a] * w[q] * sp.Symbol(f"B1_{a + 1}{q + 1}")
        for r in range(len(s)):
            for q in range(len(w)):
                if cp.B3[r][q][b] != 0:
                    rhs -= s[r] * w[q] * (B["B3"] if nb == 1 and len(w) == 1 else sp.Symbol(f"B3_{r + 1}{q + 1}"))
        rhs -= B["B5"] if nb == 1 else sp.Symbol(f"B5_{b + 1}")
        parts.append(_eq("ds/dt" if nb == 1 else f"ds{b + 1}/dt", rhs))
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
