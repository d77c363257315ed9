"""The closed loop of the two-link walker on its generated scalar kernels (:mod:`explorer.generated.two_link_walker`).

The generated kernels (single-support dynamics, ground reaction, swing foot, landmarks, outputs, impact) take the
sines and cosines of the coordinates; here they are composed into what the integrator evaluates ~400 times a
walking step, each Runge-Kutta stage waiting on the last, so it is written for latency:

- :func:`field` takes scalars and is inlined into the walker's stage loops; the flags ``exact`` and ``estrin`` are
  constants there (a branch on a run-time flag cost ~7 ns of ~35);
- :func:`explorer.kernel.trig.sincos` is inlined (14 ns for the C library's two calls, 9 ns);
- the constraint is evaluated by Estrin's scheme (:mod:`explorer.kernel.bezier`);
- FMA contraction and NumPy's error model (no zero-division checks).

The sines and cosines the field computes are handed on in the state record ``xq`` (layout ``XQ_*``), so the guard
and the normal force at an accepted step need no trigonometric call (:func:`foot_xq`, :func:`fn_xq`).

Layouts: the parameters ``p`` (``P_*``), the controller settings ``ctl`` (``CTL_*``) and ``xq`` (``XQ_*``) are the
generated module's constants.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

import explorer.generated.two_link_walker as gen

from ..generated.two_link_walker import (
    CTL_KD,
    CTL_KP,
    CTL_ON,
    CTL_TORQUE_LIMIT,
    NOUT,
    OUT_FN,
    OUT_FT,
    OUT_POINTS,
    OUT_S,
    OUT_U,
    P_GAMMA,
    XQ_DDQ,
    XQ_DQ,
    XQ_Q,
    XQ_TRIG,
)
from .bezier import bezier_coefficients, bezier_piece, constraint
from .jit import inline, jit
from .trig import sincos

__all__ = ["single_support", "single_support_coefficients", "single_support_hoisted",
           "ground_reaction", "swing_foot", "points", "outputs", "total_weight", "impact",
           "drift", "hzd", "closed_loop", "closed_loop_s", "field", "rhs", "set_xq", "foot_xq", "fn_xq",
           "guard_at", "outputs_kernel", "constraint_kernel", "tan_slope", "B_VALUE", "B_SLOPE", "B_CURVATURE"]

Array = NDArray[np.float64]

single_support = inline(gen.single_support)
#: the parameter-only values of :func:`single_support` (a tuple, computed once per walking step) and the rest of it
single_support_coefficients = inline(gen.single_support_coefficients)
single_support_hoisted = inline(gen.single_support_hoisted)
ground_reaction = inline(gen.ground_reaction)
swing_foot = inline(gen.swing_foot)
points = inline(gen.points)
outputs = inline(gen.outputs)
total_weight = jit(gen.total_weight)
_impact_matrices = inline(gen.impact_matrices)
_impact = inline(gen.impact)


@jit
def impact(x: Array, p: Array, W: Array, out: Array) -> None:
    """The impact and leg swap at the pre-impact state ``x`` into ``out`` (layout ``IMPACT_*``; ``W`` a workspace
    of shape ``IMPACT_WORKSPACE``)."""
    _impact(_impact_matrices(np.sin(x[0]), np.cos(x[0]), np.sin(x[1]), np.cos(x[1]), p), x, W, out)


@inline
def tan_slope(p: Array) -> float:
    """The tangent of the ground slope (the guard's)."""
    return np.tan(p[P_GAMMA])


@inline
def drift(s1: float, c1: float, s2: float, c2: float, dq1: float, dq2: float,
          p: Array) -> tuple[float, float, float, float, float, float]:
    """The single support without divisions: ``(N1, N2, M12, M22, det M, coupling)`` with ``M^-1 (-C dq - G) = N /
    det M`` and ``M^-1 B = [M22, -M12] / det M`` (``B = [1, 0]``)."""
    M11, M12, M22, r1, r2, cp = single_support(s1, c1, s2, c2, dq1, dq2, p)
    return M22 * r1 - M12 * r2, M11 * r2 - M12 * r1, M12, M22, M11 * M22 - M12 * M12, cp


@inline
def hzd(s1: float, c1: float, s2: float, c2: float, y: float, dq1: float, dq2: float, sl: float, s2d: float,
        p: Array, pc: Array, ctl: Array) -> tuple[float, float, float, float, float, float, float]:
    """The general closed loop at a state with output ``y = q1 - b`` (slope ``sl = db/dq2``, curvature ``s2d``):
    ``(ddq1, ddq2, u, M12, M22, det M, coupling)``, the HZD law from the controller's model ``pc``, torque-limited,
    the plant's ``p``. Two divisions on the critical path: with ``f = N / det``, ``g = [M22, -M12] / det``
    (controller's model), ``u = (-Kp y - Kd dy - Lf2h) / LgLfh = ((v + s2d dq2^2) det - N1 + sl N2) / (M22 + sl
    M12)``.

    Branch-free: the control law is evaluated even when the controller is off and then selected; a branch on these
    flags costs more latency than the arithmetic it skips (measured: 79 ns against 53 ns per evaluation)."""
    N0, N1, M12, M22, det, cp = drift(s1, c1, s2, c2, dq1, dq2, p)
    cN0, cN1, cM12, cM22, cdet, _ccp = drift(s1, c1, s2, c2, dq1, dq2, pc)
    v = -ctl[CTL_KP] * y - ctl[CTL_KD] * (dq1 - sl * dq2)
    u = ((v + s2d * dq2 * dq2) * cdet - cN0 + sl * cN1) / (cM22 + sl * cM12)
    lim = ctl[CTL_TORQUE_LIMIT] if ctl[CTL_TORQUE_LIMIT] > 0.0 else np.inf
    u = min(max(u, -lim), lim)
    u = u if ctl[CTL_ON] > 0.5 else 0.0
    idet = 1.0 / det
    return (N0 + M22 * u) * idet, (N1 - M12 * u) * idet, u, M12, M22, det, cp


@inline
def closed_loop_s(q1: float, q2: float, dq1: float, dq2: float, mode: int, p: Array, pc: Array, ctl: Array,
                  coef: Array) -> tuple[float, float, float, float, float, float, float]:
    """``(ddq1, ddq2, u, M12, M22, det M, coupling)`` at ``x`` on the Bezier piece ``mode`` (``coef`` from
    :func:`~explorer.kernel.bezier.bezier_coefficients`)."""
    s1 = np.sin(q1)
    c1 = np.cos(q1)
    s2 = np.sin(q2)
    c2 = np.cos(q2)
    b, sl, s2d = constraint(coef, q2, mode, ctl, False)
    return hzd(s1, c1, s2, c2, q1 - b, dq1, dq2, sl, s2d, p, pc, ctl)


@jit
def closed_loop(x: Array, mode: int, p: Array, pc: Array, ctl: Array,
                coef: Array) -> tuple[float, float, float, float, float, float, float]:
    """:func:`closed_loop_s` at the state array ``x``."""
    return closed_loop_s(x[0], x[1], x[2], x[3], mode, p, pc, ctl, coef)


@inline
def field(y: float, q2: float, dy: float, dq2: float, mode: int, exact: bool, estrin: bool, p: Array, kp: Any,
          pc: Array, ctl: Array, coef: Array) -> tuple[float, float, float, float, float, float, float, float, float,
                                                       float, float]:
    """The closed loop in the output coordinates ``z = [y, q2, dy, dq2]`` (``y = q1 - b(tau(q2))``):
    ``(ddy, ddq2, u dq1, coupling, q1, dq1, ddq1, sin q1, cos q1, sin q2, cos q2)``.

    ``exact`` (controller on, its model the plant's, no torque limit): feedback linearisation makes the output
    dynamics exactly ``ddy = -Kp y - Kd dy``, and the unactuated row of ``M ddq = r + B u`` with ``ddq1 = s2d dq2^2
    + sl ddq2 + ddy`` gives ``ddq2 = (r2 - M12 (s2d dq2^2 + ddy)) / (M22 + M12 sl)``: one division, no ``det M``;
    ``u = M11 ddq1 + M12 ddq2 - r1`` is off the critical path. Otherwise :func:`hzd` and ``ddy = ddq1 - s2d dq2^2 -
    sl ddq2``. With the controller off the walker passes a zero ``coef`` (``y = q1``). ``estrin``: ``coef`` has the
    layout of a constraint of degree < 16 (:func:`~explorer.kernel.bezier.bezier16`). ``kp`` is
    :func:`single_support_coefficients` of ``p`` (the exact field's single support takes its parameter-only values
    from it: in a tuple they stay in registers across the stages; the general one reads ``p`` and ``pc``)."""
    b, sl, s2d = constraint(coef, q2, mode, ctl, estrin)
    q1 = y + b
    dq1 = dy + sl * dq2
    s1, c1 = sincos(q1)
    s2, c2 = sincos(q2)
    if exact:
        M11, M12, M22, r1, r2, cp = single_support_hoisted(s1, c1, s2, c2, dq1, dq2, kp)
        ddy = -ctl[CTL_KP] * y - ctl[CTL_KD] * dy
        acc = s2d * dq2 * dq2 + ddy
        ddq2 = (r2 - M12 * acc) / (M22 + M12 * sl)
        ddq1 = acc + sl * ddq2
        u = M11 * ddq1 + M12 * ddq2 - r1
    else:
        ddq1, ddq2, u, _M12, _M22, _det, cp = hzd(s1, c1, s2, c2, y, dq1, dq2, sl, s2d, p, pc, ctl)
        ddy = ddq1 - s2d * dq2 * dq2 - sl * ddq2
    return ddy, ddq2, u * dq1, cp, q1, dq1, ddq1, s1, c1, s2, c2


@inline
def set_xq(xq: Array, q1: float, q2: float, dq1: float, dq2: float, ddq1: float, ddq2: float, s1: float,
           c1: float, s2: float, c2: float) -> None:
    """The state record ``xq`` (layout ``XQ_*``)."""
    xq[XQ_Q] = q1
    xq[XQ_Q + 1] = q2
    xq[XQ_DQ] = dq1
    xq[XQ_DQ + 1] = dq2
    xq[XQ_DDQ] = ddq1
    xq[XQ_DDQ + 1] = ddq2
    xq[XQ_TRIG] = s1
    xq[XQ_TRIG + 1] = c1
    xq[XQ_TRIG + 2] = s2
    xq[XQ_TRIG + 3] = c2


@jit
def rhs(z: Array, mode: int, exact: bool, p: Array, pc: Array, ctl: Array, coef: Array, out: Array,
        xq: Array) -> None:
    """The augmented field ``(dy, dq2, ddy, ddq2, u dq1, coupling)`` at ``z`` into ``out``, and the state in the
    original coordinates into ``xq``."""
    ddy, ddq2, pw, cp, q1, dq1, ddq1, s1, c1, s2, c2 = field(z[0], z[1], z[2], z[3], mode, exact, False, p,
                                                              single_support_coefficients(p), pc, ctl, coef)
    out[0] = z[2]
    out[1] = z[3]
    out[2] = ddy
    out[3] = ddq2
    out[4] = pw
    out[5] = cp
    set_xq(xq, q1, z[1], dq1, z[3], ddq1, ddq2, s1, c1, s2, c2)


@inline
def foot_xq(xq: Array, p: Array, tg: float) -> tuple[float, float, float, float, float]:
    """Swing foot ``(x, y, vx, vy, height above the slope's line)`` from ``xq`` (no trigonometric call; ``tg`` the
    tangent of the slope)."""
    return swing_foot(xq[XQ_TRIG], xq[XQ_TRIG + 1], xq[XQ_TRIG + 2], xq[XQ_TRIG + 3], xq[XQ_DQ], xq[XQ_DQ + 1], p,
                      tg)


@inline
def fn_xq(xq: Array, p: Array) -> float:
    """The normal force ``Fn`` on the stance foot from ``xq`` (its accelerations included)."""
    _ft, fn = ground_reaction(xq[XQ_TRIG], xq[XQ_TRIG + 1], xq[XQ_TRIG + 2], xq[XQ_TRIG + 3], xq[XQ_DQ],
                              xq[XQ_DQ + 1], xq[XQ_DDQ], xq[XQ_DDQ + 1], p)
    return fn


@jit
def guard_at(z: Array, mode: int, ctl: Array, coef: Array, p: Array, tg: float, step_height: float) -> float:
    """The guard ``height - step_height`` at a state ``z`` in output coordinates."""
    b, _sl, _s2d = constraint(coef, z[1], mode, ctl, False)
    s1, c1 = sincos(z[0] + b)
    s2, c2 = sincos(z[1])
    return swing_foot(s1, c1, s2, c2, 0.0, 0.0, p, tg)[4] - step_height


B_VALUE, B_SLOPE, B_CURVATURE = range(3)  # the columns of constraint_kernel's rows


@jit
def constraint_kernel(Q2: Array, ctl: Array, alpha: Array) -> Array:
    """Rows ``[b, db/dq2, d2b/dq2^2]`` (columns :data:`B_VALUE`, :data:`B_SLOPE`, :data:`B_CURVATURE`) of the
    constraint at the stance angles ``Q2``, on the piece the walker uses
    there (:func:`~explorer.kernel.bezier.bezier_piece`); zeros without a controller (where the walker's ``y`` is
    ``q1``)."""
    out = np.zeros((Q2.shape[0], 3))
    if ctl[CTL_ON] <= 0.5:
        return out
    coef = bezier_coefficients(alpha)
    for k in range(Q2.shape[0]):
        out[k, B_VALUE], out[k, B_SLOPE], out[k, B_CURVATURE] = constraint(coef, Q2[k], bezier_piece(Q2[k], ctl), ctl,
                                                                          False)
    return out


@jit
def outputs_kernel(X: Array, p: Array, pc: Array, ctl: Array, alpha: Array) -> Array:
    """Rows of ``OUT_COLUMNS`` (the input, the ground reaction, s, w, the coupling coefficients, the landmarks) at
    the states ``X[k] = [q1, q2, dq1, dq2]``."""
    out = np.zeros((X.shape[0], NOUT))
    coef = bezier_coefficients(alpha)
    for k in range(X.shape[0]):
        x = X[k]
        a0, a1, u, _m12, _m22, _det, _c = closed_loop(x, bezier_piece(x[1], ctl), p, pc, ctl, coef)
        s1, c1, s2, c2 = np.sin(x[0]), np.cos(x[0]), np.sin(x[1]), np.cos(x[1])
        Ft, Fn = ground_reaction(s1, c1, s2, c2, x[2], x[3], a0, a1, p)
        out[k, OUT_U] = u
        out[k, OUT_FN] = Fn
        out[k, OUT_FT] = Ft
        o = outputs(s1, c1, s2, c2, x[2], x[3], p)
        for i in range(len(o)):
            out[k, OUT_S + i] = o[i]
        pts = points(s1, c1, s2, c2, p)
        for i in range(len(pts)):
            out[k, OUT_POINTS + i] = pts[i]
    return out
