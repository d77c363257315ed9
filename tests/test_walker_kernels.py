"""The walker's kernels (the generated scalar back end and the closed loop on it) against the generated NumPy model
code (random states and parameters)."""

from __future__ import annotations

from math import comb

import numpy as np
import pytest

import explorer.generated.two_link as tl
from explorer.gait import load_gait
from explorer.kernel.bezier import ESTRIN, bezier_coefficients
from explorer.kernel.bezier import bezier as bezier
from explorer.kernel.bezier import bezier_piece as _mode
from explorer.kernel.mechanics import closed_loop as _closed_loop
from explorer.kernel.mechanics import drift, ground_reaction, single_support, single_support_hoisted
from explorer.kernel.mechanics import field as _field
from explorer.kernel.mechanics import single_support_coefficients as _kp
from explorer.kernel.trig import sincos as _sincos
from explorer.simulate import controller_settings


def _drift(x: np.ndarray, p: np.ndarray) -> tuple[float, ...]:
    return drift(np.sin(x[0]), np.cos(x[0]), np.sin(x[1]), np.cos(x[1]), x[2], x[3], p)[:5]


def _normal_force(x: np.ndarray, a0: float, a1: float, p: np.ndarray) -> float:
    return ground_reaction(np.sin(x[0]), np.cos(x[0]), np.sin(x[1]), np.cos(x[1]), x[2], x[3], a0, a1, p)[1]


def _ctl(q2s: float, q2e: float, lim: float = 0.0, on: bool = True) -> np.ndarray:
    return controller_settings(q2s, q2e, 500.0 if on else 0.0, 10.0 if on else 0.0, lim or None, on)

RNG = np.random.default_rng(7)


def _random_params() -> np.ndarray:
    L = RNG.uniform(0.5, 1.5)
    return np.array([L, RNG.uniform(0.1, 1.0) * L, RNG.uniform(0.5, 10.0), RNG.uniform(0.0, 20.0),
                     RNG.uniform(0.0, 0.2), RNG.uniform(1.0, 20.0), RNG.uniform(-0.1, 0.1)])


def _random_state() -> np.ndarray:
    return np.concatenate([RNG.uniform(-1.2, 1.2, 2), RNG.uniform(-3.0, 3.0, 2), np.zeros(2)])


