"""extract_knee: the knee geometry record from real meshes (pose and unit invariance,
the shipped knees, horn points, JSON, errors)."""

import json
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from condyle._paths import repo_root
from condyle.anatomy import (
    AnatomyError,
    extract_knee,
    femur_frame,
    load_knee_geometry,
    load_mesh,
    mesh_from_arrays,
    tibia_frame,
)
from condyle.anatomy.tibia import HORN_RULE, horns_from_menisci, rule_constants
from condyle.geometry import Ellipse

ROOT = repo_root()

KNEE_A = (
    str(ROOT / "meshes/mskt_kneeA_R_femur_bone.ply"),
    str(ROOT / "meshes/mskt_kneeA_R_tibia_bone.ply"),
)
ATLAS = (
    str(ROOT / "meshes/gias_LLP26mean_L_distal_femur.ply"),
    str(ROOT / "meshes/gias_LLP26mean_L_proximal_tibia.ply"),
)
SET_B = str(ROOT / "meshes/mskt_setB_R_tibia_bone.ply")
MENISCI = (
    str(ROOT / "meshes/mskt_setB_R_meniscus_medial.ply"),
    str(ROOT / "meshes/mskt_setB_R_meniscus_lateral.ply"),
)


@pytest.fixture(scope="module")
def knee_a():
    return [load_mesh(p) for p in KNEE_A]


@pytest.fixture(scope="module")
def atlas():
    return [load_mesh(p) for p in ATLAS]


def _ellipse(c):
    return Ellipse(
        xc=c.xc_mm, yc=c.yc_mm, a=c.a_mm, b=c.b_mm, theta=np.radians(c.theta_deg)
    )


def curve_rms(c1, c2):
    """RMS distance of curve 2 from curve 1 over the articular arc (-20..120 deg)."""
    e1, e2 = _ellipse(c1), _ellipse(c2)
    phi = np.radians(np.linspace(-20, 120, 141))
    probe = np.array(c1.circle_centre_mm) + 40 * np.c_[-np.sin(phi), -np.cos(phi)]
    foot, _, _ = e1.foot_points(probe)
    return float(np.sqrt(np.mean(e2.signed_distance(foot) ** 2)))


def _reposed(mesh, rot, shift, scale):
    return mesh_from_arrays((mesh.vertices_mm @ rot.T + shift) * scale, mesh.faces)


@pytest.mark.parametrize("which", ["knee_a", "atlas"])
def test_pose_and_unit_invariance(which, request):
    femur, tibia = request.getfixturevalue(which)
    base = extract_knee(femur, tibia)
    rng = np.random.default_rng(7)
    for k in range(3):
        rot = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
        shift = rng.normal(size=3) * 250.0
        scale = 1e-3 if k % 2 else 1.0  # every other copy saved in metres
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rec = extract_knee(
                _reposed(femur, rot, shift, scale), _reposed(tibia, rot, shift, scale)
            )
        assert rec.side == base.side
        for n in ("medial", "lateral"):
            assert curve_rms(base.condyles[n], rec.condyles[n]) < 0.1
            assert rec.condyles[n].plane_z_mm == pytest.approx(
                base.condyles[n].plane_z_mm, abs=0.05
            )
        for h in base.horns_mm:
            assert np.linalg.norm(np.subtract(base.horns_mm[h], rec.horns_mm[h])) < 0.5


def test_shipped_femurs(knee_a, atlas):
    a = extract_knee(*knee_a)
    g = extract_knee(*atlas)
    assert a.side == "right" and a.side_inferred
    assert g.side == "left" and g.side_inferred
    for rec in (a, g):
        for n, c in rec.condyles.items():
            # flexion-facet radius in the published range (19-23 mm)
            assert 19.0 <= c.posterior_radius_mm <= 23.0, (n, c.posterior_radius_mm)
            assert c.rms_mm < 0.15
            assert 20.0 < c.b_mm <= c.a_mm < 60.0
            assert 10.0 < c.c_mm < 40.0
        # right knee: medial at -z; left knee: medial at +z
        sign = -1.0 if rec.side == "right" else 1.0
        assert sign * rec.condyles["medial"].plane_z_mm > 15.0
        assert -sign * rec.condyles["lateral"].plane_z_mm > 15.0
        for h, p in rec.horns_mm.items():
            assert (p[2] < 0) == ((h.startswith("medial")) == (rec.side == "right"))
            assert (p[0] > 0) == h.endswith("anterior")


