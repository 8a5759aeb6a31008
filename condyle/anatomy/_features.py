"""Mesh features the anatomical frames are built from: the cut end of a bone, its long
axis, sections, the intercondylar notch and the condylar lobes (private helpers of
:mod:`condyle.anatomy.frames`; the method is described there)."""

from __future__ import annotations

import logging
import math

import numpy as np

from condyle._typing import FloatArray
from condyle.anatomy.mesh import BoneMesh

log = logging.getLogger(__name__)

CUT_MIN_LOOP_MM = 60.0
CUT_MIN_CAP_MM2 = 300.0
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


def _face_data(mesh: BoneMesh):
    c = mesh._cache
    if "faces" not in c:
        tri = mesh.vertices_mm[mesh.faces]
        cen = tri.mean(axis=1)
        cr = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        area = 0.5 * np.linalg.norm(cr, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            nrm = cr / (2.0 * area[:, None])
        nrm[~np.isfinite(nrm)] = 0.0
        c["faces"] = (cen, area, nrm)
    return c["faces"]


def _cut_end(mesh: BoneMesh):
    """(centroid, outward normal, kind) of the cut end of a segment, or None."""
    tm = mesh.trimesh()
    centre = mesh.vertices_mm.mean(axis=0)
    # open boundary loops
    edges = np.sort(mesh.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    uniq, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = uniq[counts == 1]
    if len(boundary):
        import networkx as nx

        g = nx.Graph()
        g.add_edges_from(boundary.tolist())
        best = None
        for comp in nx.connected_components(g):
            idx = np.fromiter(comp, dtype=np.int64)
            sub = g.subgraph(comp)
            length = sum(
                float(np.linalg.norm(mesh.vertices_mm[a] - mesh.vertices_mm[b]))
                for a, b in sub.edges()
            )
            if best is None or length > best[0]:
                best = (length, idx)
        if best is not None and best[0] >= CUT_MIN_LOOP_MM:
            pts = mesh.vertices_mm[best[1]]
            cen = pts.mean(axis=0)
            _, _, vt = np.linalg.svd(pts - cen)
            n = vt[2]
            if n @ (cen - centre) < 0:
                n = -n
            return cen, _unit(n), "open boundary"
    # planar cap
    try:
        facets = tm.facets
        areas = tm.facets_area
    except Exception:  # pragma: no cover - trimesh internals
        facets, areas = [], []
    if len(areas):
        k = int(np.argmax(areas))
        if areas[k] >= CUT_MIN_CAP_MM2:
            cen_f, area_f, _ = _face_data(mesh)
            idx = facets[k]
            cen = (cen_f[idx] * area_f[idx, None]).sum(0) / area_f[idx].sum()
            n = np.asarray(tm.facets_normal[k], dtype=float)
            if n @ (cen - centre) < 0:
                n = -n
            return cen, _unit(n), "planar cap"
    return None


def _principal_axes(points: FloatArray):
    c = points.mean(axis=0)
    _, _s, vt = np.linalg.svd(points - c, full_matrices=False)
    proj = (points - c) @ vt.T
    ext = proj.max(axis=0) - proj.min(axis=0)
    return c, vt, ext


def _section_centroids(
    mesh: BoneMesh, origin: FloatArray, axis: FloatArray, heights: FloatArray
):
    """Perimeter-weighted centroids of the sections at ``origin + h axis`` (3-D)."""
    import trimesh

    tm = mesh.trimesh()
    lines, to3d, _ = trimesh.intersections.mesh_multiplane(
        tm, plane_origin=origin, plane_normal=axis, heights=heights
    )
    out = []
    for seg, tf in zip(lines, to3d, strict=True):
        if len(seg) == 0:
            out.append(None)
            continue
        seg = np.asarray(seg)
        mid = 0.5 * (seg[:, 0] + seg[:, 1])
        ln = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)
        if ln.sum() <= 0:
            out.append(None)
            continue
        c2 = (mid * ln[:, None]).sum(0) / ln.sum()
        c3 = tf[:3, :3] @ np.r_[c2, 0.0] + tf[:3, 3]
        out.append(c3)
    return out


def _section_points(mesh: BoneMesh, origin: FloatArray, normal: FloatArray) -> FloatArray:
    """Points (3-D) of the section with a plane, resampled every ~0.5 mm."""
    import trimesh

    lines = trimesh.intersections.mesh_plane(
        mesh.trimesh(), plane_normal=normal, plane_origin=origin
    )
    if len(lines) == 0:
        return np.empty((0, 3))
    lines = np.asarray(lines)
    ln = np.linalg.norm(lines[:, 1] - lines[:, 0], axis=1)
    n_sub = np.maximum(1, np.ceil(ln / 0.5).astype(int))
    pieces = [lines[:, 0]]
    for k in range(1, int(n_sub.max())):
        sel = n_sub > k
        f = (k / n_sub[sel])[:, None]
        pieces.append(lines[sel, 0] + f * (lines[sel, 1] - lines[sel, 0]))
    return np.concatenate(pieces)


def _fit_line_direction(points: list[FloatArray | None], ref: FloatArray):
    pts = np.array([p for p in points if p is not None])
    if len(pts) < 3:
        return None
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c)
    d = vt[0]
    return d if d @ ref > 0 else -d


def _long_axis(mesh: BoneMesh, kind: str):
    """(unit y axis towards proximal, distal-end point, segment height, how).

    ``kind`` is "femur" or "tibia".
    """
    v = mesh.vertices_mm
    cut = _cut_end(mesh)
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
        cents = _section_centroids(mesh, centre, a, heights - 0.0)
        d = _fit_line_direction(cents, a) if cents else None
        d = a if d is None else d
        mids = np.array([c for c in cents if c is not None])
        line_c = mids.mean(axis=0) if len(mids) else centre

        def end_stats(sign):
            sel = sign * proj >= sign * (hi if sign > 0 else lo) - 30.0
            pts = v[sel]
            off = pts.mean(axis=0) - line_c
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


def _refine_axis(mesh: BoneMesh, y: FloatArray, kind: str) -> FloatArray:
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
        cents = _section_centroids(mesh, origin, y, heights)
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


def _lobes(local: FloatArray, ymin: float, z_notch: float, notch_depth: float):
    """z ranges (lo, hi) of the two posterior condyles.

    The posterior condyles are the bone behind the roof of the intercondylar notch
    (``x < x_min + 0.6 * notch depth``) in the distal 30 mm, split at the notch; each
    range is the 2-98 percentile of its points' z.
    """
    reg = local[local[:, 1] < ymin + 30.0]
    reg = reg[reg[:, 0] < reg[:, 0].min() + 0.6 * notch_depth]
    z = reg[:, 2]
    neg = z[z < z_notch]
    pos = z[z > z_notch]
    if len(neg) < 20 or len(pos) < 20:
        raise AnatomyError("cannot separate two condyles on either side of the notch")
    lo_n, hi_n = np.percentile(neg, [2, 98])
    lo_p, hi_p = np.percentile(pos, [2, 98])
    width = hi_p - lo_n
    if not 40.0 <= width <= 130.0:
        raise AnatomyError(
            f"condylar width {width:.1f} mm is outside 40-130 mm: not an "
            "adult distal femur in mm"
        )
    return (float(lo_n), float(hi_n)), (float(lo_p), float(hi_p))
