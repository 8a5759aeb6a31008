"""condyle export opensim from a model file: the .osim joint and the .mot it writes,
and the errors (the joint patching of host models is in tests/test_opensim.py)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd

from condyle._paths import repo_root
from condyle.cli import main
from condyle.model import load_model
from condyle.solver import solve

KNEE_A = repo_root() / "studies" / "models" / "knee_a.toml"


def _mot(path):
    lines = path.read_text().splitlines()
    head = lines.index("endheader")
    return lines[:head], pd.read_csv(path, sep="\t", skiprows=head + 1)


def test_model_file_to_osim_and_mot_carries_the_solved_frames(tmp_path, capsys):
    osim, mot = tmp_path / "k.osim", tmp_path / "k.mot"
    args = ["export", "opensim", str(KNEE_A), "--flexion", "0:30:10"]
    assert main([*args, "--out", str(osim), "--mot", str(mot)]) == 0
    assert "4 solved frames over 0..30 deg (right knee)" in capsys.readouterr().out
    joints = ET.parse(osim).getroot().findall(".//CustomJoint")
    assert [j.get("name") for j in joints] == ["knee"]
    header, df = _mot(mot)
    assert "inDegrees=yes" in header and "nRows=4" in header
    kin = solve(load_model(KNEE_A), np.arange(0.0, 31.0, 10.0))
    assert np.array_equal(df["knee_flexion"].to_numpy(), np.arange(0.0, 31.0, 10.0))
    assert np.allclose(df["knee_rotation"], kin.internal_rotation_deg, atol=1e-8)
    assert np.allclose(df["knee_adduction"], kin.adduction_deg, atol=1e-8)
    # translations in metres (OpenSim's unit)
    assert np.allclose(df["knee_tx"] * 1000.0, kin.translation_mm[:, 0], atol=1e-6)


def test_export_errors_name_the_problem_and_write_nothing(tmp_path, capsys):
    out = tmp_path / "z.osim"
    assert main(["export", "opensim", str(tmp_path / "no.toml"), "--out", str(out)]) == 1
    assert "model file not found" in capsys.readouterr().err
    assert not out.exists()
