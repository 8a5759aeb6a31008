"""The ligament knee's patch contact (``Cartilage.patch_spacing_mm > 0``): the elastic
foundation integrated over samples of the condyle's surface instead of the deepest
point. Known answers, its gradient and Hessian, agreement with the point contact where
both hold, and the conforming plateaus only the patch solves."""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
import pytest

from condyle._numba import kernels
from condyle._paths import repo_root
from condyle.anatomy.mesh import load_mesh
from condyle.anatomy.plateau import fit_surface, plateau_surfaces
from condyle.geometry import bspline
from condyle.model import JointLoad, KneeModel, load_model, save_model
from condyle.model.model import Cartilage, Plateau
from condyle.solver import _sliding as S
from condyle.solver import solve
from condyle.solver._pack_contact import patch_samples
from condyle.solver.sliding import pack_sliding
from condyle.testing import ligament_potential_differences, sphere_ligament_knee

LENHART = repo_root() / "studies" / "models" / "lenhart2015.toml"
FLEX = np.arange(0.0, 121.0, 2.0)


def _patch(m: KneeModel, spacing_mm: float = 1.0) -> KneeModel:
    return m.replace(cartilage=dc.replace(m.cartilage, patch_spacing_mm=spacing_mm))


@pytest.fixture(scope="module")
def lenhart() -> KneeModel:
    return load_model(LENHART)


@pytest.fixture(scope="module")
def lenhart_spline(lenhart) -> KneeModel:
    """The Lenhart knee with its whole-compartment spline plateaus (patch contact)."""
    tc = load_mesh(repo_root() / "meshes" / "jam_lenhart2015_R_tibia_cartilage.ply")
    pl = plateau_surfaces(tc.vertices_mm, tc.faces, lenhart.plateaus, side="right")
    return _patch(lenhart.replace(plateaus=pl))


def _flat_spline(z0_mm: float, y0_mm: float, tilt: float = 0.0) -> dict:
    """The surface fields of a plane ``y = y0 + tilt (z - z0)`` as a spline over 40 by
    40 mm round (0, z0): B-splines reproduce a plane exactly."""
    step, n = 2.0, 20
    x0, zg = -20.0, z0_mm - 20.0
    # the coefficient of basis j sits at its centre, the knot x0 + (j - 1) step
    zc = zg + (np.arange(n + 3) - 1.0) * step
    coef = np.tile(y0_mm + tilt * (zc - z0_mm), (n + 3, 1))
    return {
        "surface_step_mm": step,
        "surface_origin_mm": (x0, zg),
        "surface_coefficients_mm": coef,
    }


def _sphere_knee(
    spacing_mm: float, load_n: float = 700.0, side="right", spline_tilt=None
) -> KneeModel:
    """The two spheres over flat plateaus (:func:`condyle.testing.sphere_ligament_knee`,
    menisci 50 N/mm) with the patch contact; ``spline_tilt``: the plateaus as spline
    planes tilted toward the knee's lateral side."""
    fields = None
    if spline_tilt is not None:

        def fields(z0, y0, zs):
            return _flat_spline(z0, y0, zs * spline_tilt)

    return sphere_ligament_knee(
        load_n, 50.0, side, patch_spacing_mm=spacing_mm, plateau_fields=fields
    )


def test_samples_cover_the_facing_surface_with_its_area():
    """The samples' areas add up to the ellipsoid's surface between the kept normals:
    for a sphere, the zone between the two latitudes of the frontal limit and the
    sagittal sector of -30..150 deg of flexion (half the longitudes)."""
    r = 25.0
    smp = patch_samples((0.0, 0.0, 0.0, r, r, r, 0.0), 0.5)
    frontal = math.radians(50.0)
    exact = (180.0 / 360.0) * 2.0 * math.pi * r * r * 2.0 * math.sin(frontal)
    assert smp[:, 3].sum() == pytest.approx(exact, rel=0.02)
    # every sample on the sphere, none facing proximally-anteriorly
    np.testing.assert_allclose(np.linalg.norm(smp[:, :3], axis=1), r, rtol=1e-12)
    flex = np.degrees(np.arctan2(-smp[:, 0], -smp[:, 1]))
    assert flex.min() >= -30.0 and flex.max() <= 150.0
    # a finer spacing gives more, smaller samples over the same surface
    fine = patch_samples((0.0, 0.0, 0.0, r, r, r, 0.0), 0.25)
    assert len(fine) > 3 * len(smp)
    assert fine[:, 3].sum() == pytest.approx(exact, rel=0.01)


