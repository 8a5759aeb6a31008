"""The ligament knee's articular parts: each compartment's tibial plateau
(:class:`Plateau`, a quadratic height field with an optional whole-compartment spline
surface) and the cartilage's contact law (:class:`Cartilage`). Frames and signs:
:mod:`condyle.geometry.frames`; the other parts: :mod:`condyle.model.parts`."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from condyle.model.parts import _finite

__all__ = [
    "CARTILAGE_SCALARS",
    "PLATEAU_SCALARS",
    "PLATEAU_SURFACE_FIELDS",
    "Cartilage",
    "Plateau",
]


@dataclass(frozen=True, slots=True, kw_only=True)
class Plateau:
    """A tibial plateau (one compartment's articular surface) as a quadratic height field
    in the tibial frame, about the centre ``(x0_mm, z0_mm)`` of the region it was fitted
    on: ``y = y0 + sx dx + sz dz + (kxx dx^2 + 2 kxz dx dz + kzz dz^2) / 2`` with
    ``dx = x - x0``, ``dz = z - z0``. The curvatures are second derivatives (1/mm):
    positive is concave (a cup), negative convex; ``1 / |curvature|`` is the radius of the
    section at zero slope. ``half_length_mm`` / ``half_width_mm``: the fitted region's
    half extents (AP, ML); ``rms_mm`` the fit residual (information only).

    The whole compartment's surface may ride along as a bicubic B-spline height field
    (:mod:`condyle.geometry.bspline`; ``surface_step_mm > 0``: its cell side, the grid's
    corner ``surface_origin_mm`` (x, z) and the (nx + 3, nz + 3) coefficients), fitted
    to the cartilage with its rims, eminence and drop-offs
    (:func:`condyle.anatomy.plateau.plateau_surfaces`). The ligament knee's patch
    contact (``Cartilage.patch_spacing_mm > 0``) presses on it; the quadratic stays the
    point contact's surface, the menisci's base and the study handles.
    """

    x0_mm: float
    z0_mm: float
    y0_mm: float
    slope_sagittal: float = 0.0
    slope_frontal: float = 0.0
    curvature_sagittal_per_mm: float = 0.0
    curvature_frontal_per_mm: float = 0.0
    curvature_twist_per_mm: float = 0.0
    half_length_mm: float = 20.0
    half_width_mm: float = 15.0
    rms_mm: float = 0.0
    surface_step_mm: float = 0.0
    surface_origin_mm: tuple[float, float] = (0.0, 0.0)
    surface_coefficients_mm: tuple[tuple[float, ...], ...] = ()
    surface_rms_mm: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name not in ("surface_origin_mm", "surface_coefficients_mm"):
                _finite(self, f.name)
        for n in ("half_length_mm", "half_width_mm"):
            _finite(self, n, positive=True)
        _finite(self, "rms_mm", nonneg=True)
        _finite(self, "surface_step_mm", nonneg=True)
        _finite(self, "surface_rms_mm", nonneg=True)
        try:
            org = tuple(float(v) for v in self.surface_origin_mm)
            coef = np.asarray(self.surface_coefficients_mm, float)
        except (TypeError, ValueError):
            raise ValueError(
                "Plateau.surface_origin_mm and surface_coefficients_mm must be numbers"
            ) from None
        if len(org) != 2 or not all(math.isfinite(v) for v in org):
            raise ValueError(
                f"Plateau.surface_origin_mm must be two finite numbers, got {org}"
            )
        if self.surface_step_mm > 0.0:
            if coef.ndim != 2 or min(coef.shape) < 4 or not np.isfinite(coef).all():
                raise ValueError(
                    "Plateau.surface_coefficients_mm must be a finite grid of at least "
                    f"4 x 4 numbers, got shape {coef.shape}"
                )
        elif coef.size:
            raise ValueError(
                "Plateau.surface_coefficients_mm given without surface_step_mm > 0"
            )
        object.__setattr__(self, "surface_origin_mm", org)
        object.__setattr__(
            self,
            "surface_coefficients_mm",
            tuple(tuple(float(v) for v in row) for row in coef) if coef.size else (),
        )

    @property
    def has_surface(self) -> bool:
        """True when the whole compartment's spline surface rides along."""
        return self.surface_step_mm > 0.0

    def surface(self, x_mm, z_mm) -> np.ndarray:
        """``h, h_x, h_z, h_xx, h_xz, h_zz`` (n, 6) of the spline surface at tibial
        ``(x, z)`` (NaN off its grid, where it ends); the quadratic's where there is
        none."""
        x = np.atleast_1d(np.asarray(x_mm, float))
        z = np.atleast_1d(np.asarray(z_mm, float))
        if self.has_surface:
            # here, not at the top: importing the model layer stays free of numba
            from condyle.geometry.bspline import surface_values

            x0, z0 = self.surface_origin_mm
            return surface_values(
                self.surface_coefficients_mm,
                x0,
                z0,
                self.surface_step_mm,
                x,
                z,
                outside_nan=True,
            )
        sx, sz = self.slopes(x, z)
        out = np.empty((len(x), 6))
        out[:, 0] = self.height(x, z)
        out[:, 1], out[:, 2] = sx, sz
        out[:, 3] = self.curvature_sagittal_per_mm
        out[:, 4] = self.curvature_twist_per_mm
        out[:, 5] = self.curvature_frontal_per_mm
        return out

    def height(self, x_mm, z_mm):
        """Surface height ``y`` (mm) at tibial ``(x, z)``."""
        dx = np.asarray(x_mm, float) - self.x0_mm
        dz = np.asarray(z_mm, float) - self.z0_mm
        return (
            self.y0_mm
            + self.slope_sagittal * dx
            + self.slope_frontal * dz
            + 0.5 * self.curvature_sagittal_per_mm * dx * dx
            + self.curvature_twist_per_mm * dx * dz
            + 0.5 * self.curvature_frontal_per_mm * dz * dz
        )

    def slopes(self, x_mm, z_mm):
        """The surface's slopes ``(dy/dx, dy/dz)`` at tibial ``(x, z)``."""
        dx = np.asarray(x_mm, float) - self.x0_mm
        dz = np.asarray(z_mm, float) - self.z0_mm
        return (
            self.slope_sagittal
            + self.curvature_sagittal_per_mm * dx
            + self.curvature_twist_per_mm * dz,
            self.slope_frontal
            + self.curvature_twist_per_mm * dx
            + self.curvature_frontal_per_mm * dz,
        )


# the plateau's numbers flat parameters and studies reach: the quadratic (the spline
# surface, like a patella's geometry, rides with the model file)
PLATEAU_SURFACE_FIELDS = (
    "surface_step_mm",
    "surface_origin_mm",
    "surface_coefficients_mm",
    "surface_rms_mm",
)
PLATEAU_SCALARS = tuple(
    f.name for f in fields(Plateau) if f.name not in PLATEAU_SURFACE_FIELDS
)


@dataclass(frozen=True, slots=True, kw_only=True)
class Cartilage:
    """Elastic-foundation contact law of the ligament knee (both cartilage layers).

    Foundation modulus ``K = (1 - nu) E / ((1 + nu)(1 - 2 nu) h)`` (N/mm^3) with ``h``
    the combined thickness of the two layers (same modulus, in series); for two bodies
    of relative principal radii ``R1, R2`` pressed by a depth ``d`` the foundation gives
    ``F = pi K sqrt(R1 R2) d^2`` (integrating ``K (d - r^2 / 2R)`` over the overlap).
    Defaults: the Lenhart 2015 model's E = 5 MPa, nu = 0.45, and 3 mm tibial + 2 mm
    femoral cartilage (``shared/reference/lenhart2015_ligaments.csv`` header).

    ``patch_spacing_mm``: 0 (the default) is the point contact, the deepest overlap
    with ``F = pi K sqrt(R1 R2) d^2`` from the curvatures at the condyle's distal point
    and the plateau's centre; a positive spacing integrates the foundation over the
    patch instead, from samples of the condyle's surface about that far apart
    (``condyle.solver._pack_contact.patch_samples``). The patch holds where the point
    contact cannot: a concave plateau as curved as the condyle, and a stiffness that
    follows the overlap rather than the two curvatures at one pose.

    ``femoral_samples_mm``: empty (the default), or the femur's own articular surface
    for the patch contact, as (medial rows, lateral rows) of ``(x, y, z, area)`` in the
    femoral frame (:func:`condyle.anatomy.femoral_surface.with_femoral_surface`: a
    mesh offset by its cartilage); they then replace the condyle ellipsoids' samples,
    so the ellipsoids set only the flexion-facet centres and the meniscus springs, and
    a study of their shape no longer reaches the contact. Needs ``patch_spacing_mm >
    0`` (the spacing they were binned at).
    """

    modulus_mpa: float = 5.0
    poisson: float = 0.45
    thickness_mm: float = 5.0
    patch_spacing_mm: float = 0.0
    femoral_samples_mm: tuple = ()

    def __post_init__(self) -> None:
        _finite(self, "modulus_mpa", positive=True)
        _finite(self, "thickness_mm", positive=True)
        _finite(self, "poisson", nonneg=True)
        _finite(self, "patch_spacing_mm", nonneg=True)
        if 0.0 < self.patch_spacing_mm < 0.25 or self.patch_spacing_mm > 5.0:
            raise ValueError(
                "Cartilage.patch_spacing_mm must be 0 (point contact) or 0.25-5 mm, got "
                f"{self.patch_spacing_mm}"
            )
        if not self.poisson < 0.5:
            raise ValueError(f"Cartilage.poisson must be < 0.5, got {self.poisson}")
        self._check_samples()

    def _check_samples(self) -> None:
        s = self.femoral_samples_mm
        if s is None or len(s) == 0:
            object.__setattr__(self, "femoral_samples_mm", ())
            return
        if len(s) != 2:
            raise ValueError(
                "Cartilage.femoral_samples_mm must be (medial rows, lateral rows), got "
                f"{len(s)} entries"
            )
        rows = []
        for name, part in zip(("medial", "lateral"), s, strict=True):
            try:
                a = np.asarray(part, float)
            except (TypeError, ValueError):
                raise ValueError(
                    f"Cartilage.femoral_samples_mm ({name}) must be rows of numbers"
                ) from None
            if a.ndim != 2 or a.shape[1] != 4 or len(a) == 0:
                raise ValueError(
                    f"Cartilage.femoral_samples_mm ({name}) must be rows of (x, y, z, "
                    f"area), got shape {a.shape}"
                )
            if not np.isfinite(a).all() or (a[:, 3] <= 0.0).any():
                raise ValueError(
                    f"Cartilage.femoral_samples_mm ({name}): NaN, or an area <= 0"
                )
            rows.append(tuple(map(tuple, a.tolist())))
        if self.patch_spacing_mm == 0.0:
            raise ValueError(
                "Cartilage.femoral_samples_mm needs the patch contact "
                "(patch_spacing_mm > 0); the point contact presses the ellipsoids"
            )
        object.__setattr__(self, "femoral_samples_mm", tuple(rows))

    @property
    def has_femoral_surface(self) -> bool:
        """True when the femur's own surface samples replace the ellipsoids'."""
        return len(self.femoral_samples_mm) == 2

    @property
    def foundation_modulus_n_per_mm3(self) -> float:
        """``K`` of the elastic foundation, N/mm^3."""
        nu, e = self.poisson, self.modulus_mpa
        return (1 - nu) * e / ((1 + nu) * (1 - 2 * nu) * self.thickness_mm)


# the cartilage's numbers flat parameters and studies reach (the femoral surface, like
# a plateau's spline, rides with the model file)
CARTILAGE_SCALARS = tuple(
    f.name for f in fields(Cartilage) if f.name != "femoral_samples_mm"
)
