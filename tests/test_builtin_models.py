"""The built-in gaits of the n-DOF models: every shipped file loads, is HZD-consistent and solved under
the spec preset, passes the NumPy re-check at the nodes and between them (the five-link's within the NLP's bound there), and re-solving the three-link SCOT gait with the shipped command's settings gives the
shipped gait again."""

from __future__ import annotations

import numpy as np
import pytest

from explorer.builtin_models import BUILTIN_MODEL_OBJECTIVES, BUILTIN_MODEL_SPEEDS
from explorer.model_gait import builtin_model_gaits, load_model_gait
from explorer.optimize.ndof_driver import optimize_model_gait


@pytest.mark.parametrize("model", [m for m in BUILTIN_MODEL_SPEEDS if builtin_model_gaits(m)])
def test_shipped_gaits_load(model: str) -> None:
    v = BUILTIN_MODEL_SPEEDS[model]
    assert builtin_model_gaits(model) == sorted(f"{o}-{v:.2f}" for o in BUILTIN_MODEL_OBJECTIVES)
    for name in builtin_model_gaits(model):
        g = load_model_gait(f"{model}/{name}")
        assert g.model == model and g.solver["hzd_consistent"] and g.constraints["preset"] == "spec"
        assert g.figures["speed"] == pytest.approx(v, rel=1e-9)
        assert g.fit_error < 1e-8
    j = {o: load_model_gait(f"{model}/{o}-{v:.2f}").figures["j_coup"] for o in BUILTIN_MODEL_OBJECTIVES}
    assert j["max-coupling"] > j["min-coupling"]


def test_three_link_scot_resolves_to_the_shipped_gait() -> None:
    v = BUILTIN_MODEL_SPEEDS["three-link"]
    shipped = load_model_gait(f"three-link/scot-{v:.2f}")
    r = optimize_model_gait("three-link", v, "scot")
    assert r.success and r.gait is not None, r.message
    for key in ("scot", "step_length", "step_period", "j_coup"):
        assert r.gait.figures[key] == pytest.approx(shipped.figures[key], rel=1e-5, abs=1e-8), key
    np.testing.assert_allclose(r.gait.q, shipped.q, atol=1e-5)


_SHIPPED = [(m, n) for m in BUILTIN_MODEL_SPEEDS for n in builtin_model_gaits(m)]


@pytest.mark.parametrize(("model", "name"), _SHIPPED)
def test_shipped_gaits_recheck(model: str, name: str) -> None:
    """Every shipped gait passes the NumPy re-check (imposed collocation defects, every constraint row and
    bound, the virtual constraints, the phase rate and the unactuated dynamics between the nodes) and is periodic
    through the model's impact map."""
    from explorer.optimize.ndof_driver import NDOF_BETWEEN_TOL
    from explorer.optimize.ndof_models import model_spec
    from explorer.optimize.ndof_nlp import defects_between, recheck_ndof

    spec = model_spec(model)
    g = load_model_gait(f"{model}/{name}")
    X = np.vstack([g.q.T, g.dq.T])
    defect, _every, viol, _active = recheck_ndof(spec, "spec", g.objective["name"], g.figures["step_period"], X,
                                                 g.u.T, g.alpha, g.p, g.constraints["speed"])
    assert defect < 1e-6 and max(viol.values()) < 1e-6, viol
    between = defects_between(spec, g.figures["step_period"], X, g.u.T, g.alpha, g.p)
    assert between < NDOF_BETWEEN_TOL, between
    if spec.between_tol:  # the NLP's dynamics-between rows, recomputed in NumPy (also a row of the re-check)
        assert between <= spec.between_tol * (1 + 1e-5), between
    if "max_defect_between" in g.solver:  # recorded since the driver checks it
        assert between == pytest.approx(g.solver["max_defect_between"])
    q_plus, dq_plus, _impulse, _foot = spec.numpy.impact_map(g.q[-1], g.dq[-1], g.p)
    np.testing.assert_allclose(np.concatenate([q_plus, dq_plus]), g.x_plus, atol=1e-7)


def test_between_rows_are_rows_of_the_recheck() -> None:
    """The five-link's rows between the points are rows of its constraint table, so the NumPy re-check reports them
    (at the closed loop's torques there: the implicit equations of motion and ``ddy = 0`` to rounding), and a gait
    moved off the dynamics between its nodes fails ``dynamics-between`` by what :func:`defects_between` measures
    beyond the model's bound."""
    from explorer.optimize.collocation import element_points
    from explorer.optimize.ndof_models import model_spec
    from explorer.optimize.ndof_nlp import defects_between, normal_force_between, recheck_ndof

    spec = model_spec("five-link")
    v = BUILTIN_MODEL_SPEEDS["five-link"]
    g = load_model_gait(f"five-link/scot-{v:.2f}")
    X, T = np.vstack([g.q.T, g.dq.T]), g.figures["step_period"]
    _d, _e, viol, _a = recheck_ndof(spec, "spec", "scot", T, X, g.u.T, g.alpha, g.p, v)
    names = ("equations-of-motion-between", "virtual-constraint-between", "dynamics-between", "normal-force-between")
    for name in names:
        assert viol[name] < 1e-6, (name, viol[name])
    assert normal_force_between(spec, T, X, g.alpha, g.p) >= spec.limits("spec")["fn_min"] - 1e-6
    X2 = X.copy()
    X2[spec.n + spec.unactuated, element_points(10)[2]] += 0.05  # the unactuated rate at an inner node of element 10
    _d, _e, viol2, _a = recheck_ndof(spec, "spec", "scot", T, X2, g.u.T, g.alpha, g.p, v)
    between = defects_between(spec, T, X2, g.u.T, g.alpha, g.p)
    assert between > spec.between_tol + 0.1, between
    assert viol2["dynamics-between"] == pytest.approx(between - spec.between_tol, rel=1e-9)
    assert viol2["virtual-constraint-between"] < 1e-6 and viol2["equations-of-motion-between"] < 1e-6


@pytest.mark.parametrize("name", builtin_model_gaits("five-link"))
def test_five_link_phase_coordinate(name: str) -> None:
    """The phase-coordinate rows: gamma = dq_u/dtheta on the virtual constraints stays >= the model's bound, and the
    closed form (Bezier slopes) agrees with the gait's own nodes, where dq_u / (c . dq) is the same quantity."""
    from explorer.optimize.hzd import bezier
    from explorer.optimize.ndof_constraints import phase_gamma
    from explorer.optimize.ndof_models import model_spec

    spec = model_spec("five-link")
    g = load_model_gait(f"five-link/{name}")
    span = g.theta_end - g.theta_start
    assert min(phase_gamma(spec, g.alpha, span)) >= spec.gamma_min * (1 - 1e-6)
    c = np.asarray(g.phase)
    tau = (g.q @ c - g.theta_start) / span
    closed = [(1 - sum(c[a] * bezier(list(g.alpha[j]), float(t))[1] for j, a in enumerate(spec.actuated)) / span)
              / c[spec.unactuated] for t in tau]
    np.testing.assert_allclose(closed, g.dq[:, spec.unactuated] / (g.dq @ c), atol=1e-6)
