"""condyle.geometry.planar: paper 000 eqs. 2-6 against finite differences."""

import numpy as np
import pytest

from condyle.geometry import (
    point_acceleration,
    point_position,
    point_velocity,
    rotation_matrix,
    rotation_matrix_derivative,
)


def test_rotation_is_orthonormal_and_b_is_its_derivative():
    phi = np.linspace(-4, 4, 17)
    a = rotation_matrix(phi)
    assert np.allclose(a @ np.swapaxes(a, -1, -2), np.eye(2))
    assert np.allclose(np.linalg.det(a), 1.0)
    h = 1e-6
    fd = (rotation_matrix(phi + h) - rotation_matrix(phi - h)) / (2 * h)
    assert np.allclose(rotation_matrix_derivative(phi), fd, atol=1e-9)


def test_velocity_and_acceleration_are_time_derivatives():
    # a body moving on r(t), phi(t) carrying the point s'
    s_local = np.array([0.3, -0.12])

    def r(t):
        return np.stack([np.sin(t), 0.5 * t**2], -1)

    def phi(t):
        return 0.7 * t + 0.2 * np.sin(3 * t)

    t = np.linspace(0.1, 1.5, 9)
    h = 1e-5
    rd = (r(t + h) - r(t - h)) / (2 * h)
    rdd = (r(t + h) - 2 * r(t) + r(t - h)) / h**2
    pd = (phi(t + h) - phi(t - h)) / (2 * h)
    pdd = (phi(t + h) - 2 * phi(t) + phi(t - h)) / h**2
    pos = lambda tt: point_position(r(tt), phi(tt), s_local)  # noqa: E731
    vel_fd = (pos(t + h) - pos(t - h)) / (2 * h)
    acc_fd = (pos(t + h) - 2 * pos(t) + pos(t - h)) / h**2
    assert np.allclose(point_velocity(rd, phi(t), pd, s_local), vel_fd, atol=1e-7)
    assert np.allclose(
        point_acceleration(rdd, phi(t), pd, pdd, s_local), acc_fd, atol=1e-4
    )


def test_position_of_origin_and_quarter_turn():
    assert np.allclose(point_position([1.0, 2.0], np.pi / 2, [1.0, 0.0]), [1.0, 3.0])
    assert point_position(np.zeros((4, 2)), np.zeros(4), [1.0, 0.0]).shape == (4, 2)


@pytest.mark.parametrize("phi", [0.0, 1.0])
def test_broadcasting_shapes(phi):
    assert rotation_matrix(np.full((3, 5), phi)).shape == (3, 5, 2, 2)


def test_scalar_and_array_angles_give_the_same_matrices():
    from condyle.geometry.planar import rotation_matrix, rotation_matrix_derivative

    for phi in (0.3, np.float64(0.3)):
        r = rotation_matrix(phi)
        dr = rotation_matrix_derivative(phi)
        assert r.shape == dr.shape == (2, 2)
        assert dr == pytest.approx(
            np.array([[-np.sin(0.3), -np.cos(0.3)], [np.cos(0.3), -np.sin(0.3)]])
        )
    many = rotation_matrix_derivative(np.array([0.3, 1.1]))
    assert many.shape == (2, 2, 2) and many[0] == pytest.approx(dr)
