"""The patella's packed block and its outputs (the equations:
:mod:`condyle.solver._patella`)."""

from __future__ import annotations

import math

import numpy as np

from condyle._typing import FloatArray
from condyle.model.patella import Patella

__all__ = ["PATELLA_COLUMNS", "pack_patella", "patella_columns", "patellar_angles_deg"]


def pack_patella(pat: Patella, zs: float) -> FloatArray:
    """The block of :mod:`condyle.solver._patella` for a right knee (``zs = -1``
    mirrors a left knee's patella into the right-knee convention)."""
    from condyle.solver import _patella as P

    nb, nq = len(pat.bundles), len(pat.quadriceps)
    pts = np.asarray(pat.femoral_points_mm, float)
    out = np.zeros(P.HEAD + P.B_SIZE * nb + P.Q_SIZE * nq + P.PT_SIZE * len(pts))
    mz = np.array([1.0, 1.0, zs])
    mm = np.diag(mz)
    out[P.H_NB], out[P.H_NQ], out[P.H_NP] = nb, nq, len(pts)
    out[P.H_FQ] = pat.quadriceps_force_n
    table = pat.quadriceps_table
    if len(table) > P.MAX_KNOTS:
        raise ValueError(
            f"Patella.quadriceps_table: at most {P.MAX_KNOTS} knots, got {len(table)}"
        )
    out[P.H_NK] = len(table)
    for i, (a, f) in enumerate(table):
        out[P.H_KNOTS + 2 * i : P.H_KNOTS + 2 * i + 2] = (math.radians(a), f)
    y0, z0 = pat.surface_origin_mm
    out[P.H_POLY : P.H_POLY + 3] = (y0, zs * z0, pat.surface_scale_mm)
    c = np.asarray(pat.surface_coefficients, float).copy()
    k = 0
    for i in range(P.POLY_DEG + 1):
        for j in range(P.POLY_DEG + 1 - i):
            c[k] *= zs**j  # P(y, -z) for a mirrored knee
            k += 1
    out[P.H_POLY + 3 : P.H_POLY + 3 + P.N_COEF] = c
    wy, wz = pat.window_centre_mm
    ay, az = pat.window_semi_axes_mm
    out[P.H_WIN : P.H_WIN + 5] = (wy, zs * wz, ay, az, pat.window_inner)
    out[P.H_KF] = pat.foundation_modulus_n_per_mm3
    out[P.H_CULL : P.H_CULL + 4] = (0.0, wy, zs * wz, max(ay, az) + 5.0)
    out[P.H_XMIN] = _surface_floor(pat) - 1.0
    rv = np.radians(pat.initial_rotation_deg) * np.array([zs, zs, 1.0])
    out[P.H_POSE0 : P.H_POSE0 + 6] = (*rv, *(mz * pat.initial_translation_mm))
    o = P.HEAD
    for b in pat.bundles:
        out[o : o + P.B_SIZE] = (
            P.B_TIBIA if b.other_body == "tibia" else P.B_FEMUR,
            *(mz * b.patella_mm),
            *(mz * b.other_mm),
            b.stiffness_n,
            2.0 * b.linear_strain,
            b.slack_length_mm,
        )
        o += P.B_SIZE
    for q in pat.quadriceps:
        row = [q.share, *(mz * q.patella_mm), *(mz * q.femur_mm)]
        if q.wrap_radius_mm is None:
            row += [0.0] * 14
        else:
            w = mm @ np.asarray(q.wrap_axes, float).reshape(3, 3) @ mm
            row += [1.0, *(mz * q.wrap_centre_mm), *w.reshape(-1), q.wrap_radius_mm]
        out[o : o + P.Q_SIZE] = row
        o += P.Q_SIZE
    pts = pts.copy()
    pts[:, 2] *= zs
    out[o:] = pts.reshape(-1)
    return out


