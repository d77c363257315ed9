"""The fast RoA (thresholds on the start's energy, the search compiled) against the step-by-step zero dynamics
and the compiled walker, at gaits solved here (not the built-in ones)."""

from __future__ import annotations

import numpy as np
import pytest
from utils import boundary_probes

from explorer.analysis import fast_roa
from explorer.analysis.roa import (
    TOLERANCE,
    _brute_oracle,
    _fast_oracle,
    _search,
    _stepwise_oracle,
    region_of_attraction,
    roa_context,
)
from explorer.optimize import optimize_gait

NEW = {"scot-0.35-D0.35": dict(speed=0.35, step_length=0.35, objective="scot"),
       "torque2-0.45": dict(speed=0.45, objective="torque2")}


@pytest.fixture(scope="module")
def contexts():
    out = {}
    for name, kw in NEW.items():
        r = optimize_gait(name=name, **kw)
        assert r.success, r.message
        out[name] = roa_context(r.gait)
    return out


@pytest.mark.parametrize("name", list(NEW))
def test_fast_boundaries_are_where_the_walker_changes_at_new_gaits(contexts, name):
    """At 20 % and 80 %, three offsets: 2 tolerances inside each fast boundary the walker converges,
    2.01 tolerances outside it does not (the fast path is exact up to the bisection tolerance)."""
    ctx = contexts[name]
    for phase in (20, 80):
        r = region_of_attraction(ctx.gait, phase, intervals=2, context=ctx)
        q2c = r.nominal_q2 + r.dq2_offsets
        brute = _brute_oracle(ctx, q2c, np.full(len(q2c), r.nominal_dq2))
        js, dd = boundary_probes(r.lower, r.upper, TOLERANCE)
        assert js.size, f"{name} {phase}%: empty region"
        res = brute(js, dd)
        assert np.all(res[0::2]), f"{name} {phase}%: a start inside a fast boundary falls in the walker"
        assert not np.any(res[1::2]), f"{name} {phase}%: a start outside a fast boundary converges in the walker"


@pytest.mark.parametrize("name", list(NEW))
def test_compiled_search_equals_the_step_by_step_search(contexts, name):
    """The whole search compiled around the threshold oracle gives the very boundaries (and number of starts)
    of the Python search around the step-by-step zero-dynamics oracle."""
    ctx = contexts[name]
    for phase in (0, 50):
        r = region_of_attraction(ctx.gait, phase, intervals=6, context=ctx)
        q2c = r.nominal_q2 + r.dq2_offsets
        dq2c = np.full(len(q2c), r.nominal_dq2)
        lo, hi, capped, evals = _search(_stepwise_oracle(ctx, q2c, dq2c), len(q2c), -dq2c)
        assert np.array_equal(lo, r.lower, equal_nan=True) and np.array_equal(hi, r.upper, equal_nan=True)
        assert capped == r.capped and evals == r.evaluations
        assert np.all(np.isfinite(r.lower)) and r.tightest_bound < 0


def test_threshold_oracle_equals_step_by_step_at_scattered_and_near_stall_starts(contexts):
    """Random starts over the whole searched range, and starts packed just above the lower boundary where
    the step all but stalls (the step-time rule and its bounds decide there)."""
    ctx = contexts["scot-0.35-D0.35"]
    rng = np.random.default_rng(3)
    for phase in (10, 45):
        r = region_of_attraction(ctx.gait, phase, intervals=4, context=ctx)
        q2c = r.nominal_q2 + r.dq2_offsets
        dq2c = np.full(len(q2c), r.nominal_dq2)
        js = rng.integers(0, len(q2c), 60)
        dd = rng.uniform(-r.nominal_dq2 * 1.05, 1.0, 60)
        near = np.arange(len(q2c)).repeat(8)
        dd_near = r.lower[near] - np.tile(np.geomspace(1e-9, 3e-4, 8), len(q2c))
        J, D = np.concatenate([js, near]), np.concatenate([dd, dd_near])
        fast = _fast_oracle(ctx, q2c, dq2c)(J, D)
        step = _stepwise_oracle(ctx, q2c, dq2c)(J, D)
        assert np.array_equal(fast, step), np.nonzero(fast != step)
        assert fast.any() and not fast.all()


def test_step_time_bounds_decide_as_the_exact_sum(contexts):
    """Near a stall (e just above -min W) the blockwise bounds and their refinement agree with the step
    kernel's sum on which side of 3 T the step time is, over energies spanning the transition."""
    ctx = contexts["torque2-0.45"]
    tab = ctx.fast
    q2n, dq2n = ctx.nominal(30)
    col = fast_roa.columns(tab, np.array([q2n]), np.array([dq2n]))[0]
    zd = tab.zd
    e_stall = -col[fast_roa._C_MINW]
    hits = {True: 0, False: 0}
    for de in np.geomspace(1e-14, 1e2, 200) * max(1.0, abs(e_stall)):
        e = e_stall + de
        zeta0 = e + col[fast_roa._C_W0]
        if zeta0 <= 0 or (e + col[fast_roa._C_WIG]) + col[fast_roa._C_PART] <= 0:
            continue
        exact = fast_roa._time_exact(e, zeta0, col, zd.q, zd.W, zd.I) < zd.t_max
        ok = fast_roa._time_ok(e, zeta0, col, zd.q, zd.W, zd.I, tab.block_I, tab.block_Wmin, tab.block_Wmax,
                               tab.block_Wmean, tab.apex, zd.t_max)
        assert ok == exact, de
        hits[exact] += 1
    assert hits[True] and hits[False], hits
