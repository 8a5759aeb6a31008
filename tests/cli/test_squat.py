"""condyle squat."""

from __future__ import annotations

import pandas as pd

from condyle._paths import repo_root
from condyle.cli import main


def test_squat_command(tmp_path, capsys):
    model = tmp_path / "lp.toml"
    assert main(["model", "lenhart2015", "--patella", "--out", str(model)]) == 0
    out = tmp_path / "squat.csv"
    args = ["squat", str(model), "--flexion", "0,30,60", "--out", str(out)]
    assert main([*args, "--strict"]) == 0
    text = capsys.readouterr().out
    assert "3 of 3 frames balanced" in text and "quadriceps" in text
    df = pd.read_csv(out)
    assert df["squat_balanced"].all()
    assert (df["flexion_residual_nm"].abs() < 0.01).all()
    assert df["quadriceps_force_n"].is_monotonic_increasing
    # the hip in front of the knee: frames near extension need a flexor; --strict says so
    code = main([*args, "--hip-mm", "60,380,0", "--strict"])
    assert code == 3
    assert "would need a flexor" in capsys.readouterr().out


def test_squat_command_errors(tmp_path, capsys):
    base = repo_root() / "studies" / "models" / "lenhart2015.toml"
    assert main(["squat", str(base), "--out", str(tmp_path / "x.csv")]) == 1
    assert "needs contact='ligament' and a patella" in capsys.readouterr().err
    bad = ["squat", str(base), "--hip-mm", "0,1", "--out", str(tmp_path / "x.csv")]
    assert main(bad) == 2
    assert "expected x,y,z in mm" in capsys.readouterr().err
