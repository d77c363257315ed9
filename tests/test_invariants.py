"""Physical invariants and independent cross-checks of the generated model functions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from utils import assert_close, random_parameters, random_state

from explorer.model import MODEL_NAMES, load_model

CONTACT_MODELS = [n for n in MODEL_NAMES if n != "acrobot"]


def _fd(f, q, h=1e-6):
    """Central differences of f(q) along each coordinate: list over i of df/dq_i."""
    out = []
    for i in range(len(q)):
        e = np.zeros_like(q)
        e[i] = h
        out.append((f(q + e) - f(q - e)) / (2 * h))
    return out


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_frame_is_M_orthonormal_and_oriented(name):
    mod = load_model(name).module
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, _dq = random_state(rng, mod.N)
        p = random_parameters(rng, mod)
        M = mod.mass_matrix(q, p)
        Y, Yp = mod.frame(q, p)
        E = np.hstack([Y, Yp])
        assert_close(E.T @ M @ E, np.eye(mod.N), atol=1e-10, what="frame Gram matrix")
        F = mod.input_matrix(q, p)
        assert_close(F.T @ Yp, np.zeros((mod.M_INPUTS, mod.N - mod.M_INPUTS)), atol=1e-12, what="F^T Yp")
        # Y spans M^-1 F: M Y lies in the column space of F.
        MY = M @ Y
        coef = np.linalg.lstsq(F, MY, rcond=None)[0]
        assert_close(F @ coef, MY, atol=1e-10, what="M Y in span F")
        unact = [i for i, a in enumerate(mod.ACTUATED) if not a]
        for b, i in enumerate(unact):
            assert Yp[i, b] > 0, "orientation: Yp_b has a positive component along its coordinate"


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_skew_symmetry_and_christoffel_against_finite_differences(name):
    mod = load_model(name).module
    rng = np.random.default_rng(2)
    q, dq = random_state(rng, mod.N)
    p = random_parameters(rng, mod)
    dM = _fd(lambda x: mod.mass_matrix(x, p), q)
    Mdot = sum(dM[i] * dq[i] for i in range(mod.N))
    Nmat = Mdot - 2 * mod.coriolis_matrix(q, dq, p)
    assert_close(Nmat + Nmat.T, np.zeros_like(Nmat), atol=1e-7, what="dM/dt - 2C skew")
    M = mod.mass_matrix(q, p)
    n = mod.N
    g1 = np.array([[[0.5 * (dM[j][l, i] + dM[i][l, j] - dM[l][i, j]) for j in range(n)] for i in range(n)]
                   for l in range(n)])
    g2 = np.einsum("kl,lij->kij", np.linalg.inv(M), g1)
    assert_close(mod.christoffel(q, p), g2, rtol=1e-6, atol=1e-7, what="Christoffel symbols")


def _covariant(mod, q, p, field, X, Z, W):
    """<nabla_X Z, W>_M by finite differences of the vector field ``field(q) -> Z``."""
    M = mod.mass_matrix(q, p)
    dZ = sum(Xi * dZi for Xi, dZi in zip(X, _fd(field, q)))
    gamma = mod.christoffel(q, p)
    return W @ M @ (dZ + np.einsum("kij,i,j->k", gamma, X, Z))


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_coupling_coefficients_against_covariant_derivative_by_finite_differences(name):
    """B1..B4 and A1..A4 from the generated code agree with <nabla_X Z, W>_M computed from finite
    differences of the frame fields: an independent path through the definitions."""
    mod = load_model(name).module
    rng = np.random.default_rng(3)
    q, _ = random_state(rng, mod.N)
    p = random_parameters(rng, mod)
    m, k = mod.M_INPUTS, mod.N - mod.M_INPUTS
    Y, Yp = mod.frame(q, p)
    fY = [lambda x, a=a: mod.frame(x, p)[0][:, a] for a in range(m)]
    fYp = [lambda x, b=b: mod.frame(x, p)[1][:, b] for b in range(k)]
    B1, B2, B3, B4, _B5 = mod.coupling_coefficients(q, p)
    A1, A2, A3, A4, _A5 = mod.rate_coefficients(q, p)
    tol = dict(rtol=1e-5, atol=1e-6)
    for b in range(k):
        for a in range(m):
            for pp in range(m):
                assert_close(B1[a, pp, b], _covariant(mod, q, p, fY[pp], Y[:, a], Y[:, pp], Yp[:, b]), **tol, what="B1")
            for r in range(k):
                assert_close(B2[a, r, b], _covariant(mod, q, p, fYp[r], Y[:, a], Yp[:, r], Yp[:, b]), **tol, what="B2")
        for r in range(k):
            for pp in range(m):
                assert_close(B3[r, pp, b], _covariant(mod, q, p, fY[pp], Yp[:, r], Y[:, pp], Yp[:, b]), **tol, what="B3")
            for kk in range(k):
                assert_close(B4[r, kk, b], _covariant(mod, q, p, fYp[kk], Yp[:, r], Yp[:, kk], Yp[:, b]), **tol, what="B4")
    for a in range(m):
        for b in range(k):
            for c in range(k):
                assert_close(A1[b, c, a], _covariant(mod, q, p, fYp[c], Yp[:, b], Yp[:, c], Y[:, a]), **tol, what="A1")
            for r in range(m):
                assert_close(A2[b, r, a], _covariant(mod, q, p, fY[r], Yp[:, b], Y[:, r], Y[:, a]), **tol, what="A2")
                assert_close(A3[r, b, a], _covariant(mod, q, p, fYp[b], Y[:, r], Yp[:, b], Y[:, a]), **tol, what="A3")
        for r in range(m):
            for kk in range(m):
                assert_close(A4[r, kk, a], _covariant(mod, q, p, fY[kk], Y[:, r], Y[:, kk], Y[:, a]), **tol, what="A4")


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_B2_B4_vanish_exactly_when_one_direction_is_unactuated(name):
    mod = load_model(name).module
    rng = np.random.default_rng(4)
    q, _ = random_state(rng, mod.N)
    p = random_parameters(rng, mod)
    _B1, B2, _B3, B4, _B5 = mod.coupling_coefficients(q, p)
    if mod.N - mod.M_INPUTS == 1:
        assert np.max(np.abs(B2)) < 1e-12 and np.max(np.abs(B4)) < 1e-12
    else:
        assert np.max(np.abs(B2)) > 1e-3, "B2 should not vanish with three unactuated directions"
        assert np.max(np.abs(B4)) > 1e-3, "B4 should not vanish with three unactuated directions"


def _simulate(mod, p, q0, dq0, u_of_t, t_end):
    n = mod.N

    def rhs(t, x):
        return np.concatenate([x[n:], mod.forward_dynamics(x[:n], x[n:], u_of_t(t), p)])

    return solve_ivp(rhs, (0, t_end), np.concatenate([q0, dq0]), method="DOP853", rtol=1e-12,
                     atol=1e-12, dense_output=True)


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_rates_of_s_and_w_match_the_numerical_derivative_along_a_trajectory(name):
    """ds/dt and dw/dt from the coefficients equal the time derivative of s(t), w(t) along a
    simulated trajectory driven by a non-zero input."""
    mod = load_model(name).module
    rng = np.random.default_rng(5)
    p = np.array(mod.DEFAULTS)
    q0 = rng.uniform(-0.3, 0.3, mod.N)
    dq0 = rng.uniform(-0.5, 0.5, mod.N)
    amp = rng.uniform(0.5, 2.0, mod.M_INPUTS)

    def u_of_t(t):
        return amp * np.sin(3.0 * t + np.arange(mod.M_INPUTS))

    sol = _simulate(mod, p, q0, dq0, u_of_t, 0.3)
    assert sol.success
    n, h = mod.N, 2e-3

    def ws(t):
        x = sol.sol(t)
        w, s = mod.velocities(x[:n], x[n:], p)
        return np.concatenate([w, s])

    for t in (0.07, 0.15, 0.22):
        x = sol.sol(t)
        _c, ds_dt, dw_dt = mod.rates(x[:n], x[n:], u_of_t(t), p)
        d1 = (ws(t + h) - ws(t - h)) / (2 * h)
        d2 = (ws(t + h / 2) - ws(t - h / 2)) / h
        numeric = (4 * d2 - d1) / 3  # Richardson: O(h^4)
        assert_close(np.concatenate([dw_dt, ds_dt]), numeric, rtol=1e-7, atol=1e-7, what="d(w, s)/dt")


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_energy_is_conserved_without_input(name):
    mod = load_model(name).module
    p = np.array(mod.DEFAULTS)
    n = mod.N
    q0 = np.full(n, 0.2)
    dq0 = np.linspace(-0.5, 0.5, n)
    sol = _simulate(mod, p, q0, dq0, lambda t: np.zeros(mod.M_INPUTS), 0.5)

    def energy(x):
        T, V = mod.energy(x[:n], x[n:], p)
        return T[0] + V[0]

    e0 = energy(sol.y[:, 0])
    assert abs(energy(sol.y[:, -1]) - e0) < 1e-9 * max(1.0, abs(e0))
    # and an input does change it (the check can fail)
    sol_u = _simulate(mod, p, q0, dq0, lambda t: np.ones(mod.M_INPUTS) * 5.0, 0.5)
    assert abs(energy(sol_u.y[:, -1]) - e0) > 1e-3


@pytest.mark.parametrize("name", CONTACT_MODELS)
def test_impact_conserves_angular_momentum_about_the_impact_point(name, derivations_by_name):
    import sympy as sp

    d = derivations_by_name(name)
    mod = load_model(name).module
    model = d.model
    rng = np.random.default_rng(6)
    p = random_parameters(rng, mod)
    q, dq = random_state(rng, mod.N, scale=0.4)
    n = mod.N
    xs, ys = sp.symbols("x_s y_s", real=True)
    qe = list(model.q) + [xs, ys]
    dqe = sp.symbols(f"v0:{n + 2}", real=True)
    foot = sp.Matrix(model.contact.swing_foot)
    H = 0
    for body in model.bodies:
        r = sp.Matrix([body.com[0] + xs, body.com[1] + ys]) - (foot + sp.Matrix([xs, ys]))
        v = sp.Matrix([body.com[0] + xs, body.com[1] + ys]).jacobian(qe) * sp.Matrix(dqe)
        # The bipeds' link angles grow clockwise (a link points along (sin a, cos a)), while the
        # cross product counts counter-clockwise: the link's own spin enters with a minus sign.
        omega_ccw = -sum(sp.diff(body.angle, c) * vc for c, vc in zip(qe, dqe))
        H += body.mass * (r[0] * v[1] - r[1] * v[0]) + body.inertia * omega_ccw
    for pm in model.point_masses:
        r = sp.Matrix(pm.position) - foot
        v = sp.Matrix([pm.position[0] + xs, pm.position[1] + ys]).jacobian(qe) * sp.Matrix(dqe)
        H += pm.mass * (r[0] * v[1] - r[1] * v[0])
    fH = sp.lambdify([list(model.q), list(dqe), list(model.parameter_symbols)], H)
    q_plus, dq_plus, impulse, foot_vel = mod.impact_map(q, dq, p)
    S = np.array(mod.RELABEL, dtype=float)
    dq_post = np.linalg.solve(S, dq_plus)
    assert_close(q_plus, S @ q, what="relabel")
    before = fH(q, list(dq) + [0.0, 0.0], p)
    after = fH(q, list(dq_post) + list(foot_vel), p)
    assert abs(after - before) < 1e-10 * max(1.0, abs(before))
    # the swing foot is at rest after the impact
    E = mod.foot_jacobian(q, p)
    assert_close(E @ np.concatenate([dq_post, foot_vel]), np.zeros(2), atol=1e-10, what="no slip")
    assert np.all(np.isfinite(impulse))


def test_two_link_eval_against_the_spec_forms():
    model = load_model("two-link")
    out = model.evaluate([0.4, 0.2], [-1.0, 1.0])
    M = np.array(out["M"])
    assert_close(np.array(out["Yp"]).ravel(), [0.0, 1 / np.sqrt(M[1, 1])], what="Yp")
    w, s, B3, B5 = out["w"][0], out["s"][0], out["B3"][0][0][0], out["B5"][0]
    assert_close(out["coupling"], [s * w * B3], what="coupling = s w B3")
    assert_close(out["ds_dt"], [-s * w * B3 - B5], what="ds/dt = -s w B3 - B5")
    # s = <dq, Yp>_M, w = <dq, Y>_M
    dq = np.array([-1.0, 1.0])
    assert_close(s, dq @ M @ np.array(out["Yp"]).ravel(), what="s")
    assert_close(w, dq @ M @ np.array(out["Y"]).ravel(), what="w")


@pytest.mark.parametrize("name", CONTACT_MODELS)
def test_ground_reaction_and_swing_foot_against_finite_differences(name, derivations_by_name):
    """F_grf equals the rate of the total linear momentum plus the weight (Newton for the whole
    robot), and the swing-foot velocity is the time derivative of its position."""
    import sympy as sp

    d = derivations_by_name(name)
    mod = load_model(name).module
    model = d.model
    p = np.array(mod.DEFAULTS)
    n = mod.N
    masses_positions = [(b.mass, b.com) for b in model.bodies] + [(pm.mass, pm.position) for pm in model.point_masses]
    momentum = sum((mass * sp.Matrix(pos).jacobian(model.q) * model.dq for mass, pos in masses_positions),
                   sp.zeros(2, 1))
    total_mass = float(sum(mass for mass, _ in masses_positions).subs(dict(zip(model.parameter_symbols, p))))
    g = p[list(mod.PARAMETERS).index("g")]
    f_mom = sp.lambdify([list(model.q), list(model.dq), list(model.parameter_symbols)], list(momentum))
    rng = np.random.default_rng(7)
    amp = rng.uniform(1, 3, mod.M_INPUTS)
    sol = _simulate(mod, p, np.full(n, 0.1), np.linspace(-0.4, 0.6, n), lambda t: amp * np.cos(2 * t), 0.2)
    h, t = 1e-3, 0.1
    x = sol.sol(t)
    q, dq = x[:n], x[n:]
    ddq = mod.forward_dynamics(q, dq, amp * np.cos(2 * t), p)

    def mom(tt):
        xx = sol.sol(tt)
        return np.array(f_mom(xx[:n], xx[n:], p), dtype=float)

    dP = (4 * (mom(t + h / 2) - mom(t - h / 2)) / h - (mom(t + h) - mom(t - h)) / (2 * h)) / 3
    assert_close(mod.ground_reaction(q, dq, ddq, p), dP + np.array([0.0, total_mass * g]), rtol=1e-7, atol=1e-7,
                 what="ground reaction")

    def foot(tt):
        xx = sol.sol(tt)
        return mod.swing_foot(xx[:n], xx[n:], p)[0]

    dfoot = (4 * (foot(t + h / 2) - foot(t - h / 2)) / h - (foot(t + h) - foot(t - h)) / (2 * h)) / 3
    assert_close(mod.swing_foot(q, dq, p)[1], dfoot, rtol=1e-7, atol=1e-8, what="swing-foot velocity")


def test_swing_foot_height_uses_the_slope():
    mod = load_model("two-link").module
    p = np.array(mod.DEFAULTS)
    q, dq = np.array([0.5, 0.25]), np.zeros(2)
    pos, _, height = mod.swing_foot(q, dq, p)
    assert_close(height[0], pos[1], what="flat ground")
    p[list(mod.PARAMETERS).index("gamma")] = 0.05
    pos, _, height = mod.swing_foot(q, dq, p)
    assert_close(height[0], pos[1] + pos[0] * np.tan(0.05), what="downhill slope")
    # at heel strike with symmetric legs (q1 = 2 q2) on flat ground the foot is on the ground
    p[list(mod.PARAMETERS).index("gamma")] = 0.0
    pos, _, height = mod.swing_foot(np.array([0.5, 0.25]), dq, p)
    assert abs(height[0]) < 1e-12 and pos[0] > 0
