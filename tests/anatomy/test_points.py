"""Bone point clouds: readers, cleaning and normals on known shapes, the cut end, the
pipeline on clouds of the shipped knee, and bad clouds refused with nothing written."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from condyle._paths import repo_root
from condyle.anatomy import (
    AnatomyError,
    PointCloudError,
    extract_knee,
    load_bone,
    load_mesh,
    points_from_arrays,
    read_points,
)
from condyle.anatomy.compare import compare_knees

MESHES = repo_root() / "meshes"


def _sphere(n, r=30.0, seed=0):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return r * d, d


def _write_ply(path, p, normals=None):
    props = "property float x\nproperty float y\nproperty float z\n"
    if normals is not None:
        props += "property float nx\nproperty float ny\nproperty float nz\n"
        p = np.c_[p, normals]
    with open(path, "w") as f:
        f.write(f"ply\nformat ascii 1.0\nelement vertex {len(p)}\n{props}end_header\n")
        np.savetxt(f, p, fmt="%.6f")


def _knee_clouds(seed=0, frac=0.5, noise=0.2):
    rng = np.random.default_rng(seed)
    out = []
    for name in ("mskt_kneeA_R_femur_bone.ply", "mskt_kneeA_R_tibia_bone.ply"):
        v = load_mesh(MESHES / name).vertices_mm
        idx = np.sort(rng.choice(len(v), int(frac * len(v)), replace=False))
        out.append(v[idx] + rng.normal(0.0, noise, (len(idx), 3)))
    return out


# ---------------------------------------------------------------- known shapes
def test_sphere_normals_areas_and_slab():
    p, _ = _sphere(6000)
    b = points_from_arrays(p, units="mm")
    assert b.n_outliers == 0 and b.kind == "points" and b.faces is None
    # estimated normals point outward, along the radius
    cos_err = np.sum(b.normals * (b.points_mm / 30.0), axis=1)
    assert cos_err.min() > 0.98
    # the points' areas add up to the sphere's (random sampling: within 10%)
    assert b.weights_mm2.sum() == pytest.approx(4 * math.pi * 30.0**2, rel=0.1)
    # the slab holds ~1.2 points per mm of outline of the sparser parts
    assert b.slab_mm == pytest.approx(1.2 / b.density_per_mm2, rel=1e-12)
    # a section through the centre: the slab's points moved onto the plane within
    # their tangent planes land on the great circle, outside it by at most the
    # tangent plane's gap (w/2)^2 / 2R plus (w/2) tan(normal error)
    sec = b.section_points(np.zeros(3), np.array([0.0, 0.0, 1.0]))
    assert np.abs(sec[:, 2]).max() < 1e-9
    half = b.slab_mm / 2
    tan_err = math.tan(math.acos(float(cos_err.min())))
    dev = np.linalg.norm(sec, axis=1) - 30.0
    assert dev.min() > -half * tan_err
    assert dev.max() < half**2 / 60.0 + half * tan_err


def test_given_normals_are_oriented_outward():
    p, d = _sphere(5000)
    flip = np.where(np.arange(len(p)) % 3 == 0, -1.0, 1.0)[:, None]
    b = points_from_arrays(p, d * flip * 2.5, units="mm")  # any length, mixed signs
    assert b.normals_from.startswith("given")
    radial = b.points_mm / np.linalg.norm(b.points_mm, axis=1, keepdims=True)
    np.testing.assert_allclose(np.sum(b.normals * radial, axis=1), 1.0, atol=1e-9)


def test_outliers_are_removed():
    p, d = _sphere(5000, seed=1)
    rng = np.random.default_rng(2)
    n = 100  # 2%: 2-10 mm off the surface
    src = rng.integers(0, len(p), n)
    off = p[src] + d[src] * rng.choice([-1.0, 1.0], (n, 1)) * rng.uniform(2, 10, (n, 1))
    b = points_from_arrays(np.concatenate([p, off]), units="mm")
    r = np.linalg.norm(b.points_mm, axis=1)
    assert np.abs(r - 30.0).max() < 1.0  # every point off by 2 mm or more is gone
    assert 100 <= b.n_outliers <= 130  # and few surface points with them


def test_cut_end_of_open_and_capped_cylinders():
    rng = np.random.default_rng(3)
    axis = np.array([0.3, 0.9, 0.2])
    axis /= np.linalg.norm(axis)
    e1 = np.cross(axis, [1.0, 0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    t = rng.uniform(0, 2 * np.pi, 8000)
    h = rng.uniform(0, 70, 8000)
    wall = 15 * (np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2) + h[:, None] * axis
    # a hemispherical distal end (the condyles' stand-in) and an open or capped top
    s, _ = _sphere(4000, r=15.0, seed=4)
    end = s[s @ axis < 0]
    rr = 15 * np.sqrt(rng.uniform(0, 1, 1500))
    tt = rng.uniform(0, 2 * np.pi, 1500)
    cap = 70 * axis + rr[:, None] * (np.cos(tt)[:, None] * e1 + np.sin(tt)[:, None] * e2)
    for pts, how in (
        (np.concatenate([wall, end]), "open rim"),
        (
            np.concatenate([wall, end, cap]),
            "cap",
        ),
    ):
        b = points_from_arrays(pts + rng.normal(0, 0.1, pts.shape), units="mm")
        c, n, found = b.cut_end()
        assert how in found
        assert math.degrees(math.acos(min(1.0, n @ axis))) < 1.0
        assert abs((c - 70 * axis) @ axis) < 1.0


# ---------------------------------------------------------------- readers
def test_readers_ply_xyz_csv_give_the_same_cloud(tmp_path):
    f, _ = _knee_clouds()
    _write_ply(tmp_path / "f.ply", f)
    np.savetxt(tmp_path / "f.xyz", f, fmt="%.6f")
    np.savetxt(
        tmp_path / "f.csv",
        f / 10.0,
        delimiter=",",
        header="x_cm,y_cm,z_cm",
        comments="",
        fmt="%.7f",
    )
    clouds = [load_bone(tmp_path / n) for n in ("f.ply", "f.xyz", "f.csv")]
    for c in clouds:
        assert c.kind == "points" and c.n_input == len(f)
    assert clouds[2].units == "cm"
    np.testing.assert_allclose(clouds[0].points_mm, clouds[1].points_mm, atol=1e-5)
    np.testing.assert_allclose(clouds[0].points_mm, clouds[2].points_mm, atol=1e-4)
    # with normals, in PLY and in 6-column XYZ
    p, d = _sphere(5000)
    _write_ply(tmp_path / "s.ply", p, d)
    np.savetxt(tmp_path / "s.txt", np.c_[p, d] / [1, 1, 1, 1, 1, 1], fmt="%.6f")
    for name in ("s.ply", "s.txt"):
        b = read_points(tmp_path / name, units="mm")
        assert b.normals_from.startswith("given")


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("a,b,c\n1,2,3\n", "needs columns x, y, z"),
        ("x_furlong,y_furlong,z_furlong\n1,2,3\n", "unknown length unit 'furlong'"),
        ("x_mm,y_cm,z_mm\n1,2,3\n", "mix units"),
        ("x,y,z\n1,2,oops\n", "non-numeric"),
    ],
)
def test_malformed_csv(tmp_path, text, match):
    p = tmp_path / "c.csv"
    p.write_text(text)
    with pytest.raises(PointCloudError, match=match):
        read_points(p)


def test_header_units_are_checked_against_the_width(tmp_path):
    f, _ = _knee_clouds()
    np.savetxt(tmp_path / "f.csv", f, delimiter=",", header="x_m,y_m,z_m", comments="")
    with pytest.raises(ValueError, match="the file says m, but then the bone is"):
        read_points(tmp_path / "f.csv")


# ---------------------------------------------------------------- bad clouds
def test_bad_clouds_are_refused_with_the_reason():
    f, _ = _knee_clouds()
    with pytest.raises(PointCloudError, match="a bone surface needs at least 300"):
        points_from_arrays(f[:250], units="mm")
    flat = np.c_[np.random.default_rng(0).uniform(0, 80, (2000, 2)), np.zeros(2000)]
    with pytest.raises(PointCloudError, match="all points lie in one plane"):
        points_from_arrays(flat, units="mm")
    g = f.copy()
    g[[5, 17], 1] = np.nan
    with pytest.raises(PointCloudError, match=r"2 of \d+ points have NaN .* row 5"):
        points_from_arrays(g, units="mm")
    sparse = f[::12]  # about 1 point per 20 mm^2
    with pytest.raises(
        PointCloudError, match=r"too sparse (or too noisy )?for a section"
    ):
        points_from_arrays(sparse, units="mm")


def test_femur_given_as_tibia_and_articular_only_are_refused(tmp_path):
    f, t = _knee_clouds()
    fb, tb = points_from_arrays(f), points_from_arrays(t)
    with pytest.raises(AnatomyError, match="tibia"):
        extract_knee(fb, fb)
    top = t[:, 1] > np.percentile(t[:, 1], 80)  # a plateau patch, no shaft
    with pytest.raises(AnatomyError, match="frames='given'"):
        extract_knee(fb, points_from_arrays(t[top]))
    del tb


def test_cli_refuses_bad_clouds_and_writes_nothing(tmp_path, capsys):
    from condyle.cli import main

    f, t = _knee_clouds()
    _write_ply(tmp_path / "f.ply", f)
    _write_ply(tmp_path / "t.ply", t[:100])
    out = tmp_path / "k.json"
    assert (
        main(
            [
                "extract",
                str(tmp_path / "f.ply"),
                str(tmp_path / "t.ply"),
                "--out",
                str(out),
            ]
        )
        == 1
    )
    assert "100 distinct points" in capsys.readouterr().err
    assert not out.exists()


# ---------------------------------------------------------------- the pipeline
@pytest.fixture(scope="module")
def knee_a_mesh_geometry():
    return extract_knee(
        MESHES / "mskt_kneeA_R_femur_bone.ply", MESHES / "mskt_kneeA_R_tibia_bone.ply"
    )


@pytest.mark.parametrize("fmt", ["ply", "csv"])
def test_knee_a_clouds_extract_like_the_meshes(tmp_path, fmt, knee_a_mesh_geometry):
    """Half the vertices, 0.2 mm noise: the condyle shapes (common frame) within
    0.3 mm of the mesh extraction along the articular arc, the planes within 1 mm
    (benchmarks/point_clouds.py has the own-frame numbers and the other knees)."""
    from condyle.cli import main

    f, t = _knee_clouds(seed=0)
    for name, p in (("f", f), ("t", t)):
        if fmt == "ply":
            _write_ply(tmp_path / f"{name}.ply", p)
        else:
            np.savetxt(
                tmp_path / f"{name}.csv",
                p,
                delimiter=",",
                header="x,y,z",
                comments="",
                fmt="%.5f",
            )
    out = tmp_path / "k.json"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert (
            main(
                [
                    "extract",
                    str(tmp_path / f"f.{fmt}"),
                    str(tmp_path / f"t.{fmt}"),
                    "--out",
                    str(out),
                ]
            )
            == 0
        )
    from condyle.anatomy import load_knee_geometry

    g = load_knee_geometry(out)
    assert g.inputs["femur"]["kind"] == "points" and g.inputs["femur"]["slab_mm"] > 0
    d = compare_knees(knee_a_mesh_geometry, g)
    assert d["arc_common_mm"] <= 0.3
    assert d["plane_mm"] <= 1.0
    assert d["arc_own_mm"] <= 0.5
    for c in g.condyles.values():  # the fits carry their uncertainty as for meshes
        assert np.all(np.isfinite(c.cov)) and c.se_a_mm > 0


def test_ligament_knee_from_clouds_solves_like_the_mesh_one(knee_a_mesh_geometry):
    """Knee A as a ligament knee from clouds: the registration works and the passive
    path converges everywhere; internal rotation within 3 deg of the mesh-built knee
    (the benchmark gives 1.0-2.6 deg over seeds: the passive knee is lax, and the
    quadratic plateaus move with the points their fit region holds)."""
    from condyle.model import model_from_geometry
    from condyle.solver import solve

    f, t = _knee_clouds(seed=0)
    gc = extract_knee(
        points_from_arrays(f), points_from_arrays(t), ligaments="lenhart2015"
    )
    gm = extract_knee(
        MESHES / "mskt_kneeA_R_femur_bone.ply",
        MESHES / "mskt_kneeA_R_tibia_bone.ply",
        ligaments="lenhart2015",
    )
    assert gc.registration["femur"]["rms_mm"] < 2.0
    assert compare_knees(gm, gc)["plateau_rms_mm"] < 0.5
    flex = np.arange(0.0, 121.0, 20.0)
    kc = solve(model_from_geometry(gc, contact="ligament"), flex)
    km = solve(model_from_geometry(gm, contact="ligament"), flex)
    assert kc.converged.all()
    assert np.abs(kc.internal_rotation_deg - km.internal_rotation_deg).max() < 3.0


def test_holes_and_noise_beyond_what_fits_are_refused(knee_a_mesh_geometry):
    """A 10 mm hole on the posterior medial condyle leaves ~50 deg of its profile
    without points (the ellipse would be extrapolated across it: refused); 1.2 mm of
    noise is too noisy."""
    from condyle.geometry.frames import RigidTransform

    f, t = _knee_clouds()
    g = knee_a_mesh_geometry
    c = g.condyles["medial"]
    # the posterior point of the medial facet circle, back in the mesh's coordinates
    post = np.r_[
        c.circle_centre_mm[0] - c.circle_radius_mm, c.circle_centre_mm[1], c.plane_z_mm
    ]
    centre = RigidTransform.from_matrix(g.femur_frame).inverse().apply(post)
    holed = f[np.linalg.norm(f - centre, axis=1) > 10.0]
    with pytest.raises(
        AnatomyError, match=r"medial condyle: the profile .* has no points from"
    ):
        extract_knee(points_from_arrays(holed), points_from_arrays(t))
    rng = np.random.default_rng(5)
    with pytest.raises(PointCloudError, match="too noisy"):
        points_from_arrays(f + rng.normal(0, 1.2, f.shape))


def test_boundary_points_are_the_rim_of_an_open_hemisphere():
    """A hemisphere's cloud: its rim points see an empty half plane among their
    neighbours (a gap near 180 deg, wherever it falls in angle), the points of the cap
    do not."""
    from condyle.anatomy.points import _boundary

    n = 12000  # a Fibonacci sphere: even spacing, so that only the rim has gaps
    k = np.arange(n) + 0.5
    zc = 1.0 - 2.0 * k / n
    phi = math.pi * (1.0 + math.sqrt(5.0)) * k
    d = np.column_stack(
        [np.sqrt(1 - zc**2) * np.cos(phi), np.sqrt(1 - zc**2) * np.sin(phi), zc]
    )
    keep = d[:, 2] > 0.0
    b = points_from_arrays(30.0 * d[keep], d[keep], units="mm")
    z = b.points_mm[:, 2]
    rim = z < 0.3
    cap = z > 8.0
    mask = _boundary(b, np.flatnonzero(rim | cap))
    flagged = np.zeros(len(z), bool)
    flagged[np.flatnonzero(rim | cap)] = mask
    assert flagged[rim].mean() > 0.95
    assert not flagged[cap].any()


@pytest.mark.parametrize(("radius", "found"), [(8.0, False), (12.0, True)])
def test_a_flat_end_counts_as_the_cut_from_300_mm2(radius, found):
    """A capped cylinder's flat end is the cut when its area reaches
    ``CUT_MIN_AREA_MM2`` (300 mm^2): not at radius 8 mm (201 mm^2), at 12 mm (452)."""
    rng = np.random.default_rng(6)
    n_wall = int(8000 * radius / 15.0)
    t = rng.uniform(0, 2 * np.pi, n_wall)
    h = rng.uniform(0, 70, n_wall)
    wall = np.column_stack([radius * np.cos(t), radius * np.sin(t), h])
    s, _ = _sphere(int(4000 * (radius / 15.0) ** 2), r=radius, seed=7)
    rr = radius * np.sqrt(rng.uniform(0, 1, int(1500 * (radius / 15.0) ** 2)))
    tt = rng.uniform(0, 2 * np.pi, len(rr))
    cap = np.column_stack([rr * np.cos(tt), rr * np.sin(tt), np.full_like(rr, 70.0)])
    pts = np.concatenate([wall, s[s[:, 2] < 0], cap])
    b = points_from_arrays(pts + rng.normal(0, 0.1, pts.shape), units="mm")
    cut = b.cut_end()
    assert (cut is not None) == found
    if found:
        assert "cap" in cut[2] and abs(cut[0][2] - 70.0) < 1.0
