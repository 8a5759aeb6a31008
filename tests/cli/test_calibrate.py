"""condyle calibrate."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from condyle._paths import repo_root
from condyle.cli import main
from condyle.model import load_model
from condyle.solver import solve

ROOT = repo_root()


def test_cli_calibrate_to_a_subject_curve(tmp_path, capsys):

    model_file = ROOT / "studies" / "models" / "knee_a.toml"
    model = load_model(model_file)
    flat = model.to_flat_dict()
    flex = np.linspace(0, 40, 21)
    true_xc = flat["lateral.xc_mm"] + 0.7
    k = solve(model.with_params(**{"lateral.xc_mm": true_xc}), flex)
    csv = tmp_path / "subject.csv"
    pd.DataFrame(
        {
            "flexion_deg": flex,
            "internal_rotation_deg": k.internal_rotation_deg + 2,
            "adduction_deg": k.adduction_deg,
        }
    ).to_csv(csv, index=False)
    lo, hi = flat["lateral.xc_mm"] - 2, flat["lateral.xc_mm"] + 2

    def cli(bounds, out):
        args = ["calibrate", str(model_file), "--target", str(csv), "--parameters"]
        return main([*args, bounds, "--out", str(tmp_path / out)])

    assert cli(f"lateral.xc_mm={lo}:{hi}", "cal") == 0
    table = pd.read_csv(tmp_path / "cal" / "calibration.csv")
    assert table["fitted"].iloc[0] == pytest.approx(true_xc, abs=1e-3)
    assert (tmp_path / "cal" / "calibration.png").is_file()
    assert load_model(tmp_path / "cal" / "calibrated_model.toml").to_flat_dict()[
        "lateral.xc_mm"
    ] == pytest.approx(true_xc, abs=1e-3)
    assert cli("lateral.xc_mm=oops", "cal2") == 1
    assert "expected name=low:high" in capsys.readouterr().err
