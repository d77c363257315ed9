"""The shipped CasADi modules of the optimised n-DOF models agree with the shipped NumPy modules at
random states (two code paths printed from the same expressions)."""

from __future__ import annotations

import importlib

import casadi as ca
import numpy as np
import pytest

ROUTINES = ("mass_matrix", "coriolis_matrix", "gravity_vector", "input_matrix", "swing_foot", "ground_reaction",
            "velocities", "coupling_coefficients", "forward_dynamics", "impact_map", "energy")


def _flat(value: object) -> np.ndarray:
    if isinstance(value, list | tuple):
        return np.concatenate([_flat(v) for v in value])
    return np.asarray(value.full() if hasattr(value, "full") else value, dtype=float).ravel()


@pytest.mark.parametrize("stem", ["three_link", "five_link"])
def test_casadi_matches_numpy(stem: str) -> None:
    npm = importlib.import_module(f"explorer.generated.{stem}")
    cam = importlib.import_module(f"explorer.generated.{stem}_casadi")
    assert cam.COORDINATES == npm.COORDINATES and cam.PARAMETERS == npm.PARAMETERS
    rng = np.random.default_rng(16)
    n, m = npm.N, npm.M_INPUTS
    p = np.array(npm.DEFAULTS) * rng.uniform(0.9, 1.1, len(npm.DEFAULTS))
    for _ in range(3):
        sig = {"q": rng.uniform(-0.6, 0.6, n), "dq": rng.normal(size=n), "u": rng.normal(size=m),
               "ddq": rng.normal(size=n)}
        args = {"mass_matrix": ("q",), "coriolis_matrix": ("q", "dq"), "gravity_vector": ("q",),
                "input_matrix": ("q",), "swing_foot": ("q", "dq"), "ground_reaction": ("q", "dq", "ddq"),
                "velocities": ("q", "dq"), "coupling_coefficients": ("q",), "forward_dynamics": ("q", "dq", "u"),
                "impact_map": ("q", "dq"), "energy": ("q", "dq")}
        for name in ROUTINES:
            a = [sig[k] for k in args[name]] + [p]
            want = getattr(npm, name)(*a)
            got = getattr(cam, name)(*[ca.DM(x) for x in a])
            want_t = want if isinstance(want, tuple) else (want,)
            got_t = got if isinstance(got, tuple) else (got,)
            for w, g in zip(want_t, got_t):
                wf = np.concatenate([np.asarray(x, float).ravel() for x in w]) if isinstance(w, list) \
                    else np.asarray(w, float).ravel()
                np.testing.assert_allclose(_flat(g), wf, rtol=1e-9, atol=1e-10, err_msg=f"{stem}.{name}")
