"""condyle extract."""

from __future__ import annotations

import json

import numpy as np
import pytest

from condyle._paths import repo_root
from condyle.cli import main
from condyle.model import load_model

ROOT = repo_root()
LENHART = ROOT / "studies" / "models" / "lenhart2015.toml"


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


def test_extract_with_given_frames(tmp_path, capsys):
    fem = ROOT / "meshes" / "jam_lenhart2015_R_femur_subchondral.ply"
    tib = ROOT / "meshes" / "jam_lenhart2015_R_tibia_cartilage.ply"
    out = tmp_path / "g.json"
    args = ["extract", str(fem), str(tib), "--frames", "given", "--out", str(out)]
    assert main(args) == 1  # the side is required with given frames
    assert "needs side" in capsys.readouterr().err
    assert main([*args, "--side", "right"]) == 0
    from condyle.anatomy import load_knee_geometry

    g = load_knee_geometry(out)
    np.testing.assert_allclose(np.asarray(g.femur_frame), np.eye(4))
    assert g.condyles["medial"].plane_z_mm < 0 < g.condyles["lateral"].plane_z_mm
    # the shipped model's condyles are these plus the 2 mm of femoral cartilage
    m = load_model(LENHART)
    assert m.medial.a_mm == pytest.approx(g.condyles["medial"].a_mm + 2.0, rel=1e-12)
