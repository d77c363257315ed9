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
and the expanded form always follows. :func:`compact_forms` hands these forms (as SymPy expressions)
to other printers, such as the explorer's MathML panel.
"""

from ._printing import MAX_OPS as MAX_OPS
from ._printing import TOO_LARGE as TOO_LARGE
from ._printing import Step as Step
from ._printing import Table as Table
from ._printing import compact_forms as compact_forms
from ._render import FORMATS as FORMATS
from ._render import render as render
from ._steps import equations as equations
from ._steps import steps as steps

__all__ = ["FORMATS", "MAX_OPS", "TOO_LARGE", "Step", "Table", "compact_forms", "equations", "render", "steps"]
