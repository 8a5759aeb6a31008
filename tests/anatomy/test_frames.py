"""Anatomical frames of the femur and the tibia, from the mesh alone."""

import logging

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from condyle._paths import repo_root
from condyle.anatomy import femur_frame, load_mesh, mesh_from_arrays, sagittal_profile
from condyle.anatomy.extract import _condyle
from condyle.anatomy.frames import AnatomyError, _side, tibia_frame
from condyle.testing import synthetic_femur

ROOT = repo_root()


@pytest.fixture(scope="module")
def knee_a():
    return [
        load_mesh(ROOT / f"meshes/mskt_kneeA_R_{b}_bone.ply") for b in ("femur", "tibia")
    ]


def _moved(mesh, seed):
    rng = np.random.default_rng(seed)
    r = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    t = rng.uniform(-200, 200, 3)
    return mesh_from_arrays(mesh.vertices_mm @ r.T + t, mesh.faces, units="mm"), r, t


def test_synthetic_femur_recovers_its_condyles():
    mesh, truth = synthetic_femur()
    fr = femur_frame(mesh)
    assert fr.side == "right" and fr.side_inferred
    local = fr.transform.apply(mesh.vertices_mm)
    bone = mesh.transformed(fr.transform.rotation, fr.transform.translation)
    for n in ("medial", "lateral"):
        prof = sagittal_profile(local, mesh.faces, fr.plane_z_mm[n])
        c = _condyle(bone, prof, fr.lobe_z_mm[n])
        t = truth[n]
        centre = fr.transform.apply(t["centre"])
        assert c.a_mm == pytest.approx(t["a"], abs=0.1)
        assert c.b_mm == pytest.approx(t["b"], abs=0.1)
        dth = (np.radians(c.theta_deg) - t["theta"] + np.pi / 2) % np.pi - np.pi / 2
        assert abs(np.degrees(dth)) < 1.5
        assert c.xc_mm == pytest.approx(centre[0], abs=0.1)
        assert c.yc_mm == pytest.approx(centre[1], abs=0.1)
        assert fr.plane_z_mm[n] == pytest.approx(centre[2], abs=0.5)
        assert c.c_mm == pytest.approx(t["c"], rel=0.1)


def test_synthetic_left_femur():
    mesh, _ = synthetic_femur(side="left")
    fr = femur_frame(mesh)
    assert fr.side == "left"
    assert fr.plane_z_mm["medial"] > 0 > fr.plane_z_mm["lateral"]


def test_given_side_contradicting_geometry_is_logged(knee_a, caplog):
    with caplog.at_level(logging.WARNING):
        fr = femur_frame(knee_a[0], side="left")
    assert fr.side == "left" and not fr.side_inferred
    assert "look like a right knee" in caplog.text


def test_synthetic_femur_frame_is_its_own_frame():
    """The synthetic femur is built in its anatomical frame: the detected axes are
    the identity to about a degree (the posterior condylar line of two different
    ellipsoids is not exactly parallel to z)."""
    mesh, _ = synthetic_femur()
    r = femur_frame(mesh).transform.rotation
    angle = np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1)))
    assert angle < 1.5


@pytest.mark.parametrize("seed", [1, 2])
def test_frames_move_with_the_bone(knee_a, seed):
    """A re-posed bone gives the same frame relative to the bone (to rounding)."""
    femur, tibia = knee_a
    f0 = femur_frame(femur)
    t0 = tibia_frame(tibia, side="right")
    fm, r, t = _moved(femur, seed)
    tm, _, _ = _moved(tibia, seed)
    f1 = femur_frame(fm)
    t1 = tibia_frame(tm, side="right")
    assert f1.transform.rotation @ r == pytest.approx(f0.transform.rotation, abs=1e-9)
    assert f1.transform.apply(t) == pytest.approx(
        f0.transform.apply(np.zeros(3)), abs=1e-8
    )
    assert f1.plane_z_mm == pytest.approx(f0.plane_z_mm, abs=1e-8)
    assert f1.side == f0.side == "right"
    for k in ("medial", "lateral"):
        assert t1.compartment_centres_mm[k] == pytest.approx(
            t0.compartment_centres_mm[k], abs=1e-8
        )
    # the medial compartment of a right knee is at -z, the lateral at +z
    assert (
        t0.compartment_centres_mm["medial"][2]
        < 0
        < t0.compartment_centres_mm["lateral"][2]
    )


def test_side_inference_rules(caplog):
    assert _side(None, low_neg=-24.0, low_pos=-20.0) == ("right", True, 4.0)
    assert _side(None, low_neg=-20.0, low_pos=-24.0) == ("left", True, 4.0)
    with pytest.raises(AnatomyError, match="cannot infer the side"):
        _side(None, low_neg=-20.0, low_pos=-20.5)
    with caplog.at_level(logging.WARNING):
        assert _side("left", low_neg=-24.0, low_pos=-20.0) == ("left", False, 4.0)
    assert "look like a right knee" in caplog.text
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        _side("left", low_neg=-21.0, low_pos=-20.0)  # 1 mm: not clear enough to warn
    assert caplog.text == ""


def test_bad_side_argument(knee_a):
    with pytest.raises(ValueError, match="side must be 'right', 'left' or None"):
        femur_frame(knee_a[0], side="up")
