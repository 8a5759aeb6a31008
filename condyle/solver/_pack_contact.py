"""The ligament knee's contacts, packed: the point contact's stiffness from the two
surfaces' curvatures (:func:`contact_stiffness`), and the patch contact's block
(:func:`patch_block`): the condyles' surface samples (:func:`patch_samples`) and the
plateaus' spline surfaces (:func:`spline_block`). The kernels that read them:
:mod:`condyle.solver._sliding_contact`."""

from __future__ import annotations

import math

import numpy as np

from condyle._typing import FloatArray
from condyle.model.model import COMPARTMENTS, KneeModel

__all__ = [
    "contact_stiffness",
    "faces_tibia",
    "patch_block",
    "patch_samples",
    "spline_block",
]

MIN_RELATIVE_CURVATURE_PER_MM = 1.0 / 1000.0


def _distal_curvatures(c) -> tuple[float, float]:
    """Sagittal and frontal curvature (1/mm) of the condyle ellipsoid at the distal-most
    point of its mid-sagittal ellipse."""
    th = math.radians(c.theta_deg)
    # lowest point of x = a cos t u + b sin t v, u = (cos th, sin th), v = (-sin, cos)
    t = math.atan2(-c.b_mm * math.cos(th), -c.a_mm * math.sin(th))
    st, ct = math.sin(t), math.cos(t)
    k_sag = c.a_mm * c.b_mm / (c.a_mm**2 * st * st + c.b_mm**2 * ct * ct) ** 1.5
    u, v = ct * c.a_mm, st * c.b_mm
    g = math.hypot(u / c.a_mm**2, v / c.b_mm**2)
    k_front = 1.0 / (c.c_mm**2 * g)
    return k_sag, k_front


def contact_stiffness(model: KneeModel) -> dict[str, float]:
    """``Kc = pi K sqrt(R1 R2)`` (N/mm^2) per compartment: the elastic foundation of
    :class:`condyle.model.Cartilage` between the condyle at its distal-most point and the
    plateau at its centre, with relative curvatures ``1/R = k_condyle - k_plateau``
    (a concave plateau conforms), at least ``1/1000 mm``."""
    kf = model.cartilage.foundation_modulus_n_per_mm3
    out = {}
    for k in COMPARTMENTS:
        c = getattr(model, k)
        p = model.plateaus[k]
        ks, kfr = _distal_curvatures(c)
        k1 = max(ks - p.curvature_sagittal_per_mm, MIN_RELATIVE_CURVATURE_PER_MM)
        k2 = max(kfr - p.curvature_frontal_per_mm, MIN_RELATIVE_CURVATURE_PER_MM)
        out[k] = math.pi * kf / math.sqrt(k1 * k2)
    return out


# the patch contact's samples: the part of a condyle whose outward normal faces the
# tibia somewhere in -30..150 deg of flexion (sagittal angle from distal, posterior
# positive) and tilts at most PATCH_FRONTAL_DEG out of the sagittal plane
PATCH_FLEXION_DEG = (-30.0, 150.0)
PATCH_FRONTAL_DEG = 50.0


def patch_samples(row, spacing_mm: float) -> np.ndarray:
    """Femoral samples of a packed condyle ``row`` (:func:`condyle_row`: centre, semi-
    axes, rotation) for the patch contact: (n, 4) rows (x, y, z, area) in the femoral
    frame, on the ellipsoid ``c + Rz(theta) diag(a, b, c) u`` (``u`` on the unit sphere
    in longitude ``psi`` about z and latitude ``phi``), spaced about ``spacing_mm``
    along each parameter line; the area is ``|dp/dpsi x dp/dphi| dpsi dphi`` (the
    midpoint rule: exact as the spacing shrinks). Only the part that can face the
    plateau is kept (``PATCH_FLEXION_DEG``, ``PATCH_FRONTAL_DEG``)."""
    xc, yc, zc, a, b, c, th = row
    n_psi = max(8, math.ceil(math.pi * (a + b) / spacing_mm))
    n_phi = max(4, math.ceil(math.pi * c / spacing_mm))
    dpsi, dphi = 2.0 * math.pi / n_psi, math.pi / n_phi
    psi = (np.arange(n_psi) + 0.5) * dpsi
    phi = -0.5 * math.pi + (np.arange(n_phi) + 0.5) * dphi
    ps, ph = np.meshgrid(psi, phi, indexing="ij")
    ps, ph = ps.ravel(), ph.ravel()
    ct, st = math.cos(th), math.sin(th)
    rz = np.array([[ct, -st, 0.0], [st, ct, 0.0], [0.0, 0.0, 1.0]])
    m = rz @ np.diag([a, b, c])
    u = np.column_stack([np.cos(ph) * np.cos(ps), np.cos(ph) * np.sin(ps), np.sin(ph)])
    du_psi = np.column_stack(
        [-np.cos(ph) * np.sin(ps), np.cos(ph) * np.cos(ps), np.zeros_like(ps)]
    )
    du_phi = np.column_stack(
        [-np.sin(ph) * np.cos(ps), -np.sin(ph) * np.sin(ps), np.cos(ph)]
    )
    pts = np.array([xc, yc, zc]) + u @ m.T
    area = np.linalg.norm(np.cross(du_psi @ m.T, du_phi @ m.T), axis=1) * dpsi * dphi
    nrm = u @ np.linalg.inv(m)  # the outward normal: M^-T u (rows)
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    keep = faces_tibia(nrm)
    return np.column_stack([pts[keep], area[keep]])


