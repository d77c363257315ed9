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

The module is assembled here (the checks on the model, the named layouts, which function is written from
which expressions); the pieces are one concept each: :mod:`.walker_expressions` (the sines and cosines as
symbols, the polynomial arrangement, the scalar printer), :mod:`.walker_functions` (one kernel function from
its expressions, common subexpressions eliminated across its outputs) and :mod:`.walker_solves` (the unrolled
linear solves and the impact).

Every position in the arrays that cross the walker's kernel boundary is a named module-level integer
constant (numba folds them): parameters ``P_*``, controller settings ``CTL_*``, per-step records ``REC_*``,
dense-output nodes ``NODE_*``, the state with the field's by-products ``XQ_*`` and the rows of the
outputs ``OUT_*``.
"""

from __future__ import annotations

import sympy as sp

from ..derive import Derivation
from .common import header_lines, identifier
from .routines import routines
from .walker_expressions import ScalarPrinter
from .walker_functions import PLAIN_CSE_ABOVE, KernelWriter
from .walker_solves import impact_functions, mass_solve_function, small_solve_function

__all__ = ["walker_module", "walker_file_name", "WalkerCodegenError", "PLAIN_CSE_ABOVE"]


class WalkerCodegenError(ValueError):
    """The model is not one the walker back end handles (and what it would need)."""


def walker_file_name(d: Derivation) -> str:
    return f"{identifier(d.model.name)}_walker.py"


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
    w = KernelWriter(d)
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
        w.lines += ["", "", *mass_solve_function(n, model.actuated_indices, [Mx[i, j] == 0 for i, j in upper])]
        w.lines += ["", "", *small_solve_function(m)]
    tw = total_weight.xreplace({psym: sp.Symbol(f"p[{pname}]") for psym, pname in zip(w.params, w.pnames)})
    w.lines += ["", "", "def total_weight(p):", '    """The weight of the whole walker, M_tot g (N)."""',
                f"    return {ScalarPrinter({}).doprint(tw)}"]
    impact_functions(w, d, trig_args, trig_syms)
    return "\n".join(w.lines) + "\n"

