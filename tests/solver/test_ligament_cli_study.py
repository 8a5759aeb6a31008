"""The ligament knee through the command line, the model file and the study runner."""

from __future__ import annotations

import numpy as np
import pytest

from condyle._paths import repo_root
from condyle.config import ConfigError
from condyle.model import load_model, model_from_dict, model_to_dict

ROOT = repo_root()
LENHART = ROOT / "studies" / "models" / "lenhart2015.toml"


def test_model_file_errors_name_the_table():
    d = model_to_dict(load_model(LENHART))
    bad = dict(d)
    bad.pop("plateaus")
    with pytest.raises(ConfigError, match=r"needs \[plateaus.medial\]"):
        model_from_dict(bad, source="m.toml")
    bad = dict(d, contact="paper")
    with pytest.raises(ConfigError, match=r"m.toml: missing key 'horns'"):
        model_from_dict(bad, source="m.toml")
    bad = dict(d)
    bad["plateaus"] = {**d["plateaus"], "medial": {**d["plateaus"]["medial"], "x0": 1}}
    with pytest.raises(ConfigError, match=r"plateaus.medial.*x0"):
        model_from_dict(bad, source="m.toml")
    bad = dict(d)
    bad["ligaments"] = [dict(d["ligaments"][0], slack_length_mm=-1.0)]
    with pytest.raises(ConfigError, match=r"MCLd1: .*slack_length_mm must be > 0"):
        model_from_dict(bad, source="m.toml")


def test_calibration_recovers_a_known_slack_length_of_the_ligament_knee():
    from condyle.calibration import calibrate

    base = load_model(LENHART)
    flex = np.arange(0.0, 121.0, 5.0)
    truth = base.with_params(**{"ligament_groups.MCLs.slack_scale": 1.02})
    from condyle.solver import solve

    target = {"internal_rotation_deg": solve(truth, flex).internal_rotation_deg}
    res = calibrate(
        base,
        flex,
        target,
        {"ligament_groups.MCLs.slack_scale": (0.95, 1.05)},
        step={"ligament_groups.MCLs.slack_scale": 0.002},
    )
    assert res.names[0] == "ligament_groups.MCLs.slack_scale"
    assert res.fitted[0] == pytest.approx(1.02, abs=1e-4)
    assert abs(res.fitted[0] - 1.02) <= max(3 * res.stderr[0], 1e-6)
    assert res.rms_deg < 1e-3 < res.rms_initial_deg


def test_calibration_recovers_known_condyle_and_ligament_perturbations():
    """Lenhart knee: a condyle centre moved by 0.8 mm and the MCLs and PCLal slack
    lengths scaled by 1.02 and 0.97; calibrated back from the rotation and adduction
    curves, every parameter is recovered within three of its standard errors."""
    from condyle.calibration import calibrate
    from condyle.solver import solve

    base = load_model(LENHART)
    flex = np.arange(0.0, 121.0, 4.0)
    truth = {
        "lateral.xc_mm": base.lateral.xc_mm + 0.8,
        "ligament_groups.MCLs.slack_scale": 1.02,
        "ligament_groups.PCLal.slack_scale": 0.97,
    }
    kin = solve(base.with_params(**truth), flex)
    target = {
        "internal_rotation_deg": kin.internal_rotation_deg,
        "adduction_deg": kin.adduction_deg,
    }
    start = base.to_flat_dict()
    bounds = {
        "lateral.xc_mm": (start["lateral.xc_mm"] - 2.0, start["lateral.xc_mm"] + 2.0),
        "ligament_groups.MCLs.slack_scale": (0.95, 1.05),
        "ligament_groups.PCLal.slack_scale": (0.95, 1.05),
    }
    res = calibrate(
        base,
        flex,
        target,
        bounds,
        outputs=("internal_rotation_deg", "adduction_deg"),
        step={"lateral.xc_mm": 0.05, **dict.fromkeys(list(bounds)[1:], 0.002)},
    )
    for n, got, se in zip(res.names, res.fitted, res.stderr, strict=True):
        assert abs(got - truth[n]) <= max(3 * se, 1e-4), (n, got, truth[n], se)
