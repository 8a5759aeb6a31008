"""Compiled patella of the ligament knee: a rigid body with six degrees of freedom,
condensed out of the tibia's solve.

The patella's pose ``(R_p, t_p)`` (femoral frame; right-knee convention) carries:

* **tendon and retinacular bundles**: the patellar tendon (patella -> tibia) and the
  patellofemoral ligaments (femur -> patella), Blankevoort bundles as the tibiofemoral
  ones (:func:`condyle.solver._kernels._blankevoort`), straight lines;
* **the quadriceps**: lines of constant tension ``F_q * share`` from a femoral point to
  a patellar point, each straight or wrapped over a femoral cylinder
  (:func:`condyle.solver._wrap.cylinder_wrap`); their energy is ``F L`` (a constant
  force along the path: conservative);
* **patellofemoral contact**: a linear elastic foundation between the femoral
  articular surface, sampled as points ``f_i`` with areas ``A_i``, and the patella's
  articular surface, a polynomial height field ``x = P(y, z)`` in the patella's frame
  (posterior face: the femur lies at ``x < P``). A point at ``s = R_p^T (f - t_p)``
  penetrates by ``phi = (x_s - P) / N``, ``N = sqrt(1 + P_y^2 + P_z^2)``: the distance
  along the surface normal to first order. Its energy is ``K A W phi^2 / 2`` for
  ``phi > 0`` (``K`` the foundation modulus, ``W`` a C1 window that fades the points
  out over the rim of the fitted region). Gradient and Hessian analytic.

With the tibia's pose ``q`` fixed the patella's potential ``V_p(p; q)`` is minimised
(Newton, warm started from the last solution). The tibia then sees the reduced
potential ``W(q) = min_p V_p(p; q)``, with (envelope theorem and the implicit-function
theorem) ``dW/dq = dV_p/dq`` and ``d2W/dq2 = V_qq - V_qp V_pp^-1 V_pq`` at the
patella's equilibrium. That is the same equilibrium as a joint solve of all eleven
coordinates (``tests/solver/test_patella.py`` checks it against one); it keeps the
tibia's five-coordinate solver as it is. Only the patellar tendon couples the two.

Coordinates of the patella: a rotation increment ``w`` (femoral frame, ``R = exp([w])
R_p``) and the translation; the state kept between solves is ``R_p``'s rotation
vector and ``t_p``.
"""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.solver import _kernels, _wrap

# ---- the packed block (starts at params[S_PAT] of the ligament knee's layout) ------
H_NB = 0  # number of bundles
H_NQ = 1  # number of quadriceps lines
H_NP = 2  # number of femoral surface points
H_FQ = 3  # quadriceps force (N) where no table is given
H_NK = 4  # knots of the quadriceps force table against flexion (0: constant)
H_KNOTS = 5  # MAX_KNOTS x (flexion rad, force N)
MAX_KNOTS = 16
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


# ------------------------------------------------------------------ small algebra
@jit
def cholesky(a, n, lo):
    """Lower Cholesky factor of the leading ``n`` x ``n`` block of ``a`` into ``lo``;
    False if it is not positive definite."""
    for i in range(n):
        for j in range(i + 1):
            s = a[i, j]
            for k in range(j):
                s -= lo[i, k] * lo[j, k]
            if i == j:
                if not s > 0.0:
                    return False
                lo[i, i] = math.sqrt(s)
            else:
                lo[i, j] = s / lo[j, j]
    return True


