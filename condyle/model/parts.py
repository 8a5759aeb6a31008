"""The knee model's parts: immutable, validated parameter dataclasses.

Geometry (femoral frame for the condyles, tibial frame for the contact points; frames
and signs in :mod:`condyle.geometry.frames`):

``Condyle``
    An ellipsoid whose mid-sagittal section (plane ``z = z_mm``) is the fitted ellipse:
    semi-axes ``a_mm`` along ``theta_deg`` and ``b_mm`` in the sagittal plane, centre
    ``(xc_mm, yc_mm)``, and the mediolateral semi-axis ``c_mm``.
``ContactPoint``
    A tibial contact point at a meniscal horn, ``(x_mm, y_mm, z_mm)`` in the tibial
    frame, on an elastic meniscus: a linear spring with stiffness per tibial direction
    (``stiffness_x/y/z_n_per_mm``; ``inf`` = rigid). The contact force ``lambda`` along
    the condyle's surface normal ``n`` displaces the point by ``delta = C lambda n``
    (``C`` the compliance, ``n`` the normal in the tibial frame).
``Ligament``
    A spring between a femoral and a tibial insertion with the force law of Blankevoort
    et al. (1991, J Biomech Eng 113:263-269): ``f = 0`` for ``eps < 0``,
    ``k eps^2 / (4 eps_l)`` for ``0 <= eps <= 2 eps_l``, ``k (eps - eps_l)`` above, with
    ``eps = (L - L0) / L0``; the slack length is ``L0 = L_ref / (1 + reference_strain)``
    with ``L_ref`` the length in the reference pose. ``isometric=True`` makes it a
    distance constraint instead (an isometric fibre: Wilson & O'Connor's
    one-degree-of-freedom knee, 1997, J Biomech 30:1203-1212).
``MLRestraint``
    A linear spring on the mediolateral position of the tibial origin (femoral z),
    standing in for the collateral ligaments and tibial spines. Four point contacts under
    a compressive load alone leave the tibia free to slide mediolaterally while tilting,
    and that equilibrium is a saddle (measured below). The default ``200 N/mm`` is a modelling
    choice, not a measurement: on the shipped MRI knee under 700 N the four-contact
    equilibrium is a saddle at every flexion without it (minimum reduced stiffness -45 to
    -62 N/mm), has no equilibrium near the reference pose at 50 N/mm, folds beyond about
    70 degrees at 100 N/mm, and is stable from 0 to 120 degrees at 200 N/mm (margin about
    90 N/mm); see ``tests/solver/test_solver.py``.
``JointLoad``
    A force on the tibia, ``force_n`` in the tibial frame *of the flexed reference pose*
    (no ab/adduction, no rotation) at ``point_mm`` (tibial frame), held fixed in the
    femoral frame within a frame so that the load is conservative; plus generalised
    moments conjugate to the adduction and internal-rotation angles. The default is
    700 N of compression along the tibial axis (about one body weight; a modelling
    choice), at the tibial origin.
``KneeModel`` (:mod:`condyle.model.model`)
    All of the above plus the side and the reference translation (starting guess of the
    tibial origin in the femoral frame at zero flexion).

Every dataclass is frozen and validated on construction (``ValueError`` naming the
field). ``KneeModel.to_flat_dict`` / ``from_flat_dict`` use dotted names
(``lateral.a_mm``, ``medial.theta_deg``, ``horns.medial_anterior.stiffness_y_n_per_mm``,
``load.force_n``, ``ml_restraint.stiffness_n_per_mm``): the names studies vary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from condyle._typing import FloatArray

__all__ = [
    "COMPARTMENTS",
    "CONTACT_MODES",
    "DEFAULT_LOAD_N",
    "HORN_NAMES",
    "PASSIVE_LOAD_N",
    "Cartilage",
    "Condyle",
    "ContactPoint",
    "JointLoad",
    "Ligament",
    "LigamentGroup",
    "MLRestraint",
    "Meniscus",
    "Plateau",
]

CONTACT_MODES = ("paper", "ligament")
COMPARTMENTS = ("medial", "lateral")
HORN_NAMES = (
    "medial_anterior",
    "medial_posterior",
    "lateral_anterior",
    "lateral_posterior",
)
DEFAULT_MENISCUS_STIFFNESS_N_PER_MM = 1000.0
# the default joint loads (modelling choices, see JointLoad): about one body weight of
# compression for the loaded protocols, and the passive protocol's 20 N
DEFAULT_LOAD_N = 700.0
PASSIVE_LOAD_N = 20.0


# the largest magnitude of any model number (mm, N, N/mm, N mm): squares and products
# of model numbers stay far from overflow
MAX_MAGNITUDE = 1e9


def _finite(
    obj,
    name: str,
    *,
    positive: bool = False,
    nonneg: bool = False,
    allow_inf: bool = False,
) -> float:
    v = getattr(obj, name)
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ValueError(
            f"{type(obj).__name__}.{name} must be a number, got {v!r}"
        ) from None
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise ValueError(f"{type(obj).__name__}.{name} must be finite, got {v}")
    if math.isfinite(v) and abs(v) > MAX_MAGNITUDE:
        raise ValueError(
            f"{type(obj).__name__}.{name} = {v:g} is beyond {MAX_MAGNITUDE:g}: no knee "
            "model holds such a number (a typo, or a wrong unit?)"
        )
    if positive and not v > 0:
        raise ValueError(f"{type(obj).__name__}.{name} must be > 0, got {v}")
    if nonneg and v < 0:
        raise ValueError(f"{type(obj).__name__}.{name} must be >= 0, got {v}")
    object.__setattr__(obj, name, v)
    return v


def _vec3(obj, name: str) -> tuple[float, float, float]:
    v = getattr(obj, name)
    try:
        t = tuple(float(x) for x in v)
    except TypeError:
        raise ValueError(
            f"{type(obj).__name__}.{name} must be 3 numbers, got {v!r}"
        ) from None
    if len(t) != 3 or not all(math.isfinite(x) for x in t):
        raise ValueError(
            f"{type(obj).__name__}.{name} must be 3 finite numbers, got {v!r}"
        )
    if max(abs(x) for x in t) > MAX_MAGNITUDE:
        raise ValueError(
            f"{type(obj).__name__}.{name} = {v!r} is beyond {MAX_MAGNITUDE:g}: no knee "
            "model holds such a number (a typo, or a wrong unit?)"
        )
    object.__setattr__(obj, name, t)
    return t


@dataclass(frozen=True, slots=True, kw_only=True)
class Condyle:
    """A femoral condyle: ellipsoid with a fitted mid-sagittal ellipse (femoral frame)."""

    a_mm: float
    b_mm: float
    xc_mm: float
    yc_mm: float
    theta_deg: float
    z_mm: float
    c_mm: float = 20.0

    def __post_init__(self) -> None:
        for n in ("a_mm", "b_mm", "c_mm"):
            _finite(self, n, positive=True)
        for n in ("xc_mm", "yc_mm", "theta_deg", "z_mm"):
            _finite(self, n)

    def flexion_facet_centre_mm(self) -> tuple[float, float, float]:
        """The flexion-facet centre (femoral frame): the centre of the least-squares
        circle through the part of the mid-sagittal ellipse that faces the tibia from
        10 to 120 deg of flexion, i.e. whose outward normal turns from 10 deg posterior
        of distal to 30 deg proximal of posterior (the arc imaging studies fit: Iwaki
        et al. 2000, Johal et al. 2005). For a circle it is the centre."""
        th = math.radians(self.theta_deg)
        rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
        q = rot @ np.diag([self.a_mm**2, self.b_mm**2]) @ rot.T
        phi = np.radians(np.arange(10.0, 120.5, 1.0))
        n = np.column_stack([-np.sin(phi), -np.cos(phi)])  # outward normals
        qn = n @ q
        pts = (
            np.array([self.xc_mm, self.yc_mm])
            + qn / np.sqrt((qn * n).sum(axis=1))[:, None]
        )
        # Kasa circle: x^2 + y^2 = 2 a x + 2 b y + c, least squares
        a_ = np.column_stack([2 * pts, np.ones(len(pts))])
        sol = np.linalg.lstsq(a_, (pts**2).sum(axis=1), rcond=None)[0]
        return float(sol[0]), float(sol[1]), self.z_mm


@dataclass(frozen=True, slots=True, kw_only=True)
class ContactPoint:
    """A tibial contact point (meniscal horn) on an elastic meniscus (tibial frame)."""

    x_mm: float
    y_mm: float
    z_mm: float
    stiffness_x_n_per_mm: float = DEFAULT_MENISCUS_STIFFNESS_N_PER_MM
    stiffness_y_n_per_mm: float = DEFAULT_MENISCUS_STIFFNESS_N_PER_MM
    stiffness_z_n_per_mm: float = DEFAULT_MENISCUS_STIFFNESS_N_PER_MM

    def __post_init__(self) -> None:
        for n in ("x_mm", "y_mm", "z_mm"):
            _finite(self, n)
        for n in ("stiffness_x_n_per_mm", "stiffness_y_n_per_mm", "stiffness_z_n_per_mm"):
            _finite(self, n, positive=True, allow_inf=True)

    @property
    def rigid(self) -> bool:
        """True when every direction is infinitely stiff."""
        return all(math.isinf(k) for k in self.stiffness)

    @property
    def stiffness(self) -> tuple[float, float, float]:
        """(kx, ky, kz), N/mm."""
        return (
            self.stiffness_x_n_per_mm,
            self.stiffness_y_n_per_mm,
            self.stiffness_z_n_per_mm,
        )

    @property
    def compliance(self) -> tuple[float, float, float]:
        """(1/kx, 1/ky, 1/kz), mm/N (0 for a rigid direction)."""
        return tuple(0.0 if math.isinf(k) else 1.0 / k for k in self.stiffness)

    @property
    def position(self) -> FloatArray:
        """(x, y, z) in mm."""
        return np.array([self.x_mm, self.y_mm, self.z_mm])


@dataclass(frozen=True, slots=True, kw_only=True)
class Ligament:
    """A ligament bundle between a femoral and a tibial insertion (ligament mode: an
    optional via point ``via_mm`` fixed in ``via_body``, whose segment to that bone's
    insertion keeps its length, and an optional wrap obstacle ``wrap_kind`` fixed in
    ``wrap_body``, over which the path takes its shortest route:
    :mod:`condyle.solver._wrap`)."""

    name: str
    femur_mm: tuple[float, float, float]
    tibia_mm: tuple[float, float, float]
    stiffness_n: float = 5000.0
    reference_strain: float = 0.03
    linear_strain: float = 0.03
    isometric: bool = False
    slack_length_mm: float | None = None
    via_mm: tuple[float, float, float] | None = None
    via_body: str = "tibia"
    wrap_kind: str | None = None
    wrap_body: str | None = None
    wrap_centre_mm: tuple[float, float, float] | None = None
    wrap_axes: tuple[float, ...] | None = None
    wrap_radii_mm: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(
                f"Ligament.name must be a non-empty string, got {self.name!r}"
            )
        _vec3(self, "femur_mm")
        _vec3(self, "tibia_mm")
        _finite(self, "stiffness_n", positive=True)
        _finite(self, "reference_strain")
        if self.reference_strain <= -1.0:
            raise ValueError(
                f"Ligament.reference_strain must be > -1, got {self.reference_strain}"
            )
        _finite(self, "linear_strain", positive=True)
        object.__setattr__(self, "isometric", bool(self.isometric))
        if self.slack_length_mm is not None:
            try:
                _finite(self, "slack_length_mm", positive=True)
            except ValueError as exc:
                raise ValueError(f"ligament {self.name}: {exc}") from None
        if self.via_mm is not None:
            _vec3(self, "via_mm")
        if self.via_body not in ("tibia", "femur"):
            raise ValueError(
                f"ligament {self.name}: via_body must be 'tibia' or 'femur', got "
                f"{self.via_body!r}"
            )
        self._check_wrap()

    def _check_wrap(self) -> None:
        """The wrap obstacle: a kind, a body, a centre, orthonormal axes (the local axes'
        directions in the body frame, row-major 3 x 3: column ``j`` is local axis ``j``)
        and its radii (one for a cylinder about local ``z``, three for an ellipsoid)."""
        if self.wrap_kind is None:
            return
        who = f"ligament {self.name}"
        if self.wrap_kind not in ("cylinder", "ellipsoid"):
            raise ValueError(
                f"{who}: wrap_kind must be 'cylinder' or 'ellipsoid', got "
                f"{self.wrap_kind!r}"
            )
        if self.wrap_body not in ("tibia", "femur"):
            raise ValueError(
                f"{who}: wrap_body must be 'tibia' or 'femur', got {self.wrap_body!r}"
            )
        if self.wrap_centre_mm is None:
            raise ValueError(f"{who}: a wrap needs wrap_centre_mm")
        _vec3(self, "wrap_centre_mm")
        try:
            ax = np.asarray(
                self.wrap_axes if self.wrap_axes is not None else np.eye(3), float
            ).reshape(-1)
        except (TypeError, ValueError):
            ax = np.zeros(0)
        if ax.size != 9 or not np.all(np.isfinite(ax)):
            raise ValueError(f"{who}: wrap_axes must be 9 finite numbers (3 x 3)")
        w = ax.reshape(3, 3)
        if np.abs(w.T @ w - np.eye(3)).max() > 1e-6:
            raise ValueError(f"{who}: wrap_axes must be orthonormal")
        object.__setattr__(self, "wrap_axes", tuple(float(v) for v in ax))
        n = 1 if self.wrap_kind == "cylinder" else 3
        try:
            r = np.asarray(self.wrap_radii_mm or [], float)
        except (TypeError, ValueError):
            r = np.zeros(0)
        if r.size != n or not np.all(np.isfinite(r)) or np.any(r <= 0):
            raise ValueError(
                f"{who}: a {self.wrap_kind} wrap needs {n} positive wrap_radii_mm, got "
                f"{self.wrap_radii_mm!r}"
            )
        object.__setattr__(self, "wrap_radii_mm", tuple(float(v) for v in r.reshape(-1)))

    @property
    def group(self) -> str:
        """The bundle's group: its name without trailing digits (``ACLam3`` -> ``ACLam``)."""
        return self.name.rstrip("0123456789") or self.name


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
    (``condyle.solver.sliding.patch_samples``). The patch holds where the point
    contact cannot: a concave plateau as curved as the condyle, and a stiffness that
    follows the overlap rather than the two curvatures at one pose.
    """

    modulus_mpa: float = 5.0
    poisson: float = 0.45
    thickness_mm: float = 5.0
    patch_spacing_mm: float = 0.0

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

    @property
    def foundation_modulus_n_per_mm3(self) -> float:
        """``K`` of the elastic foundation, N/mm^3."""
        nu, e = self.poisson, self.modulus_mpa
        return (1 - nu) * e / ((1 + nu) * (1 - 2 * nu) * self.thickness_mm)


@dataclass(frozen=True, slots=True, kw_only=True)
class Meniscus:
    """The meniscus of one compartment in the ligament knee: a linear spring in the
    tibial transverse plane between the condyle's flexion-facet centre (femoral,
    :meth:`Condyle.flexion_facet_centre_mm`; the condyle turns about it as it flexes, so
    the spring does not resist plain flexion or rotation about it) and the meniscus
    centre ``(x_mm, z_mm)`` (tibial frame; by default the middle of the
    compartment's two horns). It resists femoral translation over the plateau; it
    carries no compressive load (the articular contact does). ``stiffness_n_per_mm = 0``
    is no meniscus."""

    x_mm: float
    z_mm: float
    stiffness_n_per_mm: float = 0.0

    def __post_init__(self) -> None:
        _finite(self, "x_mm")
        _finite(self, "z_mm")
        _finite(self, "stiffness_n_per_mm", nonneg=True)


@dataclass(frozen=True, slots=True, kw_only=True)
class LigamentGroup:
    """Scale factors applied to every bundle of a ligament group (``ACLam``, ``MCLs``...):
    its slack lengths and its stiffnesses. The names studies vary at group level:
    ``ligament_groups.ACLam.slack_scale``."""

    slack_scale: float = 1.0
    stiffness_scale: float = 1.0

    def __post_init__(self) -> None:
        _finite(self, "slack_scale", positive=True)
        _finite(self, "stiffness_scale", positive=True)


@dataclass(frozen=True, slots=True, kw_only=True)
class MLRestraint:
    """Mediolateral spring on the tibial origin (femoral z direction)."""

    stiffness_n_per_mm: float = 200.0
    neutral_mm: float = 0.0

    def __post_init__(self) -> None:
        _finite(self, "stiffness_n_per_mm", nonneg=True)
        _finite(self, "neutral_mm")


@dataclass(frozen=True, slots=True, kw_only=True)
class JointLoad:
    """Joint load on the tibia (see the module docstring for its frame)."""

    force_n: tuple[float, float, float] = (0.0, DEFAULT_LOAD_N, 0.0)
    point_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    adduction_moment_nmm: float = 0.0
    internal_rotation_moment_nmm: float = 0.0

    def __post_init__(self) -> None:
        _vec3(self, "force_n")
        _vec3(self, "point_mm")
        _finite(self, "adduction_moment_nmm")
        _finite(self, "internal_rotation_moment_nmm")

    @classmethod
    def compressive(cls, force_n: float, **kw) -> JointLoad:
        """A compressive force of ``force_n`` along the tibial axis."""
        return cls(force_n=(0.0, float(force_n), 0.0), **kw)
