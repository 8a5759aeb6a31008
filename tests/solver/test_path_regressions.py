"""Continuation along awkward flexion paths (regressions)."""

from pathlib import Path

import numpy as np

from condyle.model import load_model
from condyle.solver import solve

ROOT = Path(__file__).resolve().parents[2]


def test_small_uneven_steps_from_a_simulation_all_converge():
    # knee flexion from a limb simulation: steps that land a hair off their targets
    # made the predictor divide by almost-equal nodes (a false fold at 0.37 deg)
    model = load_model(ROOT / "studies" / "models" / "knee_a.toml")
    t = np.linspace(0, 0.4, 81)
    flex = np.degrees(0.76 * np.sin(np.pi * t / 0.55) ** 2)
    k = solve(model, flex)
    assert k.converged.all()
    ref = solve(model, np.round(flex, 6))
    np.testing.assert_allclose(
        k.internal_rotation_deg, ref.internal_rotation_deg, atol=1e-5
    )


def test_reversing_path_gives_the_same_pose_both_ways():
    model = load_model(ROOT / "studies" / "models" / "knee_a.toml")
    up = np.linspace(0, 60, 31)
    path = np.concatenate([up, up[-2::-1]])
    k = solve(model, path)
    assert k.converged.all()
    np.testing.assert_allclose(
        k.internal_rotation_deg[30:], k.internal_rotation_deg[30::-1], atol=1e-7
    )