def faces_tibia(normals) -> np.ndarray:
    """Which femoral outward unit ``normals`` (rows) can face the tibia: within
    ``PATCH_FLEXION_DEG`` of flexion (the sagittal angle from distal, posterior
    positive) and at most ``PATCH_FRONTAL_DEG`` out of the sagittal plane."""
    n = np.asarray(normals, float)
    flex = np.degrees(np.arctan2(-n[:, 0], -n[:, 1]))
    lo, hi = PATCH_FLEXION_DEG
    keep = (flex >= lo) & (flex <= hi)
    return keep & (np.abs(n[:, 2]) <= math.sin(math.radians(PATCH_FRONTAL_DEG)))


def spline_block(plateau, zs: float) -> np.ndarray:
    """A plateau's spline surface as the patch contact reads it (``_sliding_layout``:
    x0, z0, step, rows, columns, coefficients, each cell's bound), mirrored for a left
    knee (``zs = -1``: z -> -z reverses the columns and moves the grid's corner)."""
    coef = np.asarray(plateau.surface_coefficients_mm, float)
    x0, z0 = plateau.surface_origin_mm
    step = plateau.surface_step_mm
    if zs < 0:
        z0 = -(z0 + (coef.shape[1] - 3) * step)
        coef = coef[:, ::-1]
    # each cell's highest coefficient bounds the surface over it (a B-spline lies in
    # the convex hull of its coefficients): samples above it skip the evaluation
    nx, nz = coef.shape[0] - 3, coef.shape[1] - 3
    top = np.full((nx, nz), -np.inf)
    for i in range(4):
        for j in range(4):
            top = np.maximum(top, coef[i : i + nx, j : j + nz])
    return np.concatenate(
        [[x0, z0, step, *coef.shape], coef.reshape(-1), top.reshape(-1)]
    )


def patch_block(model: KneeModel, zs: float, start: int) -> FloatArray:
    """The patch contact's block of the packed vector, to sit at ``start``: its head
    (foundation modulus, the two compartments' sample counts, the offsets of their
    spline blocks, 0 for none), the femoral samples (the ellipsoids', from
    :func:`patch_samples`, or the femur's own surface where the cartilage carries
    one) and the plateaus' spline blocks (:func:`spline_block`)."""
    # here, not at the top: packing reaches the kernel modules only when it runs
    from condyle.solver._pack import condyle_row
    from condyle.solver._sliding_layout import PATCH_HEAD

    cart = model.cartilage
    if cart.has_femoral_surface:  # the femur's own surface, mirrored for a left knee
        samples = [np.array(rows, float) for rows in cart.femoral_samples_mm]
        for smp in samples:
            smp[:, 2] *= zs
    else:
        samples = [
            patch_samples(condyle_row(getattr(model, n), zs), cart.patch_spacing_mm)
            for n in COMPARTMENTS
        ]
    head = np.zeros(PATCH_HEAD)
    head[:3] = (
        model.cartilage.foundation_modulus_n_per_mm3,
        len(samples[0]),
        len(samples[1]),
    )
    block = [head, *(smp.reshape(-1) for smp in samples)]
    at = start + sum(len(b) for b in block)
    for k, n in enumerate(COMPARTMENTS):
        pl = model.plateaus[n]
        if pl.has_surface:
            head[3 + k] = at
            spl = spline_block(pl, zs)
            block.append(spl)
            at += len(spl)
    return np.concatenate(block)
