"""The paper study's second contact mode and cohort, on the reduced study file."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest

from condyle.paper import run_paper_study
from condyle.paper.config import PaperStudyError, load_paper_config
from tests.paper._paper_study import write_study

EXTRA = """
[ligament]
load_n = 700.0
calibration_slack = { "MCLs" = 0.05 }
full_knee = true
[[cohort.knees]]
name = "Lenhart"
template = true
[[cohort.knees]]
name = "coarse"
femur = "../meshes/myosim_r_femur.ply"
tibia = "../meshes/myosim_r_tibia.ply"
[[cohort.knees]]
name = "patella as femur"
femur = "../meshes/jam_lenhart2015_R_patella_bone.ply"
tibia = "../meshes/jam_lenhart2015_R_tibia_bone.ply"
"""


@pytest.fixture(scope="module")
def lig_run(tmp_path_factory):
    from condyle._paths import repo_root

    tmp = tmp_path_factory.mktemp("lig")
    extra = EXTRA.replace("../meshes", str(repo_root() / "meshes"))
    study = write_study(tmp, extra=extra)
    res = run_paper_study(study, output=tmp / "out", progress=False)
    return res


def test_ligament_section_and_files(lig_run):
    out = lig_run["folder"]
    rep = lig_run["report"].read_text()
    assert "## 6. The same questions asked of the ligament knee" in rep
    assert "Paper 001's claim" in rep
    for f in (
        "model_ligament.toml",
        "stance_kinematics_ligament.csv",
        "oat_effects_ligament.csv",
        "fig_ligament_stance.png",
        "fig_ligament_calibration_shape.png",
        "fig_ligament_calibration_shape_slack.png",
    ):
        assert (out / f).is_file(), f
    s = lig_run["summary"]["ligament"]
    # the registration of the Lenhart bones onto knee A, and its residuals in the report
    reg = s["registration"]
    assert 0.5 < reg["femur"]["rms_mm"] < 2.0 and 1.0 < reg["tibia"]["scale"] < 1.2
    assert f"{reg['femur']['rms_mm']:.2f} mm RMS" in rep
    # the slack calibration has one more parameter than the shape calibration
    assert len(s["calibration_slack"]["names"]) == len(s["calibration"]["names"]) + 1
    k = pd.read_csv(out / "stance_kinematics_ligament.csv")
    assert (k["status"] == "ok").all()


def test_cohort_table_figure_and_pictures(lig_run):
    out = lig_run["folder"]
    t = pd.read_csv(out / "cohort.csv")
    assert list(t["knee"]) == ["Lenhart", "coarse", "patella as femur"]
    # a bone that is not a femur: a row that says why, and the study goes on
    assert "cannot find the long axis of this femur" in t.loc[2, "error"]
    row = t.iloc[0]
    assert row["paper_frames_ok"] == row["ligament_frames_ok"] == 61
    assert row["femur_registration_rms_mm"] == 0.0
    # the coarse generic femur (10 mm facets) is refined and built: both modes start
    # (the ligament contact's foot-point search retried from under the condyle) and
    # fold in early flexion on its faceted plateaus; the report says where
    coarse = t.iloc[1]
    assert 0.5 < coarse["femur_registration_rms_mm"] < 1.5
    for mode in ("paper", "ligament"):
        assert 5 < coarse[f"{mode}_frames_ok"] < 61
        assert coarse[f"{mode}_first_failure"].endswith("deg: fold")
        assert (out / "knees" / f"knee_coarse_{mode}.png").is_file()
    assert (out / "fig_cohort_rotation.png").is_file()
    rep = lig_run["report"].read_text()
    assert "## 7. Cohort" in rep and "| patella as femur | | not built:" in rep
    assert re.search(
        r"\| \d+ / \d+ of 61 \(paper: first failure at \d+ deg: fold\) "
        r"\(ligament: first failure at \d+ deg: fold\) \|",
        rep,
    )

    png = out / "knees" / "knee_lenhart_ligament.png"
    html = out / "knees" / "knee_lenhart_ligament.html"
    assert png.stat().st_size > 10_000
    text = html.read_text()
    data = json.loads(
        re.search(
            r'<script type="application/json" id="knee">(.*?)</script>', text, re.S
        ).group(1)
    )
    # the slider's stops: 25 solved frames spread over 0-120 deg, both ends included
    flex = [p["flexion_deg"] for p in data["poses"]]
    assert len(flex) == 25 and flex[0] == 0.0 and flex[-1] == 120.0
    assert np.all(np.diff(flex) > 0)
    assert len(data["poses"][0]["ligaments"]) == 56
    # the colours follow the forces: the most loaded bundle at 120 deg is the reddest
    p = data["poses"][-1]
    i = int(np.argmax(p["forces_n"]))
    assert (p["ligaments"][i][2] >> 16) == 255
    assert len(data["condyles"]) == 2


def test_a_cohort_knee_that_converges_nowhere_is_recorded(tmp_path, monkeypatch):
    """A knee whose paper model fails in every frame (the template under a load that
    pulls the tibia off: the four horns cannot hold it, the ligaments can): its row
    says where that mode stopped, only the other mode is drawn, and the stage goes
    on."""
    import condyle.solver
    from condyle.model import JointLoad
    from condyle.paper.cache import StageCache
    from condyle.paper.ligament import stage_cohort

    real = condyle.solver.solve

    def pulled_off(model, flexion, **kw):
        return real(model.replace(load=JointLoad(force_n=(0.0, -700.0, 0.0))), flexion)

    monkeypatch.setattr(condyle.solver, "solve", pulled_off)
    extra = '[[cohort.knees]]\nname = "Lenhart"\ntemplate = true\n'
    cfg = load_paper_config(write_study(tmp_path, extra=extra))
    (tmp_path / "out").mkdir()
    st = stage_cohort(cfg, tmp_path / "out", StageCache(tmp_path / "out"))
    row = st.table.iloc[0]
    assert (
        row["paper_frames_ok"] == 0 and row["paper_first_failure"] == "0 deg: bad_start"
    )
    assert row["ligament_frames_ok"] == 61 and row["ligament_first_failure"] == ""
    assert row["pictures"] == [
        "knees/knee_lenhart_ligament.png",
        "knees/knee_lenhart_ligament.html",
    ]
    assert not list((tmp_path / "out" / "knees").glob("*paper*"))
    assert (tmp_path / "out" / "cohort.csv").is_file()


def test_full_ligament_knee_oat(lig_run):
    """The OAT of the knee with its menisci and patella: its model file, its effects
    beside the ligament mode's in the report."""
    from condyle.model import load_model

    out = lig_run["folder"]
    full = load_model(out / "model_ligament_full.toml")
    assert full.patella is not None and set(full.wedges) == {"medial", "lateral"}
    eff = pd.read_csv(out / "oat_effects_ligament_full.csv")
    assert list(eff["parameter"]) == [
        "lateral.xc_mm",
        "medial.xc_mm",
        "lateral.theta_deg",
    ]
    assert (eff["frames_failed"] == 0).all()
    rep = lig_run["report"].read_text()
    assert "The same study of the full ligament knee" in rep
    assert re.search(
        r"- ligament mode with menisci and patella, condyle shape: RMS [0-9.]+ -> "
        r"\*\*[0-9.]+ deg\*\*",
        rep,
    )
    assert (out / "fig_ligament_calibration_shape_full.png").is_file()
    for p, v in zip(eff["parameter"], eff["ir_spread_max_deg"], strict=True):
        assert re.search(rf"\| {re.escape(p)} \| [0-9.]+ \| {v:.2f} \| 0 \|", rep), p


@pytest.mark.parametrize(
    "extra, match",
    [
        ('[ligament]\ncalibration_slack = { "MCX" = 0.05 }', "not a ligament group"),
        ("[ligament]\nload_n = -1", "load_n"),
        ('[ligament]\nfull_knee = "yes"', "full_knee must be true or false"),
        ('[[cohort.knees]]\nname = "x"', "give femur and tibia, or template = true"),
        (
            '[[cohort.knees]]\nname = "x"\ntemplate = true\n[[cohort.knees]]\n'
            'name = "x"\ntemplate = true',
            "duplicate knee names",
        ),
    ],
)
def test_ligament_and_cohort_tables_are_checked(tmp_path, extra, match):
    with pytest.raises(PaperStudyError, match=match):
        load_paper_config(write_study(tmp_path, extra=extra))
