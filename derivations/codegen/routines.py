"""What is exported: the list of routines (name, arguments, outputs, docs) of a derivation.

Every routine takes some of ``q, dq, ddq, u, p`` (state vectors and the parameter vector, in the
model's order) and returns arrays of fixed shapes. The language back ends only print these; two
composite routines (``forward_dynamics`` and ``impact_map``) need a linear solve and are written by
each back end around the generated ``mass_matrix`` / ``extended_mass_matrix`` routines.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from math import prod

import sympy as sp

from ..derive import Derivation

__all__ = ["Output", "Routine", "routines", "argument_symbols", "code_names"]

ARG_DOCS = {
    "q": "configuration, shape (n,)",
    "dq": "velocity, shape (n,)",
    "ddq": "acceleration, shape (n,)",
    "u": "inputs, shape (m,)",
    "p": "parameters, shape (len(PARAMETERS),), in the order of PARAMETERS",
}


@dataclass(frozen=True)
class Output:
    """One output array: flattened row-major expressions and the shape."""

    name: str
    shape: tuple[int, ...]
    exprs: tuple[sp.Expr, ...]
    doc: str

    @property
    def size(self) -> int:
        return prod(self.shape)


@dataclass(frozen=True)
class Routine:
    name: str
    doc: str
    args: tuple[str, ...]
    outputs: tuple[Output, ...]


def _flat(x: object) -> list[sp.Expr]:
    if isinstance(x, sp.MatrixBase):
        return [sp.sympify(e) for e in x]
    if isinstance(x, (list, tuple)):
        return [e for y in x for e in _flat(y)]
    return [sp.sympify(x)]


def _out(name: str, shape: Sequence[int], value: object, doc: str) -> Output:
    exprs = tuple(_flat(value))
    if len(exprs) != prod(shape):
        raise AssertionError(f"{name}: {len(exprs)} entries for shape {tuple(shape)}")
    return Output(name, tuple(shape), exprs, doc)


def argument_symbols(d: Derivation) -> dict[str, list[sp.Symbol]]:
    model = d.model
    args = {"q": list(model.q), "dq": list(model.dq), "u": list(model.u),
            "p": list(model.parameter_symbols)}
    if d.contact is not None:
        args["ddq"] = list(d.contact.ddq)
    return args


RESERVED = {"q", "dq", "ddq", "u", "p", "out", "numpy", "np", "ca", "math", "double", "int", "const",
            "function", "end", "if", "for", "return", "void", "pi", "e", "i", "j", "lambda"}


def code_names(d: Derivation) -> dict[sp.Symbol, str]:
    """A valid, clash-free identifier for each argument symbol, in every target language."""
    names: dict[sp.Symbol, str] = {}
    for syms in argument_symbols(d).values():
        for s in syms:
            base = "".join(ch if ch.isalnum() else "_" for ch in s.name)
            if base in RESERVED or base[0].isdigit() or base.startswith("cse"):
                base = base + "_"
            names[s] = base
    if len(set(names.values())) != len(names):
        raise ValueError("two symbols of the model map to the same identifier")
    return names


def routines(d: Derivation) -> list[Routine]:
    """The routines exported for a derivation (the same list for every language)."""
    model, mech, fr, cp = d.model, d.mech, d.frame, d.coupling
    n, m = model.n, model.m
    k = n - m
    w, s = fr.w, fr.s
    coupling = []
    ds_dt = []
    for b in range(k):
        c = sum((w[a] * w[pp] * cp.B1[a][pp][b] for a in range(m) for pp in range(m)), sp.Integer(0))
        c += sum((w[a] * s[r] * cp.B2[a][r][b] for a in range(m) for r in range(k)), sp.Integer(0))
        c += sum((s[r] * w[pp] * cp.B3[r][pp][b] for r in range(k) for pp in range(m)), sp.Integer(0))
        b4 = sum((s[r] * s[kk] * cp.B4[r][kk][b] for r in range(k) for kk in range(k)), sp.Integer(0))
        coupling.append(c)
        ds_dt.append(-c - b4 - cp.B5[b])
    dw_dt = []
    for a in range(m):
        e = -sum((s[b] * s[c] * cp.A1[b][c][a] for b in range(k) for c in range(k)), sp.Integer(0))
        e -= sum((s[b] * w[r] * cp.A2[b][r][a] for b in range(k) for r in range(m)), sp.Integer(0))
        e -= sum((w[r] * s[b] * cp.A3[r][b][a] for r in range(m) for b in range(k)), sp.Integer(0))
        e -= sum((w[r] * w[kk] * cp.A4[r][kk][a] for r in range(m) for kk in range(m)), sp.Integer(0))
        dw_dt.append(e - cp.A5[a] + cp.input_term[a])
    out = [
        Routine("mass_matrix", "Inertia matrix M(q).", ("q", "p"),
                (_out("M", (n, n), mech.M, "M(q)"),)),
        Routine("energy", "Kinetic energy T = 1/2 dq^T M dq and potential energy V (gravity).",
                ("q", "dq", "p"), (_out("T", (1,), [mech.kinetic], "T"), _out("V", (1,), [mech.potential], "V"))),
        Routine("coriolis_matrix", "Coriolis matrix C(q, dq) built from Christoffel symbols "
                "(dM/dt - 2C is skew-symmetric).", ("q", "dq", "p"),
                (_out("C", (n, n), mech.C, "C(q, dq)"),)),
        Routine("gravity_vector", "Gravity vector G(q) = dV/dq.", ("q", "p"),
                (_out("G", (n,), mech.G, "G(q)"),)),
        Routine("input_matrix", "Input matrix B (columns: generalised force of each input).",
                ("q", "p"), (_out("B", (n, m), mech.B, "B"),)),
        Routine("single_support", "M, C, G and B in one call, sharing their subexpressions (for "
                "integrators: M(q) ddq + C(q, dq) dq + G(q) = B u).", ("q", "dq", "p"),
                (_out("M", (n, n), mech.M, "M(q)"), _out("C", (n, n), mech.C, "C(q, dq)"),
                 _out("G", (n,), mech.G, "G(q)"), _out("B", (n, m), mech.B, "B"))),
        Routine("christoffel", "Christoffel symbols of the second kind, Gamma[k, i, j] = Gamma^k_ij.",
                ("q", "p"), (_out("Gamma", (n, n, n), d.gamma2, "Gamma^k_ij"),)),
        Routine("frame", "M-orthonormal frame: Y[:, a] spans the input directions M^-1 F, "
                "Yp[:, b] their M-orthogonal complement.", ("q", "p"),
                (_out("Y", (n, m), fr.Y, "Y, columns Y_a"), _out("Yp", (n, k), fr.Yp, "Yp, columns Yp_b"))),
        Routine("velocities", "Controlled and uncontrolled velocities w_a = <dq, Y_a>_M, "
                "s_b = <dq, Yp_b>_M.", ("q", "dq", "p"),
                (_out("w", (m,), w, "w"), _out("s", (k,), s, "s"))),
        Routine("coupling_coefficients", "Coupling coefficients: B1[a,p,b], B2[a,r,b], B3[r,p,b], "
                "B4[r,k,b], B5[b] (ds_b/dt = -w_a w_p B1 - w_a s_r B2 - s_r w_p B3 - s_r s_k B4 - B5).",
                ("q", "p"),
                (_out("B1", (m, m, k), cp.B1, "B1"), _out("B2", (m, k, k), cp.B2, "B2"),
                 _out("B3", (k, m, k), cp.B3, "B3"), _out("B4", (k, k, k), cp.B4, "B4"),
                 _out("B5", (k,), cp.B5, "B5"))),
        Routine("rate_coefficients", "Coefficients of dw/dt: A1[b,c,a], A2[b,r,a], A3[r,b,a], "
                "A4[r,k,a], A5[a] (dw_a/dt = -s_b s_c A1 - s_b w_r A2 - w_r s_b A3 - w_r w_k A4 - A5 "
                "+ u . F^T Y_a).", ("q", "p"),
                (_out("A1", (k, k, m), cp.A1, "A1"), _out("A2", (k, m, m), cp.A2, "A2"),
                 _out("A3", (m, k, m), cp.A3, "A3"), _out("A4", (m, m, m), cp.A4, "A4"),
                 _out("A5", (m,), cp.A5, "A5"))),
        Routine("rates", "The coupling (sum of the three coupling terms of ds/dt, one per "
                "uncontrolled direction), ds/dt and dw/dt.", ("q", "dq", "u", "p"),
                (_out("coupling", (k,), coupling, "w_a w_p B1 + w_a s_r B2 + s_r w_p B3"),
                 _out("ds_dt", (k,), ds_dt, "ds/dt"), _out("dw_dt", (m,), dw_dt, "dw/dt"))),
    ]
    if model.points:
        out.append(Routine("points", "Positions of the model's landmarks, rows in the order of "
                           "POINTS (stance foot at the origin).", ("q", "p"),
                           (_out("P", (len(model.points), 2), [list(pos) for _, pos in model.points],
                                 "positions"),)))
    ct = d.contact
    if ct is not None:
        out += [
            Routine("extended_mass_matrix", "Inertia matrix in extended coordinates qe = [q, xs, ys] "
                    "(stance-foot position added).", ("q", "p"),
                    (_out("Me", (n + 2, n + 2), ct.Me, "Me(q)"),)),
            Routine("foot_jacobian", "Jacobian E = d(swing foot)/d(qe), shape (2, n + 2).", ("q", "p"),
                    (_out("E", (2, n + 2), ct.E, "E(q)"),)),
            Routine("swing_foot", "Swing-foot position, velocity, and height above the ground line "
                    "through the stance foot.", ("q", "dq", "p"),
                    (_out("position", (2,), ct.swing_foot, "position"),
                     _out("velocity", (2,), ct.swing_foot_velocity, "velocity"),
                     _out("height", (1,), [ct.swing_height], "height above the ground"))),
            Routine("ground_reaction", "Ground reaction force on the stance foot in single support, "
                    "F = sum_i m_i a_i + M_tot g e_y = [Ft, Fn] on flat ground.", ("q", "dq", "ddq", "p"),
                    (_out("F", (2,), ct.grf, "[Fx, Fy]"),)),
        ]
    return out
