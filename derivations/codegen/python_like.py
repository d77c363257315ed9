"""NumPy and CasADi back ends (Python modules)."""

from __future__ import annotations

import sympy as sp
from sympy.printing.numpy import NumPyPrinter
from sympy.printing.pycode import PythonCodePrinter

from ..derive import Derivation
from .common import Block, cse_block, header_lines, names_for, unravel, used_arguments
from .routines import ARG_DOCS, Routine, routines

__all__ = ["numpy_module", "casadi_module"]


class _Renamed:
    """Mixin: print argument symbols with their code identifiers."""

    rename: dict[sp.Symbol, str] = {}

    def _print_Symbol(self, expr: sp.Symbol) -> str:
        return self.rename.get(expr, expr.name)


class _NumPy(_Renamed, NumPyPrinter):
    pass


class _CasADi(_Renamed, PythonCodePrinter):
    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        if expr.exp == sp.Rational(1, 2):
            return f"ca.sqrt({self._print(expr.base)})"
        if expr.exp == -sp.Rational(1, 2):
            return f"(1/ca.sqrt({self._print(expr.base)}))"
        return super()._print_Pow(expr, rational=rational)

    def _print_Function(self, expr: sp.Function) -> str:  # sin, cos, tan
        return f"ca.{type(expr).__name__}({', '.join(self._print(a) for a in expr.args)})"

    _print_sin = _print_cos = _print_tan = _print_Function


def _meta(d: Derivation) -> list[str]:
    model = d.model
    lines = [
        f"MODEL = {model.name!r}",
        f"COORDINATES = {tuple(c.symbol.name for c in model.coordinates)!r}",
        f"ACTUATED = {tuple(c.actuated for c in model.coordinates)!r}",
        f"INPUTS = {model.input_names!r}",
        f"PARAMETERS = {tuple(p.name for p in model.parameters)!r}",
        f"DEFAULTS = {tuple(p.default for p in model.parameters)!r}",
        f"UNITS = {tuple(p.unit for p in model.parameters)!r}",
        f"DESCRIPTIONS = {tuple(p.description for p in model.parameters)!r}",
        "RANGES = (" + "".join(f"({_num(p.low)}, {_num(p.high)}, {p.low_inclusive}, {p.high_inclusive}), "
                               for p in model.parameters) + ")",
        f"RELATIONS = {model.relations!r}",
        f"N = {model.n}",
        f"M_INPUTS = {model.m}",
        f"POINTS = {tuple(name for name, _ in model.points)!r}",
    ]
    if d.contact is not None:
        lines.append(f"RELABEL = {tuple(tuple(int(x) for x in row) for row in d.contact.relabel.tolist())!r}")
    return lines


def _num(x: float) -> str:
    return repr(x) if x == x and abs(x) != float("inf") else f'float("{x}")'


def _docstring(r: Routine) -> list[str]:
    lines = ['    """' + r.doc, "", "    Arguments:"]
    lines += [f"        {a}: {ARG_DOCS[a]}" for a in r.args]
    lines += ["", "    Returns:" if len(r.outputs) == 1 else "    Returns, in this order:"]
    lines += [f"        {o.name}: {o.doc}, shape {o.shape}" for o in r.outputs]
    return lines + ['    """']


def _body(d: Derivation, r: Routine, printer: PythonCodePrinter, casadi: bool, flat: bool = False,
          block: Block | None = None) -> list[str]:
    block = cse_block(r) if block is None else block
    if flat:
        lines = [f"def {r.name}_flat({', '.join(r.args)}):",
                 f'    """{r.name} with every output flattened (row-major) into one tuple of floats: no arrays are '
                 'allocated, for compiled (numba) kernels."""']
    else:
        lines = [f"def {r.name}({', '.join(r.args)}):"] + _docstring(r)
    rename = names_for(d)
    for arg, i, s in used_arguments(d, r, block):
        lines.append(f"    {rename[s]} = {arg}[{i}]")
    for sym, e in block.temps:
        lines.append(f"    {sym.name} = {printer.doprint(e)}")
    if flat:
        items = [printer.doprint(e) for exprs in block.outputs for e in exprs]
        lines.append(f"    return ({', '.join(items)},)")
        return lines
    results = []
    for out, exprs in zip(r.outputs, block.outputs):
        name = out.name
        results.append(name)
        if casadi:
            lines.append(f"    {name} = {_casadi_array(out.shape, [printer.doprint(e) for e in exprs])}")
        else:
            lines.append(f"    {name} = numpy.zeros({out.shape})")
            for pos, e in enumerate(exprs):
                if e != 0:
                    idx = ", ".join(str(x) for x in unravel(pos, out.shape))
                    lines.append(f"    {name}[{idx}] = {printer.doprint(e)}")
    lines.append(f"    return {', '.join(results)}")
    return lines


