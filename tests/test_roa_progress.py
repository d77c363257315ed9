"""The RoA search's progress reports: increasing fractions ending at 1, at most every PROGRESS_PERIOD_S,
a true lower bound of the work done, and the same result with and without them."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import explorer.analysis.roa as roa
from explorer.analysis.roa import _search, region_of_attraction, roa_context
from explorer.app.catalog import shared_gait

CASES = [("scot-0.40", "fast"), ("passive-0.05", "brute")]  # flat ground; the passive gait's slope


@pytest.fixture(scope="module")
def contexts():
    return {name: roa_context(shared_gait(name)) for name, _ in CASES}


def _same(a: roa.RoAResult, b: roa.RoAResult) -> bool:
    ja, jb = a.to_json(), b.to_json()
    ja.pop("seconds"), jb.pop("seconds")
    return ja == jb


def _starts_so_far(text: str) -> int:
    m = re.search(r"(\d+) starts so far", text)
    assert m, text
    return int(m.group(1))


@pytest.mark.parametrize(("name", "method"), CASES)
def test_every_round_reports_an_increasing_fraction_ending_at_one_and_the_result_is_unchanged(
        contexts, monkeypatch, name, method):
    ctx = contexts[name]
    plain = region_of_attraction(ctx.gait, 40, intervals=2, method=method, context=ctx)
    monkeypatch.setattr(roa, "PROGRESS_PERIOD_S", 0.0)
    calls: list[tuple[float, str]] = []
    watched = region_of_attraction(ctx.gait, 40, intervals=2, method=method, context=ctx,
                                   progress=lambda f, text: calls.append((f, text)))
    assert _same(plain, watched)
    fractions = [f for f, _ in calls]
    assert fractions[-1] == 1.0 and "done" in calls[-1][1], calls[-1]
    search = [(f, text) for f, text in calls[:-1] if f > 0]
    assert all(f == 0.0 for f, _ in calls[:len(calls) - 1 - len(search)]), "a set-up stage after the search began"
    assert len(search) >= 10, f"only {len(search)} rounds reported with no throttle"
    fs = [f for f, _ in search]
    assert all(0.0 < f < 1.0 for f in fs) and all(x < y for x, y in zip(fs, fs[1:])), fs
    assert [int(re.search(r"round (\d+)", t).group(1)) for _, t in search] == list(range(1, len(search) + 1))
    assert method in search[0][1], search[0]
    # the fraction is of the most the search can take: never more than the share of the starts done
    assert all(f <= _starts_so_far(t) / plain.evaluations + 1e-12 for f, t in search), search


def test_a_tqdm_bar_and_a_fresh_context_leave_the_result_alone(contexts, capsys):
    ctx = contexts["scot-0.40"]
    plain = region_of_attraction(ctx.gait, 60, intervals=2, context=ctx)
    calls: list[tuple[float, str]] = []
    fresh = region_of_attraction(ctx.gait, 60, intervals=2, progress=lambda f, text: calls.append((f, text)))
    assert _same(plain, fresh)
    assert calls[0] == (0.0, "the closed-loop limit cycle of scot-0.40"), calls[0]
    assert any("hybrid zero dynamics" in text for f, text in calls if f == 0.0)
    assert _same(plain, region_of_attraction(ctx.gait, 60, intervals=2, context=ctx, progress=True))
    assert "RoA scot-0.40 60%" in capsys.readouterr().err


def test_the_search_reports_at_most_every_period(contexts, monkeypatch):
    """With a period longer than the search only the first round is reported (and the set-up and the end)."""
    ctx = contexts["scot-0.40"]
    monkeypatch.setattr(roa, "PROGRESS_PERIOD_S", 1e9)
    calls: list[tuple[float, str]] = []
    region_of_attraction(ctx.gait, 40, intervals=4, context=ctx, progress=lambda f, text: calls.append((f, text)))
    search = [f for f, _ in calls if 0.0 < f < 1.0]
    assert len(search) == 1 and calls[-1][0] == 1.0, calls


def test_a_bad_progress_argument_is_refused(contexts):
    with pytest.raises(TypeError, match="progress must be"):
        region_of_attraction(contexts["scot-0.40"].gait, 40, intervals=2, context=contexts["scot-0.40"],
                             progress="yes")  # type: ignore[arg-type]


def test_the_most_left_to_do_never_grows_and_bounds_every_search():
    """Synthetic oracles (column j inside for ddq2_off in (lo_j, hi_j), some past the caps, some empty): the
    starts evaluated rise, the bound on the total never rises, and it ends equal to the starts evaluated."""
    rng = np.random.default_rng(1)
    for trial in range(200):
        ncol = int(rng.integers(1, 6))
        lo_cap = -rng.uniform(0.05, 3.0, ncol)
        lo = -np.exp(rng.uniform(math.log(1e-5), math.log(4.0), ncol))
        hi = np.exp(rng.uniform(math.log(1e-5), math.log(8.0), ncol))  # past 5 rad/s: the upper search is capped
        if trial % 7 == 0:
            hi[0] = -1.0  # an empty column: its nominal start is outside

        def oracle(j, dd):
            return (dd > np.maximum(lo[j], lo_cap[j])) & (dd < hi[j])

        seen: list[tuple[int, int]] = []
        lower, upper, _capped, evals = _search(oracle, ncol, lo_cap, lambda n, most, text: seen.append((n, most)))
        done, most = zip(*seen)
        assert all(x < y for x, y in zip(done, done[1:])), seen
        assert all(x >= y for x, y in zip(most, most[1:])), seen
        assert done[-1] == most[-1] == evals, seen
        # and the progress costs the search nothing
        assert np.array_equal(_search(oracle, ncol, lo_cap)[0], lower, equal_nan=True)
        assert np.array_equal(_search(oracle, ncol, lo_cap)[1], upper, equal_nan=True)
