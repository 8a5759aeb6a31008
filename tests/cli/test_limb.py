"""condyle limb: simulate, squat, drive."""

from __future__ import annotations

import pandas as pd
import pytest

from condyle._paths import repo_root
from condyle.cli import main
from condyle.limb.starting import (
    LimbStudyError,
)
from condyle.limb.starting_file import load_starting_motion
from condyle.model import load_model

ROOT = repo_root()


STUDY = ROOT / "studies" / "starting_motion.toml"


def test_missing_study_file(tmp_path, capsys):
    with pytest.raises(LimbStudyError, match="not found"):
        load_starting_motion(tmp_path / "none.toml")
    assert (
        main(
            [
                "limb",
                "simulate",
                str(tmp_path / "none.toml"),
                "--out",
                str(tmp_path / "x.csv"),
            ]
        )
        == 1
    )
    assert "limb study file not found" in capsys.readouterr().err


def test_cli_simulate_writes_the_paper_columns(tmp_path, capsys):
    out = tmp_path / "sim.csv"
    rc = main(
        [
            "limb",
            "simulate",
            str(STUDY),
            "--out",
            str(out),
            "--plot",
            str(tmp_path / "s.png"),
            "--no-identify",
        ]
    )
    assert rc == 0
    import pandas as pd

    df = pd.read_csv(out)
    assert list(df.columns[:5]) == [
        "time_s",
        "hip_angle_rad",
        "hip_velocity_rad_s",
        "knee_angle_rad",
        "knee_velocity_rad_s",
    ]
    assert df["time_s"].iloc[-1] == pytest.approx(0.4)
    assert (tmp_path / "s.png").stat().st_size > 10000
    text = capsys.readouterr().out
    assert "Table 5 (hip angle): RMS" in text and "Table 8" in text
    assert (tmp_path / "sim_report.json").is_file()


def test_cli_squat(tmp_path, capsys):
    out = tmp_path / "sq.csv"
    assert (
        main(
            [
                "limb",
                "squat",
                str(ROOT / "studies" / "squat.toml"),
                "--out",
                str(out),
                "--plot",
                str(tmp_path / "sq.png"),
            ]
        )
        == 0
    )
    df = pd.read_csv(out)
    assert {
        "time_s",
        "squat_angle_deg",
        "tibiofemoral_force_n",
        "contact_stress_mpa",
    } <= set(df)
    assert df["squat_angle_deg"].max() == pytest.approx(90.0)
    t1 = pd.read_csv(tmp_path / "sq_table1.csv")
    assert len(t1) == 4
    text = capsys.readouterr().out
    assert "INCONSISTENT" in text and "2741.6 N" in text
    bad = tmp_path / "bad.toml"
    bad.write_text("[subject]\nweight = 3\n")
    assert main(["limb", "squat", str(bad), "--out", str(out)]) == 1
    assert "unknown key 'weight'" in capsys.readouterr().err


@pytest.fixture(scope="module")
def knee():
    return load_model(ROOT / "studies" / "models" / "knee_a.toml")


def test_cli_drive_from_a_squat(knee, tmp_path, capsys):
    sq = tmp_path / "sq.csv"
    assert main(["limb", "squat", "--out", str(sq)]) == 0
    out = tmp_path / "knee.csv"
    rc = main(
        [
            "limb",
            "drive",
            str(sq),
            "--model",
            str(ROOT / "studies/models/knee_a.toml"),
            "--out",
            str(out),
            "--plot",
            str(tmp_path / "k.png"),
            "--strict",
        ]
    )
    assert rc == 0
    df = pd.read_csv(out)
    assert df["converged"].all() and len(df) == len(pd.read_csv(sq))
    assert (tmp_path / "k.png").is_file()
    assert "0 frames failed" in capsys.readouterr().out
