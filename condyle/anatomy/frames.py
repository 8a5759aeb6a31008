"""Anatomical frames of a distal femur and a proximal tibia from the mesh alone.

Every rule below uses only the geometry of the mesh (no vertex order, no scanner axes),
so the frames follow the bone when the mesh is saved in another pose or unit.

Long axis (both bones)
    A segmented knee bone is either a segment with a cut end (an open boundary loop or
    a planar cap of at least 300 mm^2) or a whole bone (principal extents 2.5:1 or more).
    The axis is the cut's normal (or the principal axis). Bones longer than 150 mm
    (whole bones) have it refined as the line through the centroids of transverse
    sections of the shaft: 55-90% of 200 mm above the distal end of a femur, 10-45% of
    the length above the distal end of a tibia. Short segments keep the cut's normal:
    their sections lie in the metaphysis, whose flare tilts a centroid line by 5-12
    degrees on the shipped meshes, while their cuts are within 0.1-7 degrees of the
    shaft. The femur's y axis points to the cut (proximal), the tibia's away
    from it. For a whole bone the knee end is found as the end whose terminal 30 mm lie
    closest to the shaft line (the femoral head is offset by its neck) for a femur, and
    the wider end (plateau against malleoli) for a tibia.

Femur
    The mediolateral direction is the widest direction of the distal 35% (the
    condyles), perpendicular to the axis. Anterior is the side without the intercondylar
    notch: in sections 15 and 20 mm above the distal end, the outline at the middle
    recedes ~25 mm from the condyles posteriorly (the notch) but only ~3-9 mm
    anteriorly (the trochlear groove). The medial condyle is the one reaching further
    distally along the shaft axis (the anatomical axis is in valgus: 2-6 mm on the
    shipped femurs), which gives the side when it is not given. Then, iterated until
    stable: a sphere is fitted to each posterior condyle (its faces facing between
    distal and posterior); **z** is the line through the two sphere centres (the
    geometric centre axis, GCA: Kurosawa et al. 1985, J Biomech 18:487-499; Eckhoff et
    al. 2007, J Bone Joint Surg Am 89 Suppl 3:13-21), pointing right; **y** the shaft
    axis made orthogonal to z; **x = y x z** (anterior); the origin is the midpoint of
    the sphere centres. (Circles fitted in sagittal sections were tried first: on the
    atlas femur the obliquely curved medial condyle makes their centres shift with the
    planes' yaw and that iteration oscillates.) Finally each condyle's sagittal plane is
    placed at the middle of its mediolateral extent in the distal-posterior 30 mm,
    where its articular profile is taken (:mod:`condyle.anatomy.profiles`).

Tibia
    The plateau is the upward-facing surface within 15 mm of the top; its widest
    direction gives a provisional mediolateral axis. Anterior is the side where the
    outline 35 mm below the plateau stays out (the tibial tuberosity) while the posterior
    outline retreats under the overhanging plateau: the difference is 5-21 mm on the
    shipped tibias. The compartments are the plateau on either side of its mediolateral
    middle, leaving out a 6 mm band (the intercondylar eminence). Iterated: **z** is the
    line from the medial to the lateral compartment centroid (pointing right) made
    orthogonal to the long axis **y**; **x = y x z**; the origin is the midpoint of the
    two centroids.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from condyle._typing import FloatArray
from condyle.anatomy.mesh import BoneMesh
from condyle.geometry.frames import RigidTransform

__all__ = ["AnatomyError", "FemurFrame", "TibiaFrame", "femur_frame", "tibia_frame"]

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


# ----------------------------------------------------------------- mesh features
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


# ----------------------------------------------------------------------- femur
@dataclass(frozen=True, slots=True, kw_only=True)
class FemurFrame:
    """The femoral anatomical frame and what it was built from.

    ``transform`` maps mesh coordinates (mm) into the frame. ``side_inferred`` tells
    whether the side came from the geometry; ``distal_margin_mm`` is how much further
    distally the medial condyle reaches (the side cue); ``notch_depth_mm`` the depth of
    the intercondylar notch behind the posterior condylar line. Planes, lobes and
    circle centres are in the frame.
    """

    transform: RigidTransform
    side: str
    side_inferred: bool
    distal_margin_mm: float
    notch_depth_mm: float
    axis_from: str
    plane_z_mm: dict[str, float]
    lobe_z_mm: dict[str, tuple[float, float]]
    circle_centres_mm: dict[str, FloatArray]
    circle_radii_mm: dict[str, float]


def femur_frame(
    mesh: BoneMesh, *, side: str | None = None, plane_z_mm: dict[str, float] | None = None
) -> FemurFrame:
    """Femoral anatomical frame from the mesh (module docstring has the rules).

    Parameters
    ----------
    side : {"right", "left"}, optional
        Inferred from the condyles when omitted (``AnatomyError`` if ambiguous).
    plane_z_mm : {"medial": z, "lateral": z}, optional
        Sagittal planes (in the final frame) to use instead of the automatic ones.
    """
    from condyle.anatomy.profiles import sagittal_profile

    if side not in (None, "right", "left"):
        raise ValueError(f"side must be 'right', 'left' or None, got {side!r}")
    v = mesh.vertices_mm
    cen_f, _, _ = _face_data(mesh)
    y, _, how = _long_axis(mesh, "femur")
    y = _refine_axis(mesh, y, "femur")
    pts = np.concatenate([v, cen_f])
    proj = pts @ y
    slab = pts[proj < proj.min() + 20.0]
    x, _, depth, _ = _notch_edge(slab, y)
    z = np.cross(x, y)  # right-handed: x anterior, y proximal -> z to the right
    origin = slab.mean(axis=0)
    tf = RigidTransform.from_frame(origin, x, y, z)
    local = tf.apply(v)
    ymin = float(local[:, 1].min())
    # the notch: middle of the posterior-most points of the distal slab
    loc_slab = tf.apply(slab)
    post = loc_slab[loc_slab[:, 0] < np.percentile(loc_slab[:, 0], 10)]
    z_notch = 0.5 * (post[:, 2].min() + post[:, 2].max())
    lobe_neg, lobe_pos = _lobes(local, ymin, z_notch, depth)
    low_neg = local[local[:, 2] < z_notch][:, 1].min()
    low_pos = local[local[:, 2] > z_notch][:, 1].min()
    margin = float(abs(low_pos - low_neg))
    inferred = "left" if low_pos < low_neg else "right"  # the medial condyle is lower
    if side is None:
        if margin < SIDE_MARGIN_MM:
            raise AnatomyError(
                f"cannot infer the side: the condyles reach the same depth (within "
                f"{margin:.2f} mm); pass side='right' or 'left'"
            )
        side = inferred
        side_inferred = True
    else:
        side_inferred = False
        if side != inferred and margin >= 3.0:
            log.warning(
                "side given as %s, but the condyles look like a %s knee "
                "(medial condyle %.1f mm lower)",
                side,
                inferred,
                margin,
            )
    right = side == "right"
    lobes = {
        "medial": lobe_neg if right else lobe_pos,
        "lateral": lobe_pos if right else lobe_neg,
    }

    def profiles():
        out = {}
        for name in ("medial", "lateral"):
            zp = float((plane_z_mm or {}).get(name, 0.5 * sum(lobes[name])))
            try:
                out[name] = sagittal_profile(local, mesh.faces, zp)
            except ValueError as exc:
                raise AnatomyError(f"{name} condyle: {exc}") from None
        return out

    # origin: the midpoint of the two flexion-facet circle centres
    prof = profiles()
    c3 = {k: np.r_[p.centre_mm, p.plane_z_mm] for k, p in prof.items()}
    shift = 0.5 * (c3["medial"] + c3["lateral"])
    tf = RigidTransform.from_frame(tf.inverse().apply(shift), x, y, z)
    local = tf.apply(v)
    if plane_z_mm is None:
        lobes = {k: (lo - shift[2], hi - shift[2]) for k, (lo, hi) in lobes.items()}
    prof = profiles()
    return FemurFrame(
        transform=tf,
        side=side,
        side_inferred=side_inferred,
        distal_margin_mm=margin,
        notch_depth_mm=depth,
        axis_from=how,
        plane_z_mm={k: p.plane_z_mm for k, p in prof.items()},
        lobe_z_mm=lobes,
        circle_centres_mm={k: np.r_[p.centre_mm, p.plane_z_mm] for k, p in prof.items()},
        circle_radii_mm={k: p.radius_mm for k, p in prof.items()},
    )


# ----------------------------------------------------------------------- tibia
@dataclass(frozen=True, slots=True, kw_only=True)
class TibiaFrame:
    """The tibial anatomical frame and its plateau compartments (in the frame)."""

    transform: RigidTransform
    side: str
    axis_from: str
    compartment_centres_mm: dict[str, FloatArray]
    compartment_extent_x_mm: dict[str, tuple[float, float]]
    plateau_points_mm: FloatArray
    ap_score_mm: float


def _plateau(local_c: FloatArray, normals_local: FloatArray, area: FloatArray):
    top = local_c[:, 1].max()
    sel = (local_c[:, 1] > top - 15.0) & (normals_local[:, 1] > 0.5)
    return sel


def _compartments(local_c, normals_local, area, side):
    sel = _plateau(local_c, normals_local, area)
    pts = local_c[sel]
    ar = area[sel]
    if len(pts) < 30:
        raise AnatomyError("no upward-facing plateau found at the top of the tibia")
    zlo, zhi = np.percentile(pts[:, 2], [2, 98])
    width = zhi - zlo
    if not 40.0 <= width <= 130.0:
        raise AnatomyError(
            f"tibial plateau width {width:.1f} mm is outside 40-130 mm: "
            "not an adult proximal tibia in mm"
        )
    zm = 0.5 * (zlo + zhi)
    med_neg = side == "right"
    out, ext = {}, {}
    for name in ("medial", "lateral"):
        neg = (name == "medial") == med_neg
        m = (
            (pts[:, 2] < zm - EMINENCE_HALF_WIDTH_MM)
            if neg
            else (pts[:, 2] > zm + EMINENCE_HALF_WIDTH_MM)
        )
        if m.sum() < 10:
            raise AnatomyError(f"the {name} tibial compartment is missing")
        p = pts[m]
        w = ar[m]
        cx = float((p[:, 0] * w).sum() / w.sum())
        cz = float((p[:, 2] * w).sum() / w.sum())
        near = np.hypot(p[:, 0] - cx, p[:, 2] - cz) < 3.0
        cy = float(p[near, 1].max()) if near.any() else float(np.median(p[:, 1]))
        out[name] = np.array([cx, cy, cz])
        ext[name] = tuple(float(v) for v in np.percentile(p[:, 0], [2, 98]))
    return out, ext, pts


def tibia_frame(mesh: BoneMesh, *, side: str) -> TibiaFrame:
    """Tibial anatomical frame and compartments from the mesh (rules in the docstring).

    The side cannot be read off a proximal tibia reliably; pass the femur's.
    """
    if side not in ("right", "left"):
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")
    v = mesh.vertices_mm
    cen, area, nrm = _face_data(mesh)
    y, height, how = _long_axis(mesh, "tibia")
    y = _refine_axis(mesh, y, "tibia")
    proj = cen @ y
    top = float(proj.max())
    plate = (proj > top - 15.0) & (nrm @ y > 0.5)
    if plate.sum() < 30:
        raise AnatomyError(
            f"{mesh.source or 'tibia'}: no upward-facing plateau at the "
            "proximal end: not a proximal tibia"
        )
    p = cen[plate]
    _, axes, _ = _principal_axes(p - np.outer(p @ y, y))
    z = _perp(axes[0], y)
    x = np.cross(y, z)
    # anterior: the side where the outline below the plateau stays out (tuberosity)
    # while the posterior outline retreats under the overhanging plateau
    depth = min(35.0, height - 8.0)
    ref = v[np.argmax(v @ y)]
    sec = _section_points(mesh, ref - depth * y, y)
    if len(sec) < 20:
        raise AnatomyError(f"the tibia has no section {depth:.0f} mm below the plateau")
    px, sx = p @ x, sec @ x
    score = float((sx.min() - px.min()) - (px.max() - sx.max()))
    if abs(score) < 2.0:
        raise AnatomyError(
            "cannot tell anterior from posterior on this tibia (the outline below the "
            f"plateau retreats by the same amount on both sides, {score:+.1f} mm)"
        )
    if score < 0.0:  # x points posteriorly
        x, z = -x, -z
    origin = p.mean(axis=0)
    tf = RigidTransform.from_frame(origin, x, y, z)
    # z through the compartment centres (lateral minus medial, pointing right)
    for _ in range(4):
        local_c = tf.apply(cen)
        nl = tf.apply_vector(nrm)
        comps, ext, pts = _compartments(local_c, nl, area, side)
        inv = tf.inverse()
        c_med = inv.apply(comps["medial"])
        c_lat = inv.apply(comps["lateral"])
        z_new = _perp((c_lat - c_med) * (1.0 if side == "right" else -1.0), y)
        x_new = np.cross(y, z_new)
        tf_new = RigidTransform.from_frame(0.5 * (c_med + c_lat), x_new, y, z_new)
        change = float(np.abs(tf_new.matrix - tf.matrix).max())
        tf = tf_new
        if change < 1e-6:
            break
    local_c = tf.apply(cen)
    nl = tf.apply_vector(nrm)
    comps, ext, pts = _compartments(local_c, nl, area, side)
    retreat_minus = abs(score)
    return TibiaFrame(
        transform=tf,
        side=side,
        axis_from=how,
        compartment_centres_mm=comps,
        compartment_extent_x_mm=ext,
        plateau_points_mm=pts,
        ap_score_mm=retreat_minus,
    )
