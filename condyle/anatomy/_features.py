"""Mesh features the anatomical frames are built from: the cut end of a bone, its long
axis, sections, the intercondylar notch and the condylar lobes (private helpers of
:mod:`condyle.anatomy.frames`; the method is described there)."""

from __future__ import annotations

import logging
import math

import numpy as np

from condyle._typing import FloatArray
from condyle.anatomy.mesh import CUT_MIN_CAP_MM2, CUT_MIN_LOOP_MM

log = logging.getLogger(__name__)

WHOLE_BONE_RATIO = 2.5
SIDE_MARGIN_MM = 1.0
MIN_SHAFT_MM = 150.0
EMINENCE_HALF_WIDTH_MM = 6.0


class AnatomyError(ValueError):
    """The mesh is not a usable distal femur / proximal tibia (the message says why)."""


def _unit(v: FloatArray) -> FloatArray:
    n = float(np.linalg.norm(v))
    if n == 0.0:
        raise AnatomyError("degenerate geometry: a zero-length direction")
    return v / n


def _perp(v: FloatArray, axis: FloatArray) -> FloatArray:
    return _unit(v - (v @ axis) * axis)


def _principal_axes(points: FloatArray):
    c = points.mean(axis=0)
    _, _s, vt = np.linalg.svd(points - c, full_matrices=False)
    proj = (points - c) @ vt.T
    ext = proj.max(axis=0) - proj.min(axis=0)
    return c, vt, ext


def _fit_line_direction(points: list[FloatArray | None], ref: FloatArray):
    pts = np.array([p for p in points if p is not None])
    if len(pts) < 3:
        return None
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c)
    d = vt[0]
    return d if d @ ref > 0 else -d


def _long_axis(mesh, kind: str):
    """(unit y axis towards proximal, distal-end point, segment height, how).

    ``kind`` is "femur" or "tibia".
    """
    v = mesh.vertices_mm
    wv = mesh.vertex_weights()
    cut = mesh.cut_end()
    centre, axes, ext = _principal_axes(v)
    order = np.argsort(ext)[::-1]
    whole = ext[order[0]] >= WHOLE_BONE_RATIO * ext[order[1]]
    if cut is not None and not whole:
        _cut_c, cut_n, how = cut
        # femur: the cut is proximal; tibia: the cut is distal
        y = cut_n if kind == "femur" else -cut_n
    elif whole:
        how = "whole bone"
        a = axes[order[0]]
        proj = (v - centre) @ a
        lo, hi = proj.min(), proj.max()
        # mid-shaft line
        heights = np.linspace(lo + 0.3 * (hi - lo), lo + 0.7 * (hi - lo), 9)
        cents = mesh.section_centroids(centre, a, heights - 0.0)
        d = _fit_line_direction(cents, a) if cents else None
        d = a if d is None else d
        mids = np.array([c for c in cents if c is not None])
        line_c = mids.mean(axis=0) if len(mids) else centre

        def end_stats(sign):
            sel = sign * proj >= sign * (hi if sign > 0 else lo) - 30.0
            pts = v[sel]
            off = np.average(pts, axis=0, weights=wv[sel]) - line_c
            off -= (off @ d) * d
            _, _vt2, ext2 = _principal_axes(pts)
            return float(np.linalg.norm(off)), float(np.sort(ext2)[-1])

        off_hi, w_hi = end_stats(+1.0)
        off_lo, w_lo = end_stats(-1.0)
        if kind == "femur":
            knee_at_hi = off_hi < off_lo
        else:
            knee_at_hi = w_hi > w_lo
        # y points away from the knee end for a femur, towards it for a tibia
        y = -a if knee_at_hi else a
        if kind == "tibia":
            y = -y
    elif mesh.kind == "points":
        raise AnatomyError(
            f"{mesh.source or 'point cloud'}: neither a cut segment (no cut plane of at "
            f"least {CUT_MIN_CAP_MM2:g} mm^2 at an end of the points) nor a whole bone "
            f"(principal extents {np.round(ext[order], 1).tolist()} mm): cannot find the "
            f"long axis of this {kind}. If the points cover only the articular surface "
            "(no shaft), place them in the knee's femoral and tibial frames and pass "
            "frames='given' (condyle extract --frames given --side ...)"
        )
    else:
        raise AnatomyError(
            f"{mesh.source or 'mesh'}: neither a cut segment (no open boundary loop "
            f">= {CUT_MIN_LOOP_MM:g} mm and no planar cap >= {CUT_MIN_CAP_MM2:g} mm^2) "
            f"nor a whole bone (principal extents {np.round(ext[order], 1).tolist()} mm): "
            f"cannot find the long axis of this {kind}"
        )
    proj = v @ y
    height = float(proj.max() - proj.min())
    return _unit(y), height, how


