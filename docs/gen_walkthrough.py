"""Generate the walkthrough pages and notebooks from the SymPy derivation, so they cannot drift.

Every page is built from :func:`derivations.walkthrough.steps` of :func:`derivations.derive`, the
same objects the exported code is printed from: one Markdown page and one Jupyter notebook per
shipped model. The MkDocs hook (``docs/hooks.py``) calls :func:`page_markdown` and
:func:`notebook` at build time; ``python3 docs/gen_walkthrough.py --out DIR`` writes the same files
to a directory (``walkthrough/<model>.md`` and ``notebooks/<model>.ipynb``) for use without the site.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from derivations import MODELS, derive, get_model  # noqa: E402
from derivations.walkthrough import Step, steps  # noqa: E402

__all__ = ["MODEL_SLUGS", "page_markdown", "notebook", "notebook_json", "main"]

MODEL_SLUGS: dict[str, str] = {name: name.replace("-", "_") for name in MODELS}

# The SymPy object behind each step, as the notebook shows it (``d`` is the Derivation).
_CODE: dict[str, str] = {
    "coordinates": "[(c.symbol, c.description, 'actuated' if c.actuated else 'unactuated')\n"
                   " for c in d.model.coordinates]",
    "kinematics": "{b.name: b.com for b in d.model.bodies} | {pm.name: pm.position for pm in d.model.point_masses}",
    "energy": "show(d.mech.kinetic), show(d.mech.potential)",
    "lagrangian": "show(d.mech.lagrangian)",
    "inertia-matrix": "show(d.mech.M)",
    "coriolis-matrix": "show(d.mech.C)",
    "gravity-vector": "show(d.mech.G)",
    "input-matrix": "d.mech.B",
    "christoffel": "[show(g) for g in d.gamma2]  # Gamma^k_ij: one n x n matrix per k",
    "input-fields": "show(d.frame.Z)",
    "Y": "show(d.frame.Y)",
    "Yp": "show(d.frame.Yp)",
    "w": "show(d.frame.w)",
    "s": "show(d.frame.s)",
    "ds-dt": "# the coefficients of ds_b/dt, indexed B1[a][p][b], B2[a][r][b], B3[r][p][b], B4[r][k][b], B5[b]\n"
             "[size(e) for e in d.coupling.B5]  # sizes of the gravity terms, in expression-tree nodes",
    "B1": "nonzero(d.coupling.B1)",
    "B2": "nonzero(d.coupling.B2)",
    "B3": "nonzero(d.coupling.B3)",
    "B4": "nonzero(d.coupling.B4)",
    "B5": "[show(e) for e in d.coupling.B5]",
    "dw-dt": "[nonzero(t) for t in (d.coupling.A1, d.coupling.A2, d.coupling.A3, d.coupling.A4)]",
    "impact": "show(d.contact.E), d.contact.relabel",
    "reduction": "show(d.coupling.B3[0][0][0])",
}

_PREAMBLE = '''import numpy as np
import sympy as sp

from derivations import derive, get_model

sp.init_printing(use_latex="mathjax")  # LaTeX output, rendered by the notebook front end
d = derive(get_model({name!r}))  # the cached derivation: the same objects as the page and the exported code


def size(x, cap=1500):
    """The number of nodes of ``x``'s expression tree(s), counted only up to ``cap`` (huge ones stop early)."""
    n = 0
    for e in (x if isinstance(x, sp.MatrixBase) else [x]):
        for _ in sp.preorder_traversal(e):
            n += 1
            if n > cap:
                return n
    return n


def show(x, limit=1500):
    """``x`` itself when it is small enough to read, else a note (the page boxes large entries the same way)."""
    return x if size(x, limit) <= limit else f"{{type(x).__name__}} too large to print: see the exported code"


def nonzero(tensor):
    """The nonzero entries of a nested-list coefficient, keyed by their (0-based) indices."""
    out = {{}}
    for i, row in enumerate(tensor):
        for j, col in enumerate(row):
            for k, e in enumerate(col):
                if e != 0:
                    out[(i, j, k)] = show(e)
    return out'''

_CHECK = '''# A numerical check of the derivation: the exported NumPy code, evaluated at a random state,
# gives an M-orthonormal frame, and ds/dt from the B coefficients matches the derived rates.
from explorer import load_model

num = load_model({name!r})
rng = np.random.default_rng(0)
q, dq = rng.uniform(-0.3, 0.3, num.n), rng.uniform(-1.0, 1.0, num.n)
out = num.evaluate(q, dq)
M, Y, Yp = (np.array(out[k]) for k in ("M", "Y", "Yp"))
F = np.hstack([Y, Yp])
assert np.allclose(F.T @ M @ F, np.eye(num.n), atol=1e-9), "Y, Yp are not M-orthonormal"
w, s = np.array(out["w"]), np.array(out["s"])
assert np.allclose(F @ np.concatenate([w, s]), dq), "dq != Y w + Yp s"
B1, B2, B3, B4, B5 = (np.array(out[k]) for k in ("B1", "B2", "B3", "B4", "B5"))
ds = (-np.einsum("a,p,apb->b", w, w, B1) - np.einsum("a,r,arb->b", w, s, B2)
      - np.einsum("r,p,rpb->b", s, w, B3) - np.einsum("r,k,rkb->b", s, s, B4) - B5)
