"""Passive knees (issue #16, item 6): B2 and B4 along the five-link SCOT gait's configuration trajectory vanish for
the five-link model (one uncontrolled direction) and not for the passive-knee model, as the generated code says."""

from __future__ import annotations

import numpy as np

from explorer.analysis.passive_knees import ACTIVE, PASSIVE, passive_knee_coupling, plot
from explorer.model import load_model
from explorer.model_gait import load_model_gait


def test_b2_b4_vanish_with_one_uncontrolled_direction_and_not_with_passive_knees(tmp_path):
    r = passive_knee_coupling()
    gait = load_model_gait("scot-0.50", ACTIVE)
    assert r.B2.shape == (len(gait.t), 2, 3, 3) and r.B4.shape == (len(gait.t), 3, 3, 3)
    assert np.abs(r.B2_active).max() < 1e-12 and np.abs(r.B4_active).max() < 1e-12
    assert np.abs(r.B2).max() > 0.05 and np.abs(r.B4).max() > 0.05
    # antisymmetric in the uncontrolled pair (the complement Yp is orthonormal)
    assert np.allclose(r.B2, -np.swapaxes(r.B2, 2, 3), atol=1e-12)
    assert np.allclose(r.B4, -np.swapaxes(r.B4, 2, 3), atol=1e-12)
    # against the generated functions at one node, and the ds/dt terms from the generated velocities
    passive = load_model(PASSIVE)
    p = passive.parameters(dict(gait.parameters))
    k = len(gait.t) // 3
    _, b2, _, b4, _ = passive.module.coupling_coefficients(gait.q[k], p)
    assert np.array_equal(r.B2[k], b2) and np.array_equal(r.B4[k], b4)
    w, s = passive.module.velocities(gait.q[k], gait.dq[k], p)
    expect = -sum(w[a] * s[i] * b2[a, i, :] for a in range(2) for i in range(3))
    assert np.allclose(r.term2[k], expect, rtol=1e-12, atol=1e-14)
    out = plot(r, tmp_path / "pk.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
