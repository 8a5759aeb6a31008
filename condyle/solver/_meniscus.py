"""Compiled load-bearing menisci of the ligament knee: the menisci's femoral surfaces in
elastic-foundation contact with the condyles, fixed to the tibia or mobile on it.

Each meniscus is its femoral (superior) surface sampled as points ``m_i`` (tibial
frame) with areas ``A_i``, split into two horn segments (anterior and posterior of the
meniscus's centroid; segments in the order of ``HORN_NAMES``). At the tibia's pose a
point sits at ``x = R p_i + t`` in the femoral frame; its penetration into the
condyle's ellipsoid (``F(x) = sqrt((x - c)^T G (x - c))``, ``G = R_c D^-2 R_c^T``,
``F = 1`` on the surface) is ``phi = (1 - F) / norm(grad F) = (1 - F) F / norm(G y)``
with ``y = x - c``: the distance to the surface to first order (exact on a sphere),
positive inside. Its energy is ``K A phi^2 / 2`` for ``phi > 0`` (``K`` the meniscus's
foundation modulus), with gradient and Hessian in closed form (:func:`_depth`).

**Fixed segments** are part of the tibia: ``p_i = m_i``.

**Mobile segments** slide on the plateau: ``p_i = m_i + T u`` with ``u = (u_x, u_z)``
the segment's in-plane displacement and ``T`` the plateau's tangent plane at the
segment's centroid (columns ``(1, h_x, 0)`` and ``(0, h_z, 1)``, ``h`` the plateau's
fitted height), held by its root (horn attachment): a linear spring ``k_r |u|^2 / 2``
from the rest position. The segment's potential ``W(u; q)`` (contact plus root) is
minimised over ``u`` at every tibial pose ``q`` (Newton's method from the last state,
:func:`_solve_segment`), and the tibia sees the reduced potential: gradient
``dW/dq`` at the minimum (envelope theorem) and Hessian ``W_qq - W_qu W_uu^-1 W_uq``
(the Schur complement), the same equilibrium as solving ``u`` with the tibia. The
segments do not touch each other: each is its own two-coordinate problem.
"""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.solver import _kernels

# ---- the packed block (starts at params[S_WEDGE] of the ligament knee's layout) -----
N_SEG = 4  # horn segments: medial anterior, medial posterior, lateral anterior, lateral posterior
H_N = 0  # points per segment
H_K = N_SEG  # stiffness scale per compartment (medial, lateral)
H_ROOT = H_K + 2  # root stiffness per segment, N/mm; 0: the segment is fixed to the tibia
H_TAN = H_ROOT + N_SEG  # per segment: the plateau's slopes (dy/dx, dy/dz) at its centroid
HEAD = H_TAN + 2 * N_SEG
PT_SIZE = 4  # [x, y, z (tibial frame), area]
MAX_DEPTH_MM = 8.0  # deeper than this the condyle has passed through the wedge
MAX_INNER = 50  # Newton iterations of a segment's displacement
MAX_STEP_MM = 2.0  # the longest Newton step of a segment
TOL_INNER_N = 1e-8  # converged: the segment's gradient (N) below this,
TOL_STEP_MM = 1e-10  # ... or a Newton step shorter than this (round-off in the energy)
LOOSE_INNER_N = 1e-5  # ... or below this when Newton cycles or its line search stalls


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
    """Work arrays: the condyles' quadrics and centres, point vectors, point
    derivatives, the depth's Hessian, each meniscus's force vector, and the segment's
    tangent map ``P = R T`` with its rotation derivatives, displacement derivatives
    (``W_u``, ``W_uu``, ``W_qu``) and Newton vectors."""
    return (
        np.zeros((2, 3, 3)),
        np.zeros((2, 3)),
        np.zeros((10, 3)),
        np.zeros((3, 5)),
        np.zeros((3, 3)),
        np.zeros((3, 3)),
        np.zeros((2, 3)),
        np.zeros((3, 3, 2)),  # P, dP/dbeta, dP/dgamma
        np.zeros((3, 2)),  # W_u, the trial displacement, the step
        np.zeros((2, 2)),
        np.zeros((5, 2)),
    )