def test_frame_is_orthonormal_and_knee_a_frames_agree(knee_a):
    rec = extract_knee(*knee_a)
    for m in (rec.femur_frame, rec.tibia_frame, rec.tibia_in_femur):
        r = np.asarray(m)[:3, :3]
        assert np.allclose(r @ r.T, np.eye(3), atol=1e-9) and np.linalg.det(r) > 0
    # both bones of knee A come from one scan: the tibial frame is nearly the femoral one
    r = np.asarray(rec.tibia_in_femur)[:3, :3]
    assert np.degrees(np.arccos((np.trace(r) - 1) / 2)) < 10.0


def test_horns_from_real_menisci_match_shipped_points():
    tibia = load_mesh(SET_B)
    fr = tibia_frame(tibia, side="right")
    men = [load_mesh(p, units="mm") for p in MENISCI]
    horns = horns_from_menisci(fr, *men)
    # meshes/horn_points.csv, "peak" rows, set-B mesh coordinates
    shipped = {
        "medial_anterior": (21.22, 5.00),
        "medial_posterior": (-14.01, 6.04),
        "lateral_anterior": (13.61, 5.33),
        "lateral_posterior": (-14.64, 10.34),
    }
    inv = fr.transform.inverse()
    for k, (x, y) in shipped.items():
        p = inv.apply(horns.points_mm[k])
        assert abs(p[0] - x) < 1.0 and abs(p[1] - y) < 1.0, (k, p)
    # the rule's constants are these measurements
    assert rule_constants(fr, horns) == HORN_RULE


def test_json_round_trip(tmp_path, knee_a):
    rec = extract_knee(*knee_a)
    path = rec.to_json(tmp_path / "knee.json")
    back = load_knee_geometry(path)
    assert back == rec
    data = json.loads(path.read_text())
    assert {
        "a_mm",
        "b_mm",
        "xc_mm",
        "yc_mm",
        "theta_deg",
        "plane_z_mm",
        "posterior_radius_mm",
        "rms_mm",
    } <= set(data["condyles"]["medial"])
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_knee_geometry(bad)
    bad.write_text(json.dumps({"format": "something else"}))
    with pytest.raises(ValueError, match="not a condyle knee geometry"):
        load_knee_geometry(bad)
    del data["horns_mm"]
    bad.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="missing or has a malformed field"):
        load_knee_geometry(bad)
    with pytest.raises(FileNotFoundError):
        load_knee_geometry(tmp_path / "none.json")


def test_not_a_femur_or_tibia(knee_a):
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=3, radius=40.0)
    ball = mesh_from_arrays(sphere.vertices, sphere.faces, units="mm")
    with pytest.raises(AnatomyError, match="cannot find the long axis"):
        femur_frame(ball)
    box = trimesh.creation.box(extents=(60.0, 90.0, 80.0))
    block = mesh_from_arrays(box.vertices, box.faces, units="mm")
    with pytest.raises(AnatomyError, match="notch"):
        femur_frame(block)
    with pytest.raises(AnatomyError, match="tibia"):
        extract_knee(knee_a[0], block)
    # a tibia offered as a femur
    with pytest.raises(AnatomyError):
        femur_frame(knee_a[1])


def test_planes_can_be_overridden(knee_a):
    rec = extract_knee(*knee_a, plane_z_mm={"medial": -20.0, "lateral": 24.0})
    assert rec.condyles["medial"].plane_z_mm == -20.0
    assert rec.condyles["lateral"].plane_z_mm == 24.0
    with pytest.raises(AnatomyError, match="medial condyle"):
        extract_knee(*knee_a, plane_z_mm={"medial": -80.0, "lateral": 24.0})


def test_a_coarse_generic_femur_is_refined_and_extracted(knee_a_geometry):
    """OpenSim's generic femur and tibia (gait2392/Rajagopal, via myo-sim: 10 and 14 mm
    facets) give too few points for the notch split as read; refined to 2 mm edges
    they are extracted, and the record says so. A segmentation (knee A, 1.6 mm) is
    taken as it is."""
    g = extract_knee(
        ROOT / "meshes/myosim_r_femur.ply", ROOT / "meshes/myosim_r_tibia.ply"
    )
    assert g.side == "right"
    assert g.inputs["femur"]["refined_from"]["vertices"] == 456
    assert g.inputs["tibia"]["refined_from"]["median_edge_mm"] == pytest.approx(13.77)
    assert sum("mesh is coarse" in n for n in g.notes) == 2
    for c in g.condyles.values():  # a distal femur's size
        assert 15.0 < c.b_mm < 30.0 and 15.0 < c.a_mm < 45.0
    assert "refined_from" not in knee_a_geometry.inputs["femur"]
    assert not any("mesh is coarse" in n for n in knee_a_geometry.notes)
