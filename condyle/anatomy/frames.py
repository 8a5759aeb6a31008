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
from condyle.anatomy._features import (
    EMINENCE_HALF_WIDTH_MM,
    SIDE_MARGIN_MM,
    AnatomyError,
    _lobes,
    _long_axis,
    _notch_edge,
    _percentile,
    _perp,
    _principal_axes,
    _refine_axis,
)
from condyle.anatomy.mesh import BoneMesh
from condyle.geometry.frames import RigidTransform

__all__ = ["AnatomyError", "FemurFrame", "TibiaFrame", "femur_frame", "tibia_frame"]

log = logging.getLogger(__name__)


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


def _side(side: str | None, low_neg: float, low_pos: float) -> tuple[str, bool, float]:
    """(side, inferred?, margin): the medial condyle reaches further distally; a given
    side that contradicts a clear margin (>= 3 mm) is kept with a warning."""
    margin = float(abs(low_pos - low_neg))
    inferred = "left" if low_pos < low_neg else "right"  # the medial condyle is lower
    if side is None:
        if margin < SIDE_MARGIN_MM:
            raise AnatomyError(
                f"cannot infer the side: the condyles reach the same depth (within "
                f"{margin:.2f} mm); pass side='right' or 'left'"
            )
        return inferred, True, margin
    if side != inferred and margin >= 3.0:
        log.warning(
            "side given as %s, but the condyles look like a %s knee "
            "(medial condyle %.1f mm lower)",
            side,
            inferred,
            margin,
        )
    return side, False, margin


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
    from condyle.anatomy.profiles import bone_profile

    if side not in (None, "right", "left"):
        raise ValueError(f"side must be 'right', 'left' or None, got {side!r}")
    v = mesh.vertices_mm
    cen_f, area_f, _ = mesh.samples()
    y, _, how = _long_axis(mesh, "femur")
    y = _refine_axis(mesh, y, "femur")
    if mesh.kind == "mesh":
        pts, wts = np.concatenate([v, cen_f]), None
    else:  # the samples are the points
        pts, wts = v, area_f
    proj = pts @ y
    near = proj < proj.min() + 20.0
    slab = pts[near]
    x, _, depth, _ = _notch_edge(slab, y)
    z = np.cross(x, y)  # right-handed: x anterior, y proximal -> z to the right
    origin = np.average(slab, axis=0, weights=None if wts is None else wts[near])
    tf = RigidTransform.from_frame(origin, x, y, z)
    local = tf.apply(v)
    ymin = float(local[:, 1].min())
    # the notch: middle of the posterior-most points of the distal slab
    loc_slab = tf.apply(slab)
    post = loc_slab[loc_slab[:, 0] < np.percentile(loc_slab[:, 0], 10)]
    z_notch = 0.5 * (post[:, 2].min() + post[:, 2].max())
    lobe_neg, lobe_pos = _lobes(local, ymin, z_notch, depth, mesh.vertex_weights())
    low_neg = local[local[:, 2] < z_notch][:, 1].min()
    low_pos = local[local[:, 2] > z_notch][:, 1].min()
    side, side_inferred, margin = _side(side, low_neg, low_pos)
    right = side == "right"
    lobes = {
        "medial": lobe_neg if right else lobe_pos,
        "lateral": lobe_pos if right else lobe_neg,
    }

    def profiles():
        out = {}
        bone = mesh.transformed(tf.rotation, tf.translation)
        for name in ("medial", "lateral"):
            zp = float((plane_z_mm or {}).get(name, 0.5 * sum(lobes[name])))
            try:
                out[name] = bone_profile(bone, zp)
            except ValueError as exc:
                raise AnatomyError(f"{name} condyle: {exc}") from None
        return out

    # origin: the midpoint of the two flexion-facet circle centres
    prof = profiles()
    c3 = {k: np.r_[p.centre_mm, p.plane_z_mm] for k, p in prof.items()}
    shift = 0.5 * (c3["medial"] + c3["lateral"])
    tf = RigidTransform.from_frame(tf.inverse().apply(shift), x, y, z)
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
    from_points: bool = False


