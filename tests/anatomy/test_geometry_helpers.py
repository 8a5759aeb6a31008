"""Small geometric helpers of the anatomy stage against closed forms: the quadratic
height field's value at its centre, and the condyle ellipsoid's lower surface under
a meniscus."""

from __future__ import annotations

import math

import numpy as np
import pytest

from condyle.anatomy.extract import _height_at
from condyle.anatomy.lenhart_patella import POLY_DEG, fit_patellar_surface
from condyle.anatomy.menisci import _condyle_bottom, _lowering
from condyle.anatomy.profiles import _gaps
from condyle.model import Condyle


def test_height_field_value_at_an_off_centre_point():
    """Samples of a quadratic surface, lopsided about (x0, z0) so that every term
    matters: the fit's constant is the surface height there, exactly."""
    rng = np.random.default_rng(2)
    x0, z0 = 3.0, -2.0
    x = x0 + rng.uniform(-2.0, 5.0, 80)
    z = z0 + rng.uniform(-1.0, 4.0, 80)
    dx, dz = x - x0, z - z0
    y = 1.5 + 0.2 * dx - 0.1 * dz + 0.03 * dx * dx + 0.02 * dx * dz + 0.04 * dz * dz
    q = np.column_stack([x, y, z])
    assert _height_at(q, x0, z0) == pytest.approx(1.5, abs=1e-10)
    # an outlier is trimmed
    q[5, 1] += 3.0
    assert _height_at(q, x0, z0) == pytest.approx(1.5, abs=1e-9)
    assert _height_at(q[:7], x0, z0) is None  # too few points


def test_condyle_bottom_is_on_the_rotated_ellipsoid():
    cond = Condyle(
        a_mm=26.0, b_mm=21.0, c_mm=18.0, xc_mm=2.0, yc_mm=5.0, z_mm=-20.0, theta_deg=25.0
    )
    t0 = np.array([1.5, -30.0, 0.5])
    x = np.array([-10.0, -3.0, 0.0, 4.0, 9.0, 60.0])
    z = np.array([-24.0, -18.0, -20.5, -15.0, -27.0, -20.0])
    y = _condyle_bottom(cond, x, z, t0)
    assert np.isnan(y[-1]) and np.isfinite(y[:-1]).all()  # 60 mm: past the condyle
    th = math.radians(cond.theta_deg)
    r = np.array(
        [[math.cos(th), -math.sin(th), 0], [math.sin(th), math.cos(th), 0], [0, 0, 1]]
    )
    for xi, yi, zi in zip(x[:-1], y[:-1], z[:-1], strict=True):
        p = np.array([xi, yi, zi]) + t0 - [cond.xc_mm, cond.yc_mm, cond.z_mm]
        local = r.T @ p
        assert (local**2 / [cond.a_mm**2, cond.b_mm**2, cond.c_mm**2]).sum() == (
            pytest.approx(1.0, abs=1e-12)
        )
        assert yi + t0[1] < cond.yc_mm  # the lower of the two surfaces


class _SectionBone:
    """A stand-in bone whose coronal section is given points (a mesh's section)."""

    kind = "mesh"

    def __init__(self, pts):
        self.pts = pts

    def section_points(self, origin, normal):
        return self.pts


def test_frontal_radius_of_a_circle_with_stray_points():
    """The distal outline of a coronal section on a circle of radius 18 mm (centre off
    the origin), plus bone above it in three bins: the lowest point per bin and the
    residual trim give the circle's radius."""
    from condyle.anatomy.extract import _frontal_radius

    plane_z, r, cy, cz = -20.0, 18.0, 25.0, -17.0
    z = np.arange(plane_z - 11.5, plane_z + 12.0, 0.25)
    y = cy - np.sqrt(r * r - (z - cz) ** 2)
    pts = np.column_stack([np.full_like(z, 4.0), y, z])
    # three bins where the outline is missing: only bone 4 mm higher is left there
    gone = (np.floor(z - plane_z) >= 3) & (np.floor(z - plane_z) < 6)
    pts[gone, 1] += 4.0
    got = _frontal_radius(_SectionBone(pts), 4.0, plane_z, 12.0)
    assert got == pytest.approx(r, rel=1e-6)


