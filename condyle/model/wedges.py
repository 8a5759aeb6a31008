"""Load-bearing menisci of the ligament knee: each meniscus's femoral surface, fixed to
the tibia or mobile on it (the equations: :mod:`condyle.solver._meniscus`).

``points`` are rows ``(x, y, z, stiffness)`` in the tibial frame (mm; the stiffness is
the point's foundation modulus times its area, N/mm: ``K_i A_i``). ``stiffness_scale``
multiplies them all (the study handle). ``modulus_mpa`` and ``source`` record how the
points were made.

``mobile``: the meniscus's two horn segments (anterior and posterior of its centroid)
slide on the plateau, each held by a linear spring of ``root_stiffness_n_per_mm`` (a
study handle). The segments are rigid, so this spring is the horn's whole compliance:
its root attachment in series with the meniscus body's (hoop and radial) deformation.

* ``ROOT_ATTACHMENT_N_PER_MM`` (2000 N/mm) is the root attachment alone, the stiffness
  of the finite-element knee of Haut Donahue et al. (2003, J Biomech 36:19-34), used
  by most knee models since. With it the horns move 0.1 mm from 0 to 90 deg, against
  several millimetres in weight-bearing MRI (Vedi et al. 1999, J Bone Joint Surg Br
  81:37-41): the body's compliance dominates.
* ``DEFAULT_ROOT_STIFFNESS_N_PER_MM`` (50 N/mm), the default of mobile menisci, is the
  effective horn stiffness at which the medial posterior horn of the Lenhart knee with
  the set-B menisci moves back 3.8 mm from 0 to 90 deg under 700 N, Vedi's 3.9 mm (one
  datum fitted; ``benchmarks/menisci.py`` gives the other three horns against his
  values, and the sweep from 2000 to 20 N/mm).

A model file without ``mobile`` holds fixed menisci (the files written before mobile
menisci existed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

__all__ = ["DEFAULT_ROOT_STIFFNESS_N_PER_MM", "ROOT_ATTACHMENT_N_PER_MM", "MeniscusWedge"]

ROOT_ATTACHMENT_N_PER_MM = 2000.0
DEFAULT_ROOT_STIFFNESS_N_PER_MM = 50.0
# the numbers a study may vary (the points stay with the model file)
WEDGE_SCALARS = ("stiffness_scale", "root_stiffness_n_per_mm")


@dataclass(frozen=True)
class MeniscusWedge:
    """One meniscus's femoral surface (see the module docstring)."""

    points: tuple[tuple[float, float, float, float], ...]
    stiffness_scale: float = 1.0
    modulus_mpa: float = 5.0
    source: str = ""
    mobile: bool = False
    root_stiffness_n_per_mm: float = DEFAULT_ROOT_STIFFNESS_N_PER_MM

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, float)
        if pts.ndim != 2 or pts.shape[1] != 4 or len(pts) == 0:
            raise ValueError(
                "MeniscusWedge.points must be rows of (x, y, z, stiffness), got shape "
                f"{pts.shape}"
            )
        if not np.isfinite(pts).all() or (pts[:, 3] <= 0).any():
            raise ValueError("MeniscusWedge.points: NaN, or a stiffness <= 0")
        object.__setattr__(self, "points", tuple(map(tuple, pts.tolist())))
        s = float(self.stiffness_scale)
        if not (math.isfinite(s) and s >= 0):
            raise ValueError(f"MeniscusWedge.stiffness_scale must be >= 0, got {s}")
        object.__setattr__(self, "stiffness_scale", s)
        kr = float(self.root_stiffness_n_per_mm)
        if not (math.isfinite(kr) and kr > 0):
            raise ValueError(
                f"MeniscusWedge.root_stiffness_n_per_mm must be > 0, got {kr}"
            )
        object.__setattr__(self, "root_stiffness_n_per_mm", kr)
        if not isinstance(self.mobile, bool):
            raise ValueError(
                f"MeniscusWedge.mobile must be true or false, got {self.mobile!r}"
            )

    def mirrored(self) -> MeniscusWedge:
        """The mirror image (``z -> -z``)."""
        from dataclasses import replace

        return replace(self, points=tuple((x, y, -z, k) for x, y, z, k in self.points))

    def to_dict(self) -> dict:
        return {
            "points": [list(p) for p in self.points],
            "stiffness_scale": self.stiffness_scale,
            "modulus_mpa": self.modulus_mpa,
            "source": self.source,
            "mobile": self.mobile,
            "root_stiffness_n_per_mm": self.root_stiffness_n_per_mm,
        }

    @classmethod
    def from_dict(cls, d: dict) -> MeniscusWedge:
        extra = sorted(set(d) - {f.name for f in fields(cls)})
        if extra:
            raise ValueError(f"unknown keys {extra}")
        kw = dict(d)
        kw["points"] = tuple(tuple(p) for p in d.get("points", ()))
        return cls(**kw)
