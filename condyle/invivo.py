"""The in-vivo reference of the stance comparisons and their metrics (used by the
paper study, :mod:`condyle.paper.gait`, and by the calibration's ``gray2019`` target).

Paper 001 compared its model with Lafortune et al.'s bone-pin data (1992), which are not
available here. The study uses the mean and SD of healthy adults walking, measured with
mobile biplane X-ray by Gray et al. (2019, J Orthop Res, doi:10.1002/jor.24226;
``studies/data/gray2019_*.csv``, Supplementary Data S1). Internal rotation = -external
rotation and adduction = -abduction of that table. Model and measurement use different
anatomical frames, so their zeros differ: curves are compared as changes from heel strike
(excursions), as the data's README asks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from condyle.config import ConfigError

__all__ = ["GAIT_COLUMNS", "load_gait", "stance_metrics"]

GAIT_COLUMNS = (
    "gait_cycle_pct",
    "mean_flexion_deg",
    "mean_external_rotation_deg",
    "mean_abduction_deg",
    "sd_external_rotation_deg",
    "sd_abduction_deg",
    "sd_flexion_deg",
)
LOADING_END_PCT = 25.0  # the loading response ends before 25 % of the gait cycle


def load_gait(
    path: str | Path, stance_end_pct: float = 61.58, *, error: type = ConfigError
):
    """Stance phase of the Gray et al. (2019) table: flexion, internal rotation and
    adduction (mean, SD), degrees, by gait cycle %; ``error`` (a ``ConfigError``)
    names a missing or malformed file."""
    import pandas as pd

    p = Path(path)
    if not p.is_file():
        raise error(f"gait data file not found: {p}")
    try:
        df = pd.read_csv(p, comment="#")
    except Exception as exc:
        raise error(f"{p}: cannot read the gait table ({exc})") from None
    missing = [c for c in GAIT_COLUMNS if c not in df.columns]
    if missing:
        raise error(f"{p}: missing columns {missing}")
    s = df[df["gait_cycle_pct"] <= stance_end_pct + 1e-9].copy()
    if len(s) < 5 or not np.all(np.isfinite(s[list(GAIT_COLUMNS)].to_numpy(float))):
        raise error(f"{p}: the stance rows are missing or not numeric")
    return pd.DataFrame(
        {
            "gait_cycle_pct": s["gait_cycle_pct"].to_numpy(float),
            "flexion_deg": s["mean_flexion_deg"].to_numpy(float),
            "sd_flexion_deg": s["sd_flexion_deg"].to_numpy(float),
            "internal_rotation_deg": -s["mean_external_rotation_deg"].to_numpy(float),
            "sd_internal_rotation_deg": s["sd_external_rotation_deg"].to_numpy(float),
            "adduction_deg": -s["mean_abduction_deg"].to_numpy(float),
            "sd_adduction_deg": s["sd_abduction_deg"].to_numpy(float),
        }
    )


def _excursion(a: np.ndarray) -> float:
    a = np.asarray(a, float)
    ok = np.isfinite(a)
    return float(a[ok].max() - a[ok].min()) if ok.any() else float("nan")


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    ok = np.isfinite(a) & np.isfinite(b)
    return float(np.corrcoef(a[ok], b[ok])[0, 1]) if ok.sum() > 2 else float("nan")


def _rms_change_diff(model: np.ndarray, meas: np.ndarray) -> float:
    d = ((model - model[0]) - (meas - meas[0])) ** 2
    ok = np.isfinite(d)
    return float(np.sqrt(d[ok].mean())) if ok.any() else float("nan")


def stance_metrics(gait, kin) -> dict:
    """Model (``kin``, solved along the gait's flexion) against the in-vivo mean.

    Excursions (max - min over stance), the loading response (heel strike to peak
    flexion in the first 25 % of the cycle), shape correlations, the RMS difference
    of the change-from-heel-strike curves and the timing of each curve's peak (% of
    the gait cycle), for internal rotation (``ir``) and adduction (``add``). Frames
    that failed (NaN) are left out of each measure.
    """
    flex = gait["flexion_deg"].to_numpy()
    k_peak = int(np.argmax(flex[gait["gait_cycle_pct"].to_numpy() <= LOADING_END_PCT]))
    out = {
        "frames": len(flex),
        "frames_converged": int(kin.converged.sum()),
        "frames_stable": int(kin.stable.sum()),
        "flexion_range_deg": [float(flex.min()), float(flex.max())],
    }
    pairs = {
        "ir": (kin.internal_rotation_deg, gait["internal_rotation_deg"].to_numpy()),
        "add": (kin.adduction_deg, gait["adduction_deg"].to_numpy()),
    }
    for k, (mod, meas) in pairs.items():
        out[f"{k}_excursion_model_deg"] = _excursion(mod)
        out[f"{k}_excursion_invivo_deg"] = _excursion(meas)
    for k, (mod, meas) in pairs.items():
        out[f"{k}_loading_model_deg"] = float(mod[k_peak] - mod[0])
        out[f"{k}_loading_invivo_deg"] = float(meas[k_peak] - meas[0])
    out["loading_flexion_deg"] = float(flex[k_peak] - flex[0])
    for k, (mod, meas) in pairs.items():
        out[f"{k}_corr"] = _corr(mod, meas)
    for k, (mod, meas) in pairs.items():
        out[f"{k}_rms_excursion_diff_deg"] = _rms_change_diff(mod, meas)
    pct = gait["gait_cycle_pct"].to_numpy()
    for k, (mod, meas) in pairs.items():
        # the timing of each curve's largest value over stance (% of the gait cycle)
        ok = np.isfinite(mod)
        out[f"{k}_peak_pct_model"] = (
            float(pct[ok][np.argmax(mod[ok])]) if ok.any() else None
        )
        out[f"{k}_peak_pct_invivo"] = float(pct[np.argmax(meas)])
    out["ir_sd_mean_deg"] = float(np.mean(gait["sd_internal_rotation_deg"]))
    return out
