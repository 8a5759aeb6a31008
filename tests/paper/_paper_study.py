"""The reduced paper-study file the paper tests run (shared by the test modules)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
GAIT = ROOT / "studies" / "data" / "gray2019_biplane_tibiofemoral_gait_mean_sd.csv"
FEMUR = ROOT / "meshes" / "mskt_kneeA_R_femur_bone.ply"
TIBIA = ROOT / "meshes" / "mskt_kneeA_R_tibia_bone.ply"


def write_study(tmp_path, *, extra="", gait=GAIT, femur=FEMUR):
    """A small paper study: 3 OAT parameters x 3 levels, 12 uncertainty samples."""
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
