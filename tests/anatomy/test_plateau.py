"""Plateau height fields: known quadrics, the Lenhart cartilage, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from condyle.anatomy.frames import AnatomyError
from condyle.anatomy.mesh import load_mesh
from condyle.anatomy.plateau import fit_plateau, plateaus_from_mesh
from condyle.model.model import Plateau


def test_fit_recovers_a_known_quadric_exactly():
    truth = Plateau(
        x0_mm=0.0,
        z0_mm=0.0,
        y0_mm=-22.0,
        slope_sagittal=0.12,
        slope_frontal=-0.05,
        curvature_sagittal_per_mm=0.02,  # concave, radius 50 mm
        curvature_frontal_per_mm=-0.03,  # convex
        curvature_twist_per_mm=0.004,
    )
    rng = np.random.default_rng(3)
    x, z = rng.uniform(-15, 15, 300), rng.uniform(-10, 10, 300)
    x -= x.mean()
    z -= z.mean()
    pts = np.column_stack([x, truth.height(x, z), z])
    p = fit_plateau(pts)
    for f in (
        "y0_mm",
        "slope_sagittal",
        "slope_frontal",
        "curvature_sagittal_per_mm",
        "curvature_frontal_per_mm",
        "curvature_twist_per_mm",
    ):
        assert getattr(p, f) == pytest.approx(getattr(truth, f), abs=1e-10), f
    assert p.rms_mm < 1e-10
    np.testing.assert_allclose(p.height(x, z), pts[:, 1], atol=1e-9)


def test_fit_refuses_too_few_and_collinear_points():
    with pytest.raises(ValueError, match="medial plateau: 5 plateau points"):
        fit_plateau(np.zeros((5, 3)), name="medial plateau")
    line = np.column_stack([np.arange(30.0), np.zeros(30), np.arange(30.0)])
    with pytest.raises(ValueError, match="do not span an area"):
        fit_plateau(line)


def test_lenhart_cartilage_plateaus():
    from condyle._paths import repo_root

    m = load_mesh(repo_root() / "meshes" / "jam_lenhart2015_R_tibia_cartilage.ply")
    pl = plateaus_from_mesh(m.vertices_mm, m.faces, side="right")
    med, lat = pl["medial"], pl["lateral"]
    assert med.z0_mm < 0 < lat.z0_mm
    # lateral plateau convex in the sagittal plane (radius ~35 mm), medial nearly flat
    assert lat.curvature_sagittal_per_mm < -0.02
    assert abs(med.curvature_sagittal_per_mm) < 0.005
    # both concave across (frontal), and fitted within a third of a millimetre
    assert med.curvature_frontal_per_mm > 0 and lat.curvature_frontal_per_mm > 0
    assert med.rms_mm < 0.35 and lat.rms_mm < 0.35


def test_a_mesh_without_a_plateau_is_refused():
    # a vertical wall: no upward-facing faces
    v = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0], [10, 10, 0]], float)
    f = np.array([[0, 1, 2], [1, 3, 2]])
    with pytest.raises(AnatomyError, match="no plateau region"):
        plateaus_from_mesh(v, f, side="right")


def test_plateau_points_of_the_wrong_shape_are_named():
    with pytest.raises(ValueError, match=r"medial: plateau points must be an \(n, 3\)"):
        fit_plateau(np.zeros((20, 2)), name="medial")
    with pytest.raises(ValueError, match=r"must be an \(n, 3\) array"):
        fit_plateau(np.zeros(60))
