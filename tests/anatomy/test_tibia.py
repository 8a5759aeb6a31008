"""Horn points: from meniscus meshes, and by the rule measured on them."""

import numpy as np
import pytest

from condyle._paths import repo_root
from condyle.anatomy.frames import AnatomyError, tibia_frame
from condyle.anatomy.mesh import load_mesh, mesh_from_arrays
from condyle.anatomy.tibia import (
    HORN_RULE,
    HORNS,
    horns_from_menisci,
    horns_from_rule,
    rule_constants,
)

ROOT = repo_root()


@pytest.fixture(scope="module")
def set_b():
    tibia = load_mesh(ROOT / "meshes/mskt_setB_R_tibia_bone.ply")
    menisci = [
        load_mesh(ROOT / f"meshes/mskt_setB_R_meniscus_{n}.ply", units="mm")
        for n in ("medial", "lateral")
    ]
    return tibia_frame(tibia, side="right"), menisci


def test_rule_reproduces_set_b(set_b):
    """HORN_RULE is what rule_constants measures on the set-B menisci, and the rule
    puts the horns back where the menisci have them (to the rounding of the rule)."""
    frame, menisci = set_b
    measured = horns_from_menisci(frame, *menisci)
    assert measured.method == "menisci"
    assert rule_constants(frame, measured) == HORN_RULE
    ruled = horns_from_rule(frame)
    assert np.abs(ruled.as_array() - measured.as_array()).max() < 0.01
    for h in HORNS:  # each horn lies in its compartment's sagittal plane
        name = h.split("_")[0]
        assert measured.points_mm[h][2] == frame.compartment_centres_mm[name][2]
    pts = measured.points_mm
    for name in ("medial", "lateral"):  # anterior horn in front of the posterior one
        assert pts[f"{name}_anterior"][0] > pts[f"{name}_posterior"][0]


def test_a_meniscus_off_its_compartment_is_refused(set_b):
    frame, (medial, lateral) = set_b
    far = mesh_from_arrays(
        medial.vertices_mm + np.array([0.0, 0.0, 200.0]), medial.faces, units="mm"
    )
    with pytest.raises(AnatomyError, match="medial meniscus does not reach"):
        horns_from_menisci(frame, far, lateral)


def test_horns_from_meniscus_point_clouds_match_the_meshes(set_b):
    """The menisci as point clouds (their mesh vertices, no faces): each horn is the
    mean of the top layer of points, within 0.8 mm of the horn the meshes give, and
    at the layer's height (not above the highest point)."""
    from condyle.anatomy.points import points_from_arrays

    frame, menisci = set_b
    from_mesh = horns_from_menisci(frame, *menisci)
    clouds = [points_from_arrays(m.vertices_mm, units="mm") for m in menisci]
    from_points = horns_from_menisci(frame, *clouds)
    for h in HORNS:
        got, want = from_points.points_mm[h], from_mesh.points_mm[h]
        assert np.linalg.norm(got - want) < 0.8, h
        assert got[1] <= want[1] + 0.3, h
