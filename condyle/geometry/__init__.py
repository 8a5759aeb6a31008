"""Pure geometry on arrays: ellipses, exact distances, planar rigid transforms."""

from condyle.geometry.ellipse import (
    Ellipse,
    canonical_ellipse_params,
    conic_to_ellipse_params,
    ellipse_params_to_conic,
)
from condyle.geometry.planar import (
    point_acceleration,
    point_position,
    point_velocity,
    rotation_matrix,
    rotation_matrix_derivative,
)

__all__ = [
    "Ellipse",
    "canonical_ellipse_params",
    "conic_to_ellipse_params",
    "ellipse_params_to_conic",
    "point_acceleration",
    "point_position",
    "point_velocity",
    "rotation_matrix",
    "rotation_matrix_derivative",
]
