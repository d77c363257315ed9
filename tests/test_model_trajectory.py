"""explorer.model_trajectory: what the app shows of an n-DOF walk, against the generated model and the gait."""

from __future__ import annotations

import numpy as np
import pytest

from explorer.model import load_model
from explorer.model_gait import load_model_gait
from explorer.model_trajectory import gait_step_trajectory, quantities_at, walked_trajectory


@pytest.mark.parametrize("model,name", [("three-link", "scot-0.70"), ("five-link", "scot-0.50")])
def test_the_closed_loop_walk_samples_agree_with_the_generated_model(model, name):
    gait = load_model_gait(name, model)
    tr = walked_trajectory(gait, 3)
    assert tr.steps_completed == 3 and not tr.fell and "closed-loop" in tr.source
    assert np.all(np.diff(tr.t) > 0)
    assert tr.duration == pytest.approx(3 * gait.figures["step_period"], rel=1e-3)
    nm = load_model(model)
    mod, p = nm.module, nm.parameters(dict(gait.parameters))
    k = len(tr.t) // 2
    step = int(tr.step[k])
    foot = tr.points[k, 0]  # the stance foot stands where the previous steps' swing feet landed
    assert foot[0] == pytest.approx(step * gait.figures["step_length"], rel=1e-3, abs=1e-6)
    assert np.allclose(tr.points[k] - foot, mod.points(tr.q[k], p), atol=1e-12)
    w, s = mod.velocities(tr.q[k], tr.dq[k], p)
    B3 = mod.coupling_coefficients(tr.q[k], p)[2]
    assert np.allclose(tr.terms[k], s[0] * np.asarray(w) * B3[0, :, 0]) and tr.coupling[k] == pytest.approx(
        tr.terms[k].sum())
    # the torques reproduce the recorded acceleration through the generated forward dynamics
    ddq = mod.forward_dynamics(tr.q[k], tr.dq[k], tr.u[k], p)
    nodes_ddq = np.gradient(tr.dq[tr.step == step], tr.t[tr.step == step], axis=0)
    j = int(np.searchsorted(np.flatnonzero(tr.step == step), k))
    assert np.allclose(ddq, nodes_ddq[j], rtol=0.05, atol=0.5)
    # on the gait's own step the torques are close to the optimiser's
    first = tr.step == 0
    ug = np.column_stack([np.interp(tr.t[first], gait.t, gait.u[:, i]) for i in range(gait.m)])
    assert np.median(np.abs(tr.u[first] - ug)) < 0.05 * np.abs(gait.u).max()
    values = quantities_at(tr, dict(gait.parameters), k)
    assert np.allclose(values["w"], w) and values["M"].shape == (gait.n, gait.n)


def test_the_optimisers_step_repeated_lands_each_step_on_the_last_footprint():
    gait = load_model_gait("scot-0.70", "three-link")
    tr = gait_step_trajectory(gait, 3)
    swing = tr.point_names.index("swing foot")
    end_of_first = np.flatnonzero(tr.step == 0)[-1]
    start_of_second = np.flatnonzero(tr.step == 1)[0]
    assert np.allclose(tr.points[end_of_first, swing], tr.points[start_of_second, 0], atol=1e-6)
    assert tr.segments == ((0, 1), (1, 2), (1, 3))  # stance leg, swing leg, torso
