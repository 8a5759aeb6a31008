"""Sagittal sections of the femoral condyles and their articular profile arcs.

All functions here work in the femoral anatomical frame (x anterior, y proximal,
z right; mm). The articular profile of a condyle in the sagittal plane ``z = z0`` is
the part of the section contour that contacts the tibia from full extension to deep
flexion: the distal and posterior outline. It is sampled in polar bins about a centre
``c``, with the polar angle ``phi`` measured from the distal direction (-y, phi = 0)
towards posterior (-x, phi = 90 deg); in each 1-degree bin of ``phi in [-20, 120]`` deg
the outermost contour point is kept (the articular outline, not the notch or the
cancellous cut). The centre is iterated: the least-squares circle through the
profile points becomes the next centre, until it moves less than 0.01 mm. The final
circle is the flexion-facet circle reported beside the ellipse.

The default arc (-20..120 deg) is the one of the regression numbers that ship with
the meshes (``meshes/PROVENANCE.md``): distal contact at full extension lies near
phi = 0, contact moves posteriorly with flexion and reaches the posterior facet
(phi ~ 90-120 deg) in deep flexion (Iwaki et al. 2000, J Bone Joint Surg Br
82:1189-1195; Freeman & Pinskerova 2005, J Biomech 38:197-208).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from condyle._typing import FloatArray

__all__ = ["SagittalProfile", "bone_profile", "sagittal_profile", "section_contours"]

HOLE_WINDOW_BINS = 15
HOLE_DEPTH_MM = 2.0
MAX_GAP_DEG = 35.0


@dataclass(frozen=True, slots=True, kw_only=True)
class SagittalProfile:
    """Articular profile points of one condyle in one sagittal plane.

    Attributes
    ----------
    plane_z_mm : float
        The section plane, femoral frame.
    points_mm : (n, 2) ndarray
        Profile points (x, y), ordered by the polar angle ``phi_deg``.
    phi_deg : (n,) ndarray
        Polar angle of each point about ``centre_mm`` (0 = distal, 90 = posterior).
    centre_mm : (2,) ndarray
        Centre of the flexion-facet circle (the converged polar centre).
    radius_mm : float
        Radius of that circle (least squares through the profile points).
    contour_mm : (m, 2) ndarray
        The whole section contour the profile was taken from (for figures).
    """

    plane_z_mm: float
    points_mm: FloatArray
    phi_deg: FloatArray
    centre_mm: FloatArray
    radius_mm: float
    contour_mm: FloatArray


def section_contours(
    vertices: FloatArray, faces: np.ndarray, z: float, spacing_mm: float = 0.25
) -> list[FloatArray]:
    """Closed or open polylines of the mesh's section with the plane ``z`` (x, y).

    Each polyline is resampled so that consecutive points are at most ``spacing_mm``
    apart. Returns an empty list when the plane misses the mesh.
    """
    from condyle.anatomy.mesh import BoneMesh

    mesh = BoneMesh(vertices_mm=np.asarray(vertices, float), faces=np.asarray(faces))
    return mesh.plane_contours(z, spacing_mm)


def _circle_lsq(p: FloatArray) -> tuple[FloatArray, float]:
    """Orthogonal least-squares circle (Kasa start, Gauss-Newton refinement)."""
    a = np.c_[p, np.ones(len(p))]
    rhs = -(p**2).sum(axis=1)
    sol = np.linalg.lstsq(a, rhs, rcond=None)[0]
    c = -0.5 * sol[:2]
    r = math.sqrt(max(c @ c - sol[2], 1e-12))
    for _ in range(20):
        d = p - c
        rr = np.linalg.norm(d, axis=1)
        res = rr - r
        jac = np.c_[-d / rr[:, None], -np.ones(len(p))]
        step = np.linalg.lstsq(jac, -res, rcond=None)[0]
        c = c + step[:2]
        r = r + step[2]
        if np.abs(step).max() < 1e-10:
            break
    return c, float(r)


def _polar_profile(
    contour: FloatArray, centre: FloatArray, arc_deg, bin_deg, layer_mm=None
):
    d = contour - centre
    phi = np.degrees(np.arctan2(-d[:, 0], -d[:, 1]))  # 0 distal (-y), 90 posterior (-x)
    rad = np.linalg.norm(d, axis=1)
    lo, hi = arc_deg
    sel = (phi >= lo) & (phi < hi)
    if not sel.any():
        return np.empty((0, 2)), np.empty(0)
    idx = np.flatnonzero(sel)
    b = np.floor((phi[idx] - lo) / bin_deg).astype(int)
    # outermost point per bin
    order = np.lexsort((-rad[idx], b))
    b_sorted = b[order]
    first = np.r_[True, b_sorted[1:] != b_sorted[:-1]]
    keep = idx[order][first]
    if layer_mm is not None:
        return _layer(contour, phi, rad, idx, b, layer_mm)
    keep = keep[np.argsort(phi[keep])]
    return contour[keep], phi[keep]


def _layer(contour, phi, rad, idx, b, layer_mm):
    """A slab of points: every point of each 1-degree bin's outer layer (the outline's
    points, spread across the layer by the noise; the bin's outermost point and those
    within ``layer_mm`` of it). A bin whose outermost point lies more than 2 mm inside
    the outline of the bins about it (the median of the 15 degrees either side) sees
    through a hole in the cloud to bone behind: it is left out."""
    top = np.full(int(b.max()) + 1, -np.inf)
    np.maximum.at(top, b, rad[idx])
    filled = np.flatnonzero(np.isfinite(top))
    ok = np.zeros(len(top), bool)
    for i in filled:
        near = filled[np.abs(filled - i) <= HOLE_WINDOW_BINS]
        ok[i] = top[i] >= np.median(top[near]) - HOLE_DEPTH_MM
    keep = idx[(rad[idx] >= top[b] - layer_mm) & ok[b]]
    keep = keep[np.argsort(phi[keep], kind="stable")]
    return contour[keep], phi[keep]


def _gaps(phi: FloatArray, arc_deg) -> tuple[float, float, float]:
    """(width, start, end) of the widest stretch of the arc without profile points."""
    edges = np.r_[arc_deg[0], np.sort(phi), arc_deg[1]]
    g = np.diff(edges)
    k = int(np.argmax(g))
    return float(g[k]), float(edges[k]), float(edges[k + 1])


def sagittal_profile(
    vertices: FloatArray,
    faces: np.ndarray,
    z: float,
    *,
    arc_deg: tuple[float, float] = (-20.0, 120.0),
    bin_deg: float = 1.0,
    max_iter: int = 30,
    tol_mm: float = 0.01,
    min_points: int = 20,
) -> SagittalProfile:
    """Articular profile of the condyle cut by the sagittal plane ``z`` (femoral frame).

    Raises
    ------
    ValueError
        When the plane misses the mesh or the section has too few points on the arc
        (the plane is outside the condyle).
    """
    return _profile(
        section_contours(vertices, faces, z),
        z,
        None,
        arc_deg=arc_deg,
        bin_deg=bin_deg,
        max_iter=max_iter,
        tol_mm=tol_mm,
        min_points=min_points,
    )


def bone_profile(bone, z: float, **kw) -> SagittalProfile:
    """:func:`sagittal_profile` of a bone in the femoral frame, a mesh
    (:class:`condyle.anatomy.mesh.BoneMesh`: its section) or points
    (:class:`condyle.anatomy.points.BonePoints`: the slab about the plane, every point
    of the outer layer of each polar bin kept)."""
    return _profile(bone.plane_contours(z), z, bone.layer_mm, **kw)


def _profile(
    contours: list[FloatArray],
    z: float,
    layer_mm: float | None,
    *,
    arc_deg: tuple[float, float] = (-20.0, 120.0),
    bin_deg: float = 1.0,
    max_iter: int = 30,
    tol_mm: float = 0.01,
    min_points: int = 20,
) -> SagittalProfile:
    what = "femur mesh" if layer_mm is None else "femur's points (its slab is empty)"
    if not contours:
        raise ValueError(f"the sagittal plane z = {z:.2f} mm does not cut the {what}")
    contour = np.concatenate(contours)
    if contour.shape[0] < min_points:
        raise ValueError(
            f"the section at z = {z:.2f} mm has only {contour.shape[0]} "
            "points: the plane grazes the condyle"
            + ("" if layer_mm is None else ", or the cloud is too sparse for a slab")
        )
    # start: centre of the distal part of the section
    y_min = contour[:, 1].min()
    distal = contour[contour[:, 1] < y_min + 25.0]
    centre = np.array([distal[:, 0].mean(), y_min + 20.0])
    pts = np.empty((0, 2))
    phi = np.empty(0)
    radius = float("nan")
    need = min_points
    for _ in range(max_iter):
        pts, phi = _polar_profile(contour, centre, arc_deg, bin_deg, layer_mm)
        if pts.shape[0] < need:
            raise ValueError(
                f"the section at z = {z:.2f} mm gives only {pts.shape[0]} profile points "
                f"on the arc {arc_deg} deg: the plane is outside the condyle"
            )
        new_centre, radius = _circle_lsq(pts)
        moved = float(np.linalg.norm(new_centre - centre))
        centre = new_centre
        if moved < tol_mm:
            break
    pts, phi = _polar_profile(contour, centre, arc_deg, bin_deg, layer_mm)
    if layer_mm is not None:
        width, lo, hi = _gaps(phi, arc_deg)
        if width > MAX_GAP_DEG:
            raise ValueError(
                f"the profile at z = {z:.2f} mm has no points from {lo:.0f} to "
                f"{hi:.0f} deg of the arc ({width:.0f} deg; at most {MAX_GAP_DEG:g}): "
                "a hole in the cloud, or too partial a cloud to fit"
            )
    return SagittalProfile(
        plane_z_mm=float(z),
        points_mm=pts,
        phi_deg=phi,
        centre_mm=centre,
        radius_mm=radius,
        contour_mm=contour,
    )
