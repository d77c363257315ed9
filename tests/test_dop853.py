"""The DOP853 building blocks (explorer.dop853): order of the step and of the dense output on a problem
with a known solution, and the tableau's consistency."""

from __future__ import annotations

import numba
import numpy as np

from explorer import dop853 as dp


@numba.njit(cache=True)
def _f(x: np.ndarray, out: np.ndarray) -> None:  # x' = A x, a rotation: x(t) = (cos t, -sin t) from (1, 0)
    out[0] = x[1]
    out[1] = -x[0]


@numba.njit(cache=True)
def _integrate(h: float, n: int, th: float) -> tuple[float, float]:
    """``n`` fixed DOP853 steps of ``h`` from ``(1, 0)``: final state's first component and the dense
    output's first component at ``th`` of the last step."""
    x = np.array([1.0, 0.0])
    K = np.empty((dp.N_STAGES_DENSE, 2))
    xs = np.empty(2)
    xn = np.empty(2)
    F = np.empty((7, 2))
    _f(x, K[0])
    dense = 0.0
    for _ in range(n):
        for s in range(1, dp.N_STAGES):
            dp.stage_input(x, h, K, s, xs)
            _f(xs, K[s])
        dp.advance(x, h, K, xn)
        _f(xn, K[dp.N_STAGES])
        for s in range(dp.N_STAGES + 1, dp.N_STAGES_DENSE):
            dp.stage_input(x, h, K, s, xs)
            _f(xs, K[s])
        dp.dense_coefficients(x, xn, h, K, F)
        dp.dense_eval(x, F, th, xs)
        dense = xs[0]
        x[:] = xn
        K[0] = K[dp.N_STAGES]
    return x[0], dense


def test_tableau_is_consistent():
    assert abs(dp.B.sum() - 1.0) < 1e-14
    c = dp.A.sum(axis=1)  # row sums are the nodes; the FSAL row 12 sums to 1
    assert abs(c[dp.N_STAGES] - 1.0) < 1e-14
    assert abs(dp.E3.sum()) < 1e-14 and abs(dp.E5.sum()) < 1e-14  # error weights annihilate constants


def test_tableau_is_scipys():
    """The tableau read from its data file is Hairer's, bit for bit as scipy's (the step and error estimate of
    solve_ivp's DOP853; a changed or rounded digit changes a float)."""
    from scipy.integrate._ivp import dop853_coefficients as ref

    for name, ours, theirs in (("A", dp.A, ref.A[:dp.N_STAGES_DENSE, :dp.N_STAGES_DENSE]), ("B", dp.B, ref.B),
                               ("E5", dp.E5, ref.E5), ("E3", dp.E3, ref.E3), ("D", dp.D, ref.D)):
        assert ours.shape == theirs.shape and np.array_equal(ours, theirs), name


def test_step_is_eighth_order_and_dense_output_seventh():
    T = 6.0
    errs = []
    for n in (6, 12, 24):
        x_end, _ = _integrate(T / n, n, 0.5)
        errs.append(abs(x_end - np.cos(T)))
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(rates > 7.8), rates  # global error O(h^8)
    # one step: the dense output (order 7) has a local error O(h^8), the step itself O(h^9)
    derrs, serrs = [], []
    for h in (1.6, 0.8, 0.4):
        x_end, x_dense = _integrate(h, 1, 0.37)
        serrs.append(abs(x_end - np.cos(h)))
        derrs.append(abs(x_dense - np.cos(0.37 * h)))
    srates = np.log2(np.array(serrs[:-1]) / np.array(serrs[1:]))
    drates = np.log2(np.array(derrs[:-1]) / np.array(derrs[1:]))
    assert np.all(srates > 8.8), srates
    assert np.all(drates > 7.7), drates


def test_dense_component_derivative_matches_finite_differences():
    rng = np.random.default_rng(1)
    F = rng.normal(size=(7, 3))
    x = rng.normal(size=3)
    for th in (0.1, 0.5, 0.9):
        v, d = dp.dense_component(x, F, th, 1)
        out = np.empty(3)
        dp.dense_eval(x, F, th, out)
        assert abs(v - out[1]) < 1e-14
        e = 1e-6
        vp, _ = dp.dense_component(x, F, th + e, 1)
        vm, _ = dp.dense_component(x, F, th - e, 1)
        assert abs(d - (vp - vm) / (2 * e)) < 1e-8


def test_step_factor_limits():
    assert dp.step_factor(0.0, False) == dp.FAC_MAX
    assert dp.step_factor(0.0, True) == 1.0
    assert dp.step_factor(1e12, False) == dp.FAC_MIN
    assert abs(dp.step_factor(1.0, False) - dp.SAFETY) < 1e-15
