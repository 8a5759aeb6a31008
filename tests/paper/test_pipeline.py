"""The paper study end to end on a reduced configuration: report, figures, numbers,
re-use on a second run, and clear errors for bad inputs."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from condyle.cli import main
from condyle.paper import PaperStudyError, load_gait, run_paper_study

ROOT = Path(__file__).resolve().parents[2]
GAIT = ROOT / "studies" / "data" / "gray2019_biplane_tibiofemoral_gait_mean_sd.csv"
FEMUR = ROOT / "meshes" / "mskt_kneeA_R_femur_bone.ply"
TIBIA = ROOT / "meshes" / "mskt_kneeA_R_tibia_bone.ply"


def _study(tmp_path, *, extra="", gait=GAIT, femur=FEMUR):
    text = f"""
name = "mini"
seed = 1
[knee]
femur = "{femur}"
tibia = "{TIBIA}"
[gait]
file = "{gait}"
[oat]
parameters = ["lateral.xc_mm", "medial.xc_mm", "lateral.theta_deg"]
levels = 3
flexion_range_deg = [0, 40, 10]
[meniscus]
flexion_deg = 11.459
[uncertainty]
samples = 12
[calibration]
parameters = {{ "lateral.xc_mm" = 2.0 }}
{extra}
"""
    p = tmp_path / "mini.toml"
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def mini_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("paper")
    study = _study(tmp)
    first = run_paper_study(study, output=tmp / "out", progress=False)
    second = run_paper_study(study, output=tmp / "out", progress=False)
    return tmp / "out", first, second


def test_report_and_figures_are_written(mini_run):
    out, _, _ = mini_run
    for stem in (
        "fig01_condyles",
        "fig02_stance_vs_in_vivo",
        "fig03_12_oat_internal_rotation",
        "fig03_12_oat_adduction",
        "fig13_meniscus",
        "fig_calibration",
    ):
        for ext in ("png", "pdf"):
            f = out / f"{stem}.{ext}"
            assert f.is_file() and f.stat().st_size > 5000, f
    report = (out / "report.md").read_text()
    for stem in ("fig01_condyles", "fig02_stance_vs_in_vivo", "fig13_meniscus"):
        assert f"({stem}.png)" in report
    assert "Lafortune" in report and "Gray et al. (2019" in report
    summary = json.loads((out / "summary.json").read_text())
    assert summary["oat_cases"] == 3 * 3 + 1


def test_in_vivo_numbers_match_the_data_file(mini_run):
    out, first, _ = mini_run
    st = first["summary"]["stance"]
    raw = pd.read_csv(GAIT, comment="#")
    stance = raw[raw["gait_cycle_pct"] <= 61.58]
    ir = -stance["mean_external_rotation_deg"].to_numpy()
    assert st["frames"] == len(stance)
    assert st["ir_excursion_invivo_deg"] == pytest.approx(ir.max() - ir.min(), abs=1e-12)
    # and the model side equals the stance table written next to the report
    kin = pd.read_csv(out / "stance_kinematics.csv")
    m = kin["internal_rotation_deg"].to_numpy()
    assert st["ir_excursion_model_deg"] == pytest.approx(m.max() - m.min(), abs=1e-12)
    np.testing.assert_allclose(kin["flexion_deg"], stance["mean_flexion_deg"], atol=1e-9)
    report = (out / "report.md").read_text()
    assert f"model **{st['ir_excursion_model_deg']:.2f} deg**" in report
    assert f"in vivo **{st['ir_excursion_invivo_deg']:.2f} deg**" in report


def test_oat_effects_and_meniscus_in_report(mini_run):
    out, _, _ = mini_run
    eff = pd.read_csv(out / "oat_effects.csv").set_index("parameter")
    # moving one centre is moving the other the opposite way (a femur translation)
    assert eff.loc["lateral.xc_mm", "ir_spread_max_deg"] == pytest.approx(
        eff.loc["medial.xc_mm", "ir_spread_max_deg"], rel=1e-6
    )
    report = (out / "report.md").read_text()
    top = eff["ir_spread_max_deg"].idxmax()
    assert f"moves internal rotation most is **{top}**" in report
    assert "identical effects" in report
    men = pd.read_csv(out / "meniscus.csv")
    assert list(men["horn"]) == [
        "medial_anterior",
        "medial_posterior",
        "lateral_anterior",
        "lateral_posterior",
    ]
    assert np.all(men["flexion_deg"] == 11.459)
    # meniscus displacement = contact-force share / stiffness: forces balance the load
    assert men["force_n"].sum() > 600
    for _, r in men.iterrows():
        assert f"| {r['horn']} | {r['baseline_dx_mm']:+.3f} |" in report


def test_second_run_reuses_everything(mini_run):
    _, first, second = mini_run
    assert first["summary"]["reused"] == {
        "geometry": False,
        "uncertainty": False,
        "oat_batches": "0 of 10",
        "calibration": False,
    }
    r2 = second["summary"]["reused"]
    assert r2["geometry"] and r2["uncertainty"] and r2["calibration"]
    assert r2["oat_batches"] == "10 of 10"
    assert second["summary"]["stance"] == first["summary"]["stance"]
    assert (
        second["summary"]["calibration"]["fitted"]
        == first["summary"]["calibration"]["fitted"]
    )


def test_calibration_section(mini_run):
    out, first, _ = mini_run
    cal = first["summary"]["calibration"]
    assert cal["names"] == ["lateral.xc_mm"]
    assert cal["rms_deg"] <= cal["rms_initial_deg"] + 1e-12
    assert "## 5. Calibration" in (out / "report.md").read_text()


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (
            lambda t: t.replace('name = "mini"', 'name = "mini"\nbogus = 1'),
            "unknown key 'bogus'",
        ),
        (
            lambda t: t.replace("[gait]", "[gaiiit]"),
            r"unknown key 'gaiiit' \(did you mean 'gait'\?\)",
        ),
        (lambda t: t.replace("[gait]", "[other]"), r"unknown key 'other'"),
        (
            lambda t: t.replace("levels = 3", "levels = -3"),
            r"\[oat\]: levels: must be an integer >= 2",
        ),
        (
            lambda t: t.replace('"lateral.theta_deg"]', '"lateral.theta_dg"]'),
            r"'lateral.theta_dg' is not a numeric model parameter \(did you mean "
            r"'lateral.theta_deg'\?\)",
        ),
        (lambda t: t.replace("levels = 3", "levels = 3 3"), "not valid TOML"),
        (
            lambda t: t.replace("levels = 3", "level = 3"),
            r"\[oat\]: unknown key 'level' \(did you mean 'levels'\?\)",
        ),
    ],
)
def test_malformed_study_files(tmp_path, edit, match):
    p = _study(tmp_path)
    p.write_text(edit(p.read_text()))
    with pytest.raises(PaperStudyError, match=match):
        run_paper_study(p, output=tmp_path / "o", progress=False)


def test_missing_mesh_and_gait_file(tmp_path):
    with pytest.raises(PaperStudyError, match=r"mesh file not found: .*nope\.ply"):
        run_paper_study(
            _study(tmp_path, femur=tmp_path / "nope.ply"),
            output=tmp_path / "o",
            progress=False,
        )
    with pytest.raises(PaperStudyError, match="gait data file not found"):
        run_paper_study(
            _study(tmp_path, gait=tmp_path / "no.csv"),
            output=tmp_path / "o",
            progress=False,
        )
    with pytest.raises(PaperStudyError, match="study file not found"):
        run_paper_study(tmp_path / "absent.toml", progress=False)


def test_gait_table_missing_columns(tmp_path):
    bad = tmp_path / "g.csv"
    pd.read_csv(GAIT, comment="#").drop(columns=["mean_abduction_deg"]).to_csv(
        bad, index=False
    )
    with pytest.raises(
        PaperStudyError, match="missing columns \\['mean_abduction_deg'\\]"
    ):
        load_gait(bad)


def test_cli_run_reports_errors(tmp_path, capsys):
    rc = main(["run", str(tmp_path / "absent.toml")])
    assert rc != 0
    assert "study file not found" in capsys.readouterr().err


def test_cli_calibrate_to_a_subject_curve(tmp_path, capsys):
    from condyle.model import load_model
    from condyle.solver import solve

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
    rc = main(
        [
            "calibrate",
            str(model_file),
            "--target",
            str(csv),
            "--parameters",
            f"lateral.xc_mm={lo}:{hi}",
            "--out",
            str(tmp_path / "cal"),
        ]
    )
    assert rc == 0
    table = pd.read_csv(tmp_path / "cal" / "calibration.csv")
    assert table["fitted"].iloc[0] == pytest.approx(true_xc, abs=1e-3)
    assert (tmp_path / "cal" / "calibration.png").is_file()
    assert load_model(tmp_path / "cal" / "calibrated_model.toml").to_flat_dict()[
        "lateral.xc_mm"
    ] == pytest.approx(true_xc, abs=1e-3)
    rc = main(
        [
            "calibrate",
            str(model_file),
            "--target",
            str(csv),
            "--parameters",
            "lateral.xc_mm=oops",
            "--out",
            str(tmp_path / "cal2"),
        ]
    )
    assert rc != 0 and "expected name=low:high" in capsys.readouterr().err
