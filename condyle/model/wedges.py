"""Load-bearing menisci of the ligament knee: each meniscus's femoral surface, fixed to
the tibia (the equations: :mod:`condyle.solver._meniscus`).

``points`` are rows ``(x, y, z, stiffness)`` in the tibial frame (mm; the stiffness is
the point's foundation modulus times its area, N/mm: ``K_i A_i``). ``stiffness_scale``
multiplies them all (the study handle). ``modulus_mpa`` and ``source`` record how the
points were made.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["MeniscusWedge"]


@dataclass(frozen=True)
class MeniscusWedge:
    """One meniscus's femoral surface (see the module docstring)."""

    points: tuple[tuple[float, float, float, float], ...]
    stiffness_scale: float = 1.0
    modulus_mpa: float = 5.0
    source: str = ""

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
        }

    @classmethod
    def from_dict(cls, d: dict) -> MeniscusWedge:
        extra = sorted(set(d) - {"points", "stiffness_scale", "modulus_mpa", "source"})
        if extra:
            raise ValueError(f"unknown keys {extra}")
        kw = dict(d)
        kw["points"] = tuple(tuple(p) for p in d.get("points", ()))
        return cls(**kw)
