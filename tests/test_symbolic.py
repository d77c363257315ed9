"""Symbolic results of the derivation, checked with SymPy (closed forms and identities)."""

from __future__ import annotations

import sympy as sp

from derivations.derive import derive_uncached
from derivations.models import get_model
from derivations.simplify import tidy


def _flat(x):
    if isinstance(x, list):
        return [e for y in x for e in _flat(y)]
    return [x]


def test_two_link_mass_matrix_closed_form(derivations_by_name):
    d = derivations_by_name("two-link")
    q1 = d.model.q[0]
    L, Lc, m, mH, I = (sp.Symbol(n, real=True) for n in ("L", "Lc", "m", "mH", "I"))
    # Hand derivation: stance leg (L - Lc) from the foot, swing leg Lc from the hip, hip mass at L.
    M11 = I + m * Lc**2
    M12 = m * L * Lc * sp.cos(q1) - m * Lc**2 - I
    M22 = 2 * I + m * (L - Lc) ** 2 + mH * L**2 + m * (L**2 + Lc**2 - 2 * L * Lc * sp.cos(q1))
    expected = sp.Matrix([[M11, M12], [M12, M22]])
    assert (d.mech.M - expected).applyfunc(sp.expand) == sp.zeros(2, 2)


def test_two_link_only_B3_and_B5_survive(derivations_by_name):
    cp = derivations_by_name("two-link").coupling
    assert all(sp.simplify(e) == 0 for e in _flat(cp.B1) + _flat(cp.B2) + _flat(cp.B4))
    assert sp.simplify(cp.B3[0][0][0]) != 0
    assert sp.simplify(cp.B5[0]) != 0


def test_two_link_yp_is_e2_over_sqrt_M22(derivations_by_name):
    d = derivations_by_name("two-link")
    M22 = d.mech.M[1, 1]
    assert sp.simplify(d.frame.Yp - sp.Matrix([0, 1 / sp.sqrt(M22)])) == sp.zeros(2, 1)


def test_two_link_B3_closed_form(derivations_by_name):
    """B3 = <nabla_Yp Y, Yp>_M = L Lc m sin(q1) / sqrt(M22 det M), derived by hand from
    Y = adj(M) F / sqrt(det M * M22) and Yp = e2 / sqrt(M22)."""
    d = derivations_by_name("two-link")
    M = d.mech.M
    L, Lc, m = (sp.Symbol(n, real=True) for n in ("L", "Lc", "m"))
    q1 = d.model.q[0]
    expected = L * Lc * m * sp.sin(q1) / sp.sqrt(M[1, 1] * tidy(M.det()))
    diff = d.coupling.B3[0][0][0] - expected
    subs = {s: v for s, v in zip(sp.symbols("L Lc m mH I g gamma", real=True), [1.1, 0.45, 2.5, 9, 0.03, 9.8, 0])}
    for q1v in (-0.7, 0.2, 1.1):
        assert abs(float(diff.subs(subs).subs(q1, q1v))) < 1e-13


def test_skew_symmetry_symbolic_two_link(derivations_by_name):
    d = derivations_by_name("two-link")
    q, dq = d.model.q, d.model.dq
    Mdot = sum((d.mech.M.diff(qi) * dqi for qi, dqi in zip(q, dq)), sp.zeros(2, 2))
    N = Mdot - 2 * d.mech.C
    assert (N + N.T).applyfunc(sp.expand) == sp.zeros(2, 2)


def test_christoffel_symmetric_in_lower_indices(derivations_by_name):
    d = derivations_by_name("three-link")
    for g in d.mech.gamma1:
        assert (g - g.T).applyfunc(sp.expand) == sp.zeros(3, 3)


def test_cache_roundtrip_equals_fresh_derivation(tmp_path, monkeypatch):
    monkeypatch.setenv("COUPLING_EXPLORER_CACHE", str(tmp_path))
    from derivations.derive import derive

    model = get_model("acrobot")
    fresh = derive_uncached(model)
    derive(model)  # stores
    loaded = derive(model)  # loads
    assert loaded.mech.M == fresh.mech.M
    assert loaded.frame.Y == fresh.frame.Y
    assert _flat(loaded.coupling.B3) == _flat(fresh.coupling.B3)
    assert loaded.gamma2 == fresh.gamma2


def test_corrupt_cache_entry_is_recomputed(tmp_path, monkeypatch):
    monkeypatch.setenv("COUPLING_EXPLORER_CACHE", str(tmp_path))
    from derivations.derive import derive

    model = get_model("acrobot")
    derive(model)
    (entry,) = list(tmp_path.glob("acrobot-*-derivation.json"))
    entry.write_text('{"fingerprint": "' + model.fingerprint() + '", "version": "1", "nodes": [["eval", 1]]}')
    again = derive(model)
    assert again.mech.M == derive_uncached(model).mech.M


def test_serializer_refuses_unknown_nodes():
    import pytest

    from derivations.serialize import ExpressionTable, FormatError

    with pytest.raises(FormatError, match="unknown kind"):
        ExpressionTable.load([["S", "x", True], ["__import__", 0]])
    with pytest.raises(FormatError, match="before it"):
        ExpressionTable.load([["Add", 1, 2]])
    t = ExpressionTable()
    with pytest.raises(FormatError, match="cannot store"):
        t.add(sp.exp(sp.Symbol("x")))


def test_a_derivation_is_keyed_on_the_derivation_code_and_generated_code_on_the_printers_too(tmp_path,
                                                                                              monkeypatch):
    """Editing a code printer (``derivations/codegen``) must not throw the cached derivations away (minutes of
    SymPy for the five-link models), but must invalidate the generated code: the derivation's entry is keyed
    on the hash of every derivation module except the printers, an export's on all of them."""
    import hashlib
    from pathlib import Path

    from derivations import cache
    from derivations.codegen import export_files
    from derivations.derive import derive

    monkeypatch.setenv("COUPLING_EXPLORER_CACHE", str(tmp_path))
    root = Path(cache.__file__).resolve().parent

    def independent(with_printers: bool) -> str:
        h = hashlib.sha256()
        for path in sorted(root.rglob("*.py")):
            rel = path.relative_to(root).as_posix()
            if rel.startswith("walkthrough/") or rel == "regenerate.py":
                continue
            if rel.startswith("codegen/") and not with_printers:
                continue
            h.update(rel.encode())
            h.update(path.read_bytes())
        return h.hexdigest()[:12]

    assert cache.code_hash(back_ends=False) == independent(False)
    assert cache.code_hash() == independent(True) != independent(False)
    model = get_model("acrobot")
    export_files(derive(model), "numpy")
    (entry,) = tmp_path.glob("acrobot-*-derivation.json")
    (export,) = tmp_path.glob("acrobot-*-export-numpy.json")
    assert f"-{independent(False)}-" in entry.name and f"-{independent(True)}-" in export.name
