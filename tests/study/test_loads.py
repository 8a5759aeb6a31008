"""Study files with a [loads] table, and ``condyle solve --loads``."""

from __future__ import annotations

import numpy as np
import pytest

from condyle.cli import main
from condyle.model import JointLoad, load_model
from condyle.model.loads import LoadTable
from condyle.solver import solve
from condyle.study import StudyError, load_results, load_study, run_study

from ._study_files import MODEL, OAT, write_study

FLEX = [0.0, 10.0, 20.0, 30.0]


def _table(tmp_path, n=4, name="loads.csv"):
    loads = [
        JointLoad(force_n=(0.0, 700.0 + 300.0 * i, 0.0), adduction_moment_nmm=800.0 * i)
        for i in range(n)
    ]
    t = LoadTable.from_loads(loads)
    t = LoadTable(
        force_n=t.force_n,
        point_mm=t.point_mm,
        adduction_moment_nm=t.adduction_moment_nm,
        internal_rotation_moment_nm=t.internal_rotation_moment_nm,
        flexion_deg=np.array(FLEX[:n]),
        time=np.arange(n) * 10.0,
        time_column="stance_pct",
    )
    return t.write(tmp_path / name, notes=["test loads"]), loads


def test_study_solves_every_case_under_the_table(tmp_path):
    path, loads = _table(tmp_path)
    body = OAT + f'[loads]\nfile = "{path}"\n'
    spec = load_study(write_study(tmp_path, body))
    assert len(spec.loads) == 4
    plain = load_study(write_study(tmp_path, OAT, "plain"))
    assert spec.study_hash() != plain.study_hash()  # the loads identify the study
    out = tmp_path / "res"
    run_study(spec, output=out, workers=1)
    df = load_results(out)
    base = df[df["case_id"] == 0].sort_values("flexion_deg")
    ref = solve(spec.base_model, FLEX, loads=loads)
    np.testing.assert_allclose(
        base["internal_rotation_deg"].to_numpy(), ref.internal_rotation_deg, atol=1e-12
    )
    # and the constant-load solve differs: the table was used
    const = solve(spec.base_model, FLEX)
    assert np.abs(const.internal_rotation_deg - ref.internal_rotation_deg).max() > 1e-3


def test_study_loads_errors_name_the_key(tmp_path):
    path, _ = _table(tmp_path, n=3)
    with pytest.raises(StudyError, match=r"\[loads\] file.*3 frames, but \[flexion\]"):
        load_study(write_study(tmp_path, OAT + f'[loads]\nfile = "{path}"\n'))
    with pytest.raises(StudyError, match=r"\[loads\] file.*not found"):
        load_study(write_study(tmp_path, OAT + '[loads]\nfile = "none.csv"\n'))
    with pytest.raises(StudyError, match=r"\[loads\]"):
        load_study(write_study(tmp_path, OAT + '[loads]\nfiles = "x.csv"\n'))


def test_cli_solve_with_loads(tmp_path, capsys):
    path, loads = _table(tmp_path)
    out = tmp_path / "k.csv"
    # the flexion comes from the table's flexion_deg column when --flexion is left out
    assert main(["solve", MODEL, "--loads", str(path), "--out", str(out)]) == 0
    import pandas as pd

    df = pd.read_csv(out)
    ref = solve(load_model(MODEL), FLEX, loads=loads)
    np.testing.assert_allclose(df["internal_rotation_deg"], ref.internal_rotation_deg)
    np.testing.assert_allclose(df["load_force_y_n"], [700, 1000, 1300, 1600])
    np.testing.assert_allclose(df["load_stance_pct"], [0, 10, 20, 30])
    # errors: a length mismatch, the load options mixed with a table, a bad file
    capsys.readouterr()
    args = ["solve", MODEL, "--loads", str(path), "--out", str(out)]
    assert main([*args, "--flexion", "0:20:10"]) == 1
    assert "4 frames, but the flexion path has 3" in capsys.readouterr().err
    assert main([*args, "--compression-n", "700"]) == 1
    assert "--loads replaces the load" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("force_x_n,force_y_n,force_z_n\n0,700,0\n")
    assert main(["solve", MODEL, "--loads", str(bad), "--out", str(out)]) == 1
    assert "# frame: tibia" in capsys.readouterr().err


def test_cli_flexion_from_a_csv_column(tmp_path, capsys):
    import pandas as pd

    from condyle._paths import repo_root

    gray = repo_root() / "studies/data/gray2019_biplane_tibiofemoral_gait_mean_sd.csv"
    out = tmp_path / "k.csv"
    args = ["solve", MODEL, "--flexion", str(gray), "--out", str(out)]
    assert main([*args, "--column", "mean_flexion_deg"]) == 0
    df = pd.read_csv(out)
    ref = pd.read_csv(gray, comment="#")["mean_flexion_deg"].to_numpy()
    np.testing.assert_allclose(df["flexion_deg"], ref)
    capsys.readouterr()
    assert main(args) == 1  # no flexion_deg column in that file: named
    assert "'flexion_deg' is not a column" in capsys.readouterr().err
    # the shipped walking table carries its own flexion, so --flexion can be left out
    walk = repo_root() / "studies/data/walking_loads_constructed.csv"
    assert main(["solve", MODEL, "--loads", str(walk), "--out", str(out)]) == 0
    assert len(pd.read_csv(out)) == 124
