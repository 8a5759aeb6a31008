"""The patella's packed layout, output slots and small numerics (rotation vectors,
the motion of a patella-fixed point): shared by its elements
(:mod:`condyle.solver._patella`) and its contact (:mod:`condyle.solver._patella_contact`).
"""

from __future__ import annotations

import math

from condyle._numba import jit

# ---- the packed block (starts at params[S_PAT] of the ligament knee's layout) ------
H_NB = 0  # number of bundles
H_NQ = 1  # number of quadriceps lines
H_NP = 2  # number of femoral surface points
H_FQ = 3  # quadriceps force (N) where no table is given
H_NK = 4  # knots of the quadriceps force table against flexion (0: constant)
H_KNOTS = 5  # MAX_KNOTS x (flexion rad, force N)
MAX_KNOTS = 256  # a squat solved on a 0.5-deg grid over 0-120 deg has 241 frames
H_POLY = H_KNOTS + 2 * MAX_KNOTS  # [y0, z0, scale, N_COEF coefficients]
POLY_DEG = 4
N_COEF = (POLY_DEG + 1) * (POLY_DEG + 2) // 2
H_WIN = H_POLY + 3 + N_COEF  # window [wy, wz, ay, az, rho0]
H_KF = H_WIN + 5  # foundation modulus N/mm^3
H_CULL = H_KF + 1  # [cx, cy, cz (patella frame), radius mm]: points beyond are skipped
H_XMIN = H_CULL + 4  # the surface's lowest x over the window, less a margin: points
# at or below it (patella frame) cannot touch it and skip the polynomial
H_POSE0 = H_XMIN + 1  # the starting pose: rotation vector (3), translation (3)
HEAD = H_POSE0 + 6
B_SIZE = 10  # [body (0 tibia, 1 femur), patellar point (3), other point (3), k, et, L0]
B_TIBIA, B_FEMUR = 0, 1
Q_SIZE = 21  # [share, patellar point (3), femoral point (3), wrapped, c (3), W (9), r]
PT_SIZE = 4  # [x, y, z (femoral frame), area]

# outputs of one evaluation (and per frame)
O_POSE = 0  # rotation vector (3), translation (3)
O_PF = 6  # patellofemoral contact force (N, resultant on the patella)
O_PT = 7  # patellar tendon force (N, sum of bundles)
O_QUAD = 8  # quadriceps force (N)
O_DEPTH = 9  # deepest penetration (mm)
O_NPTS = 10  # points in contact
O_ITER = 11  # the last inner solve's Newton iterations
OUT_SIZE = 12

SCALE_MM = 20.0  # rotations scaled to arc lengths at this radius (the patella's size)
TOL = 1e-9  # N, scaled gradient of the inner solve
MAX_ITER = 60
MAX_STEP_MM = 2.0
STATE_SIZE = 6
MAX_DEPTH_MM = 8.0  # a point deeper than this has passed through: no contact state


# ------------------------------------------------------------------ rotations
@jit
def rotvec_matrix(v, out):
    """``exp([v])`` (Rodrigues) into ``out``."""
    th = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if th < 1e-12:
        a, b = 1.0, 0.5
    else:
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / (th * th)
    x, y, z = v[0], v[1], v[2]
    out[0, 0] = 1.0 - b * (y * y + z * z)
    out[1, 1] = 1.0 - b * (x * x + z * z)
    out[2, 2] = 1.0 - b * (x * x + y * y)
    out[0, 1] = -a * z + b * x * y
    out[1, 0] = a * z + b * x * y
    out[0, 2] = a * y + b * x * z
    out[2, 0] = -a * y + b * x * z
    out[1, 2] = -a * x + b * y * z
    out[2, 1] = a * x + b * y * z


@jit
def matrix_rotvec(r, out):
    """The rotation vector of ``r`` (angle below pi)."""
    c = max(-1.0, min(1.0, 0.5 * (r[0, 0] + r[1, 1] + r[2, 2] - 1.0)))
    th = math.acos(c)
    s = th / (2.0 * math.sin(th)) if th > 1e-8 else 0.5 + th * th / 12.0
    out[0] = s * (r[2, 1] - r[1, 2])
    out[1] = s * (r[0, 2] - r[2, 0])
    out[2] = s * (r[1, 0] - r[0, 1])


@jit
def _apply_step(state, step, m3):
    """``R_p <- exp([w]) R_p``, ``t_p += dt``: the state (rotation vector,
    translation) moved by ``step`` (w, dt); ``m3`` (3, 3, 3) is scratch."""
    rp, m, out = m3[0], m3[1], m3[2]
    rotvec_matrix(state[0:3], rp)
    rotvec_matrix(step[0:3], m)
    for i in range(3):
        for j in range(3):
            out[i, j] = m[i, 0] * rp[0, j] + m[i, 1] * rp[1, j] + m[i, 2] * rp[2, j]
    matrix_rotvec(out, state[0:3])
    for i in range(3):
        state[3 + i] += step[3 + i]


@jit
def _patella_point(u, t, x, jac):
    """A patella-fixed point ``x = exp([w]) u + t`` (``u = R_p s``) and ``dx/dp``
    (3 x 6) at ``w = 0``."""
    for i in range(3):
        x[i] = u[i] + t[i]
        for j in range(3):
            jac[i, 3 + j] = 1.0 if i == j else 0.0
    # d x / d w_a = e_a x u
    jac[0, 0], jac[1, 0], jac[2, 0] = 0.0, -u[2], u[1]
    jac[0, 1], jac[1, 1], jac[2, 1] = u[2], 0.0, -u[0]
    jac[0, 2], jac[1, 2], jac[2, 2] = -u[1], u[0], 0.0


@jit
def _add_rot_curvature(h, c, n, u):
    """``h[:3, :3] += c * n . d2x/dw_a dw_b`` for ``x = exp([w]) u``:
    ``(n_a u_b + n_b u_a) / 2 - (n . u) delta_ab``."""
    nu = n[0] * u[0] + n[1] * u[1] + n[2] * u[2]
    for a in range(3):
        for b in range(3):
            v = 0.5 * (n[a] * u[b] + n[b] * u[a])
            if a == b:
                v -= nu
            h[a, b] += c * v