def _plateau(local_c: FloatArray, normals_local: FloatArray, area: FloatArray):
    top = local_c[:, 1].max()
    sel = (local_c[:, 1] > top - 15.0) & (normals_local[:, 1] > 0.5)
    return sel


def _compartments(local_c, normals_local, area, side, from_points: bool = False):
    """Compartment centres, AP extents and the plateau points. Of a point cloud, the
    percentiles are area-weighted (uneven sampling) and the centre's height is that of
    the plane fitted to the points within 3 mm (not the highest, noisy point)."""
    sel = _plateau(local_c, normals_local, area)
    pts = local_c[sel]
    ar = area[sel]
    wp = ar if from_points else None
    if len(pts) < 30:
        raise AnatomyError("no upward-facing plateau found at the top of the tibia")
    zlo, zhi = _percentile(pts[:, 2], [2, 98], wp)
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
        cy = surface_height(p, cx, cz, from_points=from_points)
        out[name] = np.array([cx, cy, cz])
        ext[name] = tuple(
            float(v) for v in _percentile(p[:, 0], [2, 98], w if wp is not None else None)
        )
    return out, ext, pts


CONDYLE_RADIUS_MM = 60.0


def _not_condyles(pts: FloatArray, comps: dict, label: str) -> None:
    """Refuse a 'plateau' whose two compartments are both convex in the frontal plane
    with radii under ``CONDYLE_RADIUS_MM`` (a quadratic fit within 8 mm of each
    centre): femoral condyles (frontal radii 20-29 mm on the shipped femurs seen as a
    tibia), not a tibial plateau (both compartments frontally concave on the shipped
    tibias: curvatures +0.02 to +0.10 per mm, the eminence rising at the side)."""
    convex = []
    for c in comps.values():
        q = pts[np.hypot(pts[:, 0] - c[0], pts[:, 2] - c[2]) < 8.0]
        if len(q) < 12:
            return
        dx, dz = q[:, 0] - c[0], q[:, 2] - c[2]
        a = np.column_stack(
            [np.ones_like(dx), dx, dz, 0.5 * dx * dx, dx * dz, 0.5 * dz * dz]
        )
        coef = np.linalg.lstsq(a, q[:, 1], rcond=None)[0]
        convex.append(coef[5] < -1.0 / CONDYLE_RADIUS_MM)
    if all(convex):
        raise AnatomyError(
            f"{label}: both 'compartments' at the top are convex across (frontal radii "
            f"under {CONDYLE_RADIUS_MM:g} mm), like femoral condyles, not a tibial "
            "plateau: is a femur given as the tibia?"
        )


def surface_height(
    pts: FloatArray, x: float, z: float, radius: float = 3.0, from_points: bool = False
) -> float:
    """Height of a plateau surface at ``(x, z)``: the highest of the surface samples
    within ``radius`` (a mesh's face centroids); of a point cloud, the highest point of
    the plane fitted to them over that disc (the highest noisy point would be biased
    up by about twice the noise). With no sample that near, the nearest within 1 mm
    of the closest (or the median height)."""
    d = np.hypot(pts[:, 0] - x, pts[:, 2] - z)
    near = d < radius
    if not near.any():
        near = d <= d.min() + 1.0
    q = pts[near]
    if not from_points or len(q) < 6:
        return float(q[:, 1].max())
    a = np.column_stack([np.ones(len(q)), q[:, 0] - x, q[:, 2] - z])
    c0, cx, cz = np.linalg.lstsq(a, q[:, 1], rcond=None)[0]
    return float(c0 + radius * math.hypot(cx, cz))


