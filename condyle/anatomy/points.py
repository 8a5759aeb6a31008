"""Bone surfaces given as point clouds: cleaning, normals, slabs and the cut end.

A bone comes either as a triangle mesh (:class:`condyle.anatomy.mesh.BoneMesh`) or as
points (:class:`BonePoints`: digitiser and laser-scan exports, points sampled from a
segmentation, surface points of MRI or CT pipelines). Both offer the few operations
the anatomy pipeline needs (face or point samples with areas and normals, plane
sections, section centroids, the cut end), so frames, profiles, plateaus and the
registration run on either. On points:

Cleaning
    Every point's 16 nearest neighbours are found (a k-d tree). A point is an outlier
    when it is isolated (its 16th-neighbour distance more than 3 times the median of
    its neighbours' own) or off the local surface (farther than 5 robust SDs, and
    1 mm, from the plane of its neighbours). Two passes; the count removed is kept.
    A cloud with more than 15% outliers, or whose points scatter more than 0.8 mm
    (robust SD) about their local planes, is refused.
Normals
    Given normals are used (made unit, and oriented consistently as below). Otherwise
    each is the least-variance direction of the point's 16 neighbours (local PCA: the
    tangent plane of Hoppe et al. 1992, SIGGRAPH '92, 71-78), oriented consistently by
    propagation along the minimum spanning tree of the 8-neighbour graph weighted by
    ``1 - |n_i . n_j|`` (ibid.), starting from the point farthest from the centroid,
    whose normal points away from it. A reconstruction library (Open3D's Poisson
    surface) was not taken: it would fill holes with invented surface, and adds a
    large binary dependency; every step here needs only local planes.
Areas
    Each point stands for the area ``pi d_8^2 / 8`` (``d_8``: its 8th-neighbour
    distance), so that uneven sampling does not weight a dense region more.
Sections
    A plane section is the slab of points within ``slab_mm / 2`` of the plane, each
    moved onto the plane within its tangent plane (along the steepest direction
    towards the plane: a point on a surface sloping across the plane moves along the
    slope, not straight down, which would spread the outline by the slope times the
    offset); a point whose tangent plane is within 30 degrees of the section plane is
    dropped. The slab width is chosen from the cloud's density ``rho``
    (points per mm^2 of surface: the area-weighted median of the points' own, so that
    the sparse parts of an unevenly sampled cloud count) so that a slab holds about
    1.2 points per mm of outline (60 on a 50 mm condyle arc): ``w = 1.2 / rho``, at
    least 0.5 and at most 4 mm. Within the tangent plane the move is exact to first
    order; the curvature across the plane (frontal radius R) leaves the point outside
    the surface by ``dz^2 / 2R`` (the tangent plane's gap): on average 0.03 mm for a
    4 mm slab on a 20 mm condyle (a plain projection would leave it inside by as
    much, and spread the outline by the slope times ``dz``). A cloud whose 4 mm slab would hold fewer than 0.5
    points per mm of outline (``rho < 0.125``) is refused as too sparse.
Cut end
    The cut end of a segment (open or capped) is found among groups of the cloud's
    convex-hull facets that are coplanar (normals within 10 degrees, offsets within
    ``max(1.5, 4 x scatter)`` mm of the group's largest facet; at least 300 mm^2, as
    for meshes): an open cut is spanned by hull facets across its rim, a capped one
    covered by them. The largest group whose points within that tolerance go round its
    centre (no angular gap over 60 degrees: a bridge across the notch fails) and whose
    surface just beyond it turns away by at least 65 degrees (median normal angle: the
    shaft wall at a cut, 25-55 degrees past a flattish face of the bone, measured on
    the shipped bones at 0.5 mm noise) is the cut; its plane is refitted to those
    points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from condyle._typing import FloatArray
from condyle.anatomy.mesh import UNIT_SCALE, check_extent, resolve_units
from condyle.anatomy.point_geometry import (
    K_NEIGHBOURS,
    _local_planes,
    _neighbours,
    _onto_plane,
    _orient,
    _outliers,
    _surrounds,
)

__all__ = ["BonePoints", "PointCloudError", "points_from_arrays"]

MIN_POINTS = 300
SLAB_MIN_MM, SLAB_MAX_MM = 0.5, 4.0
DENSITY_QUANTILE = 0.2
OUTLINE_POINTS_PER_MM = 1.2  # in a slab, for a profile: ~60 points on a 50 mm arc
MIN_OUTLINE_DENSITY = 0.5  # points per mm of outline in the widest slab
MIN_THICKNESS_MM = 3.0  # a bone's smallest principal extent
MAX_OUTLIER_SHARE = 0.15
MAX_SCATTER_MM = 0.8
CUT_MIN_AREA_MM2 = 300.0
RIM_MIN_DEG = 65.0
POINT_FORMATS = (".ply", ".xyz", ".txt", ".pts", ".csv")


class PointCloudError(ValueError):
    """Points that cannot be a bone surface (the message says why)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class BonePoints:
    """A bone surface as points, in millimetres (cleaned; see the module docstring).

    Attributes
    ----------
    points_mm : (n, 3) ndarray
        The points kept (outliers removed).
    normals : (n, 3) ndarray
        Unit outward normals (given, or estimated: ``normals_from``).
    weights_mm2 : (n,) ndarray
        The surface area each point stands for.
    spacing_mm : float
        Median nearest-neighbour distance.
    density_per_mm2 : float
        Points per mm^2 of the sparser parts of the surface (module docstring).
    scatter_mm : float
        Robust SD of the points about their neighbours' planes (noise, plus the
        curvature over a neighbourhood).
    slab_mm : float
        Width of the slabs that stand for plane sections.
    n_input, n_outliers : int
        Points read, and points removed as outliers.
    """

    points_mm: FloatArray
    normals: FloatArray
    weights_mm2: FloatArray
    spacing_mm: float
    density_per_mm2: float
    scatter_mm: float
    slab_mm: float
    n_input: int
    n_outliers: int
    normals_from: str
    source: str = ""
    units: str = "mm"
    scale_to_mm: float = 1.0
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    kind = "points"

    # ---- the operations the anatomy pipeline uses (BoneMesh has the same) --------
    @property
    def vertices_mm(self) -> FloatArray:
        """The points (the name the pipeline uses for meshes' vertices)."""
        return self.points_mm

    @property
    def faces(self) -> None:
        """Points have no faces."""
        return None

    @property
    def layer_mm(self) -> float:
        """Thickness of the outer layer kept in a profile bin (about the scatter)."""
        return max(0.5, 3.0 * self.scatter_mm)

    def samples(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(points, areas, unit normals): the surface samples."""
        return self.points_mm, self.weights_mm2, self.normals

    def vertex_weights(self) -> FloatArray:
        """Weights of the points in percentiles and means (their areas)."""
        return self.weights_mm2

    def transformed(self, rotation: FloatArray, translation: FloatArray) -> BonePoints:
        """A copy with points ``R p + t`` and normals ``R n``."""
        r = np.asarray(rotation, float)
        return BonePoints(
            points_mm=self.points_mm @ r.T + np.asarray(translation, float),
            normals=self.normals @ r.T,
            weights_mm2=self.weights_mm2,
            spacing_mm=self.spacing_mm,
            density_per_mm2=self.density_per_mm2,
            scatter_mm=self.scatter_mm,
            slab_mm=self.slab_mm,
            n_input=self.n_input,
            n_outliers=self.n_outliers,
            normals_from=self.normals_from,
            source=self.source,
            units=self.units,
            scale_to_mm=self.scale_to_mm,
        )

    def slab(self, origin: FloatArray, normal: FloatArray, width_mm: float | None = None):
        """Mask of the points within half a slab width of the plane."""
        n = np.asarray(normal, float) / np.linalg.norm(normal)
        d = (self.points_mm - np.asarray(origin, float)) @ n
        return np.abs(d) <= 0.5 * (width_mm or self.slab_mm), d

    def section_points(self, origin: FloatArray, normal: FloatArray) -> FloatArray:
        """The slab of the plane, each point moved onto the plane within its tangent
        plane (module docstring), 3-D."""
        n = np.asarray(normal, float) / np.linalg.norm(normal)
        sel, d = self.slab(origin, n)
        return _onto_plane(self.points_mm[sel], self.normals[sel], d[sel], n)

    def section_centroids(
        self, origin: FloatArray, axis: FloatArray, heights: FloatArray
    ) -> list[FloatArray | None]:
        """Area-weighted centroids of the slabs at ``origin + h axis`` (3-D)."""
        a = np.asarray(axis, float) / np.linalg.norm(axis)
        d = (self.points_mm - np.asarray(origin, float)) @ a
        out: list[FloatArray | None] = []
        for h in np.asarray(heights, float):
            sel = np.abs(d - h) <= 0.5 * self.slab_mm
            if sel.sum() < 10:
                out.append(None)
                continue
            w = self.weights_mm2[sel]
            p = self.points_mm[sel] - np.outer(d[sel] - h, a)
            out.append((p * w[:, None]).sum(0) / w.sum())
        return out

    def plane_contours(self, z: float, spacing_mm: float = 0.25) -> list[FloatArray]:
        """The slab about the plane ``z`` (this bone's coordinates), moved onto it
        (:meth:`section_points`), as (x, y): one unordered 'contour' (``spacing_mm``
        is the meshes' resampling; unused)."""
        del spacing_mm
        pts = self.section_points(np.array([0.0, 0.0, z]), np.array([0.0, 0.0, 1.0]))
        return [pts[:, :2]] if len(pts) else []

    def cut_end(self):
        """(centroid, outward normal, how) of the cut end, or None (module docstring)."""
        if "cut" not in self._cache:
            self._cache["cut"] = _cut_end(self)
        return self._cache["cut"]

    def summary(self) -> dict:
        """What was read and estimated, for the extraction record."""
        return {
            "points_read": self.n_input,
            "outliers_removed": self.n_outliers,
            "spacing_mm": round(self.spacing_mm, 4),
            "density_per_mm2": round(self.density_per_mm2, 4),
            "scatter_mm": round(self.scatter_mm, 4),
            "slab_mm": round(self.slab_mm, 4),
            "normals": self.normals_from,
        }


def points_from_arrays(
    points,
    normals=None,
    *,
    units: str = "auto",
    source: str = "",
) -> BonePoints:
    """Validate, clean and describe a bone's surface points (see the module docstring).

    Parameters
    ----------
    points : (n, 3) array_like
        Surface points, in ``units`` (``"auto"``: detected from the bone's width, as
        for meshes).
    normals : (n, 3) array_like, optional
        Normals at the points, any length and sign (made unit and oriented outward).

    Raises
    ------
    PointCloudError
        NaN or inf coordinates, too few points, points in one plane, or a cloud too
        sparse for a section (the message gives the numbers).
    """
    label = source or "point cloud"
    p, nrm = _checked_arrays(points, normals, label)
    units = resolve_units(p, units, label)
    scale = UNIT_SCALE[units]
    p = p * scale
    ext = np.sort(np.ptp((p - p.mean(0)) @ np.linalg.svd(p - p.mean(0), False)[2].T, 0))
    if ext[0] < MIN_THICKNESS_MM:
        raise PointCloudError(
            f"{label}: all points lie in one plane (thickness {ext[0]:.3g} mm "
            f"across {ext[2]:.3g} mm): not a bone surface"
        )
    n_input = len(p)
    p, nrm, n_out = _without_outliers(p, nrm, label)
    k = min(K_NEIGHBOURS, len(p) - 1)
    _, d, idx = _neighbours(p, k)
    spacing = float(np.median(d[:, 0]))
    c, est, _ = _local_planes(p, idx, with_self=True)
    scatter = 1.4826 * float(np.median(np.abs(((p - c) * est).sum(axis=1))))
    if nrm is None:
        normals_from = f"local PCA ({k + 1} points), oriented along a spanning tree"
        nrm = est
    else:
        ln = np.linalg.norm(nrm, axis=1)
        if (ln == 0).any():
            raise PointCloudError(f"{label}: {int((ln == 0).sum())} normals are zero")
        nrm = nrm / ln[:, None]
        normals_from = "given (oriented along a spanning tree)"
    nrm = _orient(p, nrm, idx)
    k8 = min(8, k)
    weights = math.pi * d[:, k8 - 1] ** 2 / k8
    density = _sparse_density(weights)
    _check_sampling(label, density, spacing, scatter)
    return BonePoints(
        points_mm=p,
        normals=nrm,
        weights_mm2=weights,
        spacing_mm=spacing,
        density_per_mm2=density,
        scatter_mm=scatter,
        slab_mm=float(np.clip(OUTLINE_POINTS_PER_MM / density, SLAB_MIN_MM, SLAB_MAX_MM)),
        n_input=n_input,
        n_outliers=n_out,
        normals_from=normals_from,
        source=source,
        units=units,
        scale_to_mm=scale,
    )


def _checked_arrays(points, normals, label: str):
    """The points (finite, (n, 3), distinct, enough of them) and their normals."""
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise PointCloudError(f"{label}: points must be (n, 3), got {p.shape}")
    bad = ~np.isfinite(p).all(axis=1)
    if bad.any():
        raise PointCloudError(
            f"{label}: {int(bad.sum())} of {len(p)} points have NaN or inf coordinates "
            f"(the first is row {int(np.flatnonzero(bad)[0])})"
        )
    check_extent(p, label)
    nrm = None
    if normals is not None:
        nrm = np.asarray(normals, dtype=float)
        if nrm.shape != p.shape or not np.isfinite(nrm).all():
            raise PointCloudError(
                f"{label}: normals must be finite and (n, 3) like the points, got "
                f"{nrm.shape}"
            )
    p, keep_first = np.unique(p, axis=0, return_index=True)
    if nrm is not None:
        nrm = nrm[keep_first]
    if len(p) < MIN_POINTS:
        raise PointCloudError(
            f"{label}: {len(p)} distinct points; a bone surface needs at least "
            f"{MIN_POINTS}"
        )
    return p, nrm


def _without_outliers(p, nrm, label: str):
    """The points and normals without their outliers (two passes), and how many."""
    n_input = len(p)
    out = np.zeros(len(p), bool)
    for _ in range(2):
        keep = np.flatnonzero(~out)
        o = _outliers(p[keep])
        if not o.any():
            break
        out[keep[o]] = True
    p = p[~out]
    if nrm is not None:
        nrm = nrm[~out]
    if len(p) < MIN_POINTS:
        raise PointCloudError(
            f"{label}: {len(p)} points left after removing {int(out.sum())} outliers; "
            f"at least {MIN_POINTS} needed"
        )
    if out.sum() > MAX_OUTLIER_SHARE * n_input:
        raise PointCloudError(
            f"{label}: {int(out.sum())} of {n_input} points ({out.mean():.0%}) are "
            f"outliers (isolated, or off the local surface): more than "
            f"{MAX_OUTLIER_SHARE:.0%}, too many to trust the rest"
        )
    return p, nrm, int(out.sum())


def _sparse_density(weights) -> float:
    """The density of the sparser parts of the surface (the area-weighted 20th
    percentile of the points' own densities): a slab wide enough for them."""
    rho = 1.0 / weights
    order = np.argsort(rho)
    cw = np.cumsum(weights[order])
    return float(rho[order][np.searchsorted(cw, DENSITY_QUANTILE * cw[-1])])


def _check_sampling(label: str, density: float, spacing: float, scatter: float) -> None:
    """Refuse a cloud too sparse or too noisy for a section, with the numbers."""
    per_mm = SLAB_MAX_MM * density
    sparse, noisy = per_mm < MIN_OUTLINE_DENSITY, scatter > MAX_SCATTER_MM
    if not (sparse or noisy):
        return
    why = []
    if sparse:
        why.append(
            f"{density:.3g} points per mm^2 (median spacing {spacing:.2f} mm), so "
            f"even a {SLAB_MAX_MM:g} mm slab holds only {per_mm:.2f} points per mm "
            f"of outline, at least {MIN_OUTLINE_DENSITY:g} needed"
        )
    if noisy:
        why.append(
            f"the points scatter {scatter:.2f} mm (robust SD) about their local "
            f"planes, at most {MAX_SCATTER_MM:g} mm (noise, or for a sparse cloud "
            "the curvature across its neighbourhoods; with 0.5 mm of noise the "
            "profiles are already off by 0.5-0.8 mm, benchmarks/point_clouds.py)"
        )
    kind = (
        "too sparse"
        if sparse and not noisy
        else "too noisy"
        if noisy and not sparse
        else "too sparse or too noisy"
    )
    raise PointCloudError(f"{label}: {kind} for a section: " + "; ".join(why))


# ------------------------------------------------------------------ the cut end
def _cut_end(bone: BonePoints):
    from scipy.spatial import ConvexHull, QhullError

    p = bone.points_mm
    try:
        hull = ConvexHull(p)
    except QhullError:
        return None
    eq = hull.equations  # outward unit normal, offset
    tri = p[hull.simplices]
    area = 0.5 * np.linalg.norm(
        np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1
    )
    cen = tri.mean(axis=1)
    tol = max(1.5, 4.0 * bone.scatter_mm)
    free = np.ones(len(area), bool)
    cos_tol = math.cos(math.radians(10.0))
    groups = []
    for k in np.argsort(-area):
        if not free[k]:
            continue
        n = eq[k, :3]
        grp = free & (eq[:, :3] @ n >= cos_tol) & (np.abs((cen - cen[k]) @ n) <= tol)
        free &= ~grp
        if area[grp].sum() >= CUT_MIN_AREA_MM2:
            groups.append((float(area[grp].sum()), n, grp))
    for _, n, grp in sorted(groups, key=lambda g: -g[0]):
        corners = p[np.unique(hull.simplices[grp])]
        c0 = corners.mean(axis=0)
        reach = float(np.linalg.norm(corners - c0, axis=1).max())
        near = (np.abs((p - c0) @ n) <= tol) & (np.linalg.norm(p - c0, axis=1) <= reach)
        if near.sum() < 10 or not _surrounds(p[near] - c0, n):
            continue  # a bridge across a concavity (the notch), not an end
        if _rim_angle_deg(bone, c0, n, reach, near) < RIM_MIN_DEG:
            continue  # a flattish face of the bone, which the surface rounds off
        return _cut_plane(bone, near, n)
    return None


def _cut_plane(bone: BonePoints, near, n):
    """The cut's plane from the points at it: on a cap, those facing along ``n`` (within
    25 degrees; the wall's band within the tolerance left out), as a mesh's planar
    facet; at an open cut, its rim (the points within three scatters of the highest
    along ``n``), as a mesh's boundary loop."""
    p = bone.points_mm[near]
    facing = np.abs(bone.normals[near] @ n) >= math.cos(math.radians(25.0))
    if facing.mean() >= 0.5:
        q, how = p[facing], "cut plane: cap (convex hull)"
    else:
        rim = _boundary(bone, np.flatnonzero(near))
        q, how = p[rim], "cut plane: open rim (convex hull)"
    if len(q) < 10:
        q = p
    c = q.mean(axis=0)
    _, _, vt = np.linalg.svd(q - c, full_matrices=False)
    return c, (vt[2] if vt[2] @ n > 0 else -vt[2]), how


def _boundary(bone: BonePoints, which: np.ndarray, max_gap_deg: float = 120.0):
    """Mask (over ``which``) of boundary points: the directions to their 16 nearest
    neighbours, in their tangent plane, leave a gap wider than ``max_gap_deg``."""
    from scipy.spatial import cKDTree

    if "tree" not in bone._cache:
        bone._cache["tree"] = cKDTree(bone.points_mm)
    k = min(K_NEIGHBOURS, len(bone.points_mm) - 1)
    _, idx = bone._cache["tree"].query(bone.points_mm[which], k + 1)
    d = bone.points_mm[idx[:, 1:]] - bone.points_mm[which][:, None, :]
    nrm = bone.normals[which]
    e1 = np.cross(nrm, np.where(np.abs(nrm[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(nrm, e1)
    ang = np.sort(np.arctan2((d * e2[:, None]).sum(2), (d * e1[:, None]).sum(2)), axis=1)
    gaps = np.diff(np.concatenate([ang, ang[:, :1] + 2.0 * math.pi], axis=1), axis=1)
    return np.degrees(gaps.max(axis=1)) > max_gap_deg


def _rim_angle_deg(bone: BonePoints, c0, n, reach: float, near) -> float:
    """Median angle between ``n`` and the normals of the surface just beyond the
    footprint of a candidate cut (a ring up to 6 mm outside it, up to 10 mm behind the
    plane): about 90 degrees at a cut (the shaft wall), 25-55 on a face of the bone."""
    d = bone.points_mm - c0
    h = d @ n
    rad = np.linalg.norm(d - np.outer(h, n), axis=1)
    ring = (h < 0.0) & (h > -10.0) & (rad > 0.8 * reach) & (rad < reach + 6.0) & ~near
    if ring.sum() < 10:
        return 0.0
    cosang = np.clip(np.abs(bone.normals[ring] @ n), 0.0, 1.0)
    return float(np.degrees(np.arccos(np.median(cosang))))