def _casadi_array(shape: tuple[int, ...], items: list[str]) -> str:
    if len(shape) == 1:
        return "ca.vertcat(" + ", ".join(items) + ")"
    if len(shape) == 2:
        rows, cols = shape
        return "ca.vertcat(" + ", ".join(
            "ca.horzcat(" + ", ".join(items[i * cols:(i + 1) * cols]) + ")" for i in range(rows)) + ")"
    step = len(items) // shape[0]
    return "[" + ", ".join(_casadi_array(shape[1:], items[i * step:(i + 1) * step])
                           for i in range(shape[0])) + "]"


_NUMPY_TAIL = '''

def forward_dynamics(q, dq, u, p):
    """Accelerations ddq = M^-1 (B u - C dq - G), shape (n,)."""
    q, dq, u = numpy.asarray(q, float), numpy.asarray(dq, float), numpy.asarray(u, float)
    rhs = input_matrix(q, p) @ u - coriolis_matrix(q, dq, p) @ dq - gravity_vector(q, p)
    return numpy.linalg.solve(mass_matrix(q, p), rhs)
'''

_NUMPY_IMPACT = '''

def impact_map(q, dq, p):
    """Impact by extended coordinates, then the leg swap.

    Solves [[Me, -E^T], [E, 0]] [dqe'; Lambda] = [Me [dq, 0, 0]; 0] and returns
    (q_plus, dq_plus, impulse, old_stance_foot_velocity): the relabelled state, the ground impulse
    on the new stance foot (valid when impulse[1] > 0) and the old stance foot's velocity just
    after the impact (valid when its vertical component is >= 0).
    """
    q, dq = numpy.asarray(q, float), numpy.asarray(dq, float)
    n = len(q)
    Me = extended_mass_matrix(q, p)
    E = foot_jacobian(q, p)
    A = numpy.zeros((n + 4, n + 4))
    A[:n + 2, :n + 2] = Me
    A[:n + 2, n + 2:] = -E.T
    A[n + 2:, :n + 2] = E
    rhs = numpy.zeros(n + 4)
    rhs[:n + 2] = Me[:, :n] @ dq
    sol = numpy.linalg.solve(A, rhs)
    S = numpy.array(RELABEL, dtype=float)
    return S @ q, S @ sol[:n], sol[n + 2:], sol[n:n + 2]
'''

_CASADI_TAIL = '''

def forward_dynamics(q, dq, u, p):
    """Accelerations ddq = M^-1 (B u - C dq - G) (a CasADi expression, shape (n, 1))."""
    rhs = ca.mtimes(input_matrix(q, p), u) - ca.mtimes(coriolis_matrix(q, dq, p), dq) - gravity_vector(q, p)
    return ca.solve(mass_matrix(q, p), rhs)
'''