@jit
def _segment_start(params, o, s):
    """The offset of segment ``s``'s first point."""
    op = o + HEAD
    for j in range(s):
        op += PT_SIZE * int(params[o + H_N + j])
    return op


@jit
def _tangent_map(params, o, s, tib, pm):
    """``P = R T`` of segment ``s`` (``pm[0]``) and its derivatives in the tibia's
    two rotations (``pm[1]``, ``pm[2]``)."""
    hx = params[o + H_TAN + 2 * s]
    hz = params[o + H_TAN + 2 * s + 1]
    _tangent_columns(tib[0], hx, hz, pm[0])
    _tangent_columns(tib[1], hx, hz, pm[1])
    _tangent_columns(tib[2], hx, hz, pm[2])


@jit
def _tangent_columns(m, hx, hz, out):
    """``out = m T`` (3x2)."""
    for i in range(3):
        out[i, 0] = m[i, 0] + hx * m[i, 1]
        out[i, 1] = hz * m[i, 1] + m[i, 2]


@jit
def _sums(params, o, s, tib, u, want, du, g, h, ws):
    """Segment ``s``'s contact energy at its displacement ``u``; adds the tibia's
    gradient and Hessian to ``g`` and ``h`` (want 1, 2), the displacement's ``W_u``
    and ``W_uu`` (du >= 1) and ``W_qu`` (du >= 1 and want >= 2) to the work arrays
    (:func:`make_ws`), and (want >= 1) the force on the meniscus to its compartment's
    row of the force sums. NaN when the condyle has passed through the wedge."""
    r, rb, rg, rbb, rbg, rgg, t = tib
    gm, cen, v3, dx, ddx, hess, fsum, pm, uv, huu, hqu = ws
    p, x, y, grad, w, hp = v3[0], v3[1], v3[2], v3[3], v3[4:8], v3[8:10]
    k = s // 2
    kf = params[o + H_K + k]
    hx = params[o + H_TAN + 2 * s]
    hz = params[o + H_TAN + 2 * s + 1]
    op = _segment_start(params, o, s)
    dw = 2 if (du >= 1 or want >= 2) else want
    e = 0.0
    for j in range(int(params[o + H_N + s])):
        q0 = op + PT_SIZE * j
        p[0] = params[q0] + u[0]
        p[1] = params[q0 + 1] + hx * u[0] + hz * u[1]
        p[2] = params[q0 + 2] + u[1]
        for i in range(3):
            x[i] = r[i, 0] * p[0] + r[i, 1] * p[1] + r[i, 2] * p[2] + t[i]
            y[i] = x[i] - cen[k, i]
        phi = _depth(gm[k], y, dw, grad, hess, w)
        if phi <= 0.0:
            continue
        if phi > MAX_DEPTH_MM:
            return math.nan
        kap = kf * params[q0 + 3]
        e += 0.5 * kap * phi * phi
        if dw == 0:
            continue
        if du >= 1:
            _add_displacement(kap, phi, grad, hess, pm[0], hp, uv[0], huu)
        if want >= 1:
            for i in range(3):
                fsum[k, i] -= kap * phi * grad[i]
            _kernels._point_derivs(p, (r, rb, rg, rbb, rbg, rgg), t, x, dx, ddx)
            _add_point(kap, phi, grad, hess, dx, ddx, want, g, h)
            if du >= 1 and want >= 2:
                _add_cross(kap, phi, grad, hp, dx, pm, hqu)
    return e


