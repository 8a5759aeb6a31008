"""Tibial plateau surfaces: one quadratic height field per compartment.

The ligament knee (``contact = "ligament"``) needs each compartment's articular surface
in the tibial frame as a function the solver evaluates in a few flops. A second-order
height field ``y = h(x, z)`` (:class:`condyle.model.Plateau`) is the lowest order that
can be concave or convex in each direction and twisted, which is what the plateaus do:
the medial compartment is concave (a shallow cup), the lateral flat to convex in the
sagittal plane. It is fitted by least squares to the upward-facing faces of the tibial
cartilage (or subchondral bone) surface, leaving out the tibial eminence and the rim:
only face centres within ``core`` (default 0.7) of the compartment's half extents of its
centre are used, area-weighted. The fit's RMS residual is recorded on the plateau.

The whole compartment rides along, for the ligament knee's patch contact, as a bicubic
B-spline height field (:func:`plateau_surfaces`, :func:`fit_surface`): the faces up to
72 deg from horizontal (the eminence's and rims' slopes and the posterior drop-off
kept), 2 mm cells reaching three cells past the cartilage, area-weighted least squares
with a small penalty on the coefficients' second differences (it fills cells without
data and continues the surface over the margin). The Lenhart cartilage fits within
0.012 (medial) and 0.015 mm (lateral) RMS; the quadratic on its core, 0.32 and 0.24.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from condyle._typing import FloatArray
from condyle.anatomy.frames import AnatomyError
from condyle.geometry.bspline import bicubic_grid, surface_values
from condyle.model.model import COMPARTMENTS, Plateau

__all__ = [
    "MIN_PLATEAU_POINTS",
    "face_samples",
    "fit_plateau",
    "plateau_surfaces",
    "plateaus_from_mesh",
    "plateaus_from_samples",
]

MIN_PLATEAU_POINTS = 12


def fit_plateau(
    points_mm: FloatArray, weights: FloatArray | None = None, *, name: str = "plateau"
) -> Plateau:
    """Least-squares quadratic height field through ``(n, 3)`` tibial-frame points.

    Raises ``ValueError`` naming the plateau when there are fewer than
    :data:`MIN_PLATEAU_POINTS` finite points or they do not span an area (collinear).
    """
    p = np.asarray(points_mm, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{name}: plateau points must be an (n, 3) array")
    ok = np.all(np.isfinite(p), axis=1)
    p = p[ok]
    w = np.ones(len(p)) if weights is None else np.asarray(weights, float)[ok]
    if len(p) < MIN_PLATEAU_POINTS:
        raise ValueError(
            f"{name}: {len(p)} plateau points, a quadratic surface needs at least "
            f"{MIN_PLATEAU_POINTS}"
        )
    x0, z0 = np.average(p[:, 0], weights=w), np.average(p[:, 2], weights=w)
    dx, dz = p[:, 0] - x0, p[:, 2] - z0
    a = np.column_stack([np.ones_like(dx), dx, dz, 0.5 * dx * dx, dx * dz, 0.5 * dz * dz])
    sw = np.sqrt(w)
    if np.linalg.matrix_rank(a * sw[:, None], tol=1e-8 * max(1.0, np.abs(a).max())) < 6:
        raise ValueError(
            f"{name}: the plateau points do not span an area (collinear or too few "
            "distinct positions)"
        )
    coef, *_ = np.linalg.lstsq(a * sw[:, None], p[:, 1] * sw, rcond=None)
    res = p[:, 1] - a @ coef
    rms = float(np.sqrt(np.average(res * res, weights=w)))
    return Plateau(
        x0_mm=float(x0),
        z0_mm=float(z0),
        y0_mm=float(coef[0]),
        slope_sagittal=float(coef[1]),
        slope_frontal=float(coef[2]),
        curvature_sagittal_per_mm=float(coef[3]),
        curvature_twist_per_mm=float(coef[4]),
        curvature_frontal_per_mm=float(coef[5]),
        half_length_mm=float(max(np.abs(dx).max(), 1e-3)),
        half_width_mm=float(max(np.abs(dz).max(), 1e-3)),
        rms_mm=rms,
    )


def face_samples(vertices_mm: FloatArray, faces: np.ndarray):
    """A triangle mesh's face centroids, areas and unit normals (degenerate faces:
    NaN normals)."""
    tri = np.asarray(vertices_mm, float)[np.asarray(faces)]
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(nrm, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        nrm = nrm / (2.0 * area[:, None])
    return tri.mean(axis=1), area, nrm


def plateaus_from_mesh(
    vertices_mm: FloatArray,
    faces: np.ndarray,
    *,
    side: str,
    core: float = 0.7,
    min_normal_y: float = 0.8,
) -> dict[str, Plateau]:
    """Medial and lateral plateau fits from a tibial surface mesh in the tibial frame.

    Faces whose normal has a proximal component above ``min_normal_y`` are the
    articular candidates; they are split into two compartments at the widest gap in
    their mediolateral positions near the middle (the eminence), and each compartment
    keeps the faces within ``core`` of its half extents of its area-weighted centre.
    """
    cen, area, nrm = face_samples(vertices_mm, faces)
    return plateaus_from_samples(
        cen, area, nrm, side=side, core=core, min_normal_y=min_normal_y
    )


def plateaus_from_samples(
    centres_mm: FloatArray,
    areas_mm2: FloatArray,
    normals: FloatArray,
    *,
    side: str,
    core: float = 0.7,
    min_normal_y: float = 0.8,
    what: str = "faces",
) -> dict[str, Plateau]:
    """:func:`plateaus_from_mesh` on surface samples in the tibial frame: face
    centroids, areas and normals, or a point cloud's points, areas and normals."""
    cen, area, nrm = (np.asarray(a, float) for a in (centres_mm, areas_mm2, normals))
    up = (nrm[:, 1] > min_normal_y) & (area > 0)
    if up.sum() < 2 * MIN_PLATEAU_POINTS:
        raise AnatomyError(
            f"the tibial surface has {int(up.sum())} upward-facing {what}: no plateau "
            "region (is the mesh a proximal tibia in the tibial frame?)"
        )
    c, a = cen[up], area[up]
    out = {}
    for name, (pc, pa) in _compartments(c, a, side, what).items():
        mx, mz = np.average(pc[:, 0], weights=pa), np.average(pc[:, 2], weights=pa)
        hx = core * 0.5 * (pc[:, 0].max() - pc[:, 0].min())
        hz = core * 0.5 * (pc[:, 2].max() - pc[:, 2].min())
        keep = ((pc[:, 0] - mx) / hx) ** 2 + ((pc[:, 2] - mz) / hz) ** 2 <= 1.0
        out[name] = fit_plateau(pc[keep], pa[keep], name=f"{name} plateau")
    return {k: out[k] for k in COMPARTMENTS}


