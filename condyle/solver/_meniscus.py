"""Compiled load-bearing menisci of the ligament knee: the menisci's femoral surfaces,
fixed to the tibia, in elastic-foundation contact with the condyles.

Each meniscus is its femoral (superior) surface sampled as points ``m_i`` (tibial
frame) with areas ``A_i``. At the tibia's pose the point sits at ``x = R m_i + t`` in
the femoral frame; its penetration into the condyle's ellipsoid (``F(x) =
sqrt((x - c)^T G (x - c))``, ``G = R_c D^-2 R_c^T``, ``F = 1`` on the surface) is
``phi = (1 - F) / norm(grad F) = (1 - F) F / norm(G y)`` with ``y = x - c``: the
distance to the surface to first order (exact on a sphere), positive inside. Its
energy is ``K A phi^2 / 2`` for ``phi > 0`` (``K`` the meniscus's foundation modulus),
with gradient and Hessian in closed form (:func:`_depth`) carried to the tibia's five pose
coordinates through the point's derivatives.

Fixed menisci: the roots and the coronary ligaments hold each meniscus to the tibia,
and its hoop tension carries the load the condyle puts on its wedge, so the wedge is
taken as part of the tibia (its in-plane motion, a few millimetres in flexion, is not
solved). The choice is written down where the model is built.
"""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.solver import _kernels

# ---- the packed block (starts at params[S_MENB] of the ligament knee's layout) -----
H_N = 0  # points per compartment (medial, lateral)
H_K = 2  # foundation modulus per compartment, N/mm^3
HEAD = 4
PT_SIZE = 4  # [x, y, z (tibial frame), area]
MAX_DEPTH_MM = 8.0  # deeper than this the condyle has passed through the wedge


@jit
def _depth(g_mat, y, want, grad, hess, w):
    """``phi`` at ``y = x - c`` and (want) its gradient and Hessian (3, 3x3)."""
    gy = w[0]
    for i in range(3):
        gy[i] = g_mat[i, 0] * y[0] + g_mat[i, 1] * y[1] + g_mat[i, 2] * y[2]
    f2 = y[0] * gy[0] + y[1] * gy[1] + y[2] * gy[2]
    if f2 >= 1.0:
        return 0.0
    f = math.sqrt(f2)
    b = math.sqrt(gy[0] ** 2 + gy[1] ** 2 + gy[2] ** 2)
    a = f - f2
    phi = a / b
    if want == 0 or f == 0.0:
        return phi
    ggy, da, db = w[1], w[2], w[3]
    for i in range(3):
        ggy[i] = g_mat[i, 0] * gy[0] + g_mat[i, 1] * gy[1] + g_mat[i, 2] * gy[2]
        da[i] = (1.0 - 2.0 * f) * gy[i] / f  # grad A, A = F - F^2
        db[i] = ggy[i] / b  # grad B, B = |G y|
    for i in range(3):
        grad[i] = da[i] / b - a * db[i] / (b * b)
    if want < 2:
        return phi
    for i in range(3):
        for j in range(3):
            d2f = g_mat[i, j] / f - gy[i] * gy[j] / (f * f2)
            d2a = (1.0 - 2.0 * f) * d2f - 2.0 * gy[i] * gy[j] / f2
            gg = 0.0
            for k in range(3):
                gg += g_mat[i, k] * g_mat[k, j]
            d2b = gg / b - ggy[i] * ggy[j] / (b * b * b)
            hess[i, j] = (
                d2a / b
                - (da[i] * db[j] + db[i] * da[j]) / (b * b)
                - a * d2b / (b * b)
                + 2.0 * a * db[i] * db[j] / (b * b * b)
            )
    return phi


@jit
def make_ws():
    """Work arrays: the condyle's quadric and centre, point derivatives, scratch."""
    return (
        np.zeros((2, 3, 3)),
        np.zeros((2, 3)),
        np.zeros((8, 3)),
        np.zeros((3, 5)),
        np.zeros((3, 3)),
        np.zeros((2, 3, 3)),
        np.zeros((2, 3)),
    )


@jit
def energy(params, o, tib, want, g, h, forces, ws):
    """Energy of both menisci against the condyles at the tibia's pose ``tib`` (its
    rotations and translation); adds gradient and Hessian to ``g`` (5) and ``h``
    (5x5); ``forces`` (2) receives each meniscus's contact force (the resultant on
    it). Returns NaN when a condyle has passed through a wedge."""
    r, rb, rg, rbb, rbg, rgg, t = tib
    gm, cen, v3, dx, ddx, m3, fsum = ws
    p, x, y, grad, w = v3[0], v3[1], v3[2], v3[3], v3[4:8]
    hess = m3[0]
    e = 0.0
    start = o + HEAD
    for k in range(2):
        _kernels.condyle_matrix(params, k, gm[k], cen[k])
        n = int(params[o + H_N + k])
        kf = params[o + H_K + k]
        for i in range(3):
            fsum[k, i] = 0.0
        for j in range(n):
            op = start + PT_SIZE * j
            for i in range(3):
                p[i] = params[op + i]
            for i in range(3):
                x[i] = r[i, 0] * p[0] + r[i, 1] * p[1] + r[i, 2] * p[2] + t[i]
                y[i] = x[i] - cen[k, i]
            phi = _depth(gm[k], y, want, grad, hess, w)
            if phi <= 0.0:
                continue
            if phi > MAX_DEPTH_MM:
                return math.nan
            kap = kf * params[op + 3]
            e += 0.5 * kap * phi * phi
            if want == 0:
                continue
            for i in range(3):
                fsum[k, i] -= kap * phi * grad[i]
            _kernels._point_derivs(p, r, rb, rg, rbb, rbg, rgg, t, x, dx, ddx)
            _add_point(kap, phi, grad, hess, dx, ddx, want, g, h)
        start += PT_SIZE * n
        forces[k] = math.sqrt(fsum[k, 0] ** 2 + fsum[k, 1] ** 2 + fsum[k, 2] ** 2)
    return e


@jit
def _add_point(kap, phi, grad, hess, dx, ddx, want, g, h):
    """One point's ``kap phi^2 / 2``: gradient ``kap phi grad . dx`` and Hessian
    ``dx^T kap (grad grad^T + phi hess) dx + kap phi grad . ddx``."""
    for a in range(5):
        ga = grad[0] * dx[0, a] + grad[1] * dx[1, a] + grad[2] * dx[2, a]
        g[a] += kap * phi * ga
        if want < 2:
            continue
        for b in range(a, 5):
            gb = grad[0] * dx[0, b] + grad[1] * dx[1, b] + grad[2] * dx[2, b]
            s = 0.0
            for i in range(3):
                s += dx[i, a] * (
                    hess[i, 0] * dx[0, b] + hess[i, 1] * dx[1, b] + hess[i, 2] * dx[2, b]
                )
            v = kap * (ga * gb + phi * s)
            h[a, b] += v
            if b != a:
                h[b, a] += v
    if want < 2:
        return
    c = kap * phi
    s0 = grad[0] * ddx[0, 0] + grad[1] * ddx[1, 0] + grad[2] * ddx[2, 0]
    s1 = grad[0] * ddx[0, 1] + grad[1] * ddx[1, 1] + grad[2] * ddx[2, 1]
    s2 = grad[0] * ddx[0, 2] + grad[1] * ddx[1, 2] + grad[2] * ddx[2, 2]
    h[0, 0] += c * s0
    h[0, 1] += c * s1
    h[1, 0] += c * s1
    h[1, 1] += c * s2
