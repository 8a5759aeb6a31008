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
from dataclasses import dataclass

import numpy as np

from condyle._typing import FloatArray

__all__ = [
    "COMPARTMENTS",
    "CONTACT_MODES",
    "DEFAULT_LOAD_N",
    "HORN_NAMES",
    "PASSIVE_LOAD_N",
    "Condyle",
    "ContactPoint",
    "JointLoad",
    "Ligament",
    "LigamentGroup",
    "MLRestraint",
    "Meniscus",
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
