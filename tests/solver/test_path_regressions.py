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


def test_the_predictor_leaves_about_one_newton_iteration_per_frame():
    """The cubic predictor through the last accepted states (the meniscal
    displacements and contact forces with the pose) starts Newton's method so close
    that knee A needs 1.09 iterations per frame over 0-90 deg in 1-deg steps, the
    start's march included. A predictor that drops a part of the state, or a history
    restarted at every step, lands farther off and costs a second iteration at most
    frames: answers the same, iterations not."""
    model = load_model(ROOT / "studies" / "models" / "knee_a.toml")
    k = solve(model, np.arange(0.0, 91.0, 1.0))
    assert k.converged.all()
    assert k.n_iter.mean() <= 1.15
    assert (k.n_iter[1:] <= 3).all()
