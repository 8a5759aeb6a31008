"""The paper study end to end on a reduced configuration: report, figures, numbers,
re-use on a second run."""

import json

import numpy as np
import pandas as pd
import pytest

from condyle.paper import run_paper_study

from ._paper_study import GAIT, ROOT, write_study


@pytest.fixture(scope="module")
def mini_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("paper")
    study = write_study(tmp)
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
    # largest first; the two equal x centres in the study's parameter order, whatever
    # their rounding noise (the study lists lateral.xc_mm first)
    spread = eff["ir_spread_max_deg"].to_numpy()
    assert np.all(np.diff(spread) <= 1e-9)
    assert list(eff.index[:2]) == ["lateral.xc_mm", "medial.xc_mm"]
    assert "moves internal rotation most is **lateral.xc_mm**" in report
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
    # the optimiser moved the parameter and lowered the residual by a real amount (an
    # optimiser that did nothing would leave fitted == initial, rms == rms_initial)
    assert abs(cal["fitted"][0] - cal["initial"][0]) > 0.1
    assert cal["rms_deg"] < cal["rms_initial_deg"] - 0.02
    # the reported residual is what the fitted model gives: re-solve it independently
    from condyle.model import load_model
    from condyle.solver import solve

    model = load_model(out / "model.toml").with_params(
        **{"lateral.xc_mm": cal["fitted"][0]}
    )
    gait = pd.read_csv(out / "stance_kinematics.csv")
    raw = pd.read_csv(GAIT, comment="#")
    meas = -raw[raw["gait_cycle_pct"] <= 61.58]["mean_external_rotation_deg"].to_numpy()
    rot = solve(model, gait["flexion_deg"].to_numpy()).internal_rotation_deg
    resid = (rot - rot.mean()) - (meas - meas.mean())  # offsets are free
    assert cal["rms_deg"] == pytest.approx(float(np.sqrt(np.mean(resid**2))), rel=1e-6)
    assert cal["fitted_curve"]["internal_rotation_deg"] == pytest.approx(rot, abs=1e-9)
    report = (out / "report.md").read_text()
    assert "## 5. Calibration" in report
    assert f"{cal['rms_deg']:.3f} deg after" in report


def test_report_cites_only_files_that_exist(mini_run):
    import re

    out, _, _ = mini_run
    report = (out / "report.md").read_text()
    cited = set(re.findall(r"`((?:studies|meshes)/[^`]+\.(?:csv|ply|toml))`", report))
    assert "studies/data/condyle_geometry_literature.csv" in cited
    for c in cited:
        assert (ROOT / c).is_file(), c
    for fig in re.findall(r"\]\(([^)]+\.png)\)", report):
        assert (out / fig).is_file(), fig
