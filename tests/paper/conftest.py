from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def knee_a_geometry():
    from condyle.anatomy import extract_knee

    return extract_knee(
        ROOT / "meshes" / "mskt_kneeA_R_femur_bone.ply",
        ROOT / "meshes" / "mskt_kneeA_R_tibia_bone.ply",
    )