@jit
def _add_displacement(kap, phi, grad, hess, pmat, hp, gu, huu):
    """One point's ``W_u = kap phi grad . P`` and ``W_uu = kap P^T (grad grad^T + phi
    hess) P``; leaves ``hess P`` in ``hp`` (2 x 3)."""
    for b in range(2):
        for i in range(3):
            hp[b, i] = (
                hess[i, 0] * pmat[0, b]
                + hess[i, 1] * pmat[1, b]
                + hess[i, 2] * pmat[2, b]
            )
    a0 = grad[0] * pmat[0, 0] + grad[1] * pmat[1, 0] + grad[2] * pmat[2, 0]
    a1 = grad[0] * pmat[0, 1] + grad[1] * pmat[1, 1] + grad[2] * pmat[2, 1]
    gu[0] += kap * phi * a0
    gu[1] += kap * phi * a1
    s00 = pmat[0, 0] * hp[0, 0] + pmat[1, 0] * hp[0, 1] + pmat[2, 0] * hp[0, 2]
    s01 = pmat[0, 0] * hp[1, 0] + pmat[1, 0] * hp[1, 1] + pmat[2, 0] * hp[1, 2]
    s11 = pmat[0, 1] * hp[1, 0] + pmat[1, 1] * hp[1, 1] + pmat[2, 1] * hp[1, 2]
    huu[0, 0] += kap * (a0 * a0 + phi * s00)
    huu[0, 1] += kap * (a0 * a1 + phi * s01)
    huu[1, 0] += kap * (a0 * a1 + phi * s01)
    huu[1, 1] += kap * (a1 * a1 + phi * s11)


@jit
def _add_cross(kap, phi, grad, hp, dx, pm, hqu):
    """One point's ``W_qu = kap (grad . x_q)(grad . P) + kap phi x_q^T hess P + kap
    phi grad . dP/dq`` (the last for the two rotations)."""
    for b in range(2):
        ab = grad[0] * pm[0, 0, b] + grad[1] * pm[0, 1, b] + grad[2] * pm[0, 2, b]
        for a in range(5):
            aq = grad[0] * dx[0, a] + grad[1] * dx[1, a] + grad[2] * dx[2, a]
            v = aq * ab + phi * (
                dx[0, a] * hp[b, 0] + dx[1, a] * hp[b, 1] + dx[2, a] * hp[b, 2]
            )
            if a < 2:
                m = pm[a + 1]
                v += phi * (grad[0] * m[0, b] + grad[1] * m[1, b] + grad[2] * m[2, b])
            hqu[a, b] += kap * v


@jit
def _segment_energy(params, o, s, tib, u, du, ws):
    """Contact plus root energy of a mobile segment at ``u``, with (du) ``W_u`` and
    ``W_uu`` in the work arrays (no tibial derivatives)."""
    kr = params[o + H_ROOT + s]
    uv, huu = ws[8], ws[9]
    if du >= 1:
        uv[0, 0] = kr * u[0]
        uv[0, 1] = kr * u[1]
        huu[0, 0] = kr
        huu[0, 1] = 0.0
        huu[1, 0] = 0.0
        huu[1, 1] = kr
    # want = 0: the tibial gradient and Hessian arguments are not touched
    e = _sums(params, o, s, tib, u, 0, du, ws[3], ws[4], ws)
    return e + 0.5 * kr * (u[0] * u[0] + u[1] * u[1])


@jit
def _solve_segment(params, o, s, tib, u, ws):
    """Newton's method with a backtracking line search for the displacement ``u``
    (in place, from its last value) minimising the segment's potential. False when it
    does not converge or the condyle passes through the wedge."""
    uv, huu = ws[8], ws[9]
    gu, ut, step = uv[0], uv[1], uv[2]
    _tangent_map(params, o, s, tib, ws[7])
    e = _segment_energy(params, o, s, tib, u, 1, ws)
    if not math.isfinite(e):
        return False
    gn = 0.0
    for it in range(MAX_INNER):
        gn = math.sqrt(gu[0] * gu[0] + gu[1] * gu[1])
        # piecewise-smooth (points enter and leave contact): Newton may cycle in the
        # last digits, so after a few steps the loose tolerance is enough
        if gn <= TOL_INNER_N or (it >= 8 and gn <= LOOSE_INNER_N):
            return True
        det = huu[0, 0] * huu[1, 1] - huu[0, 1] * huu[1, 0]
        if huu[0, 0] > 0.0 and det > 0.0:
            step[0] = -(huu[1, 1] * gu[0] - huu[0, 1] * gu[1]) / det
            step[1] = -(huu[0, 0] * gu[1] - huu[1, 0] * gu[0]) / det
        else:
            kr = params[o + H_ROOT + s]
            step[0] = -gu[0] / kr
            step[1] = -gu[1] / kr
        sn = math.sqrt(step[0] * step[0] + step[1] * step[1])
        if sn <= TOL_STEP_MM and huu[0, 0] > 0.0 and det > 0.0:
            return True
        if sn > MAX_STEP_MM:
            step[0] *= MAX_STEP_MM / sn
            step[1] *= MAX_STEP_MM / sn
        slope = gu[0] * step[0] + gu[1] * step[1]
        lam = 1.0
        accepted = False
        # each trial brings its own W_u and W_uu (the step and slope are kept): an
        # accepted full step, the usual case, costs one pass over the points. Near
        # the minimum the energy's decrease is below its round-off, so a step that
        # halves the gradient is accepted too
        for _ls in range(30):
            ut[0] = u[0] + lam * step[0]
            ut[1] = u[1] + lam * step[1]
            et = _segment_energy(params, o, s, tib, ut, 1, ws)
            if math.isfinite(et) and (
                et <= e + 1e-4 * lam * slope
                or math.sqrt(gu[0] * gu[0] + gu[1] * gu[1]) <= 0.5 * gn
            ):
                accepted = True
                break
            lam *= 0.5
        if not accepted:
            return gn <= LOOSE_INNER_N
        u[0] = ut[0]
        u[1] = ut[1]
        e = et
    gn = math.sqrt(gu[0] * gu[0] + gu[1] * gu[1])
    return gn <= LOOSE_INNER_N