@jit
def cholesky_solve(lo, n, b, out):
    """``out = A^-1 b`` from :func:`cholesky`'s factor (``out`` may be ``b``)."""
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= lo[i, k] * out[k]
        out[i] = s / lo[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= lo[k, i] * out[k]
        out[i] = s / lo[i, i]


# ------------------------------------------------------------------ elements
@jit
def quadriceps_force(params, o, alpha):
    """``F_q`` at flexion ``alpha``: the table's linear interpolation (held at its
    ends), or the constant."""
    nk = int(params[o + H_NK])
    if nk == 0:
        return params[o + H_FQ]
    k0 = o + H_KNOTS
    if alpha <= params[k0]:
        return params[k0 + 1]
    for i in range(1, nk):
        a1 = params[k0 + 2 * i]
        if alpha <= a1:
            a0 = params[k0 + 2 * i - 2]
            f0, f1 = params[k0 + 2 * i - 1], params[k0 + 2 * i + 1]
            return f0 + (f1 - f0) * (alpha - a0) / (a1 - a0)
    return params[k0 + 2 * nk - 1]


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


@jit
def _bundle(params, ob, rp, tp, tib, want, acc, wk):
    """Energy and force of bundle ``ob``; adds to the patella's gradient and Hessian
    (``acc``: gp, hpp, gq, hqq, hpq) and, for the tendon, the tibia's terms."""
    gp, hpp, gq, hqq, hpq = acc
    r, rb, rg, rbb, rbg, rgg, t = tib
    v3, jp, jq, ddq, kk = wk
    s, u, xa, xb, n, tau = v3[0], v3[1], v3[2], v3[3], v3[4], v3[5]
    for i in range(3):
        s[i] = params[ob + 1 + i]
    for i in range(3):
        u[i] = rp[i, 0] * s[0] + rp[i, 1] * s[1] + rp[i, 2] * s[2]
    _patella_point(u, tp, xa, jp)
    on_tibia = params[ob] == B_TIBIA
    if on_tibia:
        for i in range(3):
            tau[i] = params[ob + 4 + i]
        _kernels._point_derivs(tau, r, rb, rg, rbb, rbg, rgg, t, xb, jq, ddq)
    else:
        for i in range(3):
            xb[i] = params[ob + 4 + i]
    ls = 0.0
    for i in range(3):
        n[i] = xa[i] - xb[i]
        ls += n[i] * n[i]
    ls = math.sqrt(ls)
    for i in range(3):
        n[i] /= ls
    l0 = params[ob + 9]
    f, df, en = _kernels._blankevoort(ls / l0 - 1.0, params[ob + 7], 0.5 * params[ob + 8])
    if want == 0 or f == 0.0:
        return en * l0, f
    kax, kg = df / l0, f / ls
    for i in range(3):
        for j in range(3):
            kk[i, j] = (kax - kg) * n[i] * n[j] + (kg if i == j else 0.0)
    _accumulate_pair(f, n, u, jp, kk, gp, hpp)
    if on_tibia:
        _tibia_terms(f, n, jp, jq, ddq, kk, gq, hqq, hpq)
    return en * l0, f


@jit
def _accumulate_pair(f, n, u, jp, kk, gp, hpp):
    """The patella end of a line of tension ``f`` along ``n`` (stiffness ``kk``)."""
    for a in range(6):
        gp[a] += f * (n[0] * jp[0, a] + n[1] * jp[1, a] + n[2] * jp[2, a])
        for b in range(6):
            s = 0.0
            for i in range(3):
                s += jp[i, a] * (
                    kk[i, 0] * jp[0, b] + kk[i, 1] * jp[1, b] + kk[i, 2] * jp[2, b]
                )
            hpp[a, b] += s
    _add_rot_curvature(hpp, f, n, u)


@jit
def _tibia_terms(f, n, jp, jq, ddq, kk, gq, hqq, hpq):
    """The tibial end of the tendon (``x_b = R tau + t``): ``-f n . dx_b``, its
    Hessian and the patella-tibia cross terms ``-jp^T K jq``."""
    for a in range(5):
        gq[a] -= f * (n[0] * jq[0, a] + n[1] * jq[1, a] + n[2] * jq[2, a])
        for b in range(5):
            s = 0.0
            for i in range(3):
                s += jq[i, a] * (
                    kk[i, 0] * jq[0, b] + kk[i, 1] * jq[1, b] + kk[i, 2] * jq[2, b]
                )
            hqq[a, b] += s
    s0 = n[0] * ddq[0, 0] + n[1] * ddq[1, 0] + n[2] * ddq[2, 0]
    s1 = n[0] * ddq[0, 1] + n[1] * ddq[1, 1] + n[2] * ddq[2, 1]
    s2 = n[0] * ddq[0, 2] + n[1] * ddq[1, 2] + n[2] * ddq[2, 2]
    hqq[0, 0] -= f * s0
    hqq[0, 1] -= f * s1
    hqq[1, 0] -= f * s1
    hqq[1, 1] -= f * s2
    for a in range(6):
        for b in range(5):
            s = 0.0
            for i in range(3):
                s += jp[i, a] * (
                    kk[i, 0] * jq[0, b] + kk[i, 1] * jq[1, b] + kk[i, 2] * jq[2, b]
                )
            hpq[a, b] -= s


@jit
def _quadriceps(params, oq, fq, rp, tp, want, gp, hpp, wk):
    """Energy ``F L`` of quadriceps line ``oq`` (tension ``fq * share``); adds to the
    patella's gradient and Hessian."""
    v3, jp, _, _, kk = wk
    s, u, xa, ml, fl, ul, us, sc3 = v3[0], v3[1], v3[2], v3[3], v3[4], v3[5], v3[6], v3[7]
    f = fq * params[oq]
    for i in range(3):
        s[i] = params[oq + 1 + i]
    for i in range(3):
        u[i] = rp[i, 0] * s[0] + rp[i, 1] * s[1] + rp[i, 2] * s[2]
    _patella_point(u, tp, xa, jp)
    wm = kk  # the cylinder's axes, then the path's Hessian (3 x 3 scratch)
    oc = oq + 8
    if params[oq + 7] != 0.0:
        for a in range(3):
            m_a = 0.0
            f_a = 0.0
            for b in range(3):
                w_ba = params[oc + 3 + 3 * b + a]
                m_a += w_ba * (xa[b] - params[oc + b])
                f_a += w_ba * (params[oq + 4 + b] - params[oc + b])
            ml[a] = m_a
            fl[a] = f_a
        length, _ = _wrap.cylinder_wrap(ml, fl, params[oc + 12], ul, us)
    else:
        for a in range(3):
            ml[a] = xa[a]
            fl[a] = params[oq + 4 + a]
        length = math.sqrt(
            (ml[0] - fl[0]) ** 2 + (ml[1] - fl[1]) ** 2 + (ml[2] - fl[2]) ** 2
        )
        for a in range(3):
            ul[a] = (ml[a] - fl[a]) / length
    if want == 0 or f == 0.0:
        return f * length
    # the end tangent and the path's Hessian in the femoral frame
    if params[oq + 7] != 0.0:
        gl = np.empty((3, 3))
        _wrap.cylinder_hessian(ml, fl, params[oc + 12], gl, sc3, v3[8], v3[9])
        _wrap.cylinder_wrap(ml, fl, params[oc + 12], ul, us)
        uf = v3[10]
        for a in range(3):
            uf[a] = 0.0
            for b in range(3):
                uf[a] += params[oc + 3 + 3 * a + b] * ul[b]
        for a in range(3):
            for b in range(3):
                v = 0.0
                for c in range(3):
                    for d in range(3):
                        v += (
                            params[oc + 3 + 3 * a + c]
                            * gl[c, d]
                            * params[oc + 3 + 3 * b + d]
                        )
                wm[a, b] = f * v
        for a in range(3):
            ul[a] = uf[a]
    else:
        for a in range(3):
            for b in range(3):
                wm[a, b] = f * ((1.0 if a == b else 0.0) - ul[a] * ul[b]) / length
    _accumulate_pair(f, ul, u, jp, wm, gp, hpp)
    return f * length


# ------------------------------------------------------------------ contact
@jit(inline="always")
def _screen(params, o, s, pu, pv, dv):
    """True when the point ``s`` (patella frame) lies inside the fitted region and
    under the surface; leaves the powers in ``pu``, ``pv`` and ``P`` in ``dv[0]``."""
    ow = o + H_WIN
    ry = (s[1] - params[ow]) / params[ow + 2]
    rz = (s[2] - params[ow + 1]) / params[ow + 3]
    if ry * ry + rz * rz >= 1.0:
        return False  # outside the fitted region: W = 0
    _powers(params, o, s[1], s[2], pu, pv)
    dv[0] = _surface_value(params, o, pu, pv)
    return s[0] > dv[0]


@jit(inline="always")
def _powers(params, o, y, z, pu, pv):
    """``u^k``, ``v^k`` (k = 0..4) of the surface's scaled coordinates at (y, z)."""
    op = o + H_POLY
    sc = params[op + 2]
    u = (y - params[op]) / sc
    v = (z - params[op + 1]) / sc
    pu[0] = 1.0
    pv[0] = 1.0
    for k in range(1, POLY_DEG + 1):
        pu[k] = pu[k - 1] * u
        pv[k] = pv[k - 1] * v


@jit(inline="always")
def _surface_value(params, o, pu, pv):
    """The patellar surface ``P`` from the powers of :func:`_powers`."""
    k = o + H_POLY + 3
    val = 0.0
    for i in range(POLY_DEG + 1):
        for j in range(POLY_DEG + 1 - i):
            val += params[k] * pu[i] * pv[j]
            k += 1
    return val


@jit
def _surface(params, o, pu, pv, dv):
    """The surface's derivatives into ``dv``: P, Py, Pz, Pyy, Pyz, Pzz, Pyyy, Pyyz,
    Pyzz, Pzzz (from the powers of :func:`_powers`)."""
    for i in range(10):
        dv[i] = 0.0
    k = o + H_POLY + 3
    for i in range(POLY_DEG + 1):
        fi = float(i)
        for j in range(POLY_DEG + 1 - i):
            c = params[k]
            k += 1
            if c == 0.0:
                continue
            fj = float(j)
            dv[0] += c * pu[i] * pv[j]
            if i >= 1:
                dv[1] += c * fi * pu[i - 1] * pv[j]
            if j >= 1:
                dv[2] += c * fj * pu[i] * pv[j - 1]
            if i >= 2:
                dv[3] += c * fi * (fi - 1) * pu[i - 2] * pv[j]
            if i >= 1 and j >= 1:
                dv[4] += c * fi * fj * pu[i - 1] * pv[j - 1]
            if j >= 2:
                dv[5] += c * fj * (fj - 1) * pu[i] * pv[j - 2]
            if i >= 3:
                dv[6] += c * fi * (fi - 1) * (fi - 2) * pu[i - 3] * pv[j]
            if i >= 2 and j >= 1:
                dv[7] += c * fi * (fi - 1) * fj * pu[i - 2] * pv[j - 1]
            if i >= 1 and j >= 2:
                dv[8] += c * fi * fj * (fj - 1) * pu[i - 1] * pv[j - 2]
            if j >= 3:
                dv[9] += c * fj * (fj - 1) * (fj - 2) * pu[i] * pv[j - 3]
    sc = params[o + H_POLY + 2]
    s1, s2 = 1.0 / sc, 1.0 / (sc * sc)
    s3 = s1 * s2
    dv[1] *= s1
    dv[2] *= s1
    dv[3] *= s2
    dv[4] *= s2
    dv[5] *= s2
    for i in range(6, 10):
        dv[i] *= s3


@jit
def _window(params, o, y, z, w3):
    """The C1 window ``W`` over the fitted region and its derivatives in (y, z):
    ``w3`` = W, W_y, W_z, W_yy, W_yz, W_zz."""
    ow = o + H_WIN
    dy, dz = y - params[ow], z - params[ow + 1]
    ay2, az2 = params[ow + 2] ** 2, params[ow + 3] ** 2
    r0 = params[ow + 4] ** 2
    rho = dy * dy / ay2 + dz * dz / az2
    for i in range(6):
        w3[i] = 0.0
    if rho >= 1.0:
        return
    if rho <= r0:
        w3[0] = 1.0
        return
    span = 1.0 - r0
    x = (rho - r0) / span
    w3[0] = 1.0 - x * x * (3.0 - 2.0 * x)
    d1 = -6.0 * x * (1.0 - x) / span
    d2 = -(6.0 - 12.0 * x) / (span * span)
    ry, rz = 2.0 * dy / ay2, 2.0 * dz / az2
    w3[1], w3[2] = d1 * ry, d1 * rz
    w3[3] = d2 * ry * ry + d1 * 2.0 / ay2
    w3[4] = d2 * ry * rz
    w3[5] = d2 * rz * rz + d1 * 2.0 / az2


@jit
def _point_energy(params, o, s, kappa, want, ge, he, wk):
    """Energy ``kappa W phi^2 / 2`` of a femoral point at ``s`` (patella frame) that
    :func:`_screen` found under the surface, its gradient ``ge`` (3) and Hessian
    ``he`` (3 x 3) in ``s``; returns (energy, phi)."""
    dv, w3, gd, gn, gp_, hd, hn, hp, pu, pv = wk
    d = s[0] - dv[0]  # the caller's screen left P in dv[0] and the powers in pu, pv
    _window(params, o, s[1], s[2], w3)
    if d > MAX_DEPTH_MM:
        return math.nan, d  # through the cartilage: not a contact state
    _surface(params, o, pu, pv, dv)
    py, pz, pyy, pyz, pzz = dv[1], dv[2], dv[3], dv[4], dv[5]
    nn = math.sqrt(1.0 + py * py + pz * pz)
    phi = d / nn
    w = w3[0]
    e = 0.5 * kappa * w * phi * phi
    if want == 0:
        return e, phi
    gd[0], gd[1], gd[2] = 1.0, -py, -pz
    gn[0], gn[1], gn[2] = 0.0, (py * pyy + pz * pyz) / nn, (py * pyz + pz * pzz) / nn
    for i in range(3):
        gp_[i] = gd[i] / nn - d * gn[i] / (nn * nn)
    gw0, gw1, gw2 = 0.0, w3[1], w3[2]
    ge[0] = kappa * (w * phi * gp_[0] + 0.5 * phi * phi * gw0)
    ge[1] = kappa * (w * phi * gp_[1] + 0.5 * phi * phi * gw1)
    ge[2] = kappa * (w * phi * gp_[2] + 0.5 * phi * phi * gw2)
    if want < 2:
        return e, phi
    for i in range(3):
        for j in range(3):
            hd[i, j] = 0.0
            hn[i, j] = 0.0
    hd[1, 1], hd[1, 2], hd[2, 2] = -pyy, -pyz, -pzz
    hd[2, 1] = hd[1, 2]
    ny, nz = gn[1], gn[2]
    hn[1, 1] = (pyy * pyy + py * dv[6] + pyz * pyz + pz * dv[7] - ny * ny) / nn
    hn[1, 2] = (pyy * pyz + py * dv[7] + pyz * pzz + pz * dv[8] - ny * nz) / nn
    hn[2, 2] = (pyz * pyz + py * dv[8] + pzz * pzz + pz * dv[9] - nz * nz) / nn
    hn[2, 1] = hn[1, 2]
    n2, n3 = nn * nn, nn * nn * nn
    for i in range(3):
        for j in range(3):
            hp[i, j] = (
                hd[i, j] / nn
                - (gd[i] * gn[j] + gn[i] * gd[j]) / n2
                - d * hn[i, j] / n2
                + 2.0 * d * gn[i] * gn[j] / n3
            )
    gw = (gw0, gw1, gw2)
    hw = ((0.0, 0.0, 0.0), (0.0, w3[3], w3[4]), (0.0, w3[4], w3[5]))
    for i in range(3):
        for j in range(3):
            he[i, j] = kappa * (
                w * (gp_[i] * gp_[j] + phi * hp[i, j])
                + phi * (gp_[i] * gw[j] + gw[i] * gp_[j])
                + 0.5 * phi * phi * hw[i][j]
            )
    return e, phi


@jit
def _contact(params, o, rp, tp, want, gp, hpp, out, wk):
    """Energy of the patellofemoral contact; adds its gradient and Hessian in the
    patella's coordinates; ``out`` receives the contact force, depth and count."""
    v3, m3, pwk = wk
    s, v, ge, gf, fsum, cw = v3[0], v3[1], v3[2], v3[3], v3[4], v3[5]
    he, hf, jm = m3[0], m3[1], m3[2]
    nb, nq = int(params[o + H_NB]), int(params[o + H_NQ])
    op = o + HEAD + B_SIZE * nb + Q_SIZE * nq
    n_pts = int(params[o + H_NP])
    kf = params[o + H_KF]
    oc = o + H_CULL
    for i in range(3):
        cw[i] = (
            tp[i]
            + rp[i, 0] * params[oc]
            + rp[i, 1] * params[oc + 1]
            + rp[i, 2] * params[oc + 2]
        )
        fsum[i] = 0.0
    rc2 = params[oc + 3] ** 2
    e = 0.0
    deepest = 0.0
    n_in = 0
    for k in range(n_pts):
        ok = op + PT_SIZE * k
        e0 = params[ok] - cw[0]
        e1 = params[ok + 1] - cw[1]
        e2 = params[ok + 2] - cw[2]
        if e0 * e0 + e1 * e1 + e2 * e2 > rc2:
            continue
        for i in range(3):
            v[i] = params[ok + i] - tp[i]
        s[0] = rp[0, 0] * v[0] + rp[1, 0] * v[1] + rp[2, 0] * v[2]
        if s[0] <= params[o + H_XMIN]:
            continue
        s[1] = rp[0, 1] * v[0] + rp[1, 1] * v[1] + rp[2, 1] * v[2]
        s[2] = rp[0, 2] * v[0] + rp[1, 2] * v[1] + rp[2, 2] * v[2]
        if not _screen(params, o, s, pwk[8], pwk[9], pwk[0]):
            continue
        ek, phi = _point_energy(params, o, s, kf * params[ok + 3], want, ge, he, pwk)
        if ek == 0.0:
            continue
        if not math.isfinite(ek):
            return math.nan
        e += ek
        n_in += 1
        deepest = max(deepest, phi)
        if want == 0:
            continue
        for i in range(3):
            gf[i] = rp[i, 0] * ge[0] + rp[i, 1] * ge[1] + rp[i, 2] * ge[2]
            fsum[i] += gf[i]
        _chain_point(gf, he, hf, jm, v, rp, want, gp, hpp)
    out[O_PF] = math.sqrt(fsum[0] ** 2 + fsum[1] ** 2 + fsum[2] ** 2)
    out[O_DEPTH] = deepest
    out[O_NPTS] = n_in
    return e


@jit
def _chain_point(gf, he, hf, jm, v, rp, want, gp, hpp):
    """A femoral point's gradient ``gf`` (femoral frame) and Hessian ``he`` (patella
    frame) carried to the patella's coordinates through ``w = exp(-[w]) (f - t)``:
    ``dw/dw_a = v x e_a``, ``dw/dt = -I``."""
    # jm: d w / d p (3 x 6)
    jm[0, 0], jm[1, 0], jm[2, 0] = 0.0, v[2], -v[1]
    jm[0, 1], jm[1, 1], jm[2, 1] = -v[2], 0.0, v[0]
    jm[0, 2], jm[1, 2], jm[2, 2] = v[1], -v[0], 0.0
    for i in range(3):
        for j in range(3):
            jm[i, 3 + j] = -1.0 if i == j else 0.0
    for a in range(6):
        gp[a] += gf[0] * jm[0, a] + gf[1] * jm[1, a] + gf[2] * jm[2, a]
    if want < 2:
        return
    # H in the femoral frame: R he R^T
    for i in range(3):
        for j in range(3):
            s = 0.0
            for a in range(3):
                for b in range(3):
                    s += rp[i, a] * he[a, b] * rp[j, b]
            hf[i, j] = s
    for a in range(6):
        for b in range(a, 6):
            s = 0.0
            for i in range(3):
                s += jm[i, a] * (
                    hf[i, 0] * jm[0, b] + hf[i, 1] * jm[1, b] + hf[i, 2] * jm[2, b]
                )
            hpp[a, b] += s
            if b != a:
                hpp[b, a] += s
    _add_rot_curvature(hpp, 1.0, gf, v)
    # d2w / dw_a dt_j = e_a x e_j: gf . (e_a x e_j) = eps_ajk gf_k
    for a in range(3):
        for j in range(3):
            if a == j:
                continue
            k = 3 - a - j
            sign = 1.0 if (j - a) % 3 == 1 else -1.0
            val = sign * gf[k]
            hpp[a, 3 + j] += val
            hpp[3 + j, a] += val


# ------------------------------------------------------------------ the potential
@jit
def make_ws():
    """Work arrays of the patella: accumulators (gp, hpp, gq, hqq, hpq), the state
    pair (trial), scratch vectors and matrices, and the outputs."""
    acc = (
        np.zeros(6),
        np.zeros((6, 6)),
        np.zeros(5),
        np.zeros((5, 5)),
        np.zeros((6, 5)),
    )
    bwk = (
        np.zeros((11, 3)),
        np.zeros((3, 6)),
        np.zeros((3, 5)),
        np.zeros((3, 3)),
        np.zeros((3, 3)),
    )
    pwk = (
        np.zeros(10),
        np.zeros(6),
        np.zeros(3),
        np.zeros(3),
        np.zeros(3),
        np.zeros((3, 3)),
        np.zeros((3, 3)),
        np.zeros((3, 3)),
        np.zeros(POLY_DEG + 1),
        np.zeros(POLY_DEG + 1),
    )
    cwk = (np.zeros((6, 3)), np.zeros((3, 3, 6)), pwk)
    nwk = (
        np.zeros((6, 6)),
        np.zeros((6, 6)),
        np.zeros((6, 6)),
        np.zeros((8, 6)),
        np.zeros((4, 3, 3)),
    )
    return acc, bwk, cwk, nwk, np.zeros(OUT_SIZE)


@jit
def energy(params, o, alpha, state, tib, want, ws):
    """``V_p`` at the patella pose ``state`` (rotation vector, translation) with the
    tibia at ``tib`` (its rotations and translation); gradient and Hessian (want >= 1,
    2) into the accumulators of ``ws``, tibial terms included."""
    acc, bwk, cwk, nwk, out = ws
    gp, hpp, gq, hqq, hpq = acc
    for a in range(6):
        gp[a] = 0.0
        for b in range(6):
            hpp[a, b] = 0.0
        for b in range(5):
            hpq[a, b] = 0.0
    for a in range(5):
        gq[a] = 0.0
        for b in range(5):
            hqq[a, b] = 0.0
    rp = nwk[4][0]
    rotvec_matrix(state[0:3], rp)
    tp = state[3:6]
    e = 0.0
    pt = 0.0
    nb = int(params[o + H_NB])
    for i in range(nb):
        ob = o + HEAD + B_SIZE * i
        eb, f = _bundle(params, ob, rp, tp, tib, want, acc, bwk)
        e += eb
        if params[ob] == B_TIBIA:
            pt += f
    fq = quadriceps_force(params, o, alpha)
    for i in range(int(params[o + H_NQ])):
        oq = o + HEAD + B_SIZE * nb + Q_SIZE * i
        e += _quadriceps(params, oq, fq, rp, tp, want, gp, hpp, bwk)
    e += _contact(params, o, rp, tp, want, gp, hpp, out, cwk)
    out[O_PT] = pt
    out[O_QUAD] = fq
    for i in range(6):
        out[O_POSE + i] = state[i]
    return e


@jit
def _scaled(gp):
    s = 0.0
    for a in range(6):
        v = gp[a] / SCALE_MM if a < 3 else gp[a]
        s = max(s, abs(v))
    return s


@jit
def solve(params, o, alpha, state, tib, ws):
    """Minimise ``V_p`` over the patella's pose from ``state`` (in place): Newton with
    a Levenberg shift and a backtracking line search. Returns (converged, energy);
    on convergence the accumulators hold the derivatives at the solution."""
    acc, _, _, nwk, out = ws
    gp, hpp = acc[0], acc[1]
    hs, lo, _, vv, m = nwk
    step, trial, rhs = vv[0], vv[1], vv[2]
    tol = TOL * (1.0 + quadriceps_force(params, o, alpha) / 100.0)
    e = energy(params, o, alpha, state, tib, 2, ws)
    for it in range(MAX_ITER + 1):
        gn = _scaled(gp)
        out[O_ITER] = it
        if gn < tol:
            return True, e
        if it == MAX_ITER or not math.isfinite(e):
            break
        dmax = 0.0
        for a in range(6):
            sa = SCALE_MM if a < 3 else 1.0
            rhs[a] = -gp[a] / sa
            for b in range(6):
                sb = SCALE_MM if b < 3 else 1.0
                hs[a, b] = hpp[a, b] / (sa * sb)
            dmax = max(dmax, abs(hs[a, a]))
        mu = 0.0
        while True:
            for a in range(6):
                sa = SCALE_MM if a < 3 else 1.0
                hs[a, a] = hpp[a, a] / (sa * sa) + mu
            if cholesky(hs, 6, lo):
                break
            mu = max(10.0 * mu, 1e-6 * dmax + 1e-9)
            if mu > 1e12 * (dmax + 1.0):
                return False, e
        cholesky_solve(lo, 6, rhs, step)
        sn = 0.0
        for a in range(6):
            sn = max(sn, abs(step[a]))
        if sn > MAX_STEP_MM:
            for a in range(6):
                step[a] *= MAX_STEP_MM / sn
        slope = 0.0
        for a in range(6):
            slope -= rhs[a] * step[a]
            if a < 3:
                step[a] /= SCALE_MM
        lam = 1.0
        accepted = False
        for _ in range(30):
            for a in range(6):
                trial[a] = state[a]
                rhs[a] = lam * step[a]
            _apply_step(trial, rhs, m[1:4])
            et = energy(params, o, alpha, trial, tib, 0, ws)
            if math.isfinite(et) and et <= e + 1e-4 * lam * slope + 1e-12 * (
                abs(e) + 1.0
            ):
                accepted = True
                break
            lam *= 0.5
        if not accepted:
            return False, e
        for a in range(6):
            state[a] = trial[a]
        e = energy(params, o, alpha, state, tib, 2, ws)
    return False, e


@jit
def reduce(params, o, alpha, state, tib, g, h, want, ws):
    """The patella's reduced potential at the tibia's pose ``tib``: solves the
    patella (``state`` in place), adds ``dW/dq`` to ``g`` and (want >= 2) the Schur
    complement ``V_qq - V_qp V_pp^-1 V_pq`` to ``h``. Returns W (NaN when the patella
    finds no stable equilibrium)."""
    ok, e = solve(params, o, alpha, state, tib, ws)
    if not ok:
        return math.nan
    acc, _, _, nwk, _ = ws
    _, hpp, gq, hqq, hpq = acc
    if want >= 1:
        for j in range(5):
            g[j] += gq[j]
    if want < 2:
        return e
    lo, col = nwk[1], nwk[3][3]
    if not cholesky(hpp, 6, lo):
        return math.nan
    for b in range(5):
        for a in range(6):
            col[a] = hpq[a, b]
        cholesky_solve(lo, 6, col, col)
        for c in range(5):
            s = 0.0
            for a in range(6):
                s += hpq[a, c] * col[a]
            h[c, b] += hqq[c, b] - s
    return e


@jit
def load_state(uw, row, st):
    """The patella's state from the rows of ``uw`` from ``row`` on (two per row)."""
    for i in range(STATE_SIZE):
        st[i] = uw[row + i // 2, i % 2]


@jit
def store_state(st, uw, row):
    for i in range(STATE_SIZE):
        uw[row + i // 2, i % 2] = st[i]


@jit
def start_state(params, o, uw, row):
    """The block's starting pose into ``uw``."""
    for i in range(STATE_SIZE):
        uw[row + i // 2, i % 2] = params[o + H_POSE0 + i]