def _compartments(c, a, side: str, what: str) -> dict:
    """The samples ``c`` (areas ``a``) of each compartment: split in z at the eminence,
    the z that minimises the two compartments' spread (2-means)."""
    zsplit = float(np.average(c[:, 2], weights=a))
    for _ in range(50):
        lo, hi = c[:, 2] < zsplit, c[:, 2] >= zsplit
        if lo.sum() == 0 or hi.sum() == 0:
            break
        new = 0.5 * (
            np.average(c[lo, 2], weights=a[lo]) + np.average(c[hi, 2], weights=a[hi])
        )
        if abs(new - zsplit) < 1e-6:
            break
        zsplit = new
    neg = "medial" if side == "right" else "lateral"
    out = {}
    for name, sel in ((neg, c[:, 2] < zsplit), (_other(neg), c[:, 2] >= zsplit)):
        if sel.sum() < MIN_PLATEAU_POINTS:
            raise AnatomyError(
                f"{name} plateau: {int(sel.sum())} upward-facing {what}, too few to fit"
            )
        out[name] = (c[sel], a[sel])
    return out


# the spline surface: faces up to 72 deg from horizontal (the eminence's and the rims'
# slopes), a penalty on the coefficients' second differences that fills the cells
# without data smoothly, relative to the data's weight (and continues the surface
# over the grid's margin, where a loaded condyle may press past the cartilage)
SURFACE_MIN_NORMAL_Y = 0.3
SURFACE_SMOOTHING = 0.02
SURFACE_STEP_MM = 2.0