@pytest.mark.parametrize("spacing_mm", [0.5, 0.25])
def test_sphere_on_flat_plateau_is_the_foundation_answer(spacing_mm):
    """A sphere pressed into a flat foundation by ``d``: ``F = pi K R d^2`` (the cap's
    integral of ``K (d - R (1 - cos chi))`` over its surface, exact for the sphere).
    The solved compression is that depth, to the sampling's accuracy."""
    m = _sphere_knee(spacing_mm)
    k_found = m.cartilage.foundation_modulus_n_per_mm3
    kin = solve(m, [0.0, 30.0, 60.0, 90.0])
    assert kin.converged.all() and kin.stable.all()
    depth = math.sqrt(350.0 / (math.pi * k_found * 25.0))
    np.testing.assert_allclose(kin.contact_forces_n, 350.0, rtol=1e-6)
    tol = 0.01 if spacing_mm == 0.5 else 0.004
    np.testing.assert_allclose(kin.compression_mm, depth, rtol=tol)
    np.testing.assert_allclose(kin.contact_depth_mm, depth, rtol=tol)
    np.testing.assert_allclose(kin.internal_rotation_deg, 0.0, atol=0.05)
    np.testing.assert_allclose(kin.adduction_deg, 0.0, atol=0.05)
    np.testing.assert_allclose(kin.contact_points_mm[:, :, 0], 0.0, atol=0.05)


def test_sphere_on_a_flat_spline_plateau_is_the_same_answer():
    """The plane as a spline surface: the same depth as the quadratic plane."""
    quad = solve(_sphere_knee(0.5), [0.0, 60.0])
    spl = solve(_sphere_knee(0.5, spline_tilt=0.0), [0.0, 60.0])
    assert spl.converged.all()
    np.testing.assert_allclose(spl.compression_mm, quad.compression_mm, rtol=1e-9)
    np.testing.assert_allclose(spl.contact_forces_n, quad.contact_forces_n, rtol=1e-9)


@pytest.mark.parametrize("tilt", [None, 0.08])
def test_left_sphere_knee_is_the_mirror_image(tilt):
    """Left knees pack their mirror image: samples, and a spline surface tilted toward
    the knee's lateral side (its columns reversed)."""
    right = solve(_sphere_knee(0.5, 500.0, spline_tilt=tilt), [0.0, 45.0, 90.0])
    left = solve(
        _sphere_knee(0.5, 500.0, side="left", spline_tilt=tilt), [0.0, 45.0, 90.0]
    )
    assert right.converged.all() and left.converged.all()
    np.testing.assert_allclose(left.compression_mm, right.compression_mm, rtol=1e-10)
    np.testing.assert_allclose(left.contact_forces_n, right.contact_forces_n, rtol=1e-8)
    # each knee's own frame: the mediolateral component changes sign
    mirror = np.array([1.0, 1.0, -1.0])
    np.testing.assert_allclose(
        left.translation_mm * mirror, right.translation_mm, atol=1e-9
    )
    if tilt:  # the tilt pushes the spheres sideways against the menisci's springs
        assert np.abs(right.translation_mm[:, 2]).min() > 0.1


@pytest.mark.parametrize(
    ("flex_deg", "spline"), [(0.0, False), (60.0, False), (110.0, False), (30.0, True)]
)
def test_gradient_and_hessian_match_differences(
    lenhart, lenhart_spline, flex_deg, spline
):
    """The patch's exact gradient (the normal's tilt differentiated too) against
    central differences of the potential, and the Hessian against differences of the
    gradient, near the loaded equilibrium (moved off it); on the quadratic plateaus
    and on the spline surfaces."""
    base = lenhart_spline if spline else _patch(lenhart, 1.0)
    m = base.replace(load=JointLoad.compressive(700.0))
    p = pack_sliding(m)
    nl = len(m.ligaments)
    a = math.radians(flex_deg)
    q = solve(m, [flex_deg])._raw["q"][0] + np.array([0.01, -0.01, 0.2, 0.1, -0.2])
    uw = np.zeros((S.UW_ROWS, 2))
    g = np.zeros(5)
    h = np.zeros((5, 5))
    ws = S.make_ws(nl)
    S.evaluate(p, a, q, uw, g, h, 2, ws)
    assert ws[2].min() > 0.0  # both compartments loaded
    gf, hf = ligament_potential_differences(p, a, q, nl, uw)
    np.testing.assert_allclose(g, gf, rtol=1e-5, atol=1e-4 * np.abs(g).max())
    # samples entering or leaving the patch between the steps: a few per mille
    np.testing.assert_allclose(
        0.5 * (hf + hf.T), h, rtol=5e-3, atol=5e-3 * np.abs(h).max()
    )


