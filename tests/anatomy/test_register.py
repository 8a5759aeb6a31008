"""Registration of the Lenhart bones onto other knees, and what it refuses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from condyle._paths import repo_root
from condyle.anatomy import extract_knee
from condyle.anatomy.lenhart import _surface_sample, _template, transfer_ligaments
from condyle.anatomy.mesh import load_mesh, mesh_from_arrays
from condyle.anatomy.register import RegistrationError, register_points

MESHES = repo_root() / "meshes"


def _rot(axis, deg):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    t = math.radians(deg)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(t) * k + (1 - math.cos(t)) * k @ k


def test_known_similarity_is_recovered_and_insertions_land_within_half_a_mm():
    """The Lenhart bones moved by a known rotation, translation and scale are the
    subject: the registrations recover the transforms and put every insertion (and via
    point) back where the transform sends it, within 0.5 mm."""
    tpl = _template()
    fm = load_mesh(MESHES / "jam_lenhart2015_R_femur_subchondral.ply")
    tb = load_mesh(MESHES / "jam_lenhart2015_R_tibia_bone.ply")
    truth = {
        "femur": (_rot([0.2, 1.0, 0.3], 4.0), np.array([2.0, -1.5, 1.0]), 1.06),
        "tibia": (_rot([1.0, 0.1, -0.4], 3.0), np.array([-1.0, 2.0, 0.5]), 1.05),
    }

    def move(bone, p):
        r, t, s = truth[bone]
        return s * np.asarray(p, float).reshape(-1, 3) @ r.T + t

    res = transfer_ligaments(
        move("femur", fm.vertices_mm),
        fm.faces,
        move("tibia", tb.vertices_mm),
        tb.faces,
        side="right",
        femur_width_mm=tpl["femur_width"] * truth["femur"][2],
        tibia_width_mm=tpl["tibia_width"] * truth["tibia"][2],
        femur_centre_mm=move("femur", tpl["femur_centre"])[0],
        tibia_centre_mm=move("tibia", tpl["tibia_centre"])[0],
    )
    for bone in ("femur", "tibia"):
        reg = res["registration"][bone]
        assert reg["scale"] == pytest.approx(truth[bone][2], abs=0.005)
        # the summary's rotation is the angle of the one recovered (4 and 3 deg)
        angle = {"femur": 4.0, "tibia": 3.0}[bone]
        assert reg["rotation_deg"] == pytest.approx(angle, abs=0.3)
        assert reg["rms_mm"] < 0.3
    worst = 0.0
    far = 0.0  # the ITB's pelvic and trochanteric points, 370-510 mm from the knee

    def check(got_p, want_p):
        nonlocal worst, far
        err = float(np.linalg.norm(np.asarray(got_p) - want_p))
        dist = float(np.linalg.norm(want_p))
        if dist > 100.0:
            far = max(far, err / dist)
        else:
            worst = max(worst, err)

    for lg, got in zip(tpl["ligaments"], res["ligaments"], strict=True):
        check(got["femur_mm"], move("femur", lg.femur_mm)[0])
        check(got["tibia_mm"], move("tibia", lg.tibia_mm)[0])
        if lg.via_mm is not None:
            check(got["via_mm"], move(lg.via_body, lg.via_mm)[0])
        if lg.wrap_kind is not None:
            # the wrap obstacle travels with its bone: centre, axes and radii
            r, _, sc = truth[lg.wrap_body]
            check(got["wrap_centre_mm"], move(lg.wrap_body, lg.wrap_centre_mm)[0])
            w_got = np.reshape(got["wrap_axes"], (3, 3))
            w_want = r @ np.reshape(lg.wrap_axes, (3, 3))
            assert np.abs(w_got - w_want).max() < 0.01
            assert got["wrap_radii_mm"] == pytest.approx(
                [sc * v for v in lg.wrap_radii_mm], rel=0.01
            )
    assert worst < 0.5, worst
    # extrapolated points far from the registered region: within 1.5% of their reach
    assert far < 0.015, far
    assert [g["reference_strain"] for g in res["ligaments"]] == pytest.approx(
        list(tpl["reference_strain"])
    )


def test_a_registration_that_does_not_converge_is_refused():
    tpl = _template()
    tb = load_mesh(MESHES / "jam_lenhart2015_R_tibia_bone.ply")
    surf = _surface_sample(tb.vertices_mm, tb.faces) + np.array([4.0, -3.0, 2.0])
    with pytest.raises(RegistrationError, match="did not converge in 2 iterations"):
        register_points(tpl["tibia_points"][::10], surf, max_iter=2, name="tibia")


def test_femur_and_tibia_of_different_knees_are_refused(tmp_path, capsys):
    from condyle.cli import main

    out = tmp_path / "g.json"
    rc = main(
        [
            "extract",
            str(MESHES / "mskt_kneeA_R_femur_bone.ply"),
            str(MESHES / "gias_LLP26mean_L_proximal_tibia.ply"),
            "--side",
            "right",
            "--ligaments",
            "lenhart2015",
            "--out",
            str(out),
        ]
    )
    assert rc == 1 and not out.exists()
    assert "looks like a left knee but side = 'right'" in capsys.readouterr().err
    # a tibia of another (much larger) knee: the scales disagree
    tb = load_mesh(MESHES / "mskt_kneeA_R_tibia_bone.ply")
    big = mesh_from_arrays(tb.vertices_mm * 1.25, tb.faces, units="mm")
    with pytest.raises(RegistrationError, match="bones of different knees"):
        extract_knee(MESHES / "mskt_kneeA_R_femur_bone.ply", big, ligaments="lenhart2015")


def test_a_tibia_without_a_plateau_is_refused(tmp_path, capsys):
    from condyle.cli import main

    tb = load_mesh(MESHES / "mskt_kneeA_R_tibia_bone.ply")
    v = tb.vertices_mm
    # the shaft only: drop everything within 25 mm of the top
    axis_top = v[:, 1].max()
    keep = (v[:, 1] < axis_top - 25.0)[tb.faces].all(axis=1)
    import trimesh

    m = trimesh.Trimesh(v, tb.faces[keep], process=False)
    path = tmp_path / "shaft.ply"
    m.export(path)
    out = tmp_path / "g.json"
    rc = main(
        [
            "extract",
            str(MESHES / "mskt_kneeA_R_femur_bone.ply"),
            str(path),
            "--ligaments",
            "lenhart2015",
            "--out",
            str(out),
        ]
    )
    assert rc == 1 and not out.exists()
    assert "plateau" in capsys.readouterr().err


def test_left_gias_knee_and_its_mirror_give_the_same_motions():
    """The left GIAS knee and its mirror image (z -> -z, faces re-wound), extracted and
    built as ligament knees, give the same angles; translations flip sign in z (the
    documented mirror). Registrations, ellipses and plateaus mirror exactly; the
    condyles' mediolateral semi-axes do not (the frontal outline is sampled in 1 mm bins
    whose phase flips with the mirror), which moves the angles by up to 0.16 deg."""
    from condyle.model import model_from_geometry
    from condyle.solver import solve

    fm = load_mesh(MESHES / "gias_LLP26mean_L_distal_femur.ply")
    tb = load_mesh(MESHES / "gias_LLP26mean_L_proximal_tibia.ply")
    mz = np.array([1.0, 1.0, -1.0])
    fm_r = mesh_from_arrays(fm.vertices_mm * mz, fm.faces[:, ::-1], units="mm")
    tb_r = mesh_from_arrays(tb.vertices_mm * mz, tb.faces[:, ::-1], units="mm")
    g_l = extract_knee(fm, tb, ligaments="lenhart2015")
    g_r = extract_knee(fm_r, tb_r, ligaments="lenhart2015")
    assert (g_l.side, g_r.side) == ("left", "right")
    for bone in ("femur", "tibia"):
        assert g_l.registration[bone]["rms_mm"] == pytest.approx(
            g_r.registration[bone]["rms_mm"], abs=0.02
        )
    flex = np.arange(0.0, 121.0, 10.0)
    k_l = solve(model_from_geometry(g_l, contact="ligament"), flex)
    k_r = solve(model_from_geometry(g_r, contact="ligament"), flex)
    assert k_l.converged.all() and k_r.converged.all()
    np.testing.assert_allclose(
        k_l.internal_rotation_deg, k_r.internal_rotation_deg, atol=0.25
    )
    np.testing.assert_allclose(k_l.adduction_deg, k_r.adduction_deg, atol=0.25)
    np.testing.assert_allclose(k_l.translation_mm * mz, k_r.translation_mm, atol=0.15)
