"""The walker's straight-line linear algebra: the n-DOF walker's unrolled mass-matrix and decoupling-matrix
solves, and the impact (the extended-coordinates system eliminated in place, no allocation, no LAPACK call)."""

from __future__ import annotations

import sympy as sp

from ..derive import Derivation
from .walker_functions import KernelWriter

__all__ = ["mass_solve_function", "small_solve_function", "impact_functions"]


def mass_solve_function(n: int, act: tuple[int, ...], zero: list[bool]) -> list[str]:
    """``mass_solve_into(mr, A)``: ``M^-1 [r, B]`` by the Cholesky factorisation ``M = L L^T`` as straight-line code
    (``zero``: which entries of the upper triangle are identically zero, skipped), ``mr`` in ``single_support``'s
    order (the upper triangle, then ``r``), the results into the columns ``n .. n + m`` of ``A`` (column ``n``:
    ``M^-1 r``, column ``n + 1 + j``: ``M^-1 B e_j``, ``B e_j`` the unit vector of the ``j``-th actuated coordinate)."""
    upper = [(i, j) for i in range(n) for j in range(i, n)]
    mnz = {(i, j): not zero[k] for k, (i, j) in enumerate(upper)}
    mnz.update({(j, i): v for (i, j), v in list(mnz.items())})
    body = ["def mass_solve_into(mr, A):",
            f'    """M^-1 [r, B] (n = {n}, actuated {act}) by the Cholesky factorisation of M, unrolled: mr is '
            "single_support's\n    output (the upper triangle of M, then r), the results into A[:, "
            f'{n}:{n + 1 + len(act)}] (M^-1 r, then M^-1 B e_j)."""']
    body += [f"    M{i + 1}{j + 1} = mr[{k}]" for k, (i, j) in enumerate(upper) if mnz[(i, j)]]
    nzl: dict[tuple[int, int], bool] = {}
    for j in range(n):
        terms = [f" - L{j + 1}{k + 1}*L{j + 1}{k + 1}" for k in range(j) if nzl[(j, k)]]
        body.append(f"    L{j + 1}{j + 1} = np.sqrt(M{j + 1}{j + 1}{''.join(terms)})")
        body.append(f"    i{j + 1} = 1.0/L{j + 1}{j + 1}")
        for i in range(j + 1, n):
            terms = [f" - L{i + 1}{k + 1}*L{j + 1}{k + 1}" for k in range(j) if nzl[(i, k)] and nzl[(j, k)]]
            nzl[(i, j)] = mnz[(i, j)] or bool(terms)
            if nzl[(i, j)]:
                lead = f"M{min(i, j) + 1}{max(i, j) + 1}" if mnz[(i, j)] else "0.0"
                body.append(f"    L{i + 1}{j + 1} = ({lead}{''.join(terms)})*i{j + 1}")
    k0 = n * (n + 1) // 2
    rhs: list[tuple[str, list[str | None]]] = [("r", [f"mr[{k0 + i}]" for i in range(n)])]
    rhs += [(f"b{c + 1}", ["1.0" if i == a else None for i in range(n)]) for c, a in enumerate(act)]
    for col, (tag, b) in enumerate(rhs):
        y: list[str | None] = []
        for i in range(n):
            terms = [f" - L{i + 1}{k + 1}*{y[k]}" for k in range(i) if y[k] is not None and nzl[(i, k)]]
            if b[i] is None and not terms:
                y.append(None)
                continue
            body.append(f"    y{tag}{i + 1} = ({b[i] or '0.0'}{''.join(terms)})*i{i + 1}")
            y.append(f"y{tag}{i + 1}")
        for i in range(n - 1, -1, -1):
            terms = [f" - L{k + 1}{i + 1}*x{tag}{k + 1}" for k in range(i + 1, n) if nzl[(k, i)]]
            body.append(f"    x{tag}{i + 1} = ({y[i] or '0.0'}{''.join(terms)})*i{i + 1}")
        body += [f"    A[{i}, {n + col}] = x{tag}{i + 1}" for i in range(n)]
    return body