def _whole_femur(rot, head_subdivisions=3):
    """A closed stand-in for a whole femur: a 400 mm capsule shaft, a head on a neck
    30 mm to the side at the top, and a condylar block centred on the shaft at the
    bottom (rounded: no planar cap that could pass for a cut), turned by ``rot``. A
    finer head puts the vertices' centroid off the shaft."""
    import trimesh

    shaft = trimesh.creation.capsule(height=400.0, radius=14.0, count=[24, 24])
    head = trimesh.creation.icosphere(subdivisions=head_subdivisions, radius=22.0)
    head.apply_translation([30.0, 0.0, 215.0])
    neck = trimesh.creation.capsule(height=30.0, radius=10.0, count=[16, 16])
    neck.apply_transform(trimesh.transformations.rotation_matrix(1.2, [0, 1, 0]))
    neck.apply_translation([15.0, 0.0, 205.0])
    knee = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    knee.apply_scale([38.0, 30.0, 22.0])
    knee.apply_translation([0.0, 0.0, -205.0])
    parts = [shaft, head, neck, knee]
    v = np.concatenate([p.vertices for p in parts]) @ rot.T
    offs = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
    f = np.concatenate([p.faces + o for p, o in zip(parts, offs, strict=True)])
    return v, f


@pytest.mark.parametrize(("seed", "head_subdivisions"), [(0, 3), (1, 3), (2, 5)])
def test_whole_femur_long_axis_points_away_from_the_knee(seed, head_subdivisions):
    """A whole femur has no cut: its long axis is the principal one, and the knee is
    the end that sits on the mid-shaft line (the head is off it), wherever the
    vertices are densest."""
    from scipy.spatial.transform import Rotation

    from condyle.anatomy._features import _long_axis
    from condyle.anatomy.mesh import mesh_from_arrays

    rot = Rotation.random(random_state=seed).as_matrix()
    v, f = _whole_femur(rot, head_subdivisions)
    y, height, how = _long_axis(mesh_from_arrays(v, f, units="mm"), "femur")
    assert how == "whole bone"
    assert y @ (rot @ [0.0, 0.0, 1.0]) > 0.99  # towards the hip
    assert height > 400.0


def test_lowering_brings_points_onto_the_condyle_and_leaves_the_rest():
    """A meniscus point above the condyle's lower surface comes down onto it; one
    below it, or where the condyle is not overhead, stays where it is."""
    cond = Condyle(
        a_mm=25.0, b_mm=20.0, c_mm=18.0, xc_mm=0.0, yc_mm=0.0, z_mm=0.0, theta_deg=0.0
    )
    t0 = np.zeros(3)
    xyz = np.array([[0.0, -15.0, 0.0], [0.0, -25.0, 0.0], [60.0, 5.0, 0.0]])
    low = _lowering(cond, xyz, t0)
    assert low[0] == pytest.approx(-15.0 + 20.0, abs=1e-12)  # down to y = -20
    assert low[1] == 0.0 and low[2] == 0.0


def test_patellar_surface_is_fitted_about_its_own_origin():
    """Samples of a known quartic off the patella's origin (centred at y = 12, z = -7):
    the coefficients, read as the kernel reads them (powers of (y - y0) / scale and
    (z - z0) / scale, in the fit's order), give the surface back."""
    rng = np.random.default_rng(4)
    y = 12.0 + rng.uniform(-15.0, 15.0, 400)
    z = -7.0 + rng.uniform(-12.0, 12.0, 400)

    def surf(y, z):
        return 2.0 + 0.1 * (y - 10.0) + 0.02 * (z + 5.0) ** 2 - 1e-4 * (y - 10.0) ** 3 * z

    c = np.column_stack([surf(y, z), y, z])
    n = np.tile([-1.0, 0.0, 0.0], (len(y), 1))
    fit = fit_patellar_surface(c, np.ones(len(y)), n)
    y0, z0 = fit["surface_origin_mm"]
    sc = fit["surface_scale_mm"]
    assert fit["surface_rms_mm"] < 1e-9
    yt, zt = np.array([5.0, 12.0, 20.0]), np.array([-10.0, -7.0, 0.0])
    u, v = (yt - y0) / sc, (zt - z0) / sc
    coef = iter(fit["surface_coefficients"])
    val = sum(
        next(coef) * u**i * v**j
        for i in range(POLY_DEG + 1)
        for j in range(POLY_DEG + 1 - i)
    )
    np.testing.assert_allclose(val, surf(yt, zt), atol=1e-8)


def test_widest_gap_found_at_either_end_of_the_arc():
    """The widest stretch without points may open at the arc's start, inside it, or at
    its end."""
    arc = (10.0, 120.0)
    assert _gaps(np.array([60.0, 70.0, 115.0]), arc) == (50.0, 10.0, 60.0)
    assert _gaps(np.array([12.0, 20.0, 90.0, 118.0]), arc) == (70.0, 20.0, 90.0)
    assert _gaps(np.array([12.0, 20.0, 30.0]), arc) == (90.0, 30.0, 120.0)
