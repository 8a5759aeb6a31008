"""Sagittal sections and the articular profile of a condyle."""

import numpy as np
import pytest

from condyle.anatomy.profiles import sagittal_profile, section_contours
from condyle.testing import _ellipsoid_mesh


@pytest.fixture(scope="module")
def sphere():
    return _ellipsoid_mesh([0.0, 0.0, 0.0], 20.0, 20.0, 20.0, 0.0)


@pytest.mark.parametrize("z", [0.0, 10.0, -12.0])
def test_section_of_a_sphere_is_its_circle(sphere, z):
    v, f = sphere
    p = sagittal_profile(v, f, z)
    r = np.sqrt(400.0 - z * z)
    assert p.plane_z_mm == z
    assert p.radius_mm == pytest.approx(r, abs=0.01)
    assert p.centre_mm == pytest.approx([0.0, 0.0], abs=0.01)
    assert np.abs(np.hypot(*p.points_mm.T) - r).max() < 0.02  # the mesh's facets
    # ordered by polar angle over the requested arc, one point per degree
    assert np.all(np.diff(p.phi_deg) > 0)
    assert p.phi_deg.min() == pytest.approx(-20.0, abs=1.0)
    assert p.phi_deg.max() == pytest.approx(120.0, abs=1.0)
    # phi = 0 is distal (-y), 90 posterior (-x)
    k0 = np.argmin(np.abs(p.phi_deg))
    k90 = np.argmin(np.abs(p.phi_deg - 90.0))
    assert p.points_mm[k0] == pytest.approx([0.0, -r], abs=0.6)
    assert p.points_mm[k90] == pytest.approx([-r, 0.0], abs=0.6)


def test_planes_that_miss_or_graze_are_refused(sphere):
    v, f = sphere
    assert section_contours(v, f, 25.0) == []
    with pytest.raises(ValueError, match="does not cut the femur mesh"):
        sagittal_profile(v, f, 25.0)
    with pytest.raises(ValueError, match=r"grazes|outside the condyle"):
        sagittal_profile(v, f, 19.99)
