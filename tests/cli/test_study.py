"""condyle study."""

from __future__ import annotations

import numpy as np

from condyle._paths import repo_root
from condyle.cli import main

ROOT = repo_root()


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
