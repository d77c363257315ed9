"""The start of an HZD-consistent n-DOF solve projected onto the virtual constraints (explorer.optimize.ndof_start):
at and between the points its ``y``, ``dy`` and ``ddy`` vanish to rounding (the trajectory as it is, fitted only,
leaves them far from zero), and the BLAS thread count of a solve is set and restored."""

from __future__ import annotations

import numpy as np
import pytest

from explorer.optimize.collocation import ELEMENTS, MIDPOINTS, basis, element_points, times
from explorer.optimize.ndof_constraints import outputs
from explorer.optimize.ndof_driver import _alpha_fit
from explorer.optimize.ndof_models import model_spec
from explorer.optimize.ndof_nlp import NDOF_HZD_DEGREE
from explorer.optimize.ndof_start import _casadi_openblas, closed_loop_between, one_blas_thread, project_start

Array = np.ndarray


def _largest_output(model: str, X: Array, U: Array, A: Array, p: Array) -> tuple[float, float]:
    """The largest ``|y|, |dy|, |ddy|`` at the points (accelerations of ``U``) and ``|ddy|`` between them (the closed
    loop's accelerations there), with the phase of ``X``."""
    spec = model_spec(model)
    n, c = spec.n, np.asarray(spec.phase)
    th0, span = float(c @ X[:n, 0]), float(c @ X[:n, -1] - c @ X[:n, 0])
    at = 0.0
    for i in range(X.shape[1]):
        ddq = spec.numpy.forward_dynamics(X[:n, i], X[n:, i], U[:, i], p)
        tau = (float(c @ X[:n, i]) - th0) / span
        at = max(at, max(abs(float(v)) for o in outputs(spec, X[:n, i], X[n:, i], ddq, A, tau, span) for v in o))
    B = basis(MIDPOINTS)
    cols = closed_loop_between(spec, X, A, p, True)
    xms = [xm for k in range(ELEMENTS) for xm in (X[:, element_points(k)] @ B.T).T]
    between = max(abs(float(o[2])) for xm, col in zip(xms, cols)
                  for o in outputs(spec, xm[:n], xm[n:], col[spec.m:], A, (float(c @ xm[:n]) - th0) / span, span))
    return at, between


@pytest.mark.parametrize("model", ["five-link", "three-link"])
def test_projected_start_is_on_the_virtual_constraints(model: str) -> None:
    spec = model_spec(model)
    p = spec.numpy.DEFAULTS
    X, U = spec.guess(0.6, 0.3, times())
    A = _alpha_fit(model, X, NDOF_HZD_DEGREE)
    # fitted only: the guess is off its constraints (and its zero torques off the closed loop's)
    assert _largest_output(model, X, U, A, p)[0] > 1e-2
    Xp, Up = project_start(spec, X, A, p)
    at, between = _largest_output(model, Xp, Up, A, p)
    assert at < 1e-8 and between < 1e-8, (at, between)
    iu = spec.unactuated
    assert np.array_equal(Xp[[iu, spec.n + iu]], X[[iu, spec.n + iu]])  # the unactuated pair kept
    np.testing.assert_allclose(Xp[:spec.n, [0, -1]][list(spec.actuated)], A[:, [0, -1]], atol=1e-14)  # tau = 0, 1


def test_one_blas_thread_is_set_and_restored() -> None:
    lib = _casadi_openblas()
    assert lib is not None  # CasADi's own OpenBLAS is found
    lib.openblas_set_num_threads(2)
    with one_blas_thread():
        assert lib.openblas_get_num_threads() == 1
    assert lib.openblas_get_num_threads() == 2
    with one_blas_thread(False):
        assert lib.openblas_get_num_threads() == 2