@jit
def energy(params, o, tib, want, g, h, forces, ws, uw, row):
    """Energy of both menisci against the condyles at the tibia's pose ``tib`` (its
    rotations and translation); adds the (reduced) gradient and Hessian to ``g`` (5)
    and ``h`` (5x5); ``forces`` (2) receives each meniscus's contact force (the
    resultant on it). The mobile segments' displacements are the rows of ``uw`` from
    ``row`` on, solved in place. Returns NaN when a condyle has passed through a wedge
    or a segment finds no equilibrium."""
    gm, cen, fsum, huu, hqu = ws[0], ws[1], ws[6], ws[9], ws[10]
    for k in range(2):
        _kernels.condyle_matrix(params, k, gm[k], cen[k])
        for i in range(3):
            fsum[k, i] = 0.0
    e = 0.0
    for s in range(N_SEG):
        kr = params[o + H_ROOT + s]
        u = uw[row + s]
        if kr <= 0.0:
            u[0] = 0.0
            u[1] = 0.0
            es = _sums(params, o, s, tib, u, want, 0, g, h, ws)
        else:
            # from the last state; when that fails (a far trial pose left the segment
            # where the condyle now passes through it), from the rest position
            if not _solve_segment(params, o, s, tib, u, ws):
                u[0] = 0.0
                u[1] = 0.0
                if not _solve_segment(params, o, s, tib, u, ws):
                    return math.nan
            du = 1 if want >= 2 else 0
            if du >= 1:
                huu[0, 0], huu[0, 1], huu[1, 0], huu[1, 1] = kr, 0.0, 0.0, kr
                for a in range(5):
                    hqu[a, 0] = 0.0
                    hqu[a, 1] = 0.0
            es = _sums(params, o, s, tib, u, want, du, g, h, ws)
            es += 0.5 * kr * (u[0] * u[0] + u[1] * u[1])
            if du >= 1 and not _schur(huu, hqu, h):
                return math.nan
        if not math.isfinite(es):
            return math.nan
        e += es
    for k in range(2):
        forces[k] = math.sqrt(fsum[k, 0] ** 2 + fsum[k, 1] ** 2 + fsum[k, 2] ** 2)
    return e


@jit
def _schur(huu, hqu, h):
    """``h -= W_qu W_uu^-1 W_uq`` (2x2 ``W_uu``); False when ``W_uu`` is not
    positive definite."""
    det = huu[0, 0] * huu[1, 1] - huu[0, 1] * huu[1, 0]
    if huu[0, 0] <= 0.0 or det <= 0.0:
        return False
    i00, i01, i11 = huu[1, 1] / det, -huu[0, 1] / det, huu[0, 0] / det
    for a in range(5):
        c0 = i00 * hqu[a, 0] + i01 * hqu[a, 1]
        c1 = i01 * hqu[a, 0] + i11 * hqu[a, 1]
        for b in range(5):
            h[a, b] -= c0 * hqu[b, 0] + c1 * hqu[b, 1]
    return True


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
