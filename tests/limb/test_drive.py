"""Driving the knee solver with a limb motion."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from condyle.limb.drive import _stiffened, drive_from_limb, drive_knee, limb_load_table
from condyle.model import load_model
from condyle.model.model import JointLoad
from condyle.solver import solve

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def knee():
    return load_model(ROOT / "studies" / "models" / "knee_a.toml")


def _motion():
    t = np.linspace(0, 2, 81)
    flex = 45 * (1 - np.cos(np.pi * t))  # down to 90 and back up
    load = 300 + 500 * np.sin(np.pi * t / 2)
    return t, flex, load


def test_frames_match_direct_solves(knee):
    """Without stiffening the frames' loads are a load table: each frame is the
    equilibrium under its own load (to the solver's tolerance, no interpolation)."""
    t, flex, load = _motion()
    d = drive_knee(knee, t, flex, load, stiffening="none", levels=12)
    assert d["converged"].all()
    for i in (7, 23, 40, 61):
        k = solve(knee.replace(load=JointLoad.compressive(load[i])), flex[: i + 1])
        assert k.converged[-1]
        assert d["internal_rotation_deg"][i] == pytest.approx(
            k.internal_rotation_deg[-1], abs=1e-8
        )
        assert d["adduction_deg"][i] == pytest.approx(k.adduction_deg[-1], abs=1e-8)
        np.testing.assert_allclose(
            [
                d[f"force_{h}_n"][i]
                for h in (
                    "medial_anterior",
                    "medial_posterior",
                    "lateral_anterior",
                    "lateral_posterior",
                )
            ],
            k.contact_forces_n[-1],
            rtol=1e-7,
            atol=1e-6,
        )


def test_proportional_stiffening_keeps_the_pose_and_scales_the_forces(knee):
    t, flex, load = _motion()
    d = drive_knee(knee, t, flex, load)
    ref = solve(knee, flex)  # the model's own 700 N
    np.testing.assert_allclose(
        d["internal_rotation_deg"], ref.internal_rotation_deg, atol=1e-6
    )
    np.testing.assert_allclose(d["adduction_deg"], ref.adduction_deg, atol=1e-6)
    total = d[[c for c in d if c.startswith("force_")]].sum(axis=1).to_numpy()
    ratio = total / ref.contact_forces_n.sum(axis=1)
    np.testing.assert_allclose(ratio, load / 700.0, rtol=1e-6)
    # and a stiffened model is the same model with scaled springs
    s = _stiffened(knee, 2.0)
    assert s.ml_restraint.stiffness_n_per_mm == 2 * knee.ml_restraint.stiffness_n_per_mm


def test_path_that_reverses_is_solved_both_ways(knee):
    t, flex, _ = _motion()
    d = drive_knee(knee, t, flex, np.full_like(t, 700.0))
    # quasi-static: the same flexion gives the same pose on the way down and up
    np.testing.assert_allclose(
        d["internal_rotation_deg"][:41][::-1], d["internal_rotation_deg"][40:], atol=1e-7
    )


def test_tension_is_clamped_and_flagged(knee):
    t = np.linspace(0, 1, 11)
    d = drive_knee(
        knee, t, np.linspace(0, 20, 11), np.linspace(-100, 400, 11), min_load_n=50
    )
    assert d["load_clamped"].tolist() == [True] * 3 + [False] * 8
    assert d["load_n"].min() == 50.0 and d["converged"].all()


def test_bad_inputs(knee):
    with pytest.raises(ValueError, match="NaN"):
        drive_knee(knee, [0, 1], [0, np.nan], [100, 200])
    with pytest.raises(ValueError, match="equal length"):
        drive_knee(knee, [0, 1], [0, 1, 2], [100, 200])
    with pytest.raises(ValueError, match="needs knee_angle_rad"):
        drive_from_limb(knee, pd.DataFrame({"time_s": [0.0], "x": [1.0]}))


def test_a_limb_table_is_a_load_table(knee, tmp_path):
    """The limb's knee force as a load table: written, read back and solved, it gives
    drive_knee's frames (stiffening="none")."""
    from condyle.model.loads import read_load_table

    t, flex, load = _motion()
    limb = pd.DataFrame({"time_s": t, "flexion_deg": flex, "knee_compression_n": load})
    table = limb_load_table(limb)
    np.testing.assert_array_equal(table.force_n[:, 1], load)
    np.testing.assert_array_equal(table.flexion_deg, flex)
    back = read_load_table(table.write(tmp_path / "limb_loads.csv"))
    assert back.time_column == "time_s"
    k = solve(knee, back.flexion_deg, loads=back)
    d = drive_knee(knee, t, flex, load, stiffening="none")
    np.testing.assert_allclose(
        k.internal_rotation_deg, d["internal_rotation_deg"], atol=1e-5
    )
