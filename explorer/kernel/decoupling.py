"""The n-DOF closed loop: ``m`` Bezier virtual constraints in a linear phase variable, feedback linearisation with the
decoupling matrix (docs/methods.md#walking-the-three-link-and-five-link-bipeds).

Outputs ``y_i = q_(a_i) - h_i(tau)``, ``tau = (theta - theta_start) / (theta_end - theta_start)``, ``theta = c . q``.
With ``s = 1 / (theta_end - theta_start)``, ``h_i' = dh_i/dtau``: ``dy/dt = J dq`` with ``J_(i, :) = e_(a_i) - s h_i'
c``, and ``d2y/dt2 = J ddq - s^2 h_i'' (c . dq)^2``. With ``M ddq = r + B u`` (``r = -C dq - G``, ``B`` selecting the
actuated coordinates): ``LgLfh = J M^-1 B`` (m x m), ``Lf2h = J M^-1 r - s^2 h'' (c . dq)^2``, ``u = LgLfh^-1 (v -
Lf2h)``, ``v = -Kp y - Kd dy``. ``M^-1 [r, B]`` comes from one Cholesky factorisation of ``M``, the
``m x m`` solve is Gaussian elimination with partial pivoting, both generated per model as straight-line code
(:func:`~.model_kernels.mass_solve`, :func:`~.model_kernels.small_solve`). No allocation: the caller passes the
workspaces.

Where the output dynamics are exact (controller on, its model the plant's, no torque limit) the unactuated row of the
dynamics alone gives the accelerations (:func:`exact_state`, :func:`exact_accelerations`). The walker integrates in
the output coordinates (:func:`to_x`, :func:`from_x`, :func:`state_of` convert to and from ``[q, dq, ddq]``).

The controller settings ``ctl`` are laid out as the generated walker modules' ``CTL_*`` (one layout for every model).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

# the layout the code generator writes into every walker module, the same in each (tests/test_walker_kernels.py)
from ..generated.two_link_walker import CTL_KD, CTL_KP, CTL_ON, CTL_PHASE_END, CTL_PHASE_START, CTL_TORQUE_LIMIT, NCTL
from .bezier import ESTRIN_SHORT, bezier, bezier_short
from .jit import inline, jit
from .model_kernels import small_solve

__all__ = ["TAU_SNAP", "CTL_ON", "CTL_PHASE_START", "CTL_PHASE_END", "CTL_KP", "CTL_KD", "CTL_TORQUE_LIMIT", "NCTL",
           "phase_piece", "outputs", "to_x", "from_x", "state_of", "exact_state", "exact_accelerations",
           "decoupling", "control"]

Array = NDArray[np.float64]



TAU_SNAP = 1e-9  # the polynomial piece reaches this far outside [0, 1] (its difference from the linear extension
# there is ~h'' TAU_SNAP^2 / 2): a post-impact state lands ~1e-12 below tau = 0 and heel strike is at tau = 1, and a
# piece switch right there (the second derivative jumps) made the step-size control shrink the first steps to 1e-7 s


@inline
def phase_piece(theta: float, ctl: Array) -> int:
    """The Bezier piece at the phase ``theta``: -1 below ``tau = 0``, 0 in ``[0, 1]``, 1 above 1 (0 without control),
    the polynomial extended by :data:`TAU_SNAP` at both ends."""
    if ctl[CTL_ON] <= 0.5:
        return 0
    tau = (theta - ctl[CTL_PHASE_START]) / (ctl[CTL_PHASE_END] - ctl[CTL_PHASE_START])
    if tau < -TAU_SNAP:
        return -1
    if tau > 1.0 + TAU_SNAP:
        return 1
    return 0


@inline
def _phase(th: float, mode: int, ctl: Array) -> tuple[int, float, float]:
    """``(piece, tau, 1 / (theta_end - theta_start))`` at the phase ``th`` (``mode`` 2: the piece of ``th``)."""
    if mode == 2:
        mode = phase_piece(th, ctl)
    ispan = 1.0 / (ctl[CTL_PHASE_END] - ctl[CTL_PHASE_START])
    return mode, (th - ctl[CTL_PHASE_START]) * ispan, ispan


@inline
def _shape(c: Array, tau: float, mode: int, ctl: Array, ispan: float) -> tuple[float, float, float]:
    """One output's constraint ``(h, s h', s^2 h'')`` (zeros with the controller off) from its Taylor form
    (:func:`~.bezier.short_coefficients`' layout for a degree below 8, else :func:`~.bezier.bezier_coefficients`')."""
    if ctl[CTL_ON] <= 0.5:
        return 0.0, 0.0, 0.0
    if c.shape[0] == 3 * ESTRIN_SHORT + 4:
        b, d1, d2 = bezier_short(c, tau, mode)
    else:
        b, d1, d2 = bezier(c, tau, mode)
    return b, d1 * ispan, d2 * ispan * ispan


@inline
def outputs(q: Array, dq: Array, cvec: Array, act: Array, coef: Array, ctl: Array, mode: int,
            Y: Array) -> tuple[float, float]:
    """The outputs at ``(q, dq)`` into ``Y`` (rows: ``y``, ``dy``, ``s h'`` (slope in theta), ``s^2 h''``) on the
    Bezier piece ``mode`` (:func:`phase_piece` of the state when ``mode`` is 2); returns ``(theta, dtheta)``."""
    n = q.shape[0]
    th = 0.0
    dth = 0.0
    for k in range(n):
        th += cvec[k] * q[k]
        dth += cvec[k] * dq[k]
    mode, tau, ispan = _phase(th, mode, ctl)
    for i in range(act.shape[0]):
        a = act[i]
        b, sl, s2d = _shape(coef[i], tau, mode, ctl, ispan)
        Y[0, i] = q[a] - b
        Y[1, i] = dq[a] - sl * dth
        Y[2, i] = sl
        Y[3, i] = s2d
    return th, dth


@inline
def decoupling(A: Array, n: int, cvec: Array, act: Array, Y: Array, dth: float, D: Array) -> None:
    """``[LgLfh | -Lf2h]`` into ``D`` (m x (m + 1)) from ``A`` after :func:`~.model_kernels.mass_solve`: column ``n``
    of ``A`` is ``M^-1 r``, columns ``n + 1 + j`` are ``M^-1 B e_j``; ``Y`` from :func:`outputs`."""
    m = act.shape[0]
    for j in range(m + 1):
        col = n + 1 + j if j < m else n
        cs = 0.0
        for k in range(n):
            cs += cvec[k] * A[k, col]
        for i in range(m):
            D[i, j] = A[act[i], col] - Y[2, i] * cs
    for i in range(m):
        D[i, m] = -(D[i, m] - Y[3, i] * dth * dth)


@inline
def control(model: int, n: int, cvec: Array, act: Array, Y: Array, dth: float, ctl: Array, A: Array, D: Array,
            u: Array) -> None:
    """The input ``u = LgLfh^-1 (v - Lf2h)`` of the model whose ``M^-1 [r, B]`` is in the columns ``n..n+m`` of ``A``
    (:func:`~.model_kernels.mass_solve`), torque-limited; zero with the controller off. ``model`` selects the
    generated unrolled m x m solve (:func:`~.model_kernels.small_solve`)."""
    m = act.shape[0]
    if ctl[CTL_ON] <= 0.5:
        for i in range(m):
            u[i] = 0.0
        return
    decoupling(A, n, cvec, act, Y, dth, D)
    for i in range(m):
        D[i, m] += -ctl[CTL_KP] * Y[0, i] - ctl[CTL_KD] * Y[1, i]
    small_solve(model, D)  # the generated unrolled elimination with partial pivoting
    lim = ctl[CTL_TORQUE_LIMIT] if ctl[CTL_TORQUE_LIMIT] > 0.0 else np.inf
    for i in range(m):
        u[i] = min(max(D[i, m], -lim), lim)


@inline
def _upper(i: int, j: int, n: int) -> int:
    """The position of ``M[i, j]`` in the upper triangle of ``M`` written row by row (``single_support``'s order)."""
    if i > j:
        i, j = j, i
    return i * n - (i * (i - 1)) // 2 + j - i


@inline
def exact_state(z: Array, n: int, ph: int, act: Array | tuple[int, ...], mode: int, cvec: Array, coef: Array,
                ctl: Array, xw: Array, b: Array) -> float:
    """The first half of the exact output dynamics (controller on, its model the plant's, no torque limit): the
    state ``[q, dq]`` into ``xw[:2 n]`` from the output coordinates ``z`` (:func:`to_x`) and the accelerations'
    split ``ddq = a + b ddtheta``, ``a`` into ``xw[2 n : 3 n]``, ``b`` into ``b`` (``n``); returns ``dtheta``.

    The outputs then obey ``ddy = -Kp y - Kd dy``, so ``ddq_(a_i) = ddy_i + s h_i' ddtheta + s^2 h_i'' dtheta^2`` and,
    with ``ddtheta = c . ddq``, ``c_ph ddq_ph = ddtheta - sum_i c_(a_i) ddq_(a_i)``. One pass over the outputs, no
    ``Y``: the walker's stage loop passes the model's ``n``, ``ph`` and ``act`` as constants (the loops unroll)."""
    th = z[ph]
    dth = z[n + ph]
    mode, tau, ispan = _phase(th, mode, ctl)
    kp = ctl[CTL_KP]
    kd = ctl[CTL_KD]
    d2 = dth * dth
    sq = 0.0
    sdq = 0.0
    sa = 0.0
    sb = 0.0
    for i in range(len(act)):
        a = act[i]
        bz, sl, s2d = _shape(coef[i], tau, mode, ctl, ispan)
        qa = z[a] + bz
        dqa = z[n + a] + sl * dth
        al = -kp * z[a] - kd * z[n + a] + s2d * d2
        xw[a] = qa
        xw[n + a] = dqa
        xw[2 * n + a] = al
        b[a] = sl
        ca = cvec[a]
        sq += ca * qa
        sdq += ca * dqa
        sa += ca * al
        sb += ca * sl
    icp = 1.0 / cvec[ph]
    xw[ph] = (th - sq) * icp
    xw[n + ph] = (dth - sdq) * icp
    xw[2 * n + ph] = -sa * icp
    b[ph] = (1.0 - sb) * icp
    return dth


@inline
def exact_accelerations(n: int, ph: int, act: Array | tuple[int, ...], mr: Array | tuple[float, ...], xw: Array,
                        b: Array, u: Array) -> float:
    """The second half of the exact output dynamics: from the plant's ``M`` and ``r`` in ``mr`` (``single_support``'s
    order, an array or the generated function's tuple) and :func:`exact_state`'s ``a`` (``xw[2 n : 3 n]``) and
    ``b``, the accelerations ``ddq = a + b ddtheta`` into ``xw[2 n : 3 n]`` and the input ``u``; returns
    ``ddtheta``.

    The unactuated row of ``M ddq = r + B u`` (the left annihilator of ``B``) gives ``ddtheta = (r_ph - M_ph . a) /
    (M_ph . b)``: one division, no factorisation of ``M`` and no ``m x m`` solve; ``u = (M ddq - r)_a`` is off the
    critical path."""
    k0 = n * (n + 1) // 2
    num = mr[k0 + ph]
    den = 0.0
    for j in range(n):
        mj = mr[_upper(ph, j, n)]
        num -= mj * xw[2 * n + j]
        den += mj * b[j]
    ddth = num / den
    for j in range(n):
        xw[2 * n + j] += b[j] * ddth
    for i in range(len(act)):
        a = act[i]
        acc = -mr[k0 + a]
        for j in range(n):
            acc += mr[_upper(a, j, n)] * xw[2 * n + j]
        u[i] = acc
    return ddth


@inline
def to_x(z: Array, n: int, ph: int, mode: int, cvec: Array, act: Array, coef: Array, ctl: Array, Y: Array,
         xw: Array) -> float:
    """The state ``[q, dq]`` into ``xw[:2 n]`` from the output coordinates ``z`` on the Bezier piece ``mode`` (2: the
    piece of the state), the outputs into ``Y`` (rows ``y``, ``dy``, ``s h'``, ``s^2 h''``); returns ``dtheta``.

    ``z`` has the outputs where ``q`` has the actuated coordinates and the phase ``theta = c . q`` where it has the
    unactuated one ``ph``: ``z[a_i] = y_i``, ``z[ph] = theta``, the rates likewise. Then ``q_(a_i) = y_i +
    h_i(tau(theta))`` and ``c_ph q_ph = theta - sum_i c_(a_i) q_(a_i)``."""
    th = z[ph]
    dth = z[n + ph]
    mode, tau, ispan = _phase(th, mode, ctl)
    sq = 0.0
    sdq = 0.0
    for i in range(act.shape[0]):
        a = act[i]
        b, sl, s2d = _shape(coef[i], tau, mode, ctl, ispan)
        qa = z[a] + b
        dqa = z[n + a] + sl * dth
        xw[a] = qa
        xw[n + a] = dqa
        Y[0, i] = z[a]
        Y[1, i] = z[n + a]
        Y[2, i] = sl
        Y[3, i] = s2d
        sq += cvec[a] * qa
        sdq += cvec[a] * dqa
    icp = 1.0 / cvec[ph]
    xw[ph] = (th - sq) * icp
    xw[n + ph] = (dth - sdq) * icp
    return dth


@jit
def from_x(x: Array, n: int, ph: int, cvec: Array, act: Array, coef: Array, ctl: Array, Y: Array, z: Array) -> int:
    """The output coordinates ``z`` (:func:`to_x`) of the state ``x`` (``[q, dq, E, A]``, the integrals copied;
    ``Y`` as :func:`outputs`); returns the Bezier piece of the state."""
    th, dth = outputs(x[:n], x[n:2 * n], cvec, act, coef, ctl, 2, Y)
    for i in range(act.shape[0]):
        z[act[i]] = Y[0, i]
        z[n + act[i]] = Y[1, i]
    z[ph] = th
    z[n + ph] = dth
    z[2 * n] = x[2 * n]
    z[2 * n + 1] = x[2 * n + 1]
    return phase_piece(th, ctl)


@jit
def state_of(z: Array, f: Array, n: int, ph: int, mode: int, cvec: Array, act: Array, coef: Array, ctl: Array,
             Y: Array, xw: Array) -> None:
    """``xw = [q, dq, ddq]`` at the output coordinates ``z`` with their field ``f`` (``f[n:2 n]`` the outputs' and the
    phase's accelerations)."""
    dth = to_x(z, n, ph, mode, cvec, act, coef, ctl, Y, xw)
    ddth = f[n + ph]
    s = 0.0
    for i in range(act.shape[0]):
        a = act[i]
        dd = f[n + a] + Y[2, i] * ddth + Y[3, i] * dth * dth
        xw[2 * n + a] = dd
        s += cvec[a] * dd
    xw[2 * n + ph] = (ddth - s) / cvec[ph]