def _generated(x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    M, C, G, B = tl.single_support(x[:2], x[2:4], p)
    Minv = np.linalg.inv(np.asarray(M, dtype=float))
    f = Minv @ (-np.asarray(C, dtype=float) @ x[2:4] - np.asarray(G, dtype=float).ravel())
    g = Minv @ np.asarray(B, dtype=float).ravel()
    return np.asarray(M, dtype=float), f, g, np.array(tl.coupling_coefficients_flat(x[:2], p), dtype=float)


def test_drift_matches_the_generated_single_support() -> None:
    for _ in range(200):
        p, x = _random_params(), _random_state()
        M, f, g, _B = _generated(x, p)
        got = _drift(x, p)
        N0, N1, m10, m11, det = got
        scale = 1.0 + np.max(np.abs(f))
        assert np.allclose(np.array([N0, N1]) / det, f, rtol=0, atol=1e-12 * scale)
        assert np.allclose(np.array([m11, -m10]) / det, g, rtol=0, atol=1e-12 * (1.0 + np.max(np.abs(g))))
        assert m10 == pytest.approx(M[1, 0], abs=1e-12 * np.max(np.abs(M)))
        assert m11 == pytest.approx(M[1, 1], abs=1e-12 * np.max(np.abs(M)))
        assert det == pytest.approx(np.linalg.det(M), rel=1e-12)


def test_closed_loop_matches_the_generated_model_and_hzd_law() -> None:
    """ddq, u and the coupling s w B3 (B3 in closed form) against the generated expressions, with the same and
    with a different controller model, on every Bezier piece."""
    gait = load_gait("scot-0.40")
    alpha = np.asarray(gait.alpha, dtype=float)
    coef = bezier_coefficients(alpha)
    for same in (1.0, 0.0):
        for _ in range(100):
            p = _random_params()
            pc = p if same else _random_params()
            x = _random_state()
            x[1] = RNG.uniform(-0.3, 0.3)
            ctl = _ctl(gait.q2_start, gait.q2_end)
            mode = _mode(x[1], ctl)
            a0, a1, u, m10, m11, det, coup = _closed_loop(x, mode, p, pc, ctl, coef)
            M, f, g, B = _generated(x, p)
            _Mc, fc, gc, _Bc = _generated(x, pc)
            span = gait.q2_end - gait.q2_start
            b, d1, d2 = bezier(coef, (x[1] - gait.q2_start) / span, mode)
            sl, s2 = d1 / span, d2 / span**2
            u_ref = (-500.0 * (x[0] - b) - 10.0 * (x[2] - sl * x[3]) - (fc[0] - sl * fc[1] - s2 * x[3] ** 2)) / (
                gc[0] - sl * gc[1])
            ddq = f + g * u_ref
            assert u == pytest.approx(u_ref, rel=1e-10, abs=1e-10)
            assert np.allclose([a0, a1], ddq, rtol=1e-10, atol=1e-10)
            w = x[2] * np.sqrt(np.linalg.det(M) / M[1, 1])
            s = (M[1, 0] * x[2] + M[1, 1] * x[3]) / np.sqrt(M[1, 1])
            assert coup == pytest.approx(s * w * B[2], rel=1e-12, abs=1e-14)
            assert m10 == pytest.approx(M[1, 0], abs=1e-13) and m11 == pytest.approx(M[1, 1], rel=1e-13)
            assert det == pytest.approx(np.linalg.det(M), rel=1e-12)
            # the torque limit clips u (the kernel selects it without a branch), and with the controller off
            # (ctl[0] = 0, q2s = q2e: the law itself is inf/NaN there) u is exactly 0
            lim = 0.5 * abs(u_ref) + 1e-3
            a0l, a1l, ul, *_ = _closed_loop(x, mode, p, pc, _ctl(gait.q2_start, gait.q2_end, lim), coef)
            assert ul == pytest.approx(np.clip(u_ref, -lim, lim), rel=1e-10, abs=1e-10)
            assert np.allclose([a0l, a1l], f + g * np.clip(u_ref, -lim, lim), rtol=1e-10, atol=1e-10)
            a0o, a1o, uo, *_ = _closed_loop(x, 0, p, pc, _ctl(0.0, 0.0, on=False), coef)
            assert uo == 0.0 and np.allclose([a0o, a1o], f, rtol=1e-12, atol=1e-12)


def test_b3_closed_form() -> None:
    for _ in range(200):
        p, x = _random_params(), _random_state()
        M, _f, _g, B = _generated(x, p)
        closed = p[0] * p[1] * p[2] * np.sin(x[0]) / np.sqrt(M[1, 1] * np.linalg.det(M))
        assert closed == pytest.approx(B[2], rel=1e-12, abs=1e-15)


def test_normal_force_matches_the_generated_ground_reaction() -> None:
    for _ in range(200):
        p, x = _random_params(), _random_state()
        ddq = RNG.uniform(-50.0, 50.0, 2)
        _Ft, Fn = tl.ground_reaction(x[:2], x[2:4], ddq, p)
        Fn = float(np.asarray(Fn).ravel()[0])
        assert _normal_force(x, ddq[0], ddq[1], p) == pytest.approx(Fn, rel=1e-12, abs=1e-11)


@pytest.mark.parametrize("degree", [3, 6, 12, 16])
def test_bezier_taylor_form_matches_de_casteljau(degree: int) -> None:
    alpha = RNG.uniform(-1.0, 1.0, degree + 1)
    coef = bezier_coefficients(alpha)

    def casteljau(a: np.ndarray, t: float) -> float:
        b = a.copy()
        for r in range(1, len(b)):
            b[:-r] = (1 - t) * b[:-r] + t * b[1:len(b) - r + 1]
        return float(b[0])

    d1a = degree * np.diff(alpha)
    d2a = (degree - 1) * np.diff(d1a) if degree > 1 else np.zeros(1)
    for t in np.linspace(-0.01, 1.01, 53):
        b, d1, d2 = bezier(coef, t, 0)
        assert b == pytest.approx(casteljau(alpha, t), abs=1e-12)
        assert d1 == pytest.approx(casteljau(d1a, t), abs=1e-11)
        assert d2 == pytest.approx(casteljau(d2a, t), abs=1e-10 * max(1.0, degree**2))
    n = degree
    ref = [sum(alpha[i] * comb(n, i) * t**i * (1 - t) ** (n - i) for i in range(n + 1)) for t in (0.0, 1.0)]
    assert bezier(coef, -0.2, -1)[0] == pytest.approx(ref[0] - 0.2 * d1a[0], abs=1e-14)
    assert bezier(coef, 1.3, 1)[0] == pytest.approx(ref[1] + 0.3 * d1a[-1], abs=1e-14)
    assert bezier(coef, 1.3, 1)[1:] == (d1a[-1], 0.0)


def test_heel_strike_at_the_phase_boundary_is_not_missed() -> None:
    """A nominal step strikes at tau = 1, so the phase-boundary event and the guard are ~1e-12 s apart and their
    order is decided by rounding; the walker used to miss the strike when the boundary came first (a spurious fall
    after a few steps of min-coupling-0.40 from its on-manifold start). The steps agree with solve_ivp."""
    from explorer.hybrid import reference_step
    from explorer.hzd import HZDController
    from explorer.simulate import walk

    gait = load_gait("min-coupling-0.40")
    w = walk(gait, 4)
    assert not w.fell, w.reason
    model = gait.numeric_model
    ctl = HZDController(model, gait.p, gait.constraint)
    x = np.asarray(gait.on_manifold_start, dtype=float)
    for rec in w.steps:
        ref = reference_step(model, gait.p, x, controller=ctl, rtol=1e-11, atol=1e-13)
        assert ref.ok and ref.impact is not None
        assert np.max(np.abs(rec.x_plus - ref.impact.x_plus)) < 1e-8
        x = ref.impact.x_plus


def test_borrowed_view_shares_the_data_without_counting_references() -> None:
    """The walker's reference-count-free view (``_borrow``) reads and writes the caller's array."""
    import numba

    from explorer.kernel.jit import borrow as _borrow

    @numba.njit
    def write_through(a):  # type: ignore[no-untyped-def]
        b = _borrow(a)
        b[1] = 2.0 * b[0]
        return b.shape[0], b[2]

    a = np.array([1.5, 0.0, 7.0])
    assert write_through(a) == (3, 7.0)
    assert a[1] == 3.0


def test_field_in_output_coordinates_matches_the_closed_loop() -> None:
    """The walker's field in ``z = [y, q2, dy, dq2]``: the exact-output variant (one division) and the general one
    give the closed loop's ``ddq`` and ``u`` at the same state, ``ddy = -Kp y - Kd dy`` holds in both, and the
    general one follows a different controller model, the torque limit and the controller switched off."""
    gait = load_gait("scot-0.40")
    coef = bezier_coefficients(np.asarray(gait.alpha, dtype=float))
    assert coef.shape[0] == 3 * ESTRIN + 4
    span = gait.q2_end - gait.q2_start
    for _ in range(100):
        p = _random_params()
        x = _random_state()
        x[1] = RNG.uniform(-0.3, 0.3)
        ctl = _ctl(gait.q2_start, gait.q2_end)
        mode = _mode(x[1], ctl)
        b, d1, _d2 = bezier(coef, (x[1] - gait.q2_start) / span, mode)
        y, dy = x[0] - b, x[2] - d1 / span * x[3]
        a0, a1, u, *_ = _closed_loop(x, mode, p, p, ctl, coef)
        for exact in (True, False):
            for estrin in (True, False):
                ddy, ddq2, pw, cp, q1, dq1, ddq1, s1, c1, s2, c2 = _field(y, x[1], dy, x[3], mode, exact, estrin, p,
                                                                           _kp(p), p, ctl, coef)
                assert [q1, dq1] == pytest.approx([x[0], x[2]], abs=1e-13)
                assert [ddq1, ddq2] == pytest.approx([a0, a1], rel=1e-9, abs=1e-9)
                assert pw == pytest.approx(u * x[2], rel=1e-9, abs=1e-9)
                assert ddy == pytest.approx(-500.0 * y - 10.0 * dy, rel=1e-9, abs=1e-8)
                assert [s1, c1, s2, c2] == pytest.approx([np.sin(x[0]), np.cos(x[0]), np.sin(x[1]), np.cos(x[1])],
                                                         abs=1e-15)
        pc = _random_params()
        lim = 0.5 * abs(_closed_loop(x, mode, p, pc, ctl, coef)[2]) + 1e-3
        ctl_lim = _ctl(gait.q2_start, gait.q2_end, lim)
        a0, a1, u, *_ = _closed_loop(x, mode, p, pc, ctl_lim, coef)
        ddy, ddq2, pw, *_rest = _field(y, x[1], dy, x[3], mode, False, True, p, _kp(p), pc, ctl_lim, coef)
        assert ddq2 == pytest.approx(a1, rel=1e-9, abs=1e-9) and pw == pytest.approx(u * x[2], rel=1e-9, abs=1e-9)
        off = _ctl(0.0, 1.0, on=False)
        a0, a1, *_ = _closed_loop(x, 0, p, p, _ctl(0.0, 0.0, on=False), coef)
        ddy, ddq2, pw, *_rest = _field(x[0], x[1], x[2], x[3], 0, False, True, p, _kp(p), p, off,
                                       np.zeros_like(coef))
        assert [ddy, ddq2] == pytest.approx([a0, a1], rel=1e-12, abs=1e-12) and pw == 0.0


def test_hoisted_single_support_is_the_single_support_bit_for_bit() -> None:
    """The field's single support from its parameter-only values computed once (a tuple) gives the same floats as
    the one from ``p``: the same operations in the same order (the walks do not move)."""
    for _ in range(300):
        p, x = _random_params(), _random_state()
        trig = (np.sin(x[0]), np.cos(x[0]), np.sin(x[1]), np.cos(x[1]))
        want = single_support(*trig, x[2], x[3], p)
        got = single_support_hoisted(*trig, x[2], x[3], _kp(p))
        assert got == want


def test_inlined_sincos_matches_the_c_library() -> None:
    x = np.concatenate([RNG.uniform(-np.pi / 4, np.pi / 4, 20000), RNG.uniform(-4.0, 4.0, 2000), [0.0, np.pi / 4]])
    got = np.array([_sincos(v) for v in x])
    assert np.max(np.abs(got[:, 0] - np.sin(x))) <= 2.3e-16
    assert np.max(np.abs(got[:, 1] - np.cos(x))) <= 2.3e-16


def test_foot_normal_force_and_impact_from_the_shared_sines_match_the_generated_code() -> None:
    from explorer.generated.two_link_walker import IMPACT_WORKSPACE, NIMPACT
    from explorer.kernel.mechanics import fn_xq as _fn_xq
    from explorer.kernel.mechanics import foot_xq as _foot_xq
    from explorer.kernel.mechanics import impact as _impact

    W, out = np.empty(IMPACT_WORKSPACE), np.empty(NIMPACT)
    for _ in range(200):
        p, x = _random_params(), _random_state()
        ddq = RNG.uniform(-50.0, 50.0, 2)
        xq = np.array([*x[:4], *ddq, np.sin(x[0]), np.cos(x[0]), np.sin(x[1]), np.cos(x[1])])
        pos, vel, height = tl.swing_foot(x[:2], x[2:4], p)
        px, py, vx, vy, hh = _foot_xq(xq, p, np.tan(p[6]))
        assert [px, py, vx, vy, hh] == pytest.approx([*np.ravel(pos), *np.ravel(vel), float(np.ravel(height)[0])],
                                                      abs=1e-12)
        assert _fn_xq(xq, p) == pytest.approx(_normal_force(x, ddq[0], ddq[1], p), rel=1e-12, abs=1e-11)
        q_plus, dq_plus, F, v_old = tl.impact_map(x[:2], x[2:4], p)
        _impact(x, p, W, out)
        assert out[:4] == pytest.approx(np.concatenate([np.ravel(q_plus), np.ravel(dq_plus)]), rel=1e-10, abs=1e-10)
        assert out[4:6] == pytest.approx(np.ravel(F), rel=1e-10, abs=1e-9)
        assert out[6:8] == pytest.approx(np.ravel(v_old), rel=1e-10, abs=1e-9)


def test_outputs_and_landmarks_match_the_generated_model_code() -> None:
    """The walker's sampled outputs (generated scalar kernels: u, Fn, Ft, s, w, B1..B5, the landmarks) against the
    generated NumPy routines at random states, and the total weight against the model's masses."""
    from explorer.generated import two_link_walker as gen
    from explorer.kernel.mechanics import outputs_kernel, total_weight

    gait = load_gait("scot-0.40")
    alpha = np.asarray(gait.alpha, dtype=float)
    coef = bezier_coefficients(alpha)
    ctl = _ctl(gait.q2_start, gait.q2_end)
    X = np.array([_random_state()[:4] for _ in range(50)])
    X[:, 1] = RNG.uniform(-0.3, 0.3, len(X))
    for p in (_random_params(), _random_params()):
        out = outputs_kernel(X, p, p, ctl, alpha)
        assert out.shape == (len(X), len(gen.OUT_COLUMNS))
        for x, row in zip(X, out):
            a0, a1, u, *_ = _closed_loop(x, _mode(x[1], ctl), p, p, ctl, coef)
            Ft, Fn = tl.ground_reaction(x[:2], x[2:4], np.array([a0, a1]), p)
            w, s = tl.velocities(x[:2], x[2:4], p)
            B1, B2, B3, B4, B5 = tl.coupling_coefficients(x[:2], p)
            want = [u, float(np.ravel(Fn)[0]), float(np.ravel(Ft)[0]), *np.ravel(s), *np.ravel(w),
                    *[float(np.ravel(B)[0]) for B in (B1, B2, B3, B4, B5)], *np.ravel(tl.points(x[:2], p))]
            assert row == pytest.approx(want, rel=1e-10, abs=1e-10)
        weight = (p[tl.PARAMETERS.index("mH")] + 2 * p[tl.PARAMETERS.index("m")]) * p[tl.PARAMETERS.index("g")]
        assert total_weight(p) == pytest.approx(weight, rel=1e-15)


def test_step_control_is_hairers_rule_held_to_the_previous_error_constant() -> None:
    from explorer import dop853 as dp
    from explorer.kernel.control import next_step

    for err in (0.0, 1e-6, 0.01, 0.3, 1.0):  # no previous step: Hairer's rule
        for rejected in (False, True):
            h_next, _allow = next_step(0.02, err, rejected, np.inf)
            assert h_next == pytest.approx(0.02 * dp.step_factor(err, rejected), rel=1e-14)
    # a dip of the error constant (1e-6 after 0.5 at the same h): the next step is the one the previous
    # constant C = err / h^8 allows, not a doubling
    _h, allow = next_step(0.02, 0.5, False, np.inf)
    h_next, _allow = next_step(0.02, 1e-6, False, allow)
    assert h_next == pytest.approx(0.9 * (0.5 / 0.02**8) ** -0.125, rel=1e-12)
    assert next_step(0.02, 1e-6, False, np.inf)[0] == pytest.approx(0.04)
    assert next_step(0.02, 0.5, False, 1e-9)[0] == pytest.approx(0.2 * 0.02)  # never below FAC_MIN


def test_walking_step_takes_fewer_evaluations_than_with_hairers_rule_alone() -> None:
    """scot-0.40 from its fixed point at rtol 1e-8: 425 right-hand sides the first walking step (512 with Hairer's
    rule alone, 13 of 39 trial steps rejected), 353 the next ones (they replay the first's accepted sizes)."""
    from explorer.generated.two_link_walker import NNODE, NREC
    from explorer.simulate import WalkerProblem, WalkOptions, limit_cycle
    from explorer.walker import walk_kernel

    g = load_gait("scot-0.40")
    x_star = limit_cycle(g).fixed_point
    kernel = WalkerProblem.build(g, WalkOptions(rtol=1e-8, atol=1e-10)).kernel
    n = 5
    res = walk_kernel(x_star, n, np.zeros(n), kernel, np.zeros((n, NREC)), False, np.zeros((1, NNODE)), False)
    assert res.status == 0 and res.steps == n
    assert res.evaluations / n < 460


def test_later_walking_steps_replay_the_accepted_step_sizes_without_rejections() -> None:
    """On scot-0.40's cycle at rtol 1e-8 every walking step after the first proposes the previous one's accepted
    trial sizes: the same evaluations each step, at least five rejected trial steps (12 evaluations each) fewer than
    the first, and each step's records those of a one-step walk from its start (which has no sizes to replay: the
    controller's rejections, then the same accepted steps: agreement to 1e-10, where another grid of steps moves the
    work by ~1e-7)."""
    from explorer.generated.two_link_walker import NNODE, NREC, NX, REC_X_PLUS, REC_X_START
    from explorer.simulate import WalkerProblem, WalkOptions, limit_cycle
    from explorer.walker import walk_kernel

    g = load_gait("scot-0.40")
    x_star = limit_cycle(g).fixed_point
    kernel = WalkerProblem.build(g, WalkOptions(rtol=1e-8, atol=1e-10)).kernel
    n = 6
    rec = np.zeros((n, NREC))
    evals = []
    for k in (1, 2, n):
        res = walk_kernel(x_star, k, np.zeros(n), kernel, rec, True, np.zeros((1, NNODE)), False)
        assert res.status == 0 and res.steps == k
        evals.append(res.evaluations)
    first, replayed = evals[0], evals[1] - evals[0]
    assert evals[2] - evals[1] == (n - 2) * replayed
    assert replayed <= first - 5 * 12
    one = np.zeros((1, NREC))
    for k in range(1, n):
        res = walk_kernel(rec[k, REC_X_START:REC_X_START + NX].copy(), 1, np.zeros(1), kernel, one, True,
                          np.zeros((1, NNODE)), False)
        assert res.status == 0 and res.evaluations >= replayed + 5 * 12
        assert one[0, :REC_X_START] == pytest.approx(rec[k, :REC_X_START], rel=1e-10, abs=1e-14)
        assert np.max(np.abs(one[0, REC_X_PLUS:REC_X_PLUS + NX] - rec[k, REC_X_PLUS:REC_X_PLUS + NX])) < 1e-11


def test_a_start_on_the_guard_is_a_heel_strike_at_once_whichever_way_its_height_rounds() -> None:
    """The pre-impact state of a walking step, its q2 moved by up to 2e-14 rad either way (its height, within
    rounding of the ground, then on either side of zero): each is a step of duration 0 whose impact is the step's own;
    1e-12 rad past the guard (the foot about 3e-13 m below the ground) the start is not on it and meets no guard
    ahead."""
    from explorer.generated.two_link_walker import NNODE, NREC, NX, P_GAMMA, REC_DURATION, REC_X_MINUS, REC_X_PLUS
    from explorer.kernel.mechanics import swing_foot
    from explorer.simulate import WalkerProblem, WalkOptions, limit_cycle
    from explorer.walker import walk_kernel

    for name in ("scot-0.40", "max-coupling-0.40"):
        g = load_gait(name)
        kernel = WalkerProblem.build(g, WalkOptions(rtol=1e-8, atol=1e-10)).kernel
        rec = np.zeros((1, NREC))
        args = (np.zeros(1), kernel, rec, True, np.zeros((1, NNODE)), False)
        res = walk_kernel(limit_cycle(g).fixed_point, 1, *args)
        assert res.status == 0
        x_minus, x_plus = rec[0, REC_X_MINUS:REC_X_MINUS + NX].copy(), rec[0, REC_X_PLUS:REC_X_PLUS + NX].copy()
        signs = set()
        for j in range(-20, 21):  # q2 moved by up to 2e-14 rad: the foot by up to about 6e-15 m
            x0 = x_minus.copy()
            x0[1] += j * 1e-15
            height = swing_foot(np.sin(x0[0]), np.cos(x0[0]), np.sin(x0[1]), np.cos(x0[1]), x0[2], x0[3], kernel.p,
                                np.tan(kernel.p[P_GAMMA]))[4]
            signs.add(np.sign(height))
            res = walk_kernel(x0, 1, *args)
            assert res.status == 0 and res.steps == 1, (name, j, res.status)
            assert rec[0, REC_DURATION] == 0.0
            assert np.max(np.abs(rec[0, REC_X_PLUS:REC_X_PLUS + NX] - x_plus)) < 1e-12
        assert {-1.0, 1.0} <= signs  # the heights rounded to both sides of the ground
        x0 = x_minus.copy()
        x0[1] += 1e-12
        assert walk_kernel(x0, 1, *args).status != 0


def test_a_walk_compiles_each_kernel_for_its_variables_types_only() -> None:
    """A walk with nodes on scot-0.40 (both events, the dense output, the records) leaves no kernel compiled for a
    literal argument (each would be a second compile of it: the event root was compiled for the literals 0 and 1,
    DOP853's stage input for advance's stage 12, the step factor for True and False), and the event root once."""
    from utils import compiled_signatures, literal_signatures

    import explorer.dop853 as dp
    import explorer.walker as walker
    from explorer.kernel import control, events, mechanics, nodes, stages, step
    from explorer.simulate import walk

    w = walk(load_gait("scot-0.40"), 2, dense=True)
    assert w.steps_completed == 2
    assert literal_signatures(dp, walker, control, events, mechanics, nodes, stages, step) == []
    assert len(compiled_signatures(events.event_root)) == 1


def test_every_generated_walker_module_writes_the_one_controller_layout() -> None:
    """The n-DOF kernels and the two-link's read the controller settings by the same ``CTL_*`` names: the generator
    must write one layout into every walker module, and the settings built by name must land where each reads them."""
    import importlib

    from explorer.kernel import decoupling

    names = ("CTL_ON", "CTL_PHASE_START", "CTL_PHASE_END", "CTL_KP", "CTL_KD", "CTL_TORQUE_LIMIT", "NCTL")
    for model in ("two_link", "three_link", "five_link"):
        mod = importlib.import_module(f"explorer.generated.{model}_walker")
        assert {k: getattr(mod, k) for k in names} == {k: getattr(decoupling, k) for k in names}, model
    ctl = controller_settings(0.1, -0.2, 300.0, 40.0, 25.0, on=True)
    assert ctl.shape == (decoupling.NCTL,)
    assert (ctl[decoupling.CTL_PHASE_START], ctl[decoupling.CTL_PHASE_END]) == (0.1, -0.2)
    assert (ctl[decoupling.CTL_KP], ctl[decoupling.CTL_KD], ctl[decoupling.CTL_TORQUE_LIMIT]) == (300.0, 40.0, 25.0)
    assert ctl[decoupling.CTL_ON] == 1.0 and controller_settings(0, 1, 1, 1, on=False)[decoupling.CTL_ON] == 0.0
