"""Planar rigid-body kinematics of a body-fixed point (paper 000, eqs. 2-6).

A body with origin ``r`` and orientation ``phi`` carries a point whose body-fixed
coordinates are ``s'``. With ``A(phi)`` the rotation matrix (eq. 3) and
``B = dA/dphi`` (eq. 4)::

    r_P      = r + A s'                                  (eq. 2)
    dr_P/dt  = dr/dt + phi_dot B s'                      (eq. 5)
    d2r_P/dt2 = d2r/dt2 + phi_ddot B s' - phi_dot^2 A s'  (eq. 6)

(eq. 6 uses ``dB/dt = -phi_dot A``). Paper 000 prints these correctly. All functions
broadcast over leading axes: ``phi`` of shape ``(...)``, vectors of shape ``(..., 2)``.
"""

from __future__ import annotations

import numpy as np

from condyle._typing import ArrayLike, FloatArray

__all__ = [
    "point_acceleration",
    "point_position",
    "point_velocity",
    "rotation_matrix",
    "rotation_matrix_derivative",
]


def rotation_matrix(phi: ArrayLike) -> FloatArray:
    """``A(phi) = [[cos, -sin], [sin, cos]]`` (paper 000 eq. 3), shape ``(..., 2, 2)``."""
    phi = np.asarray(phi, dtype=float)
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def rotation_matrix_derivative(phi: ArrayLike) -> FloatArray:
    """``B(phi) = dA/dphi = [[-sin, -cos], [cos, -sin]]`` (paper 000 eq. 4)."""
    phi = np.asarray(phi, dtype=float)
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([np.stack([-s, -c], -1), np.stack([c, -s], -1)], -2)


def _apply(m: FloatArray, v: ArrayLike) -> FloatArray:
    return np.einsum("...ij,...j->...i", m, np.asarray(v, dtype=float))


def point_position(r: ArrayLike, phi: ArrayLike, s_local: ArrayLike) -> FloatArray:
    """Global position ``r + A(phi) s'`` of a body-fixed point (eq. 2)."""
    return np.asarray(r, dtype=float) + _apply(rotation_matrix(phi), s_local)


def point_velocity(
    r_dot: ArrayLike, phi: ArrayLike, phi_dot: ArrayLike, s_local: ArrayLike
) -> FloatArray:
    """Global velocity ``dr/dt + phi_dot B(phi) s'`` of a body-fixed point (eq. 5)."""
    phi_dot = np.asarray(phi_dot, dtype=float)[..., None]
    return np.asarray(r_dot, dtype=float) + phi_dot * _apply(
        rotation_matrix_derivative(phi), s_local
    )


def point_acceleration(
    r_ddot: ArrayLike,
    phi: ArrayLike,
    phi_dot: ArrayLike,
    phi_ddot: ArrayLike,
    s_local: ArrayLike,
) -> FloatArray:
    """Global acceleration ``d2r/dt2 + phi_ddot B s' - phi_dot^2 A s'`` (eq. 6)."""
    phi_dot = np.asarray(phi_dot, dtype=float)[..., None]
    phi_ddot = np.asarray(phi_ddot, dtype=float)[..., None]
    return (
        np.asarray(r_ddot, dtype=float)
        + phi_ddot * _apply(rotation_matrix_derivative(phi), s_local)
        - phi_dot**2 * _apply(rotation_matrix(phi), s_local)
    )
