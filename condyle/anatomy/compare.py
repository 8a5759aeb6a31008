"""How far apart two extractions of the same knee are (a mesh and its point cloud, two
segmentations, two scans).

:func:`arc_distance_mm` is the largest distance between two condyle ellipses along
the articular arc: the first extraction's ellipse is sampled densely over its profile's
polar arc about the flexion-facet centre (``profile_arc_deg`` about
``circle_centre_mm``), and each sample's exact distance to the other ellipse is taken.
In each extraction's own femoral frame it is what two models built from them differ
by; in the first's frame (the second ellipse mapped through both femoral frames, with
its sagittal plane) it is the shape alone, free of how the frames were placed.
:func:`compare_knees` adds the sagittal planes, the horn points (own tibial frames)
and the plateau surfaces (RMS height difference over the first's fitted region).
"""

from __future__ import annotations

import math

import numpy as np

from condyle.geometry.ellipse import Ellipse

__all__ = ["arc_distance_mm", "compare_knees"]


def _ellipse(c, to_ref: np.ndarray | None = None) -> Ellipse:
    e = Ellipse(
        xc=c.xc_mm, yc=c.yc_mm, a=c.a_mm, b=c.b_mm, theta=math.radians(c.theta_deg)
    )
    if to_ref is None:
        return e
    t = np.asarray(to_ref, float)
    centre = t[:2, :2] @ [c.xc_mm, c.yc_mm] + t[:2, 2] * c.plane_z_mm + t[:2, 3]
    turn = math.atan2(t[1, 0], t[0, 0])
    return Ellipse(xc=centre[0], yc=centre[1], a=c.a_mm, b=c.b_mm, theta=e.theta + turn)


def arc_distance_mm(ref, other, to_ref: np.ndarray | None = None, n: int = 7200) -> float:
    """Largest distance (mm) of condyle ``ref``'s ellipse over its articular arc from
    condyle ``other``'s (:class:`condyle.anatomy.CondyleGeometry`); ``to_ref`` (4x4)
    maps ``other``'s femoral frame into ``ref``'s first (the in-plane part is used)."""
    e = _ellipse(ref)
    pts = e.points(np.linspace(0.0, 2.0 * math.pi, n, endpoint=False))
    d = pts - np.asarray(ref.circle_centre_mm)
    phi = np.degrees(np.arctan2(-d[:, 0], -d[:, 1]))
    lo, hi = ref.profile_arc_deg
    sel = (phi >= lo) & (phi <= hi)
    return float(np.abs(_ellipse(other, to_ref).signed_distance(pts[sel])).max())


def _plateau_rms_mm(ref: dict, other: dict) -> float:
    from condyle.model.model import Plateau

    out = []
    t = np.linspace(0.0, 2.0 * math.pi, 60, endpoint=False)
    r = np.sqrt(np.linspace(0.0, 1.0, 12))[:, None]
    for k in ("medial", "lateral"):
        a, b = Plateau(**ref[k]), Plateau(**other[k])
        x = a.x0_mm + a.half_length_mm * r * np.cos(t)
        z = a.z0_mm + a.half_width_mm * r * np.sin(t)
        out.append(float(np.sqrt(np.mean((a.height(x, z) - b.height(x, z)) ** 2))))
    return max(out)


def compare_knees(ref, other) -> dict:
    """Differences of knee geometry ``other`` from ``ref`` (both
    :class:`condyle.anatomy.KneeGeometry` of the same knee), the largest over the
    condyles, horns or compartments: ``arc_own_mm``, ``arc_common_mm`` (module
    docstring), ``plane_mm``, ``horn_mm`` and ``plateau_rms_mm`` (NaN without
    plateaus)."""
    to_ref = np.array(ref.femur_frame) @ np.linalg.inv(np.array(other.femur_frame))
    ks = tuple(ref.condyles)
    return {
        "arc_own_mm": max(
            arc_distance_mm(ref.condyles[k], other.condyles[k]) for k in ks
        ),
        "arc_common_mm": max(
            arc_distance_mm(ref.condyles[k], other.condyles[k], to_ref) for k in ks
        ),
        "plane_mm": max(
            abs(ref.condyles[k].plane_z_mm - other.condyles[k].plane_z_mm) for k in ks
        ),
        "horn_mm": max(
            float(np.linalg.norm(np.subtract(ref.horns_mm[h], other.horns_mm[h])))
            for h in ref.horns_mm
        ),
        "plateau_rms_mm": _plateau_rms_mm(ref.plateaus, other.plateaus)
        if ref.plateaus and other.plateaus
        else math.nan,
    }