def test_agrees_with_the_point_contact_on_the_lenhart_knee(lenhart):
    """Where the point contact holds (a condyle much more curved than its plateau),
    the two laws are the same foundation: the paths agree to within a degree and a
    millimetre (measured: 0.8 deg, 0.5 mm; the point law's stiffness is frozen at the
    distal curvatures, the patch's follows the overlap)."""
    for m in (lenhart, lenhart.replace(load=JointLoad.compressive(700.0))):
        kp = solve(m, FLEX)
        kq = solve(_patch(m), FLEX)
        assert kp.converged.all() and kq.converged.all()
        assert np.abs(kq.internal_rotation_deg - kp.internal_rotation_deg).max() < 1.0
        assert np.abs(kq.adduction_deg - kp.adduction_deg).max() < 0.5
        assert np.abs(kq.translation_mm - kp.translation_mm).max() < 1.0
        # the contact forces balance the load and the bundles, whose tensions the
        # small pose differences move (passive: 16% of the total at most)
        diff = np.abs(kq.contact_forces_n - kp.contact_forces_n).max(axis=1)
        assert (diff <= 0.15 * kp.contact_forces_n.sum(axis=1)).all()


def test_a_conforming_plateau_solves_only_as_a_patch(lenhart):
    """A medial plateau as concave sagittally as the condyle (radius 20 mm): the point
    contact's deepest point is not defined and its start fails; the patch solves
    every frame, passive and loaded."""
    pl = dict(lenhart.plateaus)
    pl["medial"] = dc.replace(pl["medial"], curvature_sagittal_per_mm=0.05)
    cup = lenhart.replace(plateaus=pl)
    assert not solve(cup, FLEX).converged.any()
    for load in (None, 700.0):
        m = cup if load is None else cup.replace(load=JointLoad.compressive(load))
        kin = solve(_patch(m), FLEX)
        assert kin.converged.all()
        assert (kin.contact_forces_n > 0).all()


def test_spacing_is_checked_and_survives_the_model_file(tmp_path, lenhart):
    with pytest.raises(ValueError, match="patch_spacing_mm must be 0"):
        Cartilage(patch_spacing_mm=0.1)
    with pytest.raises(ValueError, match="patch_spacing_mm must be 0"):
        Cartilage(patch_spacing_mm=6.0)
    with pytest.raises(ValueError, match="patch_spacing_mm"):
        Cartilage(patch_spacing_mm=float("nan"))
    m = _patch(lenhart, 1.5)
    save_model(m, tmp_path / "m.toml")
    back = load_model(tmp_path / "m.toml")
    assert back.cartilage.patch_spacing_mm == 1.5
    np.testing.assert_array_equal(pack_sliding(back), pack_sliding(m))
    # the point contact packs no samples
    assert pack_sliding(lenhart)[S.S_PATCH] == 0.0


# ---------------------------------------------------------------- the spline surface
def test_spline_evaluation_numpy_and_kernel_agree_and_derivatives_are_exact():
    rng = np.random.default_rng(7)
    coef = rng.normal(0.0, 1.0, (9, 8))
    x0, z0, step = -3.0, 2.0, 1.5
    x = x0 + rng.uniform(0.0, 6 * step, 50)
    z = z0 + rng.uniform(0.0, 5 * step, 50)
    vals = bspline.surface_values(coef, x0, z0, step, x, z)
    kv = np.empty((50, 6))
    for i in range(50):
        kernels(bspline).bicubic(coef, x0, z0, step, x[i], z[i], kv[i], np.empty((6, 4)))
    np.testing.assert_allclose(kv, vals, rtol=1e-12, atol=1e-12)
    e = 1e-5
    sx = [bspline.surface_values(coef, x0, z0, step, x + d, z) for d in (e, -e)]
    sz = [bspline.surface_values(coef, x0, z0, step, x, z + d) for d in (e, -e)]
    # (column, the column it differentiates, in x or z)
    for col, of, along in ((1, 0, sx), (2, 0, sz), (3, 1, sx), (4, 1, sz), (5, 2, sz)):
        fd = (along[0][:, of] - along[1][:, of]) / (2 * e)
        np.testing.assert_allclose(vals[:, col], fd, atol=1e-6)
    # off the grid the plateau's surface ends
    pl = Plateau(
        x0_mm=0.0,
        z0_mm=0.0,
        y0_mm=0.0,
        surface_step_mm=step,
        surface_origin_mm=(x0, z0),
        surface_coefficients_mm=coef,
    )
    assert np.isnan(pl.surface([x0 - 0.1], [z0 + 1.0])).all()
    assert np.isfinite(pl.surface([x0 + 0.1], [z0 + 1.0])).all()