def small_solve_function(m: int) -> list[str]:
    """``small_solve_into(D)``: solve ``D[:, :m] x = D[:, m]`` (the decoupling matrix and ``v - Lf2h``), ``x`` into
    ``D[:, m]``, as straight-line Gaussian elimination with partial pivoting (each candidate row is compared with the
    current pivot row and swapped when larger, which leaves the largest at the pivot)."""
    body = ["def small_solve_into(D):",
            f'    """Solve D[:, :{m}] x = D[:, {m}] in place (x into D[:, {m}]): Gaussian elimination with partial '
            'pivoting,\n    unrolled."""']
    body += [f"    d{i}{j} = D[{i}, {j}]" for i in range(m) for j in range(m + 1)]
    for c in range(m):
        for r in range(c + 1, m):
            cols = range(c, m + 1)
            body.append(f"    if abs(d{r}{c}) > abs(d{c}{c}):")
            body.append(f"        {', '.join(f'd{c}{j}, d{r}{j}' for j in cols)} = "
                        f"{', '.join(f'd{r}{j}, d{c}{j}' for j in cols)}")
        body.append(f"    p{c} = 1.0/d{c}{c}")
        for r in range(c + 1, m):
            body.append(f"    f = d{r}{c}*p{c}")
            body += [f"    d{r}{j} -= f*d{c}{j}" for j in range(c + 1, m + 1)]
    for c in range(m - 1, -1, -1):
        terms = "".join(f" - d{c}{j}*x{j}" for j in range(c + 1, m))
        body.append(f"    x{c} = (d{c}{m}{terms})*p{c}")
    body += [f"    D[{i}, {m}] = x{i}" for i in range(m)]
    return body


def impact_functions(w: KernelWriter, d: Derivation, trig_args: list[str],
                     trig_syms: list[sp.Symbol]) -> None:
    """The impact function: the augmented system written into the workspace, eliminated in place."""
    model = d.model
    n = model.n
    ct = d.contact
    assert ct is not None
    ne = n + 2
    Me, E = sp.Matrix(ct.Me), sp.Matrix(ct.E)
    # W = [[Me, -E^T, Me[:, :n] dq], [E, 0, 0]]: only the blocks that depend on q are generated
    entries = [Me[i, j] for i in range(ne) for j in range(ne)] + [E[i, j] for i in range(2) for j in range(ne)]
    w.function("impact_matrices", [*trig_args, "p"],
               "The extended mass matrix Me (row by row) and the foot Jacobian E (row by row) of the impact.",
               entries, trig_syms, f"({ne * ne} entries of Me, {2 * ne} of E)")
    S = sp.Matrix(ct.relabel)
    fill = []
    for i in range(ne):
        for j in range(ne):
            fill.append(f"    W[{i}, {j}] = a[{i * ne + j}]")
    for i in range(2):
        for j in range(ne):
            fill.append(f"    W[{ne + i}, {j}] = a[{ne * ne + i * ne + j}]")
    relabel = []
    for i in range(n):
        qterm = " + ".join(f"{float(S[i, j])!r} * x[{j}]" for j in range(n) if S[i, j] != 0) or "0.0"
        vterm = " + ".join(f"{float(S[i, j])!r} * W[{j}, {ne + 2}]" for j in range(n) if S[i, j] != 0) or "0.0"
        relabel.append(f"    out[IMPACT_X_PLUS + {i}] = {qterm}")
        relabel.append(f"    out[IMPACT_X_PLUS + {n + i}] = {vterm}")
    body = [
        "", "",
        "def impact(a, x, W, out):",
        '    """Extended-coordinates impact and leg swap at the pre-impact state x into out (IMPACT_*), with a = '
        'impact_matrices(...)\n    at x; W is a workspace of shape IMPACT_WORKSPACE.',
        "",
        "    [[Me, -E^T], [E, 0]] [dqe+, F] = [Me dqe-, 0] by Gaussian elimination in place, without pivoting: "
        "the first\n    pivots are those of the positive definite Me, the last two those of the positive "
        "definite Schur complement\n    E Me^-1 E^T.\"\"\"",
        *fill,
        f"    for i in range({ne}):",
        f"        for j in range({ne}, {ne + 2}):",
        "            W[i, j] = -W[j, i]",
        "        acc = 0.0",
        f"        for j in range({n}):",
        f"            acc += W[i, j] * x[{n} + j]",
        f"        W[i, {ne + 2}] = acc",
        f"    for i in range({ne}, {ne + 2}):",
        f"        for j in range({ne}, {ne + 3}):",
        "            W[i, j] = 0.0",
        f"    for c in range({ne + 2}):",
        "        inv = 1.0 / W[c, c]",
        f"        for r in range(c + 1, {ne + 2}):",
        "            f = W[r, c] * inv",
        "            if f != 0.0:",
        f"                for j in range(c, {ne + 3}):",
        "                    W[r, j] -= f * W[c, j]",
        f"    for c in range({ne + 1}, -1, -1):",
        f"        acc = W[c, {ne + 2}]",
        f"        for j in range(c + 1, {ne + 2}):",
        f"            acc -= W[c, j] * W[j, {ne + 2}]",
        f"        W[c, {ne + 2}] = acc / W[c, c]",
        *relabel,
        "    for i in range(2):",
        f"        out[IMPACT_IMPULSE + i] = W[{ne} + i, {ne + 2}]",
        f"        out[IMPACT_FOOT_VELOCITY + i] = W[{n} + i, {ne + 2}]",
    ]
    w.lines += body
