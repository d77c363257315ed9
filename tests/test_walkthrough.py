"""The classroom walkthrough: every model renders in every format, every equation is real LaTeX.

KaTeX (``npm install --no-save katex@0.16`` at the repository root, or ``KATEX_DIR`` pointing to an
installed ``katex`` package or to a directory holding ``node_modules/katex``) checks each equation in
display mode with ``throwOnError``; one ``node`` process per model reads all of them as JSON on stdin.
The two-link LaTeX document is compiled with ``pdflatex`` when it is on PATH.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import time
from pathlib import Path

import pytest
import sympy as sp
from conftest import ALL_MODELS, ROOT

from derivations import walkthrough

COMMON_IDS = ["coordinates", "kinematics", "energy", "lagrangian", "inertia-matrix", "coriolis-matrix",
              "gravity-vector", "input-matrix", "christoffel", "input-fields", "Y", "Yp", "w", "s", "ds-dt",
              "B1", "B2", "B3", "B4", "B5", "dw-dt"]
EXPECTED_IDS = {
    "two-link": [*COMMON_IDS, "impact", "reduction"],
    "acrobot": [*COMMON_IDS, "reduction"],
    "three-link": [*COMMON_IDS, "impact"],
    "five-link": [*COMMON_IDS, "impact"],
    "five-link-passive-knees": [*COMMON_IDS, "impact"],
}
RENDER_SECONDS = 20.0

# Reads a JSON list of LaTeX strings on stdin, prints a JSON list of {index, message} failures.
_KATEX_CHECK = r"""
const katex = require(process.env.WALKTHROUGH_KATEX);
let input = "";
process.stdin.setEncoding("utf8");
process.stdin.on("data", (chunk) => { input += chunk; });
process.stdin.on("end", () => {
  const failures = [];
  JSON.parse(input).forEach((eq, index) => {
    try {
      katex.renderToString(eq, {throwOnError: true, displayMode: true, strict: "error"});
    } catch (err) {
      failures.push({index: index, message: String(err.message || err)});
    }
  });
  process.stdout.write(JSON.stringify(failures));
});
"""


def _katex_dir() -> Path | None:
    candidates = []
    if os.environ.get("KATEX_DIR"):
        base = Path(os.environ["KATEX_DIR"])
        candidates += [base, base / "node_modules" / "katex"]
    candidates.append(ROOT / "node_modules" / "katex")
    for path in candidates:
        if (path / "package.json").is_file():
            return path.resolve()
    return None


@pytest.fixture(scope="module")
def katex() -> Path:
    if shutil.which("node") is None:
        pytest.skip("node is not on PATH: the KaTeX check needs Node.js")
    path = _katex_dir()
    if path is None:
        pytest.skip("KaTeX is not installed: run `npm install --no-save katex@0.16` at the repository "
                    "root, or set KATEX_DIR to an installed katex package")
    return path


@pytest.mark.parametrize("name", ALL_MODELS)
def test_renders_every_format(name, derivations_by_name):
    d = derivations_by_name(name)
    start = time.perf_counter()
    out = {fmt: walkthrough.render(d, fmt) for fmt in walkthrough.FORMATS}
    elapsed = time.perf_counter() - start
    assert elapsed < RENDER_SECONDS, f"{name}: rendering took {elapsed:.1f} s"

    doc = json.loads(out["json"])
    assert doc["model"] == name
    assert doc["title"] == d.model.title
    assert [s["id"] for s in doc["steps"]] == EXPECTED_IDS[name]
    for s in doc["steps"]:
        assert set(s) >= {"id", "title", "text", "equations"}
        assert s["title"] and s["text"].strip(), f"{name}/{s['id']}: empty title or text"
        assert s["equations"] and all(isinstance(e, str) and e.strip() for e in s["equations"])

    md = out["markdown"]
    assert md.count("\n## ") == len(doc["steps"])
    assert md.count("$$") == 2 * sum(len(s["equations"]) for s in doc["steps"])

    tex = out["latex"]
    assert tex.startswith(r"\documentclass") and tex.rstrip().endswith(r"\end{document}")
    assert r"\usepackage{amsmath}" in tex and r"\usepackage{amssymb}" in tex
    assert tex.count(r"\section{") == len(doc["steps"])
    # the prose is escaped: outside math there is no bare underscore, caret or ampersand
    prose = re.sub(r"\$[^$]*\$", "", re.sub(r"\\\[.*?\\\]", "", tex, flags=re.S))
    prose = re.sub(r"\\begin\{tabular\}.*?\\end\{tabular\}", "", prose, flags=re.S)
    bare = re.search(r".{0,40}(?<!\\)[_^&].{0,40}", prose)
    assert bare is None, f"{name}: unescaped text {bare.group(0)!r}"

    eqs = walkthrough.equations(d)
    assert all(e in eqs for s in doc["steps"] for e in s["equations"])


def test_unknown_format_names_the_valid_ones(derivations_by_name):
    with pytest.raises(ValueError, match="latex, markdown, json"):
        walkthrough.render(derivations_by_name("two-link"), "html")


def test_two_link_content(derivations_by_name):
    d = derivations_by_name("two-link")
    by_id = {s.id: s for s in walkthrough.steps(d)}
    for name in ("B1", "B2", "B4"):
        assert "vanishes identically" in by_id[name].text, by_id[name].text
        assert rf"B_{{{name[1]}}} \equiv 0" in by_id[name].equations
    assert "vanishes" not in by_id["B3"].text
    b3 = [e for e in by_id["B3"].equations if e.startswith(("(B_{3})^{11}_{1} =", "B_{3} ="))]
    assert len(b3) == 2, by_id["B3"].equations
    assert all(r"\sin{\left(q_{1} \right)}" in e for e in b3)
    assert any(r"\det M" in e and "M_{22}" in e for e in b3)  # the compact closed form
    # the expanded form is sympy.latex of the derived coefficient itself, nothing typed by hand
    names = {**d.model.latex_names(), **{p.symbol: p.name[0] + "_{" + p.name[1:] + "}"
                                         for p in d.model.parameters if p.name in ("Lc", "mH")}}
    assert "(B_{3})^{11}_{1} = " + sp.latex(d.coupling.B3[0][0][0], symbol_names=names) in b3

    red = by_id["reduction"]
    assert red.equations[0] == r"\dot s = -\, s\, w\, B_{3} - B_{5}"
    assert any(e.startswith("B_{3} = ") and r"\sin{\left(q_{1} \right)}" in e for e in red.equations)
    assert any(e.startswith("B_{5} = ") and "G_{2}" in e for e in red.equations)
    assert walkthrough.steps(d)[-1].id == "reduction"
    # the two-link model is small: nothing is replaced by a placeholder
    assert all(walkthrough.TOO_LARGE not in e for e in walkthrough.equations(d))
    # parameters are written with subscripts, coordinates with the model's own names
    coords = by_id["coordinates"]
    assert any("$L_{c}$" in row for t in coords.tables for row in t.rows)
    assert r"\dot{q_{2}}" in coords.equations[1]


def test_five_link_uses_placeholders_and_says_so(derivations_by_name):
    d = derivations_by_name("five-link")
    sts = walkthrough.steps(d)
    boxed = [e for e in walkthrough.equations(d) if r"\boxed{" in e]
    assert boxed, "the five-link expressions should be too large to print"
    assert all(walkthrough.TOO_LARGE in e for e in boxed)
    by_id = {s.id: s for s in sts}
    assert walkthrough.TOO_LARGE in by_id["christoffel"].text
    assert "B3" in by_id and by_id["B3"].equations


@pytest.mark.parametrize("name", ALL_MODELS)
def test_katex_accepts_every_equation(name, derivations_by_name, katex):
    eqs = walkthrough.equations(derivations_by_name(name))
    proc = subprocess.run(["node", "-e", _KATEX_CHECK], input=json.dumps(eqs), capture_output=True, text=True,
                          env={**os.environ, "WALKTHROUGH_KATEX": str(katex)}, timeout=300, check=False)
    assert proc.returncode == 0, f"node failed: {proc.stderr}"
    failures = json.loads(proc.stdout)
    report = "\n".join(f"  [{f['index']}] {f['message']}\n    {eqs[f['index']][:300]}" for f in failures[:10])
    assert not failures, f"{name}: KaTeX rejected {len(failures)} of {len(eqs)} equations:\n{report}"


@pytest.mark.parametrize("name", ["two-link", "five-link-passive-knees"])
def test_latex_document_compiles(name, derivations_by_name, tmp_path):
    if shutil.which("pdflatex") is None:
        pytest.skip("pdflatex is not on PATH (apt-get install texlive-latex-base texlive-latex-recommended)")
    (tmp_path / "walkthrough.tex").write_text(walkthrough.render(derivations_by_name(name), "latex"),
                                              encoding="utf-8")
    proc = subprocess.run(["pdflatex", "-interaction=nonstopmode", "-halt-on-error", "walkthrough.tex"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stdout[-3000:]
    assert (tmp_path / "walkthrough.pdf").stat().st_size > 10_000