def test_fit_reproduces_a_quadratic_and_fits_the_cartilage_within_a_tenth_mm():
    """B-splines hold every quadratic: unsmoothed, a quadratic's samples come back
    exactly. On
    the Lenhart tibial cartilage, each compartment's whole surface (eminence, rims,
    drop-offs: faces up to 72 deg from horizontal) fits within 0.1 mm RMS (issue 24
    asks at most 0.1 mm)."""
    rng = np.random.default_rng(3)
    x, z = rng.uniform(-15, 15, 600), rng.uniform(-10, 12, 600)
    y = 1.0 + 0.1 * x - 0.2 * z + 0.02 * x * x - 0.01 * x * z + 0.03 * z * z
    pts = np.column_stack([x, y, z])
    # the default smoothing (second differences) bends a quadratic by under a micron
    assert fit_surface(pts, np.ones(600), 2.0)[2] < 1e-3
    coef, (gx, gz), rms = fit_surface(pts, np.ones(600), 2.0, smoothing=0.0)
    assert rms < 1e-9
    xt, zt = np.array([-10.0, 0.0, 7.0]), np.array([5.0, -3.0, 9.0])
    h = bspline.surface_values(coef, gx, gz, 2.0, xt, zt)[:, 0]
    np.testing.assert_allclose(
        h,
        1.0 + 0.1 * xt - 0.2 * zt + 0.02 * xt**2 - 0.01 * xt * zt + 0.03 * zt**2,
        atol=1e-5,
    )
    tc = load_mesh(repo_root() / "meshes" / "jam_lenhart2015_R_tibia_cartilage.ply")
    lenhart = load_model(LENHART)
    pl = plateau_surfaces(tc.vertices_mm, tc.faces, lenhart.plateaus, side="right")
    for k in ("medial", "lateral"):
        assert pl[k].has_surface and pl[k].surface_rms_mm < 0.1
        # the quadratic fit stays as it was
        assert (
            pl[k].curvature_sagittal_per_mm
            == lenhart.plateaus[k].curvature_sagittal_per_mm
        )


def test_lenhart_knee_on_its_spline_plateaus_converges(lenhart_spline):
    """Passive, 700 and 2100 N: every frame (at 1400 N the path folds at 92 deg, for
    any sample spacing: benchmarks/patch_contact.py reports it)."""
    for load in (None, 700.0, 2100.0):
        m = (
            lenhart_spline
            if load is None
            else lenhart_spline.replace(load=JointLoad.compressive(load))
        )
        kin = solve(m, FLEX)
        assert kin.converged.all()
        assert (kin.contact_forces_n > 0).all()


def test_bad_surface_fields_are_named(tmp_path, lenhart_spline):
    def plateau(**kw):
        return Plateau(x0_mm=0.0, z0_mm=0.0, y0_mm=0.0, **kw)

    bad = np.zeros((5, 5))
    bad[2, 2] = np.nan
    for kw, msg in (
        ({"surface_step_mm": 2.0, "surface_coefficients_mm": np.zeros((3, 5))}, "4 x 4"),
        ({"surface_coefficients_mm": np.zeros((5, 5))}, "without surface_step_mm"),
        ({"surface_origin_mm": (1.0,)}, "surface_origin_mm must be two"),
        ({"surface_step_mm": 2.0, "surface_coefficients_mm": bad}, "finite grid"),
    ):
        with pytest.raises(ValueError, match=msg):
            plateau(**kw)
    save_model(lenhart_spline, tmp_path / "s.toml")
    back = load_model(tmp_path / "s.toml")
    np.testing.assert_array_equal(pack_sliding(back), pack_sliding(lenhart_spline))


def test_studies_reach_the_quadratic_and_keep_the_surface(lenhart_spline, lenhart):
    """The flat parameters carry the plateau's quadratic and the contact law, not the
    spline's coefficients (they ride with the model file); with_params keeps them."""
    flat = lenhart_spline.to_flat_dict()
    assert "plateaus.medial.curvature_sagittal_per_mm" in flat
    assert not any(".surface_" in k for k in flat)
    assert flat["cartilage.patch_spacing_mm"] == 1.0
    m = lenhart_spline.with_params(**{"plateaus.medial.y0_mm": -22.0})
    assert m.plateaus["medial"].has_surface
    assert m.plateaus["medial"].surface_coefficients_mm == (
        lenhart_spline.plateaus["medial"].surface_coefficients_mm
    )
    point = lenhart.with_params(**{"cartilage.patch_spacing_mm": 1.0})
    assert point.cartilage.patch_spacing_mm == 1.0
    with pytest.raises(ValueError, match="unknown model parameter"):
        lenhart.with_params(**{"plateaus.medial.surface_step_mm": 2.0})


def test_the_newton_euler_reference_refuses_the_patch(lenhart):
    from condyle.solver.sliding_reference import reference_residual

    with pytest.raises(ValueError, match="reference handles the point contact"):
        reference_residual(_patch(lenhart), 30.0, np.zeros(5))
