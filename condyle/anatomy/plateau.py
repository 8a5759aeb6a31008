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
"""

from __future__ import annotations

import numpy as np

from condyle._typing import FloatArray
from condyle.anatomy.frames import AnatomyError
from condyle.model.model import COMPARTMENTS, Plateau

__all__ = [
    "MIN_PLATEAU_POINTS",
    "fit_plateau",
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
    v = np.asarray(vertices_mm, float)
    f = np.asarray(faces)
    tri = v[f]
    cen = tri.mean(axis=1)
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(nrm, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        nrm = nrm / (2.0 * area[:, None])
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
    # the eminence: the z-split that minimises the two compartments' spread (2-means)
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
        pc, pa = c[sel], a[sel]
        if len(pc) < MIN_PLATEAU_POINTS:
            raise AnatomyError(
                f"{name} plateau: {len(pc)} upward-facing {what}, too few to fit"
            )
        mx, mz = np.average(pc[:, 0], weights=pa), np.average(pc[:, 2], weights=pa)
        hx = core * 0.5 * (pc[:, 0].max() - pc[:, 0].min())
        hz = core * 0.5 * (pc[:, 2].max() - pc[:, 2].min())
        keep = ((pc[:, 0] - mx) / hx) ** 2 + ((pc[:, 2] - mz) / hz) ** 2 <= 1.0
        out[name] = fit_plateau(pc[keep], pa[keep], name=f"{name} plateau")
    return {k: out[k] for k in COMPARTMENTS}


def _other(name: str) -> str:
    return "lateral" if name == "medial" else "medial"