def tibia_frame(mesh: BoneMesh, *, side: str) -> TibiaFrame:
    """Tibial anatomical frame and compartments from the mesh (rules in the docstring).

    The side cannot be read off a proximal tibia reliably; pass the femur's.
    """
    if side not in ("right", "left"):
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")
    v = mesh.vertices_mm
    cen, area, nrm = mesh.samples()
    cloud = mesh.kind == "points"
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
    sec = mesh.section_points(ref - depth * y, y)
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
        comps, ext, pts = _compartments(local_c, nl, area, side, cloud)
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
    comps, ext, pts = _compartments(local_c, nl, area, side, cloud)
    _not_condyles(pts, comps, mesh.source or "tibia")
    retreat_minus = abs(score)
    return TibiaFrame(
        transform=tf,
        side=side,
        axis_from=how,
        compartment_centres_mm=comps,
        compartment_extent_x_mm=ext,
        plateau_points_mm=pts,
        ap_score_mm=retreat_minus,
        from_points=cloud,
    )


# ------------------------------------------------------------------ given frames
def given_frames(
    femur: BoneMesh,
    tibia: BoneMesh,
    *,
    side: str,
    plane_z_mm: dict[str, float] | None = None,
) -> tuple[FemurFrame, TibiaFrame]:
    """Frames taken as given: both meshes are already in their knee's femoral and
    tibial frames (x anterior, y proximal, z right), as in a musculoskeletal model whose
    joint frames coincide at zero angles (the OpenSim JAM knees). Nothing is detected
    but the condyles: each side of the distal femur (split at the 2-means of the distal
    10 mm in z) is profiled in the sagittal plane through its distal-most region (mean z
    of the vertices within 3 mm of its lowest point) unless ``plane_z_mm`` says; the
    tibial compartments are found as in :func:`tibia_frame`, in the given frame."""
    from condyle.anatomy.profiles import bone_profile

    if side not in ("right", "left"):
        raise ValueError(f"given frames need side = 'right' or 'left', got {side!r}")
    v = femur.vertices_mm
    distal = v[v[:, 1] < v[:, 1].min() + 10.0]
    zs = float(np.median(distal[:, 2]))
    for _ in range(50):
        lo, hi = distal[distal[:, 2] < zs, 2], distal[distal[:, 2] >= zs, 2]
        if lo.size == 0 or hi.size == 0:
            raise AnatomyError("the distal femur does not show two condyles")
        new = 0.5 * (lo.mean() + hi.mean())
        if abs(new - zs) < 1e-9:
            break
        zs = new
    neg_name, pos_name = (
        ("medial", "lateral") if side == "right" else ("lateral", "medial")
    )
    lobes, planes, prof = {}, {}, {}
    for name, sel in ((neg_name, v[:, 2] < zs), (pos_name, v[:, 2] >= zs)):
        part = v[sel]
        low = part[part[:, 1] < part[:, 1].min() + 3.0]
        lobes[name] = (float(part[:, 2].min()), float(part[:, 2].max()))
        planes[name] = float((plane_z_mm or {}).get(name, low[:, 2].mean()))
        try:
            prof[name] = bone_profile(femur, planes[name])
        except ValueError as exc:
            raise AnatomyError(f"{name} condyle: {exc}") from None
    ident = RigidTransform.identity()
    ff = FemurFrame(
        transform=ident,
        side=side,
        side_inferred=False,
        distal_margin_mm=float("nan"),
        notch_depth_mm=float("nan"),
        axis_from="given",
        plane_z_mm=planes,
        lobe_z_mm=lobes,
        circle_centres_mm={k: np.r_[p.centre_mm, p.plane_z_mm] for k, p in prof.items()},
        circle_radii_mm={k: p.radius_mm for k, p in prof.items()},
    )
    cen, area, nrm = tibia.samples()
    cloud = tibia.kind == "points"
    comps, ext, pts = _compartments(cen, nrm, area, side, cloud)
    tf = TibiaFrame(
        transform=ident,
        side=side,
        axis_from="given",
        compartment_centres_mm=comps,
        compartment_extent_x_mm=ext,
        plateau_points_mm=pts,
        ap_score_mm=float("nan"),
        from_points=cloud,
    )
    return ff, tf
