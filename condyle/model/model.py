"""The knee model: immutable, validated parameter dataclasses.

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
``KneeModel``
    All of the above plus the side and the reference translation (starting guess of the
    tibial origin in the femoral frame at zero flexion).

Every dataclass is frozen and validated on construction (``ValueError`` naming the
field). ``KneeModel.to_flat_dict`` / ``from_flat_dict`` use dotted names
(``lateral.a_mm``, ``medial.theta_deg``, ``horns.medial_anterior.stiffness_y_n_per_mm``,
``load.force_n``, ``ml_restraint.stiffness_n_per_mm``): the names studies vary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from condyle._typing import FloatArray
from condyle.model.patella import Patella
from condyle.model.wedges import WEDGE_SCALARS, MeniscusWedge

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
    "KneeModel",
    "Ligament",
    "LigamentGroup",
    "MLRestraint",
    "Meniscus",
    "Plateau",
    "parameter_names",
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

    def __post_init__(self) -> None:
        for f in fields(self):
            _finite(self, f.name)
        for n in ("half_length_mm", "half_width_mm"):
            _finite(self, n, positive=True)
        _finite(self, "rms_mm", nonneg=True)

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


@dataclass(frozen=True, slots=True, kw_only=True)
class Cartilage:
    """Elastic-foundation contact law of the ligament knee (both cartilage layers).

    Foundation modulus ``K = (1 - nu) E / ((1 + nu)(1 - 2 nu) h)`` (N/mm^3) with ``h``
    the combined thickness of the two layers (same modulus, in series); for two bodies
    of relative principal radii ``R1, R2`` pressed by a depth ``d`` the foundation gives
    ``F = pi K sqrt(R1 R2) d^2`` (integrating ``K (d - r^2 / 2R)`` over the overlap).
    Defaults: the Lenhart 2015 model's E = 5 MPa, nu = 0.45, and 3 mm tibial + 2 mm
    femoral cartilage (``shared/reference/lenhart2015_ligaments.csv`` header).
    """

    modulus_mpa: float = 5.0
    poisson: float = 0.45
    thickness_mm: float = 5.0

    def __post_init__(self) -> None:
        _finite(self, "modulus_mpa", positive=True)
        _finite(self, "thickness_mm", positive=True)
        _finite(self, "poisson", nonneg=True)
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


def _default_horns() -> dict[str, ContactPoint]:
    return {}


@dataclass(frozen=True, slots=True, kw_only=True)
class KneeModel:
    """The knee model (see the module docstring)."""

    side: str
    medial: Condyle
    lateral: Condyle
    horns: dict[str, ContactPoint] = field(default_factory=_default_horns)
    ligaments: tuple[Ligament, ...] = ()
    ml_restraint: MLRestraint = field(default_factory=MLRestraint)
    load: JointLoad = field(default_factory=JointLoad)
    reference_translation_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = "knee"
    contact: str = "paper"
    plateaus: dict[str, Plateau] = field(default_factory=dict)
    cartilage: Cartilage = field(default_factory=Cartilage)
    menisci: dict[str, Meniscus] = field(default_factory=dict)
    ligament_groups: dict[str, LigamentGroup] = field(default_factory=dict)
    patella: Patella | None = None
    wedges: dict[str, MeniscusWedge] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.side not in ("right", "left"):
            raise ValueError(
                f"KneeModel.side must be 'right' or 'left', got {self.side!r}"
            )
        if self.contact not in CONTACT_MODES:
            raise ValueError(
                f"KneeModel.contact must be one of {list(CONTACT_MODES)}, got "
                f"{self.contact!r}"
            )
        self._check_mode()
        for n in ("medial", "lateral"):
            if not isinstance(getattr(self, n), Condyle):
                raise ValueError(f"KneeModel.{n} must be a Condyle")
        horns = dict(self.horns)
        missing = [h for h in HORN_NAMES if h not in horns]
        extra = [h for h in horns if h not in HORN_NAMES]
        if (missing or extra) and not (self.contact == "ligament" and not horns):
            raise ValueError(
                f"KneeModel.horns needs exactly {list(HORN_NAMES)}; "
                f"missing {missing}, unknown {extra}"
            )
        for h, p in horns.items():
            if not isinstance(p, ContactPoint):
                raise ValueError(f"KneeModel.horns[{h!r}] must be a ContactPoint")
        object.__setattr__(self, "horns", {h: horns[h] for h in HORN_NAMES if h in horns})
        ligs = tuple(self.ligaments)
        for lg in ligs:
            if not isinstance(lg, Ligament):
                raise ValueError("KneeModel.ligaments must hold Ligament objects")
        names = [lg.name for lg in ligs]
        if len(set(names)) != len(names):
            raise ValueError(f"KneeModel.ligaments: duplicate names {names}")
        object.__setattr__(self, "ligaments", ligs)
        _vec3(self, "reference_translation_mm")
        t0 = np.asarray(self.reference_translation_mm)
        for lg in ligs:
            if (
                np.linalg.norm(np.asarray(lg.femur_mm) - np.asarray(lg.tibia_mm) - t0)
                < 1e-6
            ):
                raise ValueError(
                    f"ligament {lg.name}: the femoral and tibial insertions coincide in "
                    f"the reference pose ({list(lg.femur_mm)}); a bundle needs two "
                    "distinct ends"
                )
        groups = {lg.group for lg in ligs}
        for g, v in self.ligament_groups.items():
            if g not in groups:
                from condyle.config import suggest

                raise ValueError(
                    f"ligament_groups.{g}: no ligament of that group"
                    f"{suggest(g, sorted(groups))}"
                )
            if not isinstance(v, LigamentGroup):
                raise ValueError(f"ligament_groups.{g} must be a LigamentGroup")
        # a condyle must sit on its own side: medial at -z for a right knee
        sm = -1.0 if self.side == "right" else 1.0
        if not (sm * self.medial.z_mm > 0 and -sm * self.lateral.z_mm > 0):
            raise ValueError(
                f"KneeModel: for a {self.side} knee the medial condyle must be at "
                f"{'-' if sm < 0 else '+'}z and the lateral at the other side; got medial "
                f"z={self.medial.z_mm}, lateral z={self.lateral.z_mm}"
            )
        for h, p in self.horns.items():
            want = sm if h.startswith("medial") else -sm
            if not want * p.z_mm > 0:
                raise ValueError(
                    f"KneeModel.horns[{h!r}].z_mm = {p.z_mm} is on the wrong "
                    f"side for a {self.side} knee"
                )

    def _check_mode(self) -> None:
        """The tables each contact mode needs, and none of the other mode's."""
        if self.contact == "paper":
            for n in ("plateaus", "menisci", "patella", "wedges"):
                if getattr(self, n):
                    raise ValueError(
                        f"KneeModel: [{n}] belongs to contact = 'ligament' but this "
                        "model has contact = 'paper' (the four horn points are its "
                        f"contacts); remove [{n}] or set contact = 'ligament'"
                    )
            return
        plats = dict(self.plateaus)
        miss = [k for k in COMPARTMENTS if k not in plats]
        extra = [k for k in plats if k not in COMPARTMENTS]
        if miss or extra:
            raise ValueError(
                "KneeModel: contact = 'ligament' needs [plateaus.medial] and "
                f"[plateaus.lateral]; missing {miss}, unknown {extra}"
            )
        for k, v in plats.items():
            if not isinstance(v, Plateau):
                raise ValueError(f"KneeModel.plateaus[{k!r}] must be a Plateau")
        object.__setattr__(self, "plateaus", {k: plats[k] for k in COMPARTMENTS})
        men = dict(self.menisci)
        extra = [k for k in men if k not in COMPARTMENTS]
        if extra:
            raise ValueError(f"KneeModel.menisci: unknown compartments {extra}")
        for k, v in men.items():
            if not isinstance(v, Meniscus):
                raise ValueError(f"KneeModel.menisci[{k!r}] must be a Meniscus")
        if not isinstance(self.cartilage, Cartilage):
            raise ValueError("KneeModel.cartilage must be a Cartilage")
        if self.patella is not None and not isinstance(self.patella, Patella):
            raise ValueError("KneeModel.patella must be a Patella (or None)")
        wed = dict(self.wedges)
        extra = [k for k in wed if k not in COMPARTMENTS]
        if extra:
            raise ValueError(f"KneeModel.wedges: unknown compartments {extra}")
        for k, v in wed.items():
            if not isinstance(v, MeniscusWedge):
                raise ValueError(f"KneeModel.wedges[{k!r}] must be a MeniscusWedge")
        object.__setattr__(self, "wedges", {k: wed[k] for k in COMPARTMENTS if k in wed})
        iso = [lg.name for lg in self.ligaments if lg.isometric]
        if iso:
            raise ValueError(
                f"KneeModel: isometric fibres {iso} are a paper-mode constraint; the "
                "ligament knee takes elastic bundles only"
            )

    # ---- flat dotted parameters ------------------------------------------------
    def to_flat_dict(self) -> dict[str, object]:
        """All parameters under dotted names (the names studies use)."""
        d: dict[str, object] = {"side": self.side, "name": self.name}
        for n in ("medial", "lateral"):
            for f in fields(Condyle):
                d[f"{n}.{f.name}"] = getattr(getattr(self, n), f.name)
        for h, p in self.horns.items():
            for f in fields(ContactPoint):
                d[f"horns.{h}.{f.name}"] = getattr(p, f.name)
        for f in fields(MLRestraint):
            d[f"ml_restraint.{f.name}"] = getattr(self.ml_restraint, f.name)
        load = self.load
        d["load.force_n"] = list(load.force_n)
        d["load.point_mm"] = list(load.point_mm)
        d["load.adduction_moment_nmm"] = load.adduction_moment_nmm
        d["load.internal_rotation_moment_nmm"] = load.internal_rotation_moment_nmm
        d["reference_translation_mm"] = list(self.reference_translation_mm)
        for lg in self.ligaments:
            for f in fields(Ligament):
                if f.name == "name":
                    continue
                v = getattr(lg, f.name)
                if v is None:
                    continue
                d[f"ligaments.{lg.name}.{f.name}"] = (
                    list(v) if isinstance(v, tuple) else v
                )
        if self.contact != "paper":
            d["contact"] = self.contact
            for k, pl in self.plateaus.items():
                for f in fields(Plateau):
                    d[f"plateaus.{k}.{f.name}"] = getattr(pl, f.name)
            for f in fields(Cartilage):
                d[f"cartilage.{f.name}"] = getattr(self.cartilage, f.name)
            for k, mn in self.menisci.items():
                for f in fields(Meniscus):
                    d[f"menisci.{k}.{f.name}"] = getattr(mn, f.name)
            for g in dict.fromkeys(lg.group for lg in self.ligaments):
                lgp = self.ligament_groups.get(g, LigamentGroup())
                for f in fields(LigamentGroup):
                    d[f"ligament_groups.{g}.{f.name}"] = getattr(lgp, f.name)
            if self.patella is not None:
                for n in PATELLA_SCALARS:
                    d[f"patella.{n}"] = getattr(self.patella, n)
            for k, w in self.wedges.items():
                for n in WEDGE_SCALARS:
                    d[f"wedges.{k}.{n}"] = getattr(w, n)
        return d

    @classmethod
    def from_flat_dict(cls, d: dict[str, object]) -> KneeModel:
        """Inverse of :meth:`to_flat_dict` (unknown keys raise ``ValueError``)."""
        d = dict(d)
        try:
            side = d.pop("side")
        except KeyError:
            raise ValueError("flat model parameters need 'side'") from None
        name = d.pop("name", "knee")
        contact = d.pop("contact", "paper")
        nested: dict[str, dict[str, dict[str, object]]] = {
            "plateaus": {},
            "menisci": {},
            "ligament_groups": {},
        }
        groups: dict[str, dict[str, object]] = {}
        ligs: dict[str, dict[str, object]] = {}
        horns: dict[str, dict[str, object]] = {}
        top: dict[str, object] = {}
        for key, val in d.items():
            parts = key.split(".")
            if parts[0] in nested and len(parts) == 3:
                nested[parts[0]].setdefault(parts[1], {})[parts[2]] = val
            elif (
                parts[0] in ("medial", "lateral", "ml_restraint", "load", "cartilage")
                and len(parts) == 2
            ):
                groups.setdefault(parts[0], {})[parts[1]] = val
            elif parts[0] == "horns" and len(parts) == 3:
                horns.setdefault(parts[1], {})[parts[2]] = val
            elif parts[0] == "ligaments" and len(parts) == 3:
                ligs.setdefault(parts[1], {})[parts[2]] = val
            elif len(parts) == 1 and key == "reference_translation_mm":
                top[key] = val
            elif parts[0] in ("patella", "wedges"):
                raise ValueError(
                    f"{key!r}: a {parts[0]} geometry is not carried by flat parameters; "
                    "build the model from its model file and change it with with_params"
                )
            else:
                raise ValueError(f"unknown model parameter {key!r}")
        try:
            kw = {
                "side": side,
                "name": name,
                "medial": Condyle(**groups.get("medial", {})),
                "lateral": Condyle(**groups.get("lateral", {})),
                "horns": {h: ContactPoint(**v) for h, v in horns.items()},
                "ml_restraint": MLRestraint(**groups.get("ml_restraint", {})),
                "load": JointLoad(**groups.get("load", {})),
                "ligaments": tuple(Ligament(name=n, **v) for n, v in ligs.items()),
                "contact": contact,
                "cartilage": Cartilage(**groups.get("cartilage", {})),
                "plateaus": {k: Plateau(**v) for k, v in nested["plateaus"].items()},
                "menisci": {k: Meniscus(**v) for k, v in nested["menisci"].items()},
                "ligament_groups": {
                    k: LigamentGroup(**v) for k, v in nested["ligament_groups"].items()
                },
            }
        except TypeError as exc:
            raise ValueError(f"bad model parameter: {exc}") from None
        kw.update(top)
        return cls(**kw)

    def with_params(self, **dotted: float) -> KneeModel:
        """A copy with some dotted parameters changed: ``m.with_params(**{"lateral.a_mm":
        27.0})``. An unknown name raises ``ValueError`` with the nearest valid one."""
        groups: dict[str, dict[str, object]] = {}
        horns: dict[str, dict[str, object]] = {}
        ligs: dict[str, dict[str, object]] = {}
        nested: dict[str, dict[str, dict[str, object]]] = {}
        top: dict[str, object] = {}
        lig_names = {lg.name for lg in self.ligaments}
        for key, val in dotted.items():
            parts = key.split(".")
            if len(parts) == 2 and parts[0] in _GROUP_FIELDS:
                ok = parts[1] in _GROUP_FIELDS[parts[0]]
                groups.setdefault(parts[0], {})[parts[1]] = val
            elif len(parts) == 3 and parts[0] == "horns":
                ok = parts[1] in self.horns and parts[2] in _HORN_FIELDS
                horns.setdefault(parts[1], {})[parts[2]] = val
            elif len(parts) == 3 and parts[0] == "ligaments":
                ok = parts[1] in lig_names and parts[2] in _LIG_FIELDS
                ligs.setdefault(parts[1], {})[parts[2]] = val
            elif len(parts) == 3 and parts[0] in _NESTED:
                cls, attr = _NESTED[parts[0]]
                known = (
                    {lg.group for lg in self.ligaments}
                    if parts[0] == "ligament_groups"
                    else getattr(self, attr)
                )
                ok = parts[1] in known and parts[2] in _FIELDS[cls]
                nested.setdefault(parts[0], {}).setdefault(parts[1], {})[parts[2]] = val
            elif len(parts) == 2 and parts[0] == "patella":
                ok = self.patella is not None and parts[1] in PATELLA_SCALARS
                top.setdefault("patella", {})[parts[1]] = val
            else:
                ok = key in ("reference_translation_mm", "name", "side")
                top[key] = val
            if not ok:
                from condyle.config import suggest

                flat = [k for k in self.to_flat_dict() if "." in k]
                raise ValueError(f"unknown model parameter {key!r}{suggest(key, flat)}")
        kw: dict[str, object] = dict(top)
        if "patella" in kw:
            kw["patella"] = replace(self.patella, **kw["patella"])
        for g, ch in groups.items():
            kw[g] = replace(getattr(self, g), **ch)
        if horns:
            kw["horns"] = {
                h: replace(p, **horns[h]) if h in horns else p
                for h, p in self.horns.items()
            }
        for g, ch in nested.items():
            cls, attr = _NESTED[g]
            cur = dict(getattr(self, attr))
            for k, v in ch.items():
                cur[k] = replace(cur[k], **v) if k in cur else cls(**v)
            kw[attr] = cur
        if ligs:
            kw["ligaments"] = tuple(
                replace(lg, **ligs[lg.name]) if lg.name in ligs else lg
                for lg in self.ligaments
            )
        return replace(self, **kw)

    def replace(self, **kw) -> KneeModel:
        """``dataclasses.replace`` for the top-level fields."""
        return replace(self, **kw)


