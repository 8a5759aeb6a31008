"""The in-vivo reference table and the comparison metrics."""

import numpy as np
import pandas as pd
import pytest

from condyle.paper import PaperStudyError, load_gait
from condyle.paper.gait import stance_metrics

from ._paper_study import GAIT


def test_gait_table_missing_columns(tmp_path):
    bad = tmp_path / "g.csv"
    pd.read_csv(GAIT, comment="#").drop(columns=["mean_abduction_deg"]).to_csv(
        bad, index=False
    )
    with pytest.raises(
        PaperStudyError, match="missing columns \\['mean_abduction_deg'\\]"
    ):
        load_gait(bad)


def test_stance_metrics_known_answer():
    """Synthetic curves with known excursions, correlation and loading response."""
    from types import SimpleNamespace

    pct = np.linspace(0, 60, 13)
    flex = 10 * np.sin(np.pi * pct / 30)  # peak at 15 % (loading response)
    meas_ir = 2.0 * np.sin(np.pi * pct / 60)
    gait = pd.DataFrame(
        {
            "gait_cycle_pct": pct,
            "flexion_deg": flex,
            "internal_rotation_deg": meas_ir,
            "sd_internal_rotation_deg": np.full(13, 3.0),
            "adduction_deg": np.linspace(0.0, 0.5, 13),
        }
    )
    kin = SimpleNamespace(
        converged=np.ones(13, bool),
        stable=np.r_[np.ones(12, bool), False],
        internal_rotation_deg=-3.0 * meas_ir + 5.0,  # anti-correlated, 3x the range
        adduction_deg=np.linspace(0.0, 1.2, 13),
    )
    m = stance_metrics(gait, kin)
    assert m["frames"] == 13 and m["frames_stable"] == 12
    assert m["ir_excursion_invivo_deg"] == pytest.approx(2.0)
    assert m["ir_excursion_model_deg"] == pytest.approx(6.0)
    assert m["ir_corr"] == pytest.approx(-1.0)
    assert m["add_excursion_model_deg"] == pytest.approx(1.2)
    k = 3  # 15 % of the cycle: the flexion peak before 25 %
    assert m["loading_flexion_deg"] == pytest.approx(flex[k] - flex[0])
    assert m["ir_loading_invivo_deg"] == pytest.approx(meas_ir[k] - meas_ir[0])
    assert m["ir_loading_model_deg"] == pytest.approx(-3.0 * (meas_ir[k] - meas_ir[0]))
    change = (kin.internal_rotation_deg - 5.0) - meas_ir  # both start at 0
    assert m["ir_rms_excursion_diff_deg"] == pytest.approx(np.sqrt(np.mean(change**2)))
    assert m["ir_sd_mean_deg"] == 3.0
