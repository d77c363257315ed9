"""Dormand-Prince 8(5,3) (Hairer's DOP853) building blocks for compiled (numba) integrators.

An explicit Runge-Kutta pair of order 8 with 12 stages plus the first-same-as-last evaluation
(``K[12] = f(x + h sum_j B_j K_j)``), a fifth-order error estimate blended with a third-order one
(Hairer, Norsett, Wanner, *Solving ODEs I*, section II.10), and a continuous extension of order 7
built from three more stages (``K[13..15]``). The coefficients are Hairer's (the same as scipy's
``dop853_coefficients``).

The right-hand side is the caller's: these routines only form stage inputs, the new state, the error
norm and the dense output from the stage derivatives ``K`` (rows = stages, columns = state components),
so any compiled loop can drive them without passing functions around::

    K[0] = f(x)
    for s in range(1, 12): stage_input(x, h, K, s, xs); K[s] = f(xs)
    advance(x, h, K, xn); K[12] = f(xn)
    err = error_norm(x, xn, h, K, rtol, atol, n)   # accept when err <= 1
    for s in (13, 14, 15): stage_input(x, h, K, s, xs); K[s] = f(xs)   # only for dense output
    dense_coefficients(x, xn, h, K, F); dense_eval(x, F, theta, out)
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

__all__ = ["N_STAGES", "N_STAGES_DENSE", "ORDER", "A", "B", "stage_input", "advance", "error_norm",
           "dense_coefficients", "dense_eval", "step_factor", "dense_component", "SAFETY", "FAC_MIN",
           "FAC_MAX", "NZ_START", "NZ_COL", "NZ_VAL"]

Array = NDArray[np.float64]

N_STAGES = 12  # evaluations per step (with first-same-as-last)
N_STAGES_DENSE = 16  # rows of K with the dense-output stages
ORDER = 8
# the nonzero entries of the extended tableau (rows 0-11: the 12 stages; row 12: the weights B; 13-15: the
# three extra stages of the dense output), from Hairer's DOP853 (as in scipy's dop853_coefficients)
_A_ENTRIES = (
    (1, 0, 5.26001519587677318785587544488e-2),
    (2, 0, 1.97250569845378994544595329183e-2),
    (2, 1, 5.91751709536136983633785987549e-2),
    (3, 0, 2.95875854768068491816892993775e-2),
    (3, 2, 8.87627564304205475450678981324e-2),
    (4, 0, 2.41365134159266685502369798665e-1),
    (4, 2, -8.84549479328286085344864962717e-1),
    (4, 3, 9.24834003261792003115737966543e-1),
    (5, 0, 3.7037037037037037037037037037e-2),
    (5, 3, 1.70828608729473871279604482173e-1),
    (5, 4, 1.25467687566822425016691814123e-1),
    (6, 0, 3.7109375e-2),
    (6, 3, 1.70252211019544039314978060272e-1),
    (6, 4, 6.02165389804559606850219397283e-2),
    (6, 5, -1.7578125e-2),
    (7, 0, 3.70920001185047927108779319836e-2),
    (7, 3, 1.70383925712239993810214054705e-1),
    (7, 4, 1.07262030446373284651809199168e-1),
    (7, 5, -1.53194377486244017527936158236e-2),
    (7, 6, 8.27378916381402288758473766002e-3),
    (8, 0, 6.24110958716075717114429577812e-1),
    (8, 3, -3.36089262944694129406857109825),
    (8, 4, -8.68219346841726006818189891453e-1),
    (8, 5, 2.75920996994467083049415600797e1),
    (8, 6, 2.01540675504778934086186788979e1),
    (8, 7, -4.34898841810699588477366255144e1),
    (9, 0, 4.77662536438264365890433908527e-1),
    (9, 3, -2.48811461997166764192642586468),
    (9, 4, -5.90290826836842996371446475743e-1),
    (9, 5, 2.12300514481811942347288949897e1),
    (9, 6, 1.52792336328824235832596922938e1),
    (9, 7, -3.32882109689848629194453265587e1),
    (9, 8, -2.03312017085086261358222928593e-2),
    (10, 0, -9.3714243008598732571704021658e-1),
    (10, 3, 5.18637242884406370830023853209),
    (10, 4, 1.09143734899672957818500254654),
    (10, 5, -8.14978701074692612513997267357),
    (10, 6, -1.85200656599969598641566180701e1),
    (10, 7, 2.27394870993505042818970056734e1),
    (10, 8, 2.49360555267965238987089396762),
    (10, 9, -3.0467644718982195003823669022),
    (11, 0, 2.27331014751653820792359768449),
    (11, 3, -1.05344954667372501984066689879e1),
    (11, 4, -2.00087205822486249909675718444),
    (11, 5, -1.79589318631187989172765950534e1),
    (11, 6, 2.79488845294199600508499808837e1),
    (11, 7, -2.85899827713502369474065508674),
    (11, 8, -8.87285693353062954433549289258),
    (11, 9, 1.23605671757943030647266201528e1),
    (11, 10, 6.43392746015763530355970484046e-1),
    (12, 0, 5.42937341165687622380535766363e-2),
    (12, 5, 4.45031289275240888144113950566),
    (12, 6, 1.89151789931450038304281599044),
    (12, 7, -5.8012039600105847814672114227),
    (12, 8, 3.1116436695781989440891606237e-1),
    (12, 9, -1.52160949662516078556178806805e-1),
    (12, 10, 2.01365400804030348374776537501e-1),
    (12, 11, 4.47106157277725905176885569043e-2),
    (13, 0, 5.61675022830479523392909219681e-2),
    (13, 6, 2.53500210216624811088794765333e-1),
    (13, 7, -2.46239037470802489917441475441e-1),
    (13, 8, -1.24191423263816360469010140626e-1),
    (13, 9, 1.5329179827876569731206322685e-1),
    (13, 10, 8.20105229563468988491666602057e-3),
    (13, 11, 7.56789766054569976138603589584e-3),
    (13, 12, -8.298e-3),
    (14, 0, 3.18346481635021405060768473261e-2),
    (14, 5, 2.83009096723667755288322961402e-2),
    (14, 6, 5.35419883074385676223797384372e-2),
    (14, 7, -5.49237485713909884646569340306e-2),
    (14, 10, -1.08347328697249322858509316994e-4),
    (14, 11, 3.82571090835658412954920192323e-4),
    (14, 12, -3.40465008687404560802977114492e-4),
    (14, 13, 1.41312443674632500278074618366e-1),
    (15, 0, -4.28896301583791923408573538692e-1),
    (15, 5, -4.69762141536116384314449447206),
    (15, 6, 7.68342119606259904184240953878),
    (15, 7, 4.06898981839711007970213554331),
    (15, 8, 3.56727187455281109270669543021e-1),
    (15, 12, -1.39902416515901462129418009734e-3),
    (15, 13, 2.9475147891527723389556272149),
    (15, 14, -9.15095847217987001081870187138),
)
_E5_ENTRIES = (
    (0, 0.1312004499419488073250102996e-1),
    (5, -0.1225156446376204440720569753e+1),
    (6, -0.4957589496572501915214079952),
    (7, 0.1664377182454986536961530415e+1),
    (8, -0.3503288487499736816886487290),
    (9, 0.3341791187130174790297318841),
    (10, 0.8192320648511571246570742613e-1),
    (11, -0.2235530786388629525884427845e-1),
)
# B - (the third-order weights), nonzero only at stages 0, 8, 11 beyond B itself
_E3_SUBTRACT = (
    (0, 0.244094488188976377952755905512),
    (8, 0.733846688281611857341361741547),
    (11, 0.220588235294117647058823529412e-1),
)
_D_ENTRIES = (
    (0, 0, -0.84289382761090128651353491142e+1),
    (0, 5, 0.56671495351937776962531783590),
    (0, 6, -0.30689499459498916912797304727e+1),
    (0, 7, 0.23846676565120698287728149680e+1),
    (0, 8, 0.21170345824450282767155149946e+1),
    (0, 9, -0.87139158377797299206789907490),
    (0, 10, 0.22404374302607882758541771650e+1),
    (0, 11, 0.63157877876946881815570249290),
    (0, 12, -0.88990336451333310820698117400e-1),
    (0, 13, 0.18148505520854727256656404962e+2),
    (0, 14, -0.91946323924783554000451984436e+1),
    (0, 15, -0.44360363875948939664310572000e+1),
    (1, 0, 0.10427508642579134603413151009e+2),
    (1, 5, 0.24228349177525818288430175319e+3),
    (1, 6, 0.16520045171727028198505394887e+3),
    (1, 7, -0.37454675472269020279518312152e+3),
    (1, 8, -0.22113666853125306036270938578e+2),
    (1, 9, 0.77334326684722638389603898808e+1),
    (1, 10, -0.30674084731089398182061213626e+2),
    (1, 11, -0.93321305264302278729567221706e+1),
    (1, 12, 0.15697238121770843886131091075e+2),
    (1, 13, -0.31139403219565177677282850411e+2),
    (1, 14, -0.93529243588444783865713862664e+1),
    (1, 15, 0.35816841486394083752465898540e+2),
    (2, 0, 0.19985053242002433820987653617e+2),
    (2, 5, -0.38703730874935176555105901742e+3),
    (2, 6, -0.18917813819516756882830838328e+3),
    (2, 7, 0.52780815920542364900561016686e+3),
    (2, 8, -0.11573902539959630126141871134e+2),
    (2, 9, 0.68812326946963000169666922661e+1),
    (2, 10, -0.10006050966910838403183860980e+1),
    (2, 11, 0.77771377980534432092869265740),
    (2, 12, -0.27782057523535084065932004339e+1),
    (2, 13, -0.60196695231264120758267380846e+2),
    (2, 14, 0.84320405506677161018159903784e+2),
    (2, 15, 0.11992291136182789328035130030e+2),
    (3, 0, -0.25693933462703749003312586129e+2),
    (3, 5, -0.15418974869023643374053993627e+3),
    (3, 6, -0.23152937917604549567536039109e+3),
    (3, 7, 0.35763911791061412378285349910e+3),
    (3, 8, 0.93405324183624310003907691704e+2),
    (3, 9, -0.37458323136451633156875139351e+2),
    (3, 10, 0.10409964950896230045147246184e+3),
    (3, 11, 0.29840293426660503123344363579e+2),
    (3, 12, -0.43533456590011143754432175058e+2),
    (3, 13, 0.96324553959188282948394950600e+2),
    (3, 14, -0.39177261675615439165231486172e+2),
    (3, 15, -0.14972683625798562581422125276e+3),
)

A = np.zeros((N_STAGES_DENSE, N_STAGES_DENSE))
for _i, _j, _v in _A_ENTRIES:
    A[_i, _j] = _v
B = A[N_STAGES, :N_STAGES].copy()
# the nonzero entries of A row by row (compressed sparse rows: row s is NZ_COL/NZ_VAL[NZ_START[s]:NZ_START[s + 1]]):
# a loop over a row of A testing each entry for zero costs a mispredicted branch per zero (a third of the
# walker's time when it did)
NZ_START = np.zeros(N_STAGES_DENSE + 1, dtype=np.int64)
for _i in range(N_STAGES_DENSE):
    NZ_START[_i + 1] = NZ_START[_i] + np.count_nonzero(A[_i])
NZ_COL = np.concatenate([np.flatnonzero(A[_i]) for _i in range(N_STAGES_DENSE)]).astype(np.int64)
NZ_VAL = np.concatenate([A[_i][A[_i] != 0.0] for _i in range(N_STAGES_DENSE)])
E5 = np.zeros(N_STAGES + 1)
for _i, _v in _E5_ENTRIES:
    E5[_i] = _v
E3 = np.zeros(N_STAGES + 1)
E3[:N_STAGES] = B
for _i, _v in _E3_SUBTRACT:
    E3[_i] -= _v
D = np.zeros((4, N_STAGES_DENSE))
for _i, _j, _v in _D_ENTRIES:
    D[_i, _j] = _v

_jit = numba.njit(cache=True, fastmath=False)


@_jit
def stage_input(x: Array, h: float, K: Array, s: int, out: Array) -> None:
    """``out = x + h sum_{j < s} A[s, j] K[j]`` (the state at which stage ``s`` is evaluated)."""
    n = out.shape[0]
    for i in range(n):
        out[i] = x[i]
    for k in range(NZ_START[s], NZ_START[s + 1]):
        j = NZ_COL[k]
        ha = h * NZ_VAL[k]
        for i in range(n):
            out[i] += ha * K[j, i]


@_jit
def advance(x: Array, h: float, K: Array, xn: Array) -> None:
    """The eighth-order solution ``xn = x + h sum_j B_j K_j``."""
    stage_input(x, h, K, N_STAGES, xn)


# the stages in the error estimates (the other entries of E5 and E3 are zero)
_EJ = (0, 5, 6, 7, 8, 9, 10, 11)
assert tuple(np.flatnonzero(E5)) == _EJ and tuple(np.flatnonzero(E3)) == _EJ


@numba.njit(cache=True, fastmath={"contract"}, inline="always")
def _estimate(E: Array, K: Array, i: int) -> float:
    """``sum_j E[j] K[j, i]`` over the nonzero ``E[j]`` (:data:`_EJ`), as two independent sums."""
    a = E[0] * K[0, i] + E[5] * K[5, i] + E[6] * K[6, i] + E[7] * K[7, i]
    b = E[8] * K[8, i] + E[9] * K[9, i] + E[10] * K[10, i] + E[11] * K[11, i]
    return a + b


@numba.njit(cache=True, fastmath={"contract"}, inline="always")  # once per step, in the callers' loop
def error_norm(x: Array, xn: Array, h: float, K: Array, rtol: float, atol: float, n: int) -> float:
    """Hairer's blended RMS error norm over the first ``n`` components (``K[12] = f(xn)`` needed):
    ``|h| e5^2 / sqrt((e5^2 + 0.01 e3^2) n)``, each ``e`` scaled by ``atol + rtol max(|x|, |xn|)``.

    The next step waits on this (the step size comes from it), so the estimates' sums are short and skip the
    zero weights."""
    e5 = 0.0
    e3 = 0.0
    for i in range(n):
        isc = 1.0 / (atol + rtol * max(abs(x[i]), abs(xn[i])))
        a5 = _estimate(E5, K, i) * isc
        a3 = _estimate(E3, K, i) * isc
        e5 += a5 * a5
        e3 += a3 * a3
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / np.sqrt((e5 + 0.01 * e3) * n)


SAFETY = 0.9  # Hairer's
FAC_MIN = 0.2
# at most doubling: the blended estimate is erratic on the walking gaits (it can pass near zero), and a larger growth
# was often rejected next (with 0.8 and 3 before: 479 instead of 407 evaluations a walking step on scot-0.50)
FAC_MAX = 2.0


@_jit
def step_factor(err: float, rejected: bool) -> float:
    """Step-size factor ``SAFETY err^(-1/8)`` in ``[FAC_MIN, FAC_MAX]`` (at most 1 right after a rejection); the
    eighth root by three square roots (shorter than ``pow`` on the path to the next step)."""
    top = 1.0 if rejected else FAC_MAX
    if err == 0.0:
        return top
    return max(FAC_MIN, min(top, SAFETY / np.sqrt(np.sqrt(np.sqrt(err)))))


@_jit
def dense_coefficients(x: Array, xn: Array, h: float, K: Array, F: Array) -> None:
    """Coefficients ``F`` (7 rows) of the order-7 continuous extension on ``[t, t + h]``; ``K[13..15]``
    must hold the three dense-output stages and ``K[12] = f(xn)``."""
    n = x.shape[0]
    for i in range(n):
        dx = xn[i] - x[i]
        F[0, i] = dx
        F[1, i] = h * K[0, i] - dx
        F[2, i] = 2.0 * dx - h * (K[N_STAGES, i] + K[0, i])
        for r in range(4):
            acc = 0.0
            for j in range(N_STAGES_DENSE):
                d = D[r, j]
                if d != 0.0:
                    acc += d * K[j, i]
            F[3 + r, i] = h * acc


@_jit
def dense_eval(x: Array, F: Array, th: float, out: Array) -> None:
    """The continuous extension at ``t + th h`` (``th`` in ``[0, 1]``), written into ``out``."""
    n = out.shape[0]
    s = 1.0 - th
    for i in range(n):
        y = 0.0
        for r in range(6, -1, -1):
            y += F[r, i]
            y *= th if (6 - r) % 2 == 0 else s
        out[i] = x[i] + y


@_jit
def dense_component(x: Array, F: Array, th: float, i: int) -> tuple[float, float]:
    """Component ``i`` of the continuous extension at ``th`` and its derivative with respect to ``th``
    (divide by ``h`` for the time derivative)."""
    s = 1.0 - th
    y = 0.0
    dy = 0.0
    for r in range(6, -1, -1):
        y += F[r, i]
        if (6 - r) % 2 == 0:
            dy = dy * th + y
            y *= th
        else:
            dy = dy * s - y
            y *= s
    return x[i] + y, dy
