"""Joint coordinate system: round trips and an independent axis-based derivation."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from condyle.geometry.frames import (
    RigidTransform,
    jcs_from_rotation,
    jcs_rotation,
    mirror_z,
)


def grood_suntay_from_axes(r, side):
    """Grood & Suntay angles from the JCS axes themselves (independent derivation).

    e1 = femoral z (flexion axis), e3 = tibial y (long axis), e2 = e3 x e1 (floating).
    Flexion: angle of e2 in the femoral sagittal plane, from femoral x towards -y.
    Adduction: asin(e1 . e3), varus +. Rotation: angle of the tibial x axis from e2
    about e3 (tibial z . e2, tibial x . e2). Varus and internal rotation point towards
    -z for a right knee, +z for a left one.
    """
    e1 = np.array([0.0, 0.0, 1.0])
    e3 = r[:, 1]
    e2 = np.cross(e3, e1)
    e2 /= np.linalg.norm(e2)
    k = 1.0 if side == "right" else -1.0
    flex = math.atan2(-e2[1], e2[0])
    add = k * math.asin(e1 @ e3)
    rot = k * math.atan2(r[:, 2] @ e2, r[:, 0] @ e2)
    return flex, add, rot


@pytest.mark.parametrize("side", ["right", "left"])
def test_against_axis_derivation(side):
    rng = np.random.default_rng(3)
    for _ in range(200):
        ang = (rng.uniform(-0.5, 2.5), rng.uniform(-0.6, 0.6), rng.uniform(-1.0, 1.0))
        r = jcs_rotation(*ang, side)
        assert np.allclose(r @ r.T, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
        assert grood_suntay_from_axes(r, side) == pytest.approx(ang, abs=1e-12)
        assert jcs_from_rotation(r, side) == pytest.approx(ang, abs=1e-12)


def test_signs():
    # flexion swings the tibia's distal end posteriorly: its proximal axis tilts anterior
    r = jcs_rotation(math.radians(30), 0.0, 0.0, "right")
    assert r[0, 1] > 0
    # right knee: varus tilts the tibial axis towards +z (the ankle moves medially, -z)
    r = jcs_rotation(0.0, math.radians(5), 0.0, "right")
    assert r[2, 1] > 0
    # right knee: internal rotation turns the tibial x (anterior) towards medial (-z)
    r = jcs_rotation(0.0, 0.0, math.radians(10), "right")
    assert r[2, 0] < 0
    # left knee: the mirror image
    rl = jcs_rotation(0.4, 0.1, 0.2, "left")
    assert np.allclose(rl, mirror_z() @ jcs_rotation(0.4, 0.1, 0.2, "right") @ mirror_z())


def test_rigid_transform():
    rot = Rotation.from_euler("xyz", [0.3, -0.2, 1.0]).as_matrix()
    a = RigidTransform(rot, [1.0, 2.0, 3.0])
    b = RigidTransform(rot.T, [-4.0, 0.5, 2.0])
    p = np.random.default_rng(0).normal(size=(10, 3))
    assert np.allclose((a @ b).apply(p), a.apply(b.apply(p)))
    assert np.allclose(a.inverse().apply(a.apply(p)), p)
    assert np.allclose(RigidTransform.from_matrix(a.matrix).matrix, a.matrix)
    with pytest.raises(ValueError, match="proper rotation"):
        RigidTransform(np.diag([1.0, 1.0, -1.0]), np.zeros(3))
    with pytest.raises(ValueError, match="side"):
        jcs_rotation(0, 0, 0, "up")


def test_rigid_transform_known_answers():
    from condyle.geometry.frames import RigidTransform, rot_z

    r = rot_z(math.pi / 2)  # x -> y, y -> -x
    t = np.array([10.0, -5.0, 2.0])
    tf = RigidTransform(r, t)
    assert tf.apply([1.0, 0.0, 0.0]) == pytest.approx([10.0, -4.0, 2.0])
    assert tf.apply([[0.0, 1.0, 0.0]]) == pytest.approx(np.array([[9.0, -5.0, 2.0]]))
    assert tf.apply_vector([1.0, 0.0, 0.0]) == pytest.approx([0.0, 1.0, 0.0])
    assert tf.inverse().apply(tf.apply([3.0, 4.0, 5.0])) == pytest.approx([3.0, 4.0, 5.0])
    assert (tf @ tf.inverse()).matrix == pytest.approx(np.eye(4))
    back = RigidTransform.from_matrix(tf.matrix)
    assert back.rotation == pytest.approx(r) and back.translation == pytest.approx(t)
    assert np.asarray(tf.to_list()) == pytest.approx(tf.matrix)
    # from a frame: its origin goes to 0, its axes to the unit vectors
    origin = np.array([1.0, 2.0, 3.0])
    x, y, z = r.T  # the frame's axes in mesh coordinates
    fr = RigidTransform.from_frame(origin, x, y, z)
    assert fr.apply(origin) == pytest.approx([0.0, 0.0, 0.0])
    assert fr.apply(origin + 2 * x) == pytest.approx([2.0, 0.0, 0.0])
    assert fr.apply(origin + 3 * z) == pytest.approx([0.0, 0.0, 3.0])
    # integer input works and the stored arrays are read-only floats
    ti = RigidTransform(np.eye(3, dtype=int), [1, 2, 3])
    assert ti.rotation.dtype == float and ti.translation.dtype == float
    assert not ti.rotation.flags.writeable and not ti.translation.flags.writeable
    with pytest.raises(ValueError):
        ti.translation[0] = 5.0


@pytest.mark.parametrize(
    ("rot", "trans", "match"),
    [
        (np.eye(3), [0.0, np.nan, 0.0], "RigidTransform: non-finite entries"),
        (np.full((3, 3), np.inf), [0.0, 0.0, 0.0], "RigidTransform: non-finite entries"),
        (np.diag([1.0, 1.0, -1.0]), [0.0, 0.0, 0.0], "not a proper rotation matrix"),
        (np.eye(3) * (1 + 1e-4), [0.0, 0.0, 0.0], "not a proper rotation matrix"),
    ],
)
def test_rigid_transform_refuses(rot, trans, match):
    from condyle.geometry.frames import RigidTransform

    with pytest.raises(ValueError, match=match):
        RigidTransform(rot, trans)


def test_frame_function_errors_and_defaults():
    from condyle.geometry.frames import RigidTransform

    with pytest.raises(ValueError, match=r"expected a 4x4 matrix, got \(3, 3\)"):
        RigidTransform.from_matrix(np.eye(3))
    with pytest.raises(ValueError, match=r"rotation must be 3x3, got \(2, 2\)"):
        jcs_from_rotation(np.eye(2))
    # right is the default side
    r = jcs_rotation(0.3, 0.1, -0.2)
    assert r == pytest.approx(jcs_rotation(0.3, 0.1, -0.2, "right"))
    assert jcs_from_rotation(r) == pytest.approx((0.3, 0.1, -0.2))
    assert jcs_from_rotation(np.eye(3, dtype=int)) == pytest.approx((0.0, 0.0, 0.0))


def test_identity_transform():
    t = RigidTransform.identity()
    p = np.array([[1.0, -2.0, 3.0]])
    np.testing.assert_array_equal(t.apply(p), p)
    np.testing.assert_array_equal(t.rotation, np.eye(3))
    np.testing.assert_array_equal(t.translation, np.zeros(3))
