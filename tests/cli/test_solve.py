"""condyle solve."""

from __future__ import annotations

import pandas as pd

from condyle._paths import repo_root
from condyle.cli import main

ROOT = repo_root()
LENHART = ROOT / "studies" / "models" / "lenhart2015.toml"


def test_solve_command(tmp_path, capsys):
    out = tmp_path / "kin.csv"
    png = tmp_path / "rot.png"
    rc = main(
        [
            "solve",
            str(ROOT / "studies/models/knee_a.toml"),
            "--flexion",
            "0:60:10",
            "--out",
            str(out),
            "--plot",
            str(png),
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "7 frames, 7 converged, 7 stable" in text
    import pandas as pd

    df = pd.read_csv(out)
    assert list(df["flexion_deg"]) == [0, 10, 20, 30, 40, 50, 60]
    assert {"adduction_deg", "internal_rotation_deg", "tx_mm", "converged"} <= set(
        df.columns
    )
    assert png.stat().st_size > 20_000


def test_solve_command_errors(tmp_path, capsys):
    assert (
        main(["solve", str(tmp_path / "none.toml"), "--out", str(tmp_path / "k.csv")])
        == 1
    )
    assert "model file not found" in capsys.readouterr().err
    assert (
        main(
            [
                "solve",
                str(ROOT / "studies/models/knee_a.toml"),
                "--flexion",
                "0:x",
                "--out",
                str(tmp_path / "k.csv"),
            ]
        )
        == 1
    )
    assert "--flexion" in capsys.readouterr().err


def test_solve_passive_and_loaded(tmp_path, capsys):
    out = tmp_path / "k.csv"
    assert main(["solve", str(LENHART), "--flexion", "0:120:10", "--out", str(out)]) == 0
    df = pd.read_csv(out)
    assert (df["status"] == "ok").all()
    assert {"contact_medial_x_mm", "force_lateral_n", "ligament_ACLam_n"} <= set(df)
    # passive (20 N) vs 2100 N: the contacts carry the load
    out2 = tmp_path / "k2.csv"
    args = ["solve", str(LENHART), "--flexion", "0:120:10", "--out", str(out2)]
    assert main([*args, "--compression-n", "2100", "--varus-nmm", "1000"]) == 0
    d2 = pd.read_csv(out2)
    assert (d2["status"] == "ok").all()
    total = d2["force_medial_n"] + d2["force_lateral_n"]
    passive = df["force_medial_n"] + df["force_lateral_n"]
    # passive: ligament tension alone presses the condyles together (most in flexion)
    assert (total > 2000).all() and (passive[df["flexion_deg"] <= 30] < 300).all()