def _surface_floor(pat: Patella) -> float:
    """The patellar surface's lowest x over its window (a grid of about 1 mm, and the
    rim), the same for a knee and its mirror image."""
    wy, wz = pat.window_centre_mm
    ay, az = pat.window_semi_axes_mm
    t = np.linspace(0.0, 2.0 * np.pi, 361)
    ny, nz = int(np.ceil(2 * ay)) + 1, int(np.ceil(2 * az)) + 1  # symmetric grids
    gy, gz = np.meshgrid(np.linspace(-ay, ay, ny), np.linspace(-az, az, nz))
    inside = (gy / ay) ** 2 + (gz / az) ** 2 <= 1.0
    y = np.concatenate([wy + gy[inside], wy + ay * np.cos(t)])
    z = np.concatenate([wz + gz[inside], wz + az * np.sin(t)])
    y0, z0 = pat.surface_origin_mm
    u, v = (y - y0) / pat.surface_scale_mm, (z - z0) / pat.surface_scale_mm
    c = iter(pat.surface_coefficients)
    x = sum(next(c) * u**i * v**j for i in range(5) for j in range(5 - i))
    return float(np.min(x))


def patellar_angles_deg(rotvec: FloatArray) -> FloatArray:
    """``(flexion, b, g)`` in degrees from the patella's rotation vectors (n, 3;
    femoral frame, right-knee convention) for ``R = Rz(-flexion) Rx(b) Ry(g)``, the
    sequence of the knee's own joint coordinates (the Lenhart model's ``pf_r``):
    ``b`` about the patella's anteroposterior axis, ``g`` about its long axis."""
    rv = np.atleast_2d(np.asarray(rotvec, float))
    out = np.full((len(rv), 3), np.nan)
    for i, v in enumerate(rv):
        th = float(np.linalg.norm(v))
        if not np.isfinite(th):
            continue
        k = v / th if th > 0 else np.zeros(3)
        kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        r = np.eye(3) + math.sin(th) * kx + (1 - math.cos(th)) * kx @ kx
        # R = Rz(-f) Rx(b) Ry(g): r[2,1] = sin b; r[0,1] = sin f cos b ... (frames.jcs)
        b = math.asin(max(-1.0, min(1.0, r[2, 1])))
        f = math.atan2(r[0, 1], r[1, 1])
        g = math.atan2(-r[2, 0], r[2, 2])
        out[i] = np.degrees([f, b, g])
    return out


PATELLA_COLUMNS = (
    "patella_flexion_deg",
    "patella_tilt_deg",
    "patella_rotation_deg",
    "patella_shift_mm",
    "patella_x_mm",
    "patella_y_mm",
    "patellofemoral_force_n",
    "patellar_tendon_force_n",
    "quadriceps_force_n",
    "patellofemoral_depth_mm",
)


def patella_columns(raw, conv) -> dict[str, np.ndarray]:
    """The patella's columns from its raw outputs (right-knee convention), in the
    femoral frame: flexion, tilt and rotation from ``R = Rz(-flexion) Rx(b) Ry(g)``
    (the Lenhart model's ``pf_r`` order: about the femoral mediolateral axis, then
    the patella's anteroposterior axis, then its long axis); ``patella_tilt_deg = -g``
    is + lateral (the lateral edge moves posteriorly), ``patella_rotation_deg = b`` is
    + when the superior pole moves laterally; ``patella_shift_mm`` is the patella
    origin's mediolateral position (+ lateral), ``patella_x_mm`` / ``patella_y_mm``
    its anterior and proximal position; then the patellofemoral contact force (the
    resultant on the patella), the patellar tendon's tension (its bundles summed), the
    quadriceps force and the deepest patellofemoral penetration."""
    from condyle.solver import _patella as P

    raw = np.array(raw, float).reshape(len(conv), -1)
    raw[~np.asarray(conv)] = np.nan
    ang = patellar_angles_deg(raw[:, P.O_POSE : P.O_POSE + 3])
    vals = (
        ang[:, 0],
        -ang[:, 2],
        ang[:, 1],
        raw[:, P.O_POSE + 5],
        raw[:, P.O_POSE + 3],
        raw[:, P.O_POSE + 4],
        raw[:, P.O_PF],
        raw[:, P.O_PT],
        raw[:, P.O_QUAD],
        raw[:, P.O_DEPTH],
    )
    return dict(zip(PATELLA_COLUMNS, vals, strict=True))