_GROUP_FIELDS = {
    g: frozenset(f.name for f in fields(cls))
    for g, cls in (
        ("medial", Condyle),
        ("lateral", Condyle),
        ("ml_restraint", MLRestraint),
        ("load", JointLoad),
        ("cartilage", Cartilage),
    )
}
_NESTED = {
    "plateaus": (Plateau, "plateaus"),
    "menisci": (Meniscus, "menisci"),
    "ligament_groups": (LigamentGroup, "ligament_groups"),
    "wedges": (MeniscusWedge, "wedges"),
}
_FIELDS = {
    cls: frozenset(f.name for f in fields(cls))
    for cls in (Plateau, Meniscus, LigamentGroup)
} | {MeniscusWedge: frozenset(WEDGE_SCALARS)}
# the patella's numbers a study may vary (its geometry stays with the model file)
PATELLA_SCALARS = ("quadriceps_force_n", "foundation_modulus_n_per_mm3")
_HORN_FIELDS = frozenset(f.name for f in fields(ContactPoint))
_LIG_FIELDS = frozenset(f.name for f in fields(Ligament)) - {"name"}


def parameter_names(
    horns=HORN_NAMES, ligaments: tuple[str, ...] = (), contact: str = "paper"
) -> tuple[str, ...]:
    """The dotted names of the numeric (scalar) parameters of a model with these horns
    and ligaments: ``lateral.a_mm``, ``horns.medial_anterior.stiffness_x_n_per_mm``,
    ``ml_restraint.stiffness_n_per_mm``, ``ligaments.<name>.stiffness_n`` ...

    Available before any model is built, so that input files can be checked up front.
    """

    def scalars(cls) -> list[str]:
        return [f.name for f in fields(cls) if f.type in ("float", "bool")]

    out = [f"{g}.{n}" for g in ("medial", "lateral") for n in scalars(Condyle)]
    out += [f"horns.{h}.{n}" for h in horns for n in scalars(ContactPoint)]
    out += [f"ml_restraint.{n}" for n in scalars(MLRestraint)]
    out += [f"load.{n}" for n in scalars(JointLoad)]
    out += [f"ligaments.{lg}.{n}" for lg in ligaments for n in scalars(Ligament)]
    out += [f"ligaments.{lg}.slack_length_mm" for lg in ligaments]
    if contact == "ligament":
        out += [f"plateaus.{k}.{n}" for k in COMPARTMENTS for n in scalars(Plateau)]
        out += [f"cartilage.{n}" for n in scalars(Cartilage)]
        out += [f"menisci.{k}.{n}" for k in COMPARTMENTS for n in scalars(Meniscus)]
        groups = sorted({lg.rstrip("0123456789") or lg for lg in ligaments})
        out += [
            f"ligament_groups.{g}.{n}" for g in groups for n in scalars(LigamentGroup)
        ]
    return tuple(out)