def _refine_axis(mesh, y: FloatArray, kind: str) -> FloatArray:
    """Shaft axis through section centroids (see the module docstring).

    Only bones with at least ``MIN_SHAFT_MM`` of length are refined: on the short
    segments that segmentations usually keep (60-100 mm) the sections lie in the
    metaphysis, whose flare tilts the centroid line by 5-12 degrees on the shipped
    meshes, while the cut is perpendicular to the shaft within 0.1-7 degrees.
    """
    v = mesh.vertices_mm
    proj = v @ y
    lo, hi = float(proj.min()), float(proj.max())
    h = hi - lo
    if h < MIN_SHAFT_MM:
        return y
    base = v[np.argmin(proj)]
    if kind == "femur":
        span = min(h, 200.0)
        heights = np.linspace(0.55 * span, 0.9 * span, 8)
        origin = base - (base @ y - lo) * y
    else:
        span = min(h, 200.0)
        top = v[np.argmax(proj)]
        origin = top - (top @ y - hi) * y
        heights = -np.linspace(h - 0.45 * span, h - 0.1 * span, 8)
        heights = np.sort(heights)
    for _ in range(2):
        cents = mesh.section_centroids(origin, y, heights)
        d = _fit_line_direction(cents, y)
        if d is None:
            break
        if math.degrees(math.acos(min(1.0, abs(float(d @ y))))) > 25.0:
            break  # refinement disagrees wildly with the cut: keep the cut's axis
        y = _unit(d)
    return y


def _notch_edge(points: FloatArray, y: FloatArray):
    """The posterior condylar line from the transverse projection of the distal femur.

    Returns ``(x_anterior, z_along_edge, depth_mm, length_mm)`` with the two directions
    perpendicular to ``y`` (mesh coordinates). The edge is the convex-hull edge (longer
    than 25 mm) with the deepest concavity behind its middle: the one bridging the
    intercondylar notch between the posterior condyles; anterior is away from it.
    """
    from scipy.spatial import ConvexHull

    e1 = _perp(
        np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 0.0, 1.0]), y
    )
    e2 = np.cross(y, e1)
    q = np.c_[points @ e1, points @ e2]
    hull = ConvexHull(q)
    vs = hull.vertices
    centre = q.mean(axis=0)
    best = None
    for i in range(len(vs)):
        a = q[vs[i]]
        b = q[vs[(i + 1) % len(vs)]]
        t = b - a
        length = float(np.linalg.norm(t))
        if length < 25.0:
            continue
        t /= length
        n = np.array([-t[1], t[0]])
        mid = 0.5 * (a + b)
        if (centre - mid) @ n < 0:
            n = -n
        band = np.abs((q - mid) @ t) < 2.0
        depth = float(((q[band] - mid) @ n).min()) if band.any() else 0.0
        if best is None or depth > best[0]:
            best = (depth, length, n, t)
    if best is None or best[0] < 8.0:
        raise AnatomyError(
            "no intercondylar notch found at the distal end (the deepest posterior "
            f"concavity is {0.0 if best is None else best[0]:.1f} mm, expected > 8 mm): "
            "not a distal femur"
        )
    depth, length, n, t = best
    x = n[0] * e1 + n[1] * e2
    z = t[0] * e1 + t[1] * e2
    return _unit(x), _unit(z), depth, length


def _percentile(x: FloatArray, q, weights: FloatArray | None = None):
    """``np.percentile``, or the weighted one (inverted cumulative weights, midpoint
    rule) where the points stand for different areas."""
    if weights is None or np.all(weights == weights[0]):
        return np.percentile(x, q)
    order = np.argsort(x)
    xs, ws = x[order], weights[order]
    cw = np.cumsum(ws) - 0.5 * ws
    return np.interp(np.asarray(q, float) / 100.0 * ws.sum(), cw, xs)


def _lobes(
    local: FloatArray,
    ymin: float,
    z_notch: float,
    notch_depth: float,
    weights: FloatArray | None = None,
):
    """z ranges (lo, hi) of the two posterior condyles.

    The posterior condyles are the bone behind the roof of the intercondylar notch
    (``x < x_min + 0.6 * notch depth``) in the distal 30 mm, split at the notch; each
    range is the 2-98 percentile of its points' z.
    """
    w = np.ones(len(local)) if weights is None else np.asarray(weights, float)
    sel = local[:, 1] < ymin + 30.0
    reg, w = local[sel], w[sel]
    sel = reg[:, 0] < reg[:, 0].min() + 0.6 * notch_depth
    reg, w = reg[sel], w[sel]
    z = reg[:, 2]
    neg, pos = z < z_notch, z > z_notch
    if neg.sum() < 20 or pos.sum() < 20:
        raise AnatomyError("cannot separate two condyles on either side of the notch")
    lo_n, hi_n = _percentile(z[neg], [2, 98], w[neg])
    lo_p, hi_p = _percentile(z[pos], [2, 98], w[pos])
    width = hi_p - lo_n
    if not 40.0 <= width <= 130.0:
        raise AnatomyError(
            f"condylar width {width:.1f} mm is outside 40-130 mm: not an "
            "adult distal femur in mm"
        )
    return (float(lo_n), float(hi_n)), (float(lo_p), float(hi_p))
