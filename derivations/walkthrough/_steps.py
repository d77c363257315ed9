"""The steps of the walkthrough: one builder per part of the derivation, :func:`steps` (memoised)
and :func:`equations`."""

from __future__ import annotations

import re
import weakref
from collections.abc import Callable, Sequence

import sympy as sp

from ..derive import Derivation
from ._printing import (
    _LINE,
    Step,
    Table,
    _Compact,
    _compact,
    _count,
    _Entry,
    _idx,
    _listing,
    _matrix,
    _Printer,
    _ranges,
    _size_note,
    _tensor,
    _text,
    _unit,
    _vec,
    _zeros_note,
)

_MATH = re.compile(r"\$([^$]+)\$")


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