_CASADI_IMPACT = '''

def impact_map(q, dq, p):
    """Impact by extended coordinates, then the leg swap (see the NumPy export for the contract).

    Returns (q_plus, dq_plus, impulse, old_stance_foot_velocity) as CasADi expressions.
    """
    n = N
    Me = extended_mass_matrix(q, p)
    E = foot_jacobian(q, p)
    A = ca.vertcat(ca.horzcat(Me, -E.T), ca.horzcat(E, ca.DM.zeros(2, 2)))
    rhs = ca.vertcat(ca.mtimes(Me[:, :n], dq), ca.DM.zeros(2, 1))
    sol = ca.solve(A, rhs)
    S = ca.DM(RELABEL)
    return ca.mtimes(S, q), ca.mtimes(S, sol[:n]), sol[n + 2:], sol[n:n + 2]


def functions():
    """Every routine as a named ``casadi.Function`` on SX symbols."""
    q = ca.SX.sym("q", N)
    dq = ca.SX.sym("dq", N)
    u = ca.SX.sym("u", M_INPUTS)
    p = ca.SX.sym("p", len(PARAMETERS))
    ddq = ca.SX.sym("ddq", N)
    args = {"q": q, "dq": dq, "u": u, "p": p, "ddq": ddq}
    out = {}
    for name, (fn, arg_names, out_names) in SIGNATURES.items():
        res = fn(*[args[a] for a in arg_names])
        res = res if isinstance(res, tuple) else (res,)
        flat = [ca.vertcat(*r) if isinstance(r, list) else r for r in res]
        out[name] = ca.Function(name, [args[a] for a in arg_names], flat, list(arg_names), list(out_names))
    return out
'''

_CASADI_FUNCTIONS_NO_IMPACT = _CASADI_IMPACT[_CASADI_IMPACT.index("\n\ndef functions"):]


def _flat_offsets(rs: list[Routine]) -> list[str]:
    """``ROUTINE_FLAT_OUTPUT = k``: where each output starts in its routine's ``*_flat`` tuple (then row-major)."""
    lines = ["# where each output starts in the tuple of its routine's *_flat twin (the output row-major from there)"]
    for r in rs:
        k = 0
        for out in r.outputs:
            lines.append(f"{r.name.upper()}_FLAT_{out.name.upper()} = {k}  # {out.name}, shape {out.shape}")
            k += out.size
    return lines


def numpy_module(d: Derivation) -> str:
    """A self-contained NumPy module of every routine."""
    printer = _NumPy({"fully_qualified_modules": True})
    printer.rename = names_for(d)
    lines = ['"""' + "\n".join(header_lines(d)) + "\n\nArrays are NumPy arrays; every routine takes "
             'the parameter vector p explicitly.\n"""', "", "import numpy", "", *_meta(d)]
    rs = routines(d)
    blocks = [cse_block(r) for r in rs]
    for r, block in zip(rs, blocks):
        lines += ["", ""] + _body(d, r, printer, casadi=False, block=block)
    if d.model.n <= 3:  # tuple-returning twins for compiled kernels (small models only)
        lines += ["", ""] + _flat_offsets(rs)
        for r, block in zip(rs, blocks):
            lines += ["", ""] + _body(d, r, printer, casadi=False, flat=True, block=block)
    text = "\n".join(lines) + "\n" + _NUMPY_TAIL
    if d.contact is not None:
        text += _NUMPY_IMPACT
    return text


def casadi_module(d: Derivation) -> str:
    """A self-contained CasADi module (expressions on SX or MX, and named Functions)."""
    printer = _CasADi()
    printer.rename = names_for(d)
    lines = ['"""' + "\n".join(header_lines(d)) + "\n\nEvery routine accepts CasADi SX/MX vectors (or "
             "lists of numbers) and returns CasADi\nexpressions; three-index arrays are lists of "
             'matrices over the first index. ``functions()``\nbuilds named ``casadi.Function`` objects.\n"""',
             "", "import casadi as ca", "", *_meta(d)]
    rs = routines(d)
    for r in rs:
        lines += ["", ""] + _body(d, r, printer, casadi=True)
    sig = {r.name: (r.args, tuple(o.name for o in r.outputs)) for r in rs}
    sig["forward_dynamics"] = (("q", "dq", "u", "p"), ("ddq",))
    if d.contact is not None:
        sig["impact_map"] = (("q", "dq", "p"), ("q_plus", "dq_plus", "impulse", "foot_velocity"))
    text = "\n".join(lines) + "\n" + _CASADI_TAIL
    text += _CASADI_IMPACT if d.contact is not None else _CASADI_FUNCTIONS_NO_IMPACT
    text += "\n\nSIGNATURES = {\n" + "".join(
        f"    {name!r}: ({name}, {a!r}, {o!r}),\n" for name, (a, o) in sig.items()) + "}\n"
    return text