assert np.allclose(ds, out["ds_dt"], atol=1e-9)
print("M-orthonormal frame and ds/dt check out at q =", q.round(3), "dq =", dq.round(3))'''


def _md_cell(text: str) -> str:
    return text.replace("|", r"\|")


def _table(tb: Any) -> list[str]:
    lines = ["| " + " | ".join(_md_cell(h) for h in tb.header) + " |", "|" + "---|" * len(tb.header)]
    lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in tb.rows]
    return lines + [""]


def _step_markdown(number: int, st: Step, heading: str = "##") -> list[str]:
    lines = [f"{heading} {number}. {st.title} {{ #{st.id.lower()} }}" if heading == "##" else
             f"{heading} {number}. {st.title}", "", st.text, ""]
    for tb in st.tables:
        lines += _table(tb)
    for eq in st.equations:
        lines += ["$$", eq, "$$", ""]
    return lines


def _steps_of(name: str) -> tuple[Any, list[Step]]:
    d = derive(get_model(name))
    return d, steps(d)


def page_markdown(name: str) -> str:
    """The walkthrough page of model ``name`` (Markdown with ``$...$`` and ``$$...$$`` math)."""
    d, sts = _steps_of(name)
    slug = MODEL_SLUGS[name]
    lines = [f"# Walkthrough: {d.model.title}", "",
             f"Model `{name}`. This page is generated at build time from the SymPy derivation "
             "(`derivations.derive` and `derivations.walkthrough.steps`), the same objects the exported "
             "NumPy, C, CasADi and Octave code is printed from, so it cannot drift from the code.", "",
             f"- Re-run it: [the notebook of this page](../notebooks/{slug}.ipynb) (SymPy objects of every step "
             "and a numerical check); it is executed in CI.",
             f"- Print it: the site has a print stylesheet (navigation hidden, equations kept whole), or get "
             f"a LaTeX document with `coupling-explorer derive --model {name} --format latex --out {slug}.tex` "
             "and `pdflatex`.",
             "- Conventions (coordinates, signs, normalisation, impact): [Conventions](../conventions.md).", "",
             "Expressions too large to read are boxed with the name of their array entry; the exported code "
             "has them in full.", ""]
    for number, st in enumerate(sts, start=1):
        lines += _step_markdown(number, st)
    return "\n".join(lines)


def notebook(name: str) -> Any:
    """The notebook of model ``name`` (an ``nbformat`` v4 notebook, not executed)."""
    import nbformat.v4 as nbf

    d, sts = _steps_of(name)
    cells = [nbf.new_markdown_cell(f"# Walkthrough: {d.model.title}\n\nModel `{name}`, generated by "
                                   "coupling-explorer from the SymPy derivation. Each step shows its equations "
                                   "and the SymPy object they are printed from. Run it from the project's "
                                   "top directory (`pip install -e .` first)."),
             nbf.new_code_cell(_PREAMBLE.format(name=name))]
    for number, st in enumerate(sts, start=1):
        cells.append(nbf.new_markdown_cell("\n".join(_step_markdown(number, st, "###"))))
        if st.id in _CODE:
            cells.append(nbf.new_code_cell(_CODE[st.id]))
    cells.append(nbf.new_markdown_cell("### Check\n\nThe same quantities, evaluated numerically."))
    cells.append(nbf.new_code_cell(_CHECK.format(name=name)))
    nb = nbf.new_notebook(cells=cells)
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.metadata["language_info"] = {"name": "python"}
    return nb


def notebook_json(name: str) -> str:
    """:func:`notebook` as the text of an ``.ipynb`` file."""
    import nbformat

    return str(nbformat.writes(notebook(name)))


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="directory to write walkthrough/ and notebooks/ into")
    ap.add_argument("--model", action="append", help="only this model (repeatable; default: all)")
    args = ap.parse_args(argv)
    for name in args.model or list(MODELS):
        slug = MODEL_SLUGS[name]
        (args.out / "walkthrough").mkdir(parents=True, exist_ok=True)
        (args.out / "notebooks").mkdir(parents=True, exist_ok=True)
        (args.out / "walkthrough" / f"{slug}.md").write_text(page_markdown(name), encoding="utf-8")
        (args.out / "notebooks" / f"{slug}.ipynb").write_text(notebook_json(name), encoding="utf-8")
        print(f"wrote walkthrough/{slug}.md and notebooks/{slug}.ipynb")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
