"""The ligament knee through the command line, the model file and the study runner."""

from __future__ import annotations

import tomllib

import numpy as np
import pandas as pd
import pytest

from condyle._paths import repo_root
from condyle.cli import main
from condyle.config import ConfigError
from condyle.model import load_model, model_from_dict, model_to_dict

ROOT = repo_root()
LENHART = ROOT / "studies" / "models" / "lenhart2015.toml"


def test_model_command_rebuilds_the_shipped_file(tmp_path, capsys):
    out = tmp_path / "l.toml"
    assert main(["model", "lenhart2015", "--out", str(out)]) == 0
    assert "56 ligament bundles" in capsys.readouterr().out
    # the same file, numbers to rounding (the compiled fits sum in a vectorised order)
    _assert_same_toml(tomllib.loads(out.read_text()), tomllib.loads(LENHART.read_text()))
    lines = [ln for ln in out.read_text().splitlines() if "=" not in ln]
    assert lines == [ln for ln in LENHART.read_text().splitlines() if "=" not in ln]


def _assert_same_toml(a, b, path="") -> None:
    assert type(a) is type(b), path
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            _assert_same_toml(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same_toml(x, y, f"{path}[{i}]")
    elif isinstance(a, float):
        assert a == pytest.approx(b, rel=1e-10, abs=1e-12), path
    else:
        assert a == b, path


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


def test_shipped_ligament_oat_study_runs(tmp_path, capsys):
    study = ROOT / "studies" / "examples" / "oat_ligament.toml"
    out = tmp_path / "oat"
    assert main(["study", "run", str(study), "--out", str(out)]) == 0
    from condyle.study import load_results

    df = load_results(out)
    assert (df["case_status"] == "ok").all() and (df["status"] == "ok").all()
    assert df["case_id"].nunique() == 19
    # slackening the MCLs (scale 1.03) changes the rotation path; the baseline repeats
    base = df[df["varied_parameter"].isna() | (df["varied_parameter"] == "")]
    mcl = df[df["param_ligament_groups.MCLs.slack_scale"] > 1.0]
    b = base.groupby("flexion_deg")["internal_rotation_deg"].first()
    m = mcl.groupby("flexion_deg")["internal_rotation_deg"].first()
    assert np.abs(m - b).max() > 0.5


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


def test_model_command_path_options(tmp_path, capsys):
    out = tmp_path / "s.toml"
    args = ["model", "lenhart2015", "--paths", "straight", "--no-itb", "--out", str(out)]
    assert main(args) == 0
    assert "55 ligament bundles" in capsys.readouterr().out
    m = load_model(out)
    assert not any(lg.wrap_kind or lg.via_mm for lg in m.ligaments)
    via = tmp_path / "v.toml"
    assert main(["model", "lenhart2015", "--paths", "via", "--out", str(via)]) == 0
    mv = load_model(via)
    assert {lg.group for lg in mv.ligaments if lg.via_mm} == {
        "MCLs",
        "MCLp",
        "pCAP",
        "ITB",
    }
    assert not any(lg.wrap_kind for lg in mv.ligaments)


def test_model_command_patella_and_menisci(tmp_path, capsys):
    out = tmp_path / "p.toml"
    args = ["model", "lenhart2015", "--patella", "--quadriceps-n", "80", "--menisci"]
    assert main([*args, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "patella: 20 bundles, 4 quadriceps lines at 80 N" in text
    assert "medial meniscus:" in text and "lateral meniscus:" in text
    m = load_model(out)
    assert m.patella.quadriceps_force_n == 80.0
    assert set(m.wedges) == {"medial", "lateral"}
    csv = tmp_path / "k.csv"
    assert main(["solve", str(out), "--flexion", "0:60:30", "--out", str(csv)]) == 0
    import pandas as pd

    df = pd.read_csv(csv)
    assert (df.status == "ok").all()
    assert df.quadriceps_force_n.tolist() == [80.0, 80.0, 80.0]
    assert (df.meniscus_share_lateral > 0).all()


def test_model_command_mobile_menisci(tmp_path, capsys):
    out = tmp_path / "m.toml"
    args = ["model", "lenhart2015", "--meniscus-roots-n-per-mm"]
    assert main([*args, "300", "--paths", "straight", "--out", str(out)]) == 0
    assert "mobile on roots of 300 N/mm" in capsys.readouterr().out
    m = load_model(out)
    assert all(w.mobile and w.root_stiffness_n_per_mm == 300.0 for w in m.wedges.values())
    csv = tmp_path / "k.csv"
    assert main(["solve", str(out), "--flexion", "0:60:30", "--out", str(csv)]) == 0
    df = pd.read_csv(csv)
    assert (df.status == "ok").all()
    # the roots' forces are their stiffness times the horns' in-plane displacements
    d = df[["delta_medial_posterior_x_mm", "delta_medial_posterior_z_mm"]].to_numpy()
    np.testing.assert_allclose(
        df.root_force_medial_posterior_n, 300.0 * np.hypot(*d.T), rtol=1e-6
    )
    # fixed menisci on request; a root stiffness for them is a usage error, named
    fx = tmp_path / "f.toml"
    args = ["model", "lenhart2015", "--fixed-menisci", "--paths", "straight"]
    assert main([*args, "--out", str(fx)]) == 0
    assert "fixed" in capsys.readouterr().out
    assert not any(w.mobile for w in load_model(fx).wedges.values())
    bad = ["model", "lenhart2015", "--fixed-menisci", "--meniscus-roots-n-per-mm", "3"]
    assert main([*bad, "--out", str(tmp_path / "x.toml")]) == 1
    assert "not --fixed-menisci" in capsys.readouterr().err
