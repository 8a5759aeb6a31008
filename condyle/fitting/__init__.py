"""Least-squares ellipse fitting (algebraic, direct, geometric) with uncertainties."""

from condyle.fitting._status import STATUS_MESSAGES
from condyle.fitting.ellipse_fit import (
    EllipseFit,
    EllipseFitBatch,
    Plane,
    fit_ellipse,
    fit_ellipses,
    fit_plane,
)

__all__ = [
    "STATUS_MESSAGES",
    "EllipseFit",
    "EllipseFitBatch",
    "Plane",
    "fit_ellipse",
    "fit_ellipses",
    "fit_plane",
]
