"""The command line: exit codes, messages, files written."""

import json

import numpy as np
import pytest

from condyle._paths import repo_root
from condyle.cli import main
from condyle.geometry import Ellipse
from condyle.testing import noisy_arc

ROOT = repo_root()


@pytest.fixture
def points_csv(tmp_path):
    p, _, _ = noisy_arc(
        Ellipse(xc=1.0, yc=2.0, a=25.0, b=21.0, theta=0.3), span_deg=140, sigma=0.1, n=120
    )
    path = tmp_path / "profile.csv"
    np.savetxt(path, p, delimiter=",", header="x_mm,y_mm", comments="")
    return path


def test_fit_writes_json_and_plot(points_csv, tmp_path, capsys):
    out_json = tmp_path / "fit.json"
    out_png = tmp_path / "fit.png"
    rc = main(["fit", str(points_csv), "--json", str(out_json), "--plot", str(out_png)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "a     =" in text and "+-" in text
    data = json.loads(out_json.read_text())
    assert data["success"] and data["a"] == pytest.approx(25.0, abs=0.5)
    assert out_png.stat().st_size > 10_000


def test_fit_headerless_3d_and_methods(tmp_path, capsys):
    p, _, _ = noisy_arc(
        Ellipse(xc=0.0, yc=0.0, a=20.0, b=15.0, theta=0.0), span_deg=180, sigma=0.05, n=80
    )
    path = tmp_path / "p3.csv"
    np.savetxt(path, np.c_[p, np.full(len(p), 4.0)], delimiter=",")
    assert main(["fit", str(path), "--method", "direct"]) == 0
    assert "plane" in capsys.readouterr().out


def test_fit_errors(tmp_path, capsys):
    assert main(["fit", str(tmp_path / "missing.csv")]) == 1
    assert "points file not found" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y\n1,2\n3,oops\n4,5\n6,7\n8,9\n")
    assert main(["fit", str(bad)]) == 1
    assert "non-numeric" in capsys.readouterr().err
    few = tmp_path / "few.csv"
    few.write_text("x,y\n1,2\n3,4\n")
    assert main(["fit", str(few)]) == 1
    assert "at least 5 points" in capsys.readouterr().err
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    assert main(["fit", str(empty)]) == 1
    assert "empty" in capsys.readouterr().err


def test_fit_strict_failure_exit_code(tmp_path):
    line = tmp_path / "line.csv"
    np.savetxt(
        line,
        np.c_[np.arange(10.0), np.arange(10.0)],
        delimiter=",",
        header="x,y",
        comments="",
    )
    assert main(["fit", str(line)]) == 0
    assert main(["fit", str(line), "--strict"]) == 3  # documented: --strict failure


def test_demo(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path / "demo")]) == 0
    out = capsys.readouterr().out
    assert "medial" in out and "lateral" in out
    data = json.loads((tmp_path / "demo" / "demo.json").read_text())
    # regression numbers of meshes/PROVENANCE.md for this exact file
    assert data["medial"]["fit"]["a"] == pytest.approx(25.49, abs=0.01)
    assert data["lateral"]["fit"]["b"] == pytest.approx(23.21, abs=0.01)
    assert (tmp_path / "demo" / "demo.png").stat().st_size > 20_000


def test_no_command_prints_help(capsys):
    assert main([]) == 2  # a usage error
    out = capsys.readouterr().out
    assert "exit codes" in out and "3  --strict" in out


def test_extract_writes_geometry_and_figure(tmp_path, capsys):
    out = tmp_path / "knee.json"
    png = tmp_path / "knee.png"
    rc = main(
        [
            "extract",
            str(ROOT / "meshes/mskt_setB_R_tibia_bone.ply"),
            str(ROOT / "meshes/mskt_setB_R_tibia_bone.ply"),
            "--out",
            str(out),
        ]
    )
    assert rc == 1  # a tibia is not a femur
    assert "femur" in capsys.readouterr().err
    rc = main(
        [
            "extract",
            str(ROOT / "meshes/mskt_kneeA_R_femur_bone.ply"),
            str(ROOT / "meshes/mskt_setB_R_tibia_bone.ply"),
            "--menisci",
            str(ROOT / "meshes/mskt_setB_R_meniscus_medial.ply"),
            str(ROOT / "meshes/mskt_setB_R_meniscus_lateral.ply"),
            "--out",
            str(out),
            "--plot",
            str(png),
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "right knee (side inferred)" in text and "flexion-facet r=" in text
    data = json.loads(out.read_text())
    assert data["horn_method"] == "menisci"
    assert png.stat().st_size > 30_000


def test_extract_errors(tmp_path, capsys):
    assert (
        main(
            [
                "extract",
                str(tmp_path / "f.stl"),
                str(tmp_path / "t.stl"),
                "--out",
                str(tmp_path / "k.json"),
            ]
        )
        == 1
    )
    assert "bone file not found" in capsys.readouterr().err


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


def test_exit_codes_usage_input_strict(tmp_path, capsys):
    # 2: a usage error (unknown option, unknown command)
    assert main(["fit", "x.csv", "--bogus"]) == 2
    assert main(["nocommand"]) == 2
    # 1: a failed input
    assert main(["fit", str(tmp_path / "missing.csv")]) == 1
    assert "points file not found" in capsys.readouterr().err
    # 3: --strict and a failed result (collinear points: no ellipse)
    line = tmp_path / "line.csv"
    line.write_text("x,y\n" + "\n".join(f"{i},{2 * i}" for i in range(10)))
    assert main(["fit", str(line)]) == 0
    assert main(["fit", str(line), "--strict"]) == 3


def test_verbose_after_the_command_logs_the_stages(tmp_path, caplog):
    import logging

    study = str(ROOT / "studies/examples/oat_small.toml")
    lg = logging.getLogger("condyle")
    try:
        with caplog.at_level(logging.DEBUG):  # let every record through to caplog
            args = ["study", "run", study, "--quiet", "--no-plot"]
            assert main([*args, "--out", str(tmp_path / "a")]) == 0
            assert "batch 0 done" not in caplog.text  # quiet by default
            assert main([*args, "--out", str(tmp_path / "b"), "-v"]) == 0
            assert "oat_small: batch 0 done" in caplog.text
            caplog.clear()
            assert main(["-v", *args, "--out", str(tmp_path / "c")]) == 0
            assert "oat_small: batch 0 done" in caplog.text
    finally:
        lg.setLevel(logging.NOTSET)
