"""The batched RoAs of the correlation (one search over every instant's columns) against the per-phase path
(one region_of_attraction call per instant): the same bounds, rho and study figures, bitwise, on two grid gaits
of the feasible grid at the study's resolution."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from explorer.analysis.correlation import gait_correlation, phase_bounds
from explorer.analysis.gait_figures import FigureSettings, gait_figures
from explorer.analysis.roa import region_of_attraction, roa_context
from explorer.gait import parse_gait_text

DATA = Path(__file__).resolve().parent / "data" / "correlation"
GAITS = ("scot_56_32.json", "scot_81_43.json")


def _gait(name: str):
    return parse_gait_text((DATA / name).read_text(), source=name)


@pytest.mark.parametrize("name", GAITS)
def test_batch_rho_is_the_per_phase_rho_bitwise(name):
    g = _gait(name)
    ctx = roa_context(g)
    new = gait_correlation(g, instants=100, intervals=100, context=ctx)
    old = gait_correlation(g, instants=100, intervals=100, context=ctx, method="per-phase")
    assert new.bound.tobytes() == old.bound.tobytes()
    assert np.isfinite(new.bound).sum() >= 90  # the gaits have an RoA at (almost) every instant
    assert (new.rho, new.p_value, new.rho_signed, new.p_signed) == (old.rho, old.p_value, old.rho_signed,
                                                                    old.p_signed)
    assert new.coupling.tobytes() == old.coupling.tobytes() and new.left_out == old.left_out


def test_phase_bounds_match_region_of_attraction_at_other_ranges_and_refuse_bad_input():
    g = _gait(GAITS[0])
    ctx = roa_context(g)
    phases = np.array([0.0, 13.7, 50.0, 99.5, 100.0])
    for range_, intervals in ((0.02, 100), (0.005, 7)):
        got = phase_bounds(ctx, phases, range_=range_, intervals=intervals)
        want = [region_of_attraction(g, float(p), range_=range_, intervals=intervals, context=ctx).tightest_bound
                for p in phases]
        assert got.tobytes() == np.array(want).tobytes()
    with pytest.raises(ValueError, match="percentage"):
        phase_bounds(ctx, np.array([101.0]))
    with pytest.raises(ValueError, match="intervals"):
        phase_bounds(ctx, phases, intervals=0)
    with pytest.raises(ValueError, match="method"):
        gait_correlation(g, method="other")


def test_study_figures_are_the_same_on_both_paths():
    g = _gait(GAITS[1])
    s = FigureSettings(terrains=2, steps=50)
    new = gait_figures(g, s)
    old = gait_figures(g, s, method="per-phase")
    assert new.keys() == old.keys()
    for k in new:
        if k != "seconds":
            a, b = new[k], old[k]
            assert a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b)), k
