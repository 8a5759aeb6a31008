"""The patella of the ligament knee: its bundles, the quadriceps, and its articular
surfaces (the equations: :mod:`condyle.solver._patella`).

Frames (right-knee convention of the model's side): bundle ends on the patella are in
the patella's body frame, which at the starting pose sits at ``initial_translation_mm``
in the femoral frame, rotated by ``initial_rotation_deg`` (a rotation vector, degrees);
femoral points are in the femoral frame, tibial points in the tibial frame, mm.

* ``bundles``: the patellar tendon (``other_body = "tibia"``) and the patellofemoral
  ligaments (``"femur"``), Blankevoort bundles as :class:`condyle.model.Ligament`.
* ``quadriceps``: lines from a femoral point to a patellar point; each carries
  ``share`` of the quadriceps force, straight or over a femoral wrap cylinder.
* ``surface_*``: the patella's articular surface as a height field ``x = P(y, z)`` in its
  frame (a polynomial of degree 4 in ``((y - y0) / s, (z - z0) / s)``, coefficients in
  the order ``u^i v^j`` for ``i = 0..4``, ``j = 0..4-i``), valid inside the ellipse
  ``window_*`` (points fade out between ``window_inner`` and 1 of its normalised radius).
* ``femoral_points_mm``: the femoral articular surface sampled as ``(x, y, z, area)``
  rows (mm, mm^2) that the patella may touch.
* ``quadriceps_force_n``: the quadriceps tension, or ``quadriceps_table`` of
  ``(flexion_deg, force_n)`` knots (linear between them, held beyond).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

__all__ = [
    "DEFAULT_QUADRICEPS_FORCE_N",
    "Patella",
    "PatellarBundle",
    "QuadricepsLine",
]

# the passive tone the patella is held with by default: enough to seat it in the
# trochlea (a patella with no tension is not held in any direction); cadaver rigs of
# passive flexion load the quadriceps tendon with tens of newtons for the same reason
DEFAULT_QUADRICEPS_FORCE_N = 50.0
POLY_TERMS = 15


def _vec(obj, name, n=3):
    v = tuple(float(x) for x in getattr(obj, name))
    if len(v) != n or not all(math.isfinite(x) for x in v):
        raise ValueError(f"{type(obj).__name__}.{name} must be {n} finite numbers")
    object.__setattr__(obj, name, v)


@dataclass(frozen=True)
class PatellarBundle:
    """A bundle with one end on the patella (see the module docstring)."""

    name: str
    patella_mm: tuple[float, float, float]
    other_mm: tuple[float, float, float]
    other_body: str = "tibia"
    stiffness_n: float = 3000.0
    linear_strain: float = 0.03
    slack_length_mm: float = 50.0

    def __post_init__(self) -> None:
        _vec(self, "patella_mm")
        _vec(self, "other_mm")
        if self.other_body not in ("tibia", "femur"):
            raise ValueError(
                f"PatellarBundle {self.name}: other_body must be 'tibia' or 'femur', "
                f"got {self.other_body!r}"
            )
        for n in ("stiffness_n", "linear_strain", "slack_length_mm"):
            v = float(getattr(self, n))
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"PatellarBundle {self.name}: {n} must be > 0, got {v}")
            object.__setattr__(self, n, v)

    @property
    def group(self) -> str:
        return self.name.rstrip("0123456789") or self.name


@dataclass(frozen=True)
class QuadricepsLine:
    """One line of the quadriceps (see the module docstring)."""

    name: str
    patella_mm: tuple[float, float, float]
    femur_mm: tuple[float, float, float]
    share: float = 1.0
    wrap_centre_mm: tuple[float, float, float] | None = None
    wrap_axes: tuple[float, ...] | None = None
    wrap_radius_mm: float | None = None

    def __post_init__(self) -> None:
        _vec(self, "patella_mm")
        _vec(self, "femur_mm")
        if not (math.isfinite(self.share) and self.share >= 0):
            raise ValueError(f"QuadricepsLine {self.name}: share must be >= 0")
        wraps = (self.wrap_centre_mm, self.wrap_axes, self.wrap_radius_mm)
        if any(w is not None for w in wraps):
            if any(w is None for w in wraps):
                raise ValueError(
                    f"QuadricepsLine {self.name}: a wrap needs wrap_centre_mm, "
                    "wrap_axes and wrap_radius_mm"
                )
            _vec(self, "wrap_centre_mm")
            _vec(self, "wrap_axes", 9)
            w = np.asarray(self.wrap_axes).reshape(3, 3)
            if not np.allclose(w @ w.T, np.eye(3), atol=1e-6):
                raise ValueError(
                    f"QuadricepsLine {self.name}: wrap_axes must be a rotation"
                )
            if not self.wrap_radius_mm > 0:
                raise ValueError(
                    f"QuadricepsLine {self.name}: wrap_radius_mm must be > 0"
                )


@dataclass(frozen=True)
class Patella:
    """The patella (see the module docstring)."""

    bundles: tuple[PatellarBundle, ...]
    quadriceps: tuple[QuadricepsLine, ...]
    surface_coefficients: tuple[float, ...]
    surface_origin_mm: tuple[float, float]
    surface_scale_mm: float
    window_centre_mm: tuple[float, float]
    window_semi_axes_mm: tuple[float, float]
    femoral_points_mm: tuple[tuple[float, float, float, float], ...]
    window_inner: float = 0.8
    foundation_modulus_n_per_mm3: float = 1.0
    quadriceps_force_n: float = DEFAULT_QUADRICEPS_FORCE_N
    quadriceps_table: tuple[tuple[float, float], ...] = ()
    initial_rotation_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    initial_translation_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    surface_rms_mm: float = 0.0
    name: str = "patella"
    notes: tuple[str, ...] = field(default=(), compare=False)

    def __post_init__(self) -> None:
        for n in ("bundles", "quadriceps"):
            object.__setattr__(self, n, tuple(getattr(self, n)))
        if not any(b.other_body == "tibia" for b in self.bundles):
            raise ValueError("Patella: needs a patellar tendon (a bundle to the tibia)")
        _vec(self, "surface_coefficients", POLY_TERMS)
        for n in ("surface_origin_mm", "window_centre_mm", "window_semi_axes_mm"):
            _vec(self, n, 2)
        _vec(self, "initial_rotation_deg")
        _vec(self, "initial_translation_mm")
        pts = np.asarray(self.femoral_points_mm, float)
        if pts.ndim != 2 or pts.shape[1] != 4 or len(pts) == 0:
            raise ValueError(
                "Patella.femoral_points_mm must be rows of (x, y, z, area), got shape "
                f"{pts.shape}"
            )
        if not np.isfinite(pts).all() or (pts[:, 3] <= 0).any():
            raise ValueError("Patella.femoral_points_mm: NaN, or an area <= 0")
        object.__setattr__(self, "femoral_points_mm", tuple(map(tuple, pts.tolist())))
        if min(self.window_semi_axes_mm) <= 0 or not 0 <= self.window_inner < 1:
            raise ValueError("Patella: window semi-axes > 0 and 0 <= window_inner < 1")
        if not self.surface_scale_mm > 0 or not self.foundation_modulus_n_per_mm3 > 0:
            raise ValueError("Patella: surface_scale_mm and the modulus must be > 0")
        if not (math.isfinite(self.quadriceps_force_n) and self.quadriceps_force_n >= 0):
            raise ValueError(
                f"Patella.quadriceps_force_n must be >= 0 N, got {self.quadriceps_force_n}"
            )
        table = tuple((float(a), float(f)) for a, f in self.quadriceps_table)
        if table:
            flex = [a for a, _ in table]
            if any(b <= a for a, b in itertools.pairwise(flex)):
                raise ValueError("Patella.quadriceps_table: flexion must increase")
            if any(not (math.isfinite(f) and f >= 0) for _, f in table):
                raise ValueError("Patella.quadriceps_table: forces must be >= 0 N")
        object.__setattr__(self, "quadriceps_table", table)

    def quadriceps_force_at(self, flexion_deg: float) -> float:
        """The quadriceps force at ``flexion_deg``."""
        if not self.quadriceps_table:
            return self.quadriceps_force_n
        a, f = np.asarray(self.quadriceps_table).T
        return float(np.interp(flexion_deg, a, f))

    def to_dict(self) -> dict:
        """Plain data (the TOML layout of ``[patella]``)."""
        d: dict = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in ("bundles", "quadriceps"):
                d[f.name] = [
                    {
                        g.name: list(getattr(b, g.name))
                        if isinstance(getattr(b, g.name), tuple)
                        else getattr(b, g.name)
                        for g in fields(b)
                        if getattr(b, g.name) is not None
                    }
                    for b in v
                ]
            elif isinstance(v, tuple):
                d[f.name] = [list(x) if isinstance(x, tuple) else x for x in v]
            else:
                d[f.name] = v
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Patella:
        """Inverse of :meth:`to_dict`; unknown keys raise ``ValueError``."""
        known = {f.name for f in fields(cls)}
        extra = sorted(set(d) - known)
        if extra:
            raise ValueError(f"[patella]: unknown keys {extra}")
        kw = dict(d)
        kw["bundles"] = tuple(PatellarBundle(**b) for b in d.get("bundles", ()))
        kw["quadriceps"] = tuple(QuadricepsLine(**q) for q in d.get("quadriceps", ()))
        for n in ("quadriceps_table", "femoral_points_mm", "notes"):
            if n in kw:
                kw[n] = tuple(tuple(x) if isinstance(x, list) else x for x in kw[n])
        return cls(**kw)

    def mirrored(self) -> Patella:
        """The mirror image (``z -> -z``): the same patella for the other side's knee."""

        def mz(v):
            return (v[0], v[1], -v[2])

        def mirror_line(q: QuadricepsLine) -> QuadricepsLine:
            if q.wrap_axes is None:
                return replace(q, patella_mm=mz(q.patella_mm), femur_mm=mz(q.femur_mm))
            m = np.diag([1.0, 1.0, -1.0])
            w = m @ np.asarray(q.wrap_axes).reshape(3, 3) @ m
            return replace(
                q,
                patella_mm=mz(q.patella_mm),
                femur_mm=mz(q.femur_mm),
                wrap_centre_mm=mz(q.wrap_centre_mm),
                wrap_axes=tuple(w.reshape(-1)),
            )

        signs = [(-1.0) ** j for i in range(5) for j in range(5 - i)]
        rv = self.initial_rotation_deg
        return replace(
            self,
            bundles=tuple(
                replace(b, patella_mm=mz(b.patella_mm), other_mm=mz(b.other_mm))
                for b in self.bundles
            ),
            quadriceps=tuple(mirror_line(q) for q in self.quadriceps),
            surface_coefficients=tuple(
                s * c for s, c in zip(signs, self.surface_coefficients, strict=True)
            ),
            surface_origin_mm=(self.surface_origin_mm[0], -self.surface_origin_mm[1]),
            window_centre_mm=(self.window_centre_mm[0], -self.window_centre_mm[1]),
            femoral_points_mm=tuple(
                (x, y, -z, a) for x, y, z, a in self.femoral_points_mm
            ),
            initial_rotation_deg=(-rv[0], -rv[1], rv[2]),
            initial_translation_mm=mz(self.initial_translation_mm),
        )