def plateau_surfaces(
    vertices_mm: FloatArray,
    faces: np.ndarray,
    plateaus: dict[str, Plateau],
    *,
    side: str,
    step_mm: float = SURFACE_STEP_MM,
    min_normal_y: float = SURFACE_MIN_NORMAL_Y,
    smoothing: float = SURFACE_SMOOTHING,
) -> dict[str, Plateau]:
    """``plateaus`` with each compartment's whole surface added as a bicubic B-spline
    height field (:class:`condyle.model.Plateau`'s ``surface_*`` fields), fitted by
    area-weighted least squares to the mesh's faces that face up by more than
    ``min_normal_y`` (so the eminence, the rims and the posterior drop-off are kept),
    on a grid of ``step_mm`` cells with three cells of margin, with a small penalty
    (``smoothing``) on the coefficients' second differences where data are thin. The
    fit's RMS residual is ``surface_rms_mm``."""
    cen, area, nrm = face_samples(vertices_mm, faces)
    up = (nrm[:, 1] > min_normal_y) & (area > 0)
    out = {}
    for name, (pc, pa) in _compartments(cen[up], area[up], side, "faces").items():
        coef, origin, rms = fit_surface(pc, pa, step_mm, smoothing)
        out[name] = replace(
            plateaus[name],
            surface_step_mm=float(step_mm),
            surface_origin_mm=origin,
            surface_coefficients_mm=coef,
            surface_rms_mm=rms,
        )
    return {k: out[k] for k in COMPARTMENTS}


def fit_surface(
    points_mm,
    weights,
    step_mm: float,
    smoothing: float = SURFACE_SMOOTHING,
    margin_cells: int = 3,
):
    """Least-squares bicubic B-spline height field ``y(x, z)`` through ``(n, 3)``
    points, on a grid reaching ``margin_cells`` beyond them (the penalty continues
    the surface there, nearly linearly): (coefficients (nx + 3, nz + 3), grid origin
    (x0, z0), weighted RMS)."""
    p = np.asarray(points_mm, float)
    w = np.asarray(weights, float)
    pad = margin_cells * step_mm
    x0, z0 = p[:, 0].min() - pad, p[:, 2].min() - pad
    nx = int(np.ceil((p[:, 0].max() + pad - x0) / step_mm))
    nz = int(np.ceil((p[:, 2].max() + pad - z0) / step_mm))
    ncx, ncz = nx + 3, nz + 3
    m, q, (bx, _, _), (bz, _, _) = bicubic_grid(x0, z0, step_mm, nx, nz, p[:, 0], p[:, 2])
    a = np.zeros((len(p), ncx * ncz))
    rows = np.arange(len(p))
    for i in range(4):
        for j in range(4):
            a[rows, (m + i) * ncz + q + j] += bx[i] * bz[j]
    sw = np.sqrt(w / w.mean())
    # second differences of the coefficient grid in x, in z, and the cross difference
    pen = []
    idx = np.arange(ncx * ncz).reshape(ncx, ncz)
    for di, dj in ((1, 0), (0, 1)):
        lo = idx[: ncx - 2 * di, : ncz - 2 * dj].ravel()
        mid = idx[di : ncx - di, dj : ncz - dj].ravel()
        hi = idx[2 * di :, 2 * dj :].ravel()
        d = np.zeros((len(lo), ncx * ncz))
        r = np.arange(len(lo))
        d[r, lo], d[r, mid], d[r, hi] = 1.0, -2.0, 1.0
        pen.append(d)
    c00, c11 = idx[:-1, :-1].ravel(), idx[1:, 1:].ravel()
    c01, c10 = idx[:-1, 1:].ravel(), idx[1:, :-1].ravel()
    d = np.zeros((len(c00), ncx * ncz))
    r = np.arange(len(c00))
    d[r, c00], d[r, c11], d[r, c01], d[r, c10] = 1.0, 1.0, -1.0, -1.0
    pen.append(np.sqrt(2.0) * d)
    lhs = np.vstack([a * sw[:, None], smoothing * np.vstack(pen)])
    rhs = np.concatenate([p[:, 1] * sw, np.zeros(sum(len(d) for d in pen))])
    coef = np.linalg.lstsq(lhs, rhs, rcond=None)[0].reshape(ncx, ncz)
    res = surface_values(coef, x0, z0, step_mm, p[:, 0], p[:, 2])[:, 0] - p[:, 1]
    rms = float(np.sqrt(np.average(res * res, weights=w)))
    return coef, (float(x0), float(z0)), rms


def _other(name: str) -> str:
    return "lateral" if name == "medial" else "medial"
