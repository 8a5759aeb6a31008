"""Compiled quasi-static contact solver (one model's flexion path per call; batch loop).

Right-knee convention throughout (left knees are mirrored before packing). Unknowns per
frame, with flexion ``alpha`` imposed:

* ``q = (beta, gamma, tx, ty, tz)``: adduction, internal rotation (rad) and the tibial
  origin in the femoral frame (mm); the tibia's rotation is
  ``R = Rz(-alpha) Rx(beta) Ry(gamma)`` (:mod:`condyle.geometry.frames`);
* ``lam[k]``: normal force of contact k (N, >= 0 when active);
* ``delta[k]``: displacement of the meniscal point k in the tibial frame (mm);
* ``mu[j]``: tension of isometric fibre j (N).

Equations (the KKT conditions of the potential below under the contact constraints):

* equilibrium ``dV/dq - sum_k lam_k dg_k/dq - sum_j mu_j dh_j/dq = 0`` (5);
* meniscus ``delta_k - lam_k C_k R^T grad g_k(x_k) = 0`` (3 per contact; ``C`` the
  diagonal compliance, 0 for a rigid point);
* contact ``g_k(x_k) = 0`` for an active contact, ``lam_k = 0`` for a released one, with
  ``x_k = R (P_k + delta_k) + t`` and ``g = G / |grad G|`` the first-order signed
  distance to the condyle's ellipsoid ``G = ((x - c)^T M (x - c) - 1) / 2``;
* isometric fibres ``h_j = |x_F - x_T| - L_j = 0``.

``V`` = load potential ``-F . (R A + t) - M_add beta - M_rot gamma`` (``F`` fixed in the
femoral frame within a frame) + mediolateral spring ``k (tz - n)^2 / 2`` + ligament
strain energies (Blankevoort). The meniscal springs' energy ``delta^T C^-1 delta / 2``
enters through the meniscus equations.

Newton's method with analytic derivatives, the meniscal displacements eliminated per
contact (3x3 blocks), a (5 + 4 + n_iso) dense solve with row/column scaling, and a
backtracking line search. Stability: the reduced Hessian of the Lagrangian on the
tangent space of the active constraints, obtained by eliminating the meniscal points
and elastic contacts (Schur complements; an elastic contact acts as a normal spring)
and restricting to the null space of the rigid contacts and isometric fibres; its
smallest eigenvalue by Jacobi rotations warm-started from the previous frame's
eigenvectors, finished by a second-order perturbation estimate once its error bound is
negligible.

Continuation along the flexion grid: a cubic Lagrange predictor through the last four
accepted states (fewer after an active-set change or a path reversal) leaves about 1.3
Newton iterations per frame. On the hot path the kernels pass borrowed array views (no
reference counting, see ``_borrow``): the atomic reference counts of ordinary arrays
cost more than the arithmetic.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic, overload

from condyle._numba import jit

# ---- packed model layout (right-knee convention) -----------------------------------
P_COND = 0  # 2 x [xc, yc, z, a, b, c, theta_rad]
COND_SIZE = 7
P_HORN = 14  # 4 x [x, y, z, cx, cy, cz] (compliance mm/N, 0 = rigid)
HORN_SIZE = 6
P_LOAD = 38  # [Fx, Fy, Fz (tibial reference frame), Ax, Ay, Az, M_add, M_rot]
P_ML = 46  # [k, neutral]
P_REF = 48  # [tx0, ty0, tz0]
P_NLIG = 51
P_LIG = 52  # n x [fx, fy, fz, tx, ty, tz, k, eps_l, L0, iso, L_iso]
LIG_SIZE = 11
HORN_CONDYLE = (0, 0, 1, 1)

# ---- frame status codes (names and messages in condyle.solver.outputs) -----------
from condyle.solver.outputs import (  # noqa: E402  (the status codes, defined once)
    ST_ACTIVE_SET,
    ST_AFTER_FOLD,
    ST_BAD_START,
    ST_FOLD,
    ST_LOST_CONTACT,
    ST_NO_CONVERGENCE,
    ST_OK,
    ST_UNSTABLE,
)

L_SCALE = 20.0  # mm: rotations are scaled to arc lengths at this radius
MAX_NEWTON = 40
N_BACKTRACK = 6  # line-search trials per Newton iteration (full step, then halvings)
TOL_RES = 1e-10  # scaled residual (mm; forces as fractions of the load)
N_HIST = 4  # accepted states kept for the predictor (Lagrange extrapolation, cubic)


# ------------------------------------------------------------ borrowed array views
# Every array that crosses a kernel call is reference counted with an atomic
# increment/decrement; on the hot path (a few thousand array hand-overs per model) that
# cost more than the arithmetic. The solver therefore works on borrowed views (no
# reference count) of arrays whose owners are kept alive by the caller for the whole
# call: ``solve_path`` and ``solve_batch`` below.
@intrinsic
def _as_pointer(typingctx, addr):
    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return types.voidptr(types.uintp), codegen


@jit(py_func=lambda a: a)
def _borrow(a):
    """A float64 view of ``a`` without a reference count (``a`` must outlive it and be
    C-contiguous: the view is rebuilt from the data pointer and the shape)."""
    if not a.flags.c_contiguous:
        raise ValueError("solver arrays must be C-contiguous")
    return numba.carray(_as_pointer(a.ctypes.data), a.shape, np.float64)


@jit(py_func=lambda a: a)
def _borrow_bool(a):
    if not a.flags.c_contiguous:
        raise ValueError("solver arrays must be C-contiguous")
    return numba.carray(_as_pointer(a.ctypes.data), a.shape, np.bool_)


@jit(py_func=lambda a: a)
def _borrow_int(a):
    if not a.flags.c_contiguous:
        raise ValueError("solver arrays must be C-contiguous")
    return numba.carray(_as_pointer(a.ctypes.data), a.shape, np.int64)


# ------------------------------------------------------------------ small linalg
@jit
def _lu_solve(a, b, n):
    """Solve a x = b (n x n, partial pivoting); a and b are overwritten. Returns ok."""
    for k in range(n):
        p = k
        amax = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > amax:
                amax = abs(a[i, k])
                p = i
        if amax < 1e-300 or not math.isfinite(amax):
            return False
        if p != k:
            for j in range(n):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
        inv = 1.0 / a[k, k]
        for i in range(k + 1, n):
            f = a[i, k] * inv
            if f != 0.0:
                a[i, k] = f
                for j in range(k + 1, n):
                    a[i, j] -= f * a[k, j]
                b[i] -= f * b[k]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= a[i, j] * b[j]
        b[i] = s / a[i, i]
    return True


@jit(inline="always")
def _inv3(m, out):
    det = (
        m[0, 0] * (m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1])
        - m[0, 1] * (m[1, 0] * m[2, 2] - m[1, 2] * m[2, 0])
        + m[0, 2] * (m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0])
    )
    if det == 0.0 or not math.isfinite(det):
        return False
    id_ = 1.0 / det
    out[0, 0] = (m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1]) * id_
    out[0, 1] = (m[0, 2] * m[2, 1] - m[0, 1] * m[2, 2]) * id_
    out[0, 2] = (m[0, 1] * m[1, 2] - m[0, 2] * m[1, 1]) * id_
    out[1, 0] = (m[1, 2] * m[2, 0] - m[1, 0] * m[2, 2]) * id_
    out[1, 1] = (m[0, 0] * m[2, 2] - m[0, 2] * m[2, 0]) * id_
    out[1, 2] = (m[0, 2] * m[1, 0] - m[0, 0] * m[1, 2]) * id_
    out[2, 0] = (m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0]) * id_
    out[2, 1] = (m[0, 1] * m[2, 0] - m[0, 0] * m[2, 1]) * id_
    out[2, 2] = (m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]) * id_
    return True


@jit
def _chol_pd(a, n, l):
    """True when the symmetric n x n matrix a is positive definite (a is not changed;
    ``l`` is a work array of at least n x n)."""
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= l[j, k] * l[j, k]
        if not s > 0.0:
            return False
        l[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s2 = a[i, j]
            for k in range(j):
                s2 -= l[i, k] * l[j, k]
            l[i, j] = s2 / l[j, j]
    return True


@jit
def _min_eig_sym_warm(a, n, m, v, w, warm):
    """Smallest eigenvalue of a symmetric n x n matrix by cyclic Jacobi started from
    the eigenvectors ``v`` of a nearby matrix (``warm``; otherwise from the identity).

    ``v`` (n x n, orthonormal columns) is updated to the eigenvectors of ``a``, ready
    for the next call; ``m`` and ``w`` are work arrays of at least n x n. Started near the
    answer, one or two sweeps replace the five or six of a cold start.
    """
    if n == 0:
        return np.inf
    if n == 1:
        v[0, 0] = 1.0
        return a[0, 0]
    if not warm:
        for i in range(n):
            for j in range(n):
                v[i, j] = 1.0 if i == j else 0.0
        for i in range(n):
            for j in range(n):
                m[i, j] = a[i, j]
    else:
        # m = V^T (a V), through w = a V in the spare columns of m's rows
        for k in range(n):
            for j in range(n):
                acc = 0.0
                for l in range(n):
                    acc += a[k, l] * v[l, j]
                w[k, j] = acc
        for i in range(n):
            for j in range(i, n):
                acc = 0.0
                for k in range(n):
                    acc += v[k, i] * w[k, j]
                m[i, j] = acc
                m[j, i] = acc
    for _ in range(30):
        off = 0.0
        for p in range(n):
            for q in range(p + 1, n):
                off += m[p, q] * m[p, q]
        d2 = sum_diag2(m, n)
        if off < 1e-18 * d2 + 1e-300:
            break
        if off < 1e-10 * d2:
            # nearly diagonal: second-order perturbation of the smallest diagonal
            # entry, accepted when its error bound (||E||^3 / gap^2) is negligible
            lo = 0
            for i in range(1, n):
                if m[i, i] < m[lo, lo]:
                    lo = i
            gap = np.inf
            corr = 0.0
            for j in range(n):
                if j != lo:
                    dj = m[lo, lo] - m[j, j]
                    gap = min(gap, abs(dj))
                    corr += m[lo, j] * m[lo, j] / dj
            if gap * gap > 0.0 and off * math.sqrt(off) / (gap * gap) < 1e-12 * math.sqrt(
                d2
            ):
                return m[lo, lo] + corr
        for p in range(n):
            for q in range(p + 1, n):
                if abs(m[p, q]) < 1e-300:
                    continue
                theta = 0.5 * (m[q, q] - m[p, p]) / m[p, q]
                t = (1.0 if theta >= 0 else -1.0) / (
                    abs(theta) + math.sqrt(theta * theta + 1.0)
                )
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):
                    mkp = m[k, p]
                    mkq = m[k, q]
                    m[k, p] = c * mkp - s * mkq
                    m[k, q] = s * mkp + c * mkq
                for k in range(n):
                    mpk = m[p, k]
                    mqk = m[q, k]
                    m[p, k] = c * mpk - s * mqk
                    m[q, k] = s * mpk + c * mqk
                for k in range(n):
                    vkp = v[k, p]
                    vkq = v[k, q]
                    v[k, p] = c * vkp - s * vkq
                    v[k, q] = s * vkp + c * vkq
    e = m[0, 0]
    for i in range(1, n):
        e = min(e, m[i, i])
    return e


@jit
def sum_diag2(m, n):
    s = 0.0
    for i in range(n):
        s += m[i, i] * m[i, i]
    return s


# ---------------------------------------------------------------------- rotations
@jit(inline="always")
def _rz_apply(cz, sz, m, out):
    """out = Rz m for Rz = [[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]] (m given row-wise)."""
    for j in range(3):
        out[0, j] = cz * m[0][j] - sz * m[1][j]
        out[1, j] = sz * m[0][j] + cz * m[1][j]
        out[2, j] = m[2][j]


@jit(inline="always")
def rotations(alpha, beta, gamma, rz, r, rb, rg, rbb, rbg, rgg):
    """R = Rz(-alpha) Rx(beta) Ry(gamma) and its first and second derivatives in
    (beta, gamma), in closed form; rz receives Rz(-alpha)."""
    cz, sz = math.cos(-alpha), math.sin(-alpha)
    cb, sb = math.cos(beta), math.sin(beta)
    cg, sg = math.cos(gamma), math.sin(gamma)
    rz[0, 0], rz[0, 1], rz[0, 2] = cz, -sz, 0.0
    rz[1, 0], rz[1, 1], rz[1, 2] = sz, cz, 0.0
    rz[2, 0], rz[2, 1], rz[2, 2] = 0.0, 0.0, 1.0
    # Rx Ry and its derivatives (rows)
    _rz_apply(
        cz, sz, ((cg, 0.0, sg), (sb * sg, cb, -sb * cg), (-cb * sg, sb, cb * cg)), r
    )
    _rz_apply(
        cz, sz, ((0.0, 0.0, 0.0), (cb * sg, -sb, -cb * cg), (sb * sg, cb, -sb * cg)), rb
    )
    _rz_apply(
        cz, sz, ((-sg, 0.0, cg), (sb * cg, 0.0, sb * sg), (-cb * cg, 0.0, -cb * sg)), rg
    )
    _rz_apply(
        cz, sz, ((0.0, 0.0, 0.0), (-sb * sg, -cb, sb * cg), (cb * sg, -sb, -cb * cg)), rbb
    )
    _rz_apply(
        cz, sz, ((0.0, 0.0, 0.0), (cb * cg, 0.0, cb * sg), (sb * cg, 0.0, sb * sg)), rbg
    )
    _rz_apply(
        cz, sz, ((-cg, 0.0, -sg), (-sb * sg, 0.0, sb * cg), (cb * sg, 0.0, -cb * cg)), rgg
    )


@jit(inline="always")
def _point_derivs(p, r, rb, rg, rbb, rbg, rgg, t, x, dx, ddx):
    """x = R p + t; dx[:, j] = dx/dq_j (3x5); ddx[:, i, j] only for the rotations."""
    for i in range(3):
        x[i] = r[i, 0] * p[0] + r[i, 1] * p[1] + r[i, 2] * p[2] + t[i]
        dx[i, 0] = rb[i, 0] * p[0] + rb[i, 1] * p[1] + rb[i, 2] * p[2]
        dx[i, 1] = rg[i, 0] * p[0] + rg[i, 1] * p[1] + rg[i, 2] * p[2]
        dx[i, 2] = 0.0
        dx[i, 3] = 0.0
        dx[i, 4] = 0.0
        ddx[i, 0] = rbb[i, 0] * p[0] + rbb[i, 1] * p[1] + rbb[i, 2] * p[2]
        ddx[i, 1] = rbg[i, 0] * p[0] + rbg[i, 1] * p[1] + rbg[i, 2] * p[2]
        ddx[i, 2] = rgg[i, 0] * p[0] + rgg[i, 1] * p[1] + rgg[i, 2] * p[2]
    dx[0, 2] = 1.0
    dx[1, 3] = 1.0
    dx[2, 4] = 1.0


@jit
def condyle_matrix(params, k, mat, centre):
    """M = R D R^T of condyle k (D = diag(1/a^2, 1/b^2, 1/c^2)) and its centre."""
    o = P_COND + COND_SIZE * k
    xc, yc, z, a, b, c, th = (
        params[o],
        params[o + 1],
        params[o + 2],
        params[o + 3],
        params[o + 4],
        params[o + 5],
        params[o + 6],
    )
    ct, st = math.cos(th), math.sin(th)
    ia, ib, ic = 1.0 / (a * a), 1.0 / (b * b), 1.0 / (c * c)
    mat[0, 0] = ct * ct * ia + st * st * ib
    mat[0, 1] = ct * st * (ia - ib)
    mat[1, 0] = mat[0, 1]
    mat[1, 1] = st * st * ia + ct * ct * ib
    mat[0, 2] = 0.0
    mat[1, 2] = 0.0
    mat[2, 0] = 0.0
    mat[2, 1] = 0.0
    mat[2, 2] = ic
    centre[0] = xc
    centre[1] = yc
    centre[2] = z


@jit(inline="always")
def ellipsoid_distance(x, mat, mat2, centre, grad, hess, want_hess):
    """First-order signed distance g = G/|grad G| to the ellipsoid, its gradient and
    (``want_hess``) Hessian (3x3); ``mat2 = M M``. Returns g."""
    d0 = x[0] - centre[0]
    d1 = x[1] - centre[1]
    d2 = x[2] - centre[2]
    m0 = mat[0, 0] * d0 + mat[0, 1] * d1 + mat[0, 2] * d2
    m1 = mat[1, 0] * d0 + mat[1, 1] * d1 + mat[1, 2] * d2
    m2 = mat[2, 0] * d0 + mat[2, 1] * d1 + mat[2, 2] * d2
    gg = 0.5 * (d0 * m0 + d1 * m1 + d2 * m2 - 1.0)
    s2 = m0 * m0 + m1 * m1 + m2 * m2
    s = math.sqrt(s2)
    u0 = mat[0, 0] * m0 + mat[0, 1] * m1 + mat[0, 2] * m2
    u1 = mat[1, 0] * m0 + mat[1, 1] * m1 + mat[1, 2] * m2
    u2 = mat[2, 0] * m0 + mat[2, 1] * m1 + mat[2, 2] * m2
    is1 = 1.0 / s
    is3 = is1 * is1 * is1
    is5 = is3 * is1 * is1
    grad[0] = m0 * is1 - gg * u0 * is3
    grad[1] = m1 * is1 - gg * u1 * is3
    grad[2] = m2 * is1 - gg * u2 * is3
    if want_hess:
        m = (m0, m1, m2)
        u = (u0, u1, u2)
        c3 = gg * is3
        c5 = 3.0 * gg * is5
        for i in range(3):
            for j in range(3):
                hess[i, j] = (
                    mat[i, j] * is1
                    - (m[i] * u[j] + u[i] * m[j]) * is3
                    - c3 * mat2[i, j]
                    + c5 * u[i] * u[j]
                )
    return gg * is1


# ---------------------------------------------------------------- the evaluation
@jit
def _blankevoort(eps, k, el):
    """(force, d force / d strain, energy / L0) of the Blankevoort law."""
    if eps <= 0.0:
        return 0.0, 0.0, 0.0
    if eps <= 2.0 * el:
        return 0.25 * k * eps * eps / el, 0.5 * k * eps / el, k * eps**3 / (12.0 * el)
    return (
        k * (eps - el),
        k,
        2.0 * k * el * el / 3.0 + 0.5 * k * ((eps - el) ** 2 - el * el),
    )


@jit
def evaluate(params, alpha, q, lam, mu, delta, active, jac, out):
    """Residuals and (``jac``) the reduced Newton system at one state.

    ``out`` is a tuple of arrays filled in place:
    ``(res_q(5), res_g(4), res_h(niso), res_d(4,3), x(4,3), g(4), w(4,3), e(4,3),
    E(4,3,5), f(4,3), A(4,5), Wm(4,3,5), Hqq(5,5), Hd(4,3,3), Dh(niso,5), Nmat, rhs)``.
    With ``jac`` the reduced matrix ``Nmat`` (unknowns dq(5), dlam(4), dmu) and ``rhs``
    are assembled (meniscal displacements eliminated: ``d delta_k = e_k + E_k dq +
    f_k dlam_k``).
    """
    (
        res_q,
        res_g,
        res_h,
        res_d,
        xs,
        gs,
        ws,
        es,
        Es,
        fs,
        As,
        Wms,
        hqq,
        hds,
        dh,
        nmat,
        rhs,
        rz,
        r,
        rb,
        rg,
        rbb,
        rbg,
        rgg,
        cmat,
        ccen,
        v3a,
        v3b,
        v3c,
        m35a,
        m35b,
        m33a,
        m33b,
        m33c,
        m33d,
        m33e,
        m33f,
        v5,
        cmat2,
    ) = out
    n_lig = int(params[P_NLIG])
    rotations(alpha, q[0], q[1], rz, r, rb, rg, rbb, rbg, rgg)
    t = q[2:5]
    # ---- load, springs, ligaments: gradient and Hessian of V ---------------------
    for i in range(5):
        res_q[i] = 0.0
        if jac:  # without jac the derivative arrays keep the last linearisation
            for j in range(5):
                hqq[i, j] = 0.0
    ol = P_LOAD
    fl = v3a
    for i in range(3):
        fl[i] = (
            rz[i, 0] * params[ol] + rz[i, 1] * params[ol + 1] + rz[i, 2] * params[ol + 2]
        )
    ap = params[ol + 3 : ol + 6]
    xa = v3b
    dxa = m35a
    ddxa = m33a
    _point_derivs(ap, r, rb, rg, rbb, rbg, rgg, t, xa, dxa, ddxa)
    for j in range(5):
        res_q[j] -= fl[0] * dxa[0, j] + fl[1] * dxa[1, j] + fl[2] * dxa[2, j]
    if jac:
        hqq[0, 0] -= fl[0] * ddxa[0, 0] + fl[1] * ddxa[1, 0] + fl[2] * ddxa[2, 0]
        v = fl[0] * ddxa[0, 1] + fl[1] * ddxa[1, 1] + fl[2] * ddxa[2, 1]
        hqq[0, 1] -= v
        hqq[1, 0] -= v
        hqq[1, 1] -= fl[0] * ddxa[0, 2] + fl[1] * ddxa[1, 2] + fl[2] * ddxa[2, 2]
    res_q[0] -= params[ol + 6]
    res_q[1] -= params[ol + 7]
    kml = params[P_ML]
    res_q[4] += kml * (t[2] - params[P_ML + 1])
    if jac:
        hqq[4, 4] += kml
    xt = v3b
    dxt = m35a
    ddxt = m33a
    dl = v5
    i_iso = 0
    for li in range(n_lig):
        o = P_LIG + LIG_SIZE * li
        _point_derivs(params[o + 3 : o + 6], r, rb, rg, rbb, rbg, rgg, t, xt, dxt, ddxt)
        d0 = params[o] - xt[0]
        d1 = params[o + 1] - xt[1]
        d2 = params[o + 2] - xt[2]
        length = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        u0, u1, u2 = d0 / length, d1 / length, d2 / length
        for j in range(5):
            dl[j] = -(u0 * dxt[0, j] + u1 * dxt[1, j] + u2 * dxt[2, j])
        iso = params[o + 9] > 0.5
        if iso:
            coef = -mu[i_iso]  # Lagrangian term -mu h
            res_h[i_iso] = length - params[o + 10]
            if jac:
                for j in range(5):
                    dh[i_iso, j] = dl[j]
            fd = 0.0
        else:
            l0 = params[o + 8]
            eps = (length - l0) / l0
            coef, fd, _ = _blankevoort(eps, params[o + 6], params[o + 7])
            fd /= l0
        for j in range(5):
            res_q[j] += coef * dl[j]
        if jac:
            for i in range(5):
                for j in range(5):
                    dxi = (
                        dxt[0, i] * dxt[0, j]
                        + dxt[1, i] * dxt[1, j]
                        + dxt[2, i] * dxt[2, j]
                    )
                    ui = u0 * dxt[0, i] + u1 * dxt[1, i] + u2 * dxt[2, i]
                    uj = u0 * dxt[0, j] + u1 * dxt[1, j] + u2 * dxt[2, j]
                    d2l = (dxi - ui * uj) / length
                    if i < 2 and j < 2:
                        kk = i + j  # 0: bb, 1: bg, 2: gg
                        d2l -= u0 * ddxt[0, kk] + u1 * ddxt[1, kk] + u2 * ddxt[2, kk]
                    hqq[i, j] += fd * dl[i] * dl[j] + coef * d2l
        if iso:
            i_iso += 1
    n_iso = i_iso
    # ---- contacts ---------------------------------------------------------------
    p = v3b
    dxk = m35a
    ddxk = m33a
    grad = v3c
    hess = m33b
    mtmp = m33c
    minv = m33d
    hdx = m35b
    sh = m33e
    rh = m33f
    for k in range(4):
        oh = P_HORN + HORN_SIZE * k
        ck = HORN_CONDYLE[k]
        for i in range(3):
            p[i] = params[oh + i] + delta[k, i]
        _point_derivs(p, r, rb, rg, rbb, rbg, rgg, t, xs[k], dxk, ddxk)
        g = ellipsoid_distance(xs[k], cmat[ck], cmat2[ck], ccen[ck], grad, hess, jac)
        gs[k] = g
        act = active[k]
        lk = lam[k]
        comp = params[oh + 3 : oh + 6]
        # w = R^T grad g (tibial frame) and A = dg/dq; the meniscus and equilibrium
        # residuals
        for i in range(3):
            wi = r[0, i] * grad[0] + r[1, i] * grad[1] + r[2, i] * grad[2]
            res_d[k, i] = delta[k, i] - (lk * comp[i] * wi if act else 0.0)
            if jac:
                ws[k, i] = wi
        for j in range(5):
            aj = grad[0] * dxk[0, j] + grad[1] * dxk[1, j] + grad[2] * dxk[2, j]
            res_q[j] -= lk * aj
            if jac:
                As[k, j] = aj
        res_g[k] = g if act else lk
        if not jac:
            continue
        # dx = [dx_rot | I] (two rotations, three translations), so
        # hess dx = [hess dx_rot | hess]; only the rotational columns are computed
        for i in range(3):
            for j in range(2):
                hdx[i, j] = (
                    hess[i, 0] * dxk[0, j]
                    + hess[i, 1] * dxk[1, j]
                    + hess[i, 2] * dxk[2, j]
                )
            for j in range(3):
                hdx[i, 2 + j] = hess[i, j]
        # Hqq -= lam (dx^T hess dx + grad . ddx), by blocks (hess is symmetric)
        for i in range(2):
            for j in range(2):
                v = dxk[0, i] * hdx[0, j] + dxk[1, i] * hdx[1, j] + dxk[2, i] * hdx[2, j]
                kk = i + j
                v += grad[0] * ddxk[0, kk] + grad[1] * ddxk[1, kk] + grad[2] * ddxk[2, kk]
                hqq[i, j] -= lk * v
            for j in range(3):
                v = lk * hdx[j, i]
                hqq[i, 2 + j] -= v
                hqq[2 + j, i] -= v
        for i in range(3):
            for j in range(3):
                hqq[2 + i, 2 + j] -= lk * hess[i, j]
        # R^T hess (3x3): the translational columns of W and half of S
        for i in range(3):
            for j in range(3):
                rh[i, j] = (
                    r[0, i] * hess[0, j] + r[1, i] * hess[1, j] + r[2, i] * hess[2, j]
                )
        # W = d w / d q (3x5): R_j^T grad + R^T hess dx_j
        for i in range(3):
            for j in range(2):
                v = r[0, i] * hdx[0, j] + r[1, i] * hdx[1, j] + r[2, i] * hdx[2, j]
                if j == 0:
                    v += rb[0, i] * grad[0] + rb[1, i] * grad[1] + rb[2, i] * grad[2]
                else:
                    v += rg[0, i] * grad[0] + rg[1, i] * grad[1] + rg[2, i] * grad[2]
                Wms[k, i, j] = v
            for j in range(3):
                Wms[k, i, 2 + j] = rh[i, j]
        # S = R^T hess R (3x3)
        for i in range(3):
            for j in range(3):
                sh[i, j] = rh[i, 0] * r[0, j] + rh[i, 1] * r[1, j] + rh[i, 2] * r[2, j]
                hds[k, i, j] = sh[i, j]
        # meniscus block M = I - lam C S (only for active elastic contacts)
        for i in range(3):
            for j in range(3):
                mtmp[i, j] = (1.0 if i == j else 0.0) - (
                    lk * comp[i] * sh[i, j] if act else 0.0
                )
        if not _inv3(mtmp, minv):
            for i in range(3):
                for j in range(3):
                    minv[i, j] = 1.0 if i == j else 0.0
        for i in range(3):
            es[k, i] = 0.0
            fs[k, i] = 0.0
            for j in range(5):
                Es[k, i, j] = 0.0
        if act:
            for i in range(3):
                acc_e = 0.0
                acc_f = 0.0
                for m in range(3):
                    acc_e -= minv[i, m] * res_d[k, m]
                    acc_f += minv[i, m] * comp[m] * ws[k, m]
                es[k, i] = acc_e
                fs[k, i] = acc_f
                for j in range(5):
                    acc = 0.0
                    for m in range(3):
                        acc += minv[i, m] * comp[m] * Wms[k, m, j]
                    Es[k, i, j] = lk * acc
        else:
            for i in range(3):
                es[k, i] = -res_d[k, i]
    if not jac:
        return n_iso
    # ---- assemble the reduced system -------------------------------------------
    nn = 9 + n_iso
    for i in range(nn):
        rhs[i] = 0.0
        for j in range(nn):
            nmat[i, j] = 0.0
    for i in range(5):
        rhs[i] = -res_q[i]
        for j in range(5):
            nmat[i, j] = hqq[i, j]
    for k in range(4):
        lk = lam[k]
        # q rows: - lam W^T (e + E dq + f dlam) - A^T dlam
        for i in range(5):
            wt_e = 0.0
            wt_f = 0.0
            for m in range(3):
                wt_e += Wms[k, m, i] * es[k, m]
                wt_f += Wms[k, m, i] * fs[k, m]
            rhs[i] += lk * wt_e
            nmat[i, 5 + k] = -As[k, i] - lk * wt_f
            for j in range(5):
                acc = 0.0
                for m in range(3):
                    acc += Wms[k, m, i] * Es[k, m, j]
                nmat[i, j] -= lk * acc
        # contact / release rows
        if active[k]:
            we = 0.0
            wf = 0.0
            for m in range(3):
                we += ws[k, m] * es[k, m]
                wf += ws[k, m] * fs[k, m]
            rhs[5 + k] = -res_g[k] - we
            nmat[5 + k, 5 + k] = wf
            for j in range(5):
                acc = 0.0
                for m in range(3):
                    acc += ws[k, m] * Es[k, m, j]
                nmat[5 + k, j] = As[k, j] + acc
        else:
            rhs[5 + k] = -lam[k]
            nmat[5 + k, 5 + k] = 1.0
    for ii in range(n_iso):
        rhs[9 + ii] = -res_h[ii]
        for j in range(5):
            nmat[9 + ii, j] = dh[ii, j]
            nmat[j, 9 + ii] = -dh[ii, j]
    return n_iso


@jit
def make_out(n_iso):
    nn = 9 + n_iso
    return (
        np.empty(5),
        np.empty(4),
        np.empty(max(n_iso, 1)),
        np.empty((4, 3)),
        np.empty((4, 3)),
        np.empty(4),
        np.empty((4, 3)),
        np.empty((4, 3)),
        np.empty((4, 3, 5)),
        np.empty((4, 3)),
        np.empty((4, 5)),
        np.empty((4, 3, 5)),
        np.empty((5, 5)),
        np.empty((4, 3, 3)),
        np.empty((max(n_iso, 1), 5)),
        np.empty((nn, nn)),
        np.empty(nn),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((2, 3, 3)),
        np.empty((2, 3)),
        np.empty(3),
        np.empty(3),
        np.empty(3),
        np.empty((3, 5)),
        np.empty((3, 5)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty(5),
        np.empty((2, 3, 3)),
    )


@jit
def prepare_out(params, out):
    """Per-model constants in the workspace: condyle matrices M, M^2 and centres."""
    cmat, ccen, cmat2 = out[24], out[25], out[-1]
    for k in range(2):
        condyle_matrix(params, k, cmat[k], ccen[k])
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for m in range(3):
                    acc += cmat[k, i, m] * cmat[k, m, j]
                cmat2[k, i, j] = acc


@jit
def count_iso(params):
    n = 0
    for li in range(int(params[P_NLIG])):
        if params[P_LIG + LIG_SIZE * li + 9] > 0.5:
            n += 1
    return n


# ------------------------------------------------------------------- scaled norm
@jit
def _scales(params, fscale):
    f = math.sqrt(params[P_LOAD] ** 2 + params[P_LOAD + 1] ** 2 + params[P_LOAD + 2] ** 2)
    return max(f, fscale)


@jit
def residual_norm(out, n_iso, active, lam, fref):
    """Scaled infinity norm: forces / F_ref, moments / (F_ref L), distances in mm."""
    res_q, res_g, res_h, res_d = out[0], out[1], out[2], out[3]
    m = 0.0
    for i in range(5):
        s = fref * L_SCALE if i < 2 else fref
        m = max(m, abs(res_q[i]) / s)
    for k in range(4):
        m = max(m, abs(res_g[k]) if active[k] else abs(lam[k]) / fref)
        for i in range(3):
            m = max(m, abs(res_d[k, i]))
    for ii in range(n_iso):
        m = max(m, abs(res_h[ii]))
    return m


# ------------------------------------------------------------------------ newton
@jit
def make_newton_ws(n_iso):
    nn = 9 + n_iso
    return (
        np.empty((nn, nn)),
        np.empty(nn),
        np.empty(5),
        np.empty(4),
        np.empty(max(n_iso, 1)),
        np.empty((4, 3)),
        np.empty(nn),
        np.empty((4, 3)),
    )


@jit
def newton(params, alpha, q, lam, mu, delta, active, out, n_iso, fref, max_iter, nws):
    """Newton with line search at fixed active set. Returns (converged, iterations,
    residual norm).

    Every trial point is evaluated with its derivatives: an accepted step (nearly
    always the full one) then needs no second evaluation, and the converged point
    carries the derivatives of its own linearisation, which the stability test uses.
    The backtracking stops at 1/32 of the Newton step (``N_BACKTRACK`` halvings): a
    direction that does not reduce the residual even then comes from a nearly singular
    Jacobian, and the continuation's step cutting (``_path``) is the better remedy.
    """
    nn = 9 + n_iso
    a, b, q0, l0, m0, d0, col, dd = nws
    for i in range(nn):
        col[i] = L_SCALE if i < 2 else (1.0 if i < 5 else fref)
    evaluate(params, alpha, q, lam, mu, delta, active, True, out)
    rn = residual_norm(out, n_iso, active, lam, fref)
    it = 0
    for it in range(1, max_iter + 1):
        if rn < TOL_RES:
            return True, it - 1, rn
        nmat, rhs = out[15], out[16]
        # scaling: columns by the variable scales, rows by the equation scales
        for i in range(nn):
            if i < 2:
                rs = 1.0 / (fref * L_SCALE)
            elif i < 5:
                rs = 1.0 / fref
            else:
                rs = 1.0
            b[i] = rhs[i] * rs
            for j in range(nn):
                a[i, j] = nmat[i, j] * rs * col[j]
        if not _lu_solve(a, b, nn):
            return False, it, rn
        for j in range(nn):
            b[j] *= col[j]
        # the meniscal step from the elimination (before the trial evaluations
        # overwrite the blocks)
        es, Es, fs = out[7], out[8], out[9]
        for k in range(4):
            for i in range(3):
                acc = es[k, i] + fs[k, i] * b[5 + k]
                for j in range(5):
                    acc += Es[k, i, j] * b[j]
                dd[k, i] = acc
        for i in range(5):
            q0[i] = q[i]
        for k in range(4):
            l0[k] = lam[k]
            for i in range(3):
                d0[k, i] = delta[k, i]
        for ii in range(n_iso):
            m0[ii] = mu[ii]
        step = 1.0
        ok = False
        for _ls in range(N_BACKTRACK):
            for i in range(5):
                q[i] = q0[i] + step * b[i]
            for k in range(4):
                lam[k] = l0[k] + step * b[5 + k]
                for i in range(3):
                    delta[k, i] = d0[k, i] + step * dd[k, i]
            for ii in range(n_iso):
                mu[ii] = m0[ii] + step * b[9 + ii]
            evaluate(params, alpha, q, lam, mu, delta, active, True, out)
            rn_new = residual_norm(out, n_iso, active, lam, fref)
            if (
                math.isfinite(rn_new) and rn_new < (1.0 - 1e-4 * step) * rn
            ) or rn_new < TOL_RES:
                ok = True
                break
            step *= 0.5
        if not ok:
            for i in range(5):
                q[i] = q0[i]
            for k in range(4):
                lam[k] = l0[k]
                for i in range(3):
                    delta[k, i] = d0[k, i]
            for ii in range(n_iso):
                mu[ii] = m0[ii]
            # the state is restored; the workspace keeps the last trial (callers do
            # not read it after a failure)
            return False, it, rn
        rn = rn_new
        if rn < TOL_RES:
            return True, it, rn
    return rn < TOL_RES, it, rn


# --------------------------------------------------------------------- stability
@jit
def _dot5(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4]


@jit
def make_stability_ws():
    return (
        np.empty((5, 5)),
        np.empty((9, 5)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((5, 3)),
        np.empty((5, 3)),
        np.empty(5),
        np.empty((5, 5)),
        np.empty(5),
        np.empty((5, 5)),
        np.empty((6, 6)),
        np.eye(5),
        np.zeros(1),
    )


@jit
def _orthogonalise(v, basis, nb):
    """v -= its projections on the first nb (orthonormal) rows of basis."""
    for b_ in range(nb):
        pr = _dot5(v, basis[b_])
        for j in range(5):
            v[j] -= pr * basis[b_, j]


@jit
def stability(params, lam, active, out, n_iso, sws):
    """(stable, min eigenvalue N/mm) of the reduced Hessian (module docstring).

    Rotations are scaled to arc lengths at L_SCALE so that the eigenvalue is a
    stiffness in N/mm.
    """
    hqq, hds, As, ws, Wms, dh = out[12], out[13], out[10], out[6], out[11], out[14]
    e, rows, kinv, hdd, hqd, hk, bvec, basis, vw, red, jac_m, eig_v, eig_state = sws
    for i in range(5):
        for j in range(5):
            e[i, j] = hqq[i, j]
    for i in range(5):
        for j in range(i + 1, 5):
            v = 0.5 * (e[i, j] + e[j, i])
            e[i, j] = v
            e[j, i] = v
    nr = 0
    for k in range(4):
        if not active[k]:
            continue
        oh = P_HORN + HORN_SIZE * k
        comp = params[oh + 3 : oh + 6]
        elastic = comp[0] > 0.0 and comp[1] > 0.0 and comp[2] > 0.0
        if not elastic:
            for j in range(5):
                rows[nr, j] = As[k, j]
            nr += 1
            continue
        lk = lam[k]
        for i in range(3):
            for j in range(3):
                hdd[i, j] = (1.0 / comp[i] if i == j else 0.0) - lk * hds[k, i, j]
        # symmetrise (S is symmetric up to rounding)
        for i in range(3):
            for j in range(i + 1, 3):
                v = 0.5 * (hdd[i, j] + hdd[j, i])
                hdd[i, j] = v
                hdd[j, i] = v
        if not _chol_pd(hdd, 3, jac_m):
            return False, -np.inf
        if not _inv3(hdd, kinv):
            return False, -np.inf
        for i in range(5):
            for m in range(3):
                hqd[i, m] = -lk * Wms[k, m, i]
        # S_qq -= H_qd K^-1 H_dq ; b = A^T - H_qd K^-1 w ; d = w^T K^-1 w
        kw0 = kinv[0, 0] * ws[k, 0] + kinv[0, 1] * ws[k, 1] + kinv[0, 2] * ws[k, 2]
        kw1 = kinv[1, 0] * ws[k, 0] + kinv[1, 1] * ws[k, 1] + kinv[1, 2] * ws[k, 2]
        kw2 = kinv[2, 0] * ws[k, 0] + kinv[2, 1] * ws[k, 1] + kinv[2, 2] * ws[k, 2]
        kw = (kw0, kw1, kw2)
        d = ws[k, 0] * kw0 + ws[k, 1] * kw1 + ws[k, 2] * kw2
        for i in range(5):
            bvec[i] = As[k, i] - (
                hqd[i, 0] * kw[0] + hqd[i, 1] * kw[1] + hqd[i, 2] * kw[2]
            )
        for i in range(5):
            for m in range(3):
                hk[i, m] = (
                    hqd[i, 0] * kinv[0, m]
                    + hqd[i, 1] * kinv[1, m]
                    + hqd[i, 2] * kinv[2, m]
                )
        for i in range(5):
            for j in range(5):
                acc = 0.0
                for m in range(3):
                    acc += hk[i, m] * hqd[j, m]
                e[i, j] += -acc + bvec[i] * bvec[j] / d
    for ii in range(n_iso):
        for j in range(5):
            rows[nr, j] = dh[ii, j]
        nr += 1
    # scale to s = (L beta, L gamma, t): e_s = D e D, rows_s = rows D
    for i in range(5):
        si = 1.0 / L_SCALE if i < 2 else 1.0
        for j in range(5):
            sj = 1.0 / L_SCALE if j < 2 else 1.0
            e[i, j] *= si * sj
        for r_ in range(nr):
            rows[r_, i] *= si
    # null space of the constraint rows (Gram-Schmidt); none: the whole space
    nrank = 0
    if nr > 0:
        for i in range(5):
            for j in range(5):
                basis[i, j] = 0.0
        nb = 0
        for r_ in range(nr):
            for j in range(5):
                vw[j] = rows[r_, j]
            _orthogonalise(vw, basis, nb)
            nv = math.sqrt(_dot5(vw, vw))
            if nv > 1e-10:
                for j in range(5):
                    basis[nb, j] = vw[j] / nv
                nb += 1
        nrank = nb
        for c_ in range(5):
            for j in range(5):
                vw[j] = 1.0 if j == c_ else 0.0
            _orthogonalise(vw, basis, nb)
            nv = math.sqrt(_dot5(vw, vw))
            if nv > 1e-8 and nb < 5:
                for j in range(5):
                    basis[nb, j] = vw[j] / nv
                nb += 1
    nz = 5 - nrank
    if nz <= 0:
        return True, np.inf  # fully constrained: kinematically determined
    if nrank == 0:
        for i in range(5):
            for j in range(5):
                red[i, j] = e[i, j]
    else:
        for i in range(nz):
            for j in range(nz):
                acc = 0.0
                for a_ in range(5):
                    za = basis[nrank + i, a_]
                    if za == 0.0:
                        continue
                    for b_ in range(5):
                        acc += za * e[a_, b_] * basis[nrank + j, b_]
                red[i, j] = acc
    # the eigenvectors move little from frame to frame: start from the last ones
    warm = eig_state[0] == nz
    eig_state[0] = nz
    lmin = _min_eig_sym_warm(red, nz, jac_m, eig_v, basis, warm)
    return lmin > 0.0, lmin


# -------------------------------------------------------------------- one frame
@jit
def solve_frame(params, alpha, q, lam, mu, delta, active, out, n_iso, fref, nws):
    """Newton plus active-set changes at one flexion. Returns (status, iterations, res).

    A contact whose force would pull is released (the most negative first); a released
    contact that penetrates is re-activated; the frame counts as converged only once
    the active set has settled.
    """
    total = 0
    rn = np.inf
    for _ in range(10):
        conv, it, rn = newton(
            params, alpha, q, lam, mu, delta, active, out, n_iso, fref, MAX_NEWTON, nws
        )
        total += it
        if not conv:
            n_act = 0
            for k in range(4):
                if active[k]:
                    n_act += 1
            return (ST_LOST_CONTACT if n_act < 3 else ST_NO_CONVERGENCE), total, rn
        gs = out[5]
        worst = -1
        wv = -1e-6 * fref
        for k in range(4):
            if active[k] and lam[k] < wv:
                wv = lam[k]
                worst = k
        if worst >= 0:
            active[worst] = False
            lam[worst] = 0.0
            continue
        pen = -1
        pv = -1e-6
        for k in range(4):
            if not active[k] and gs[k] < pv:
                pv = gs[k]
                pen = k
        if pen >= 0:
            active[pen] = True
            continue
        return ST_OK, total, rn
    return ST_ACTIVE_SET, total, rn


# -------------------------------------------------------- loads that vary by frame
# A load table gives each frame its own packed load (the 8 values at P_LOAD). Between
# frames the load changes first, at the previous frame's flexion, by continuation in a
# fraction s of the change (load_substeps equal steps, halved on failure), then the
# flexion changes at the new load. Both contact modes use these two helpers.
LOAD_STEP_N = 50.0  # largest force change per load substep (N)
LOAD_STEP_MM = 2.0  # largest change of the load's point per substep (mm)
LOAD_STEP_NMM = 1000.0  # largest moment change per substep (N mm)
MIN_LOAD_FRACTION = 1.0 / 4096.0  # the smallest load substep, as a fraction


@jit
def load_substeps(loads, f0, f1):
    """Equal substeps for the load change from frame ``f0`` to ``f1`` of ``loads``
    (rows of 8 packed values); 0 when the rows are equal."""
    n = 0.0
    for i in range(8):
        d = abs(loads[f1, i] - loads[f0, i])
        if i < 3:
            d /= LOAD_STEP_N
        elif i < 6:
            d /= LOAD_STEP_MM
        else:
            d /= LOAD_STEP_NMM
        n = max(n, d)
    if n == 0.0:
        return 0
    return max(1, int(math.ceil(n)))  # noqa: RUF046 (numba)


@jit
def set_frame_load(params, off, loads, f0, f1, s):
    """Write the load a fraction ``s`` of the way from row ``f0`` to row ``f1`` of
    ``loads`` into ``params[off : off + 8]``."""
    for i in range(8):
        params[off + i] = loads[f0, i] + s * (loads[f1, i] - loads[f0, i])


@jit
def _state_distance(q1, q2):
    return max(
        abs(q1[0] - q2[0]) * L_SCALE,
        abs(q1[1] - q2[1]) * L_SCALE,
        abs(q1[2] - q2[2]),
        abs(q1[3] - q2[3]),
        abs(q1[4] - q2[4]),
    )


@jit
def _load_phase(params, loads, f, n_sub, alpha, out, n_iso, nws, state, flags, jump_mm):
    """Continue the equilibrium at flexion ``alpha`` while the load goes from frame
    ``f - 1``'s row of ``loads`` to frame ``f``'s, in ``n_sub`` substeps (halved on a
    failure or a jump, down to MIN_LOAD_FRACTION). Returns (status, Newton iterations,
    residual, the new force scale)."""
    # the current state (updated in place) and its saved copy: ``_path``'s work arrays
    q, lam, mu, delta = state[0], state[1], state[2], state[3]
    sq, sl, sm, sd = state[4], state[5], state[6], state[7]
    active, sa = flags
    s_cur = 0.0
    hs = 1.0 / n_sub
    iters = 0
    rn = 0.0
    fref = _scales(params, 1.0)
    while s_cur < 1.0:
        s_new = 1.0 if s_cur + hs >= 1.0 - 1e-12 else s_cur + hs
        sq[:] = q
        sl[:] = lam
        sm[:n_iso] = mu[:n_iso]
        sd[:, :] = delta
        sa[:] = active
        set_frame_load(params, P_LOAD, loads, f - 1, f, s_new)
        fref = _scales(params, 1.0)
        st, it, rn = solve_frame(
            params, alpha, q, lam, mu, delta, active, out, n_iso, fref, nws
        )
        iters += it
        if st == ST_OK and _state_distance(q, sq) <= jump_mm:
            s_cur = s_new
            hs = min(2.0 * hs, 1.0 / n_sub)
            continue
        q[:] = sq
        lam[:] = sl
        mu[:n_iso] = sm[:n_iso]
        delta[:, :] = sd
        active[:] = sa
        if hs * 0.5 < MIN_LOAD_FRACTION:
            if st == ST_OK or st == ST_NO_CONVERGENCE:
                return ST_FOLD, iters, rn, fref
            return st, iters, rn, fref
        hs *= 0.5
    return ST_OK, iters, rn, fref


@jit
def _path(
    params,
    alphas,
    loads,
    max_step,
    min_step,
    jump_mm,
    jump_mm_per_rad,
    o_q,
    o_lam,
    o_mu,
    o_delta,
    o_x,
    o_g,
    o_active,
    o_status,
    o_iter,
    o_res,
    o_stable,
    o_kmin,
    n_iso,
    out,
    nws,
    sws,
    state,
    flags,
):
    """Solve one model along the flexion grid ``alphas`` (radians) by continuation.

    Steps between grid points are subdivided (at most ``max_step``, halved on failure or
    when the solution jumps by more than ``jump_mm + jump_mm_per_rad * |step|`` from the
    predictor, down to ``min_step``). A failure at the smallest step is a fold when the
    path was converging until then (no equilibrium on the continued branch: every later
    frame is reported as such), otherwise a failed frame.

    ``loads`` (n_frames x 8, or no rows for the model's own load) gives each frame its
    load: ``params`` is then a work copy whose load is rewritten, and the change
    between frames is continued at the previous frame's flexion before the flexion
    moves (``load_substeps``).
    """
    prepare_out(params, out)
    varying = loads.shape[0] > 0
    if varying:
        set_frame_load(params, P_LOAD, loads, 0, 0, 0.0)
    fref = _scales(params, 1.0)
    n_frames = alphas.shape[0]
    # state (zeroed by the caller): current, saved (last converged) and the history of
    # accepted states for the predictor (alpha, q, lam, delta of the last three)
    q, lam, mu, delta, sq, sl, sm, sd, hist_a, hist_q, hist_l, hist_d, qp = state
    active, sa = flags
    q[2] = params[P_REF]
    q[3] = params[P_REF + 1]
    q[4] = params[P_REF + 2]
    for k in range(4):
        lam[k] = 0.25 * fref
        active[k] = True
    n_hist = 0
    # --- start: from the reference pose at zero flexion, marching to the first frame
    a_cur = 0.0
    a0 = alphas[0] if n_frames > 0 else 0.0
    n_start = max(1, int(math.ceil(abs(a0) / max_step)))  # noqa: RUF046 (numba)
    started = True
    it_start = 0
    for s_ in range(n_start + 1):
        a_try = a0 * s_ / n_start
        st, it, rn = solve_frame(
            params, a_try, q, lam, mu, delta, active, out, n_iso, fref, nws
        )
        it_start += it
        if st != ST_OK:
            started = False
            break
        a_cur = a_try
    if not started:
        for f in range(n_frames):
            o_status[f] = ST_BAD_START
            o_iter[f] = it_start
            o_res[f] = np.inf
        return
    hist_a[0] = a_cur
    hist_q[0] = q
    hist_l[0] = lam
    hist_d[0] = delta
    n_hist = 1
    folded = False
    for f in range(n_frames):
        if folded:
            o_status[f] = ST_AFTER_FOLD
            continue
        target = alphas[f]
        iters = 0
        status = ST_OK
        if f == 0:
            iters = it_start
        n_sub = load_substeps(loads, f - 1, f) if varying and f > 0 else 0
        if n_sub > 0:
            status, it, rn, fref = _load_phase(
                params, loads, f, n_sub, a_cur, out, n_iso, nws, state, flags, jump_mm
            )
            iters += it
            # the history belongs to the old load: restart it from this state
            hist_a[0] = a_cur
            hist_q[0] = q
            hist_l[0] = lam
            hist_d[0] = delta
            n_hist = 1
        while a_cur != target and status == ST_OK:
            h = target - a_cur
            if abs(h) > max_step:
                h = max_step if h > 0 else -max_step
            accepted = False
            while not accepted:
                # predictor: last converged state plus the secant of the previous step
                sq[:] = q
                sl[:] = lam
                sm[:n_iso] = mu[:n_iso]
                sd[:, :] = delta
                sa[:] = active
                # predictor: Lagrange extrapolation through the last accepted states
                # (cubic from four, quadratic from three, linear from two), only while
                # the active set is unchanged
                a_new = a_cur + h
                if abs(target - a_new) <= 1e-12:
                    a_new = target  # land exactly: a_cur + (target - a_cur) may not
                nh = min(n_hist, N_HIST)
                # a reversal of the path revisits an angle: two equal (or nearly equal)
                # nodes make the Lagrange weights blow up, so use only the newest ones
                for j in range(1, N_HIST):
                    if j < nh:
                        for m in range(j):
                            if abs(hist_a[j] - hist_a[m]) < 1e-9:
                                nh = j
                                break
                if nh >= 2:
                    for i in range(5):
                        q[i] = 0.0
                    for k in range(4):
                        lam[k] = 0.0
                        for i in range(3):
                            delta[k, i] = 0.0
                    for j in range(nh):
                        wgt = 1.0
                        for m in range(nh):
                            if m != j:
                                wgt *= (a_new - hist_a[m]) / (hist_a[j] - hist_a[m])
                        for i in range(5):
                            q[i] += wgt * hist_q[j, i]
                        for k in range(4):
                            lam[k] += wgt * hist_l[j, k] if active[k] else 0.0
                            for i in range(3):
                                delta[k, i] += wgt * hist_d[j, k, i] if active[k] else 0.0
                for i in range(5):
                    qp[i] = q[i]
                st, it, rn = solve_frame(
                    params, a_new, q, lam, mu, delta, active, out, n_iso, fref, nws
                )
                iters += it
                jump = _state_distance(q, qp) > jump_mm + jump_mm_per_rad * abs(h)
                if st == ST_OK and not jump:
                    same_set = True
                    for k in range(4):
                        if active[k] != sa[k]:
                            same_set = False
                    if not same_set:
                        n_hist = 0
                    # shift the history
                    for j in range(N_HIST - 1, 0, -1):
                        hist_a[j] = hist_a[j - 1]
                        hist_q[j] = hist_q[j - 1]
                        hist_l[j] = hist_l[j - 1]
                        hist_d[j] = hist_d[j - 1]
                    hist_a[0] = a_new
                    hist_q[0] = q
                    hist_l[0] = lam
                    hist_d[0] = delta
                    n_hist = min(n_hist + 1, N_HIST)
                    a_cur = a_new
                    accepted = True
                else:
                    # restore and halve
                    q[:] = sq
                    lam[:] = sl
                    mu[:n_iso] = sm[:n_iso]
                    delta[:, :] = sd
                    active[:] = sa
                    if abs(h) * 0.5 < min_step:
                        # the smallest step failed: no equilibrium continues the branch
                        # (a limit point, or only a jump to a distant branch), or the
                        # contacts lifted off, or the active set cycles
                        if st == ST_OK or st == ST_NO_CONVERGENCE:
                            status = ST_FOLD
                        else:
                            status = st
                        break
                    h *= 0.5
        o_iter[f] = iters
        if status != ST_OK:
            o_status[f] = status
            o_res[f] = rn
            # the path cannot be continued past this frame: later frames are not solved
            folded = True
            continue
        stable, kmin = stability(params, lam, active, out, n_iso, sws)
        o_status[f] = ST_OK if stable else ST_UNSTABLE
        o_stable[f] = stable
        o_kmin[f] = kmin
        o_res[f] = residual_norm(out, n_iso, active, lam, fref)
        for i in range(5):
            o_q[f, i] = q[i]
        for k in range(4):
            o_lam[f, k] = lam[k]
            o_active[f, k] = active[k]
            o_g[f, k] = out[5][k]
            for i in range(3):
                o_delta[f, k, i] = delta[k, i]
                o_x[f, k, i] = out[4][k, i]
        for ii in range(n_iso):
            o_mu[f, ii] = mu[ii]


def _borrow_each(t):
    """Borrowed views (``_borrow``) of every array of the tuple ``t``, as a tuple."""
    return tuple(_borrow(a) for a in t)


@overload(_borrow_each)
def _borrow_each_impl(t):
    # a tuple of differently shaped arrays cannot be looped over in compiled code: the
    # implementation is written out for the tuple's length
    body = ", ".join(f"_borrow(t[{i}])" for i in range(len(t)))
    ns = {"_borrow": _borrow}
    exec(f"def impl(t):\n    return ({body},)\n", ns)
    return ns["impl"]


@jit
def solve_path(
    params,
    alphas,
    loads,
    max_step,
    min_step,
    jump_mm,
    jump_mm_per_rad,
    o_q,
    o_lam,
    o_mu,
    o_delta,
    o_x,
    o_g,
    o_active,
    o_status,
    o_iter,
    o_res,
    o_stable,
    o_kmin,
):
    """Solve one model along the flexion grid ``alphas`` (radians): see ``_path``.

    Owns the workspace for the call and hands borrowed views of it (and of the
    arguments) to ``_path``.
    """
    n_iso = count_iso(params)
    ni = max(n_iso, 1)
    out = make_out(n_iso)
    nws = make_newton_ws(n_iso)
    sws = make_stability_ws()
    st = (
        np.zeros(5),
        np.zeros(4),
        np.zeros(ni),
        np.zeros((4, 3)),
        np.zeros(5),
        np.zeros(4),
        np.zeros(ni),
        np.zeros((4, 3)),
        np.zeros(N_HIST),
        np.zeros((N_HIST, 5)),
        np.zeros((N_HIST, 4)),
        np.zeros((N_HIST, 4, 3)),
        np.zeros(5),
    )
    fl = (np.ones(4, dtype=np.bool_), np.ones(4, dtype=np.bool_))
    pw = params.copy()  # the work copy whose load a load table rewrites
    _path(
        _borrow(pw),
        _borrow(alphas),
        _borrow(loads),
        max_step,
        min_step,
        jump_mm,
        jump_mm_per_rad,
        _borrow(o_q),
        _borrow(o_lam),
        _borrow(o_mu),
        _borrow(o_delta),
        _borrow(o_x),
        _borrow(o_g),
        _borrow_bool(o_active),
        _borrow_int(o_status),
        _borrow_int(o_iter),
        _borrow(o_res),
        _borrow_bool(o_stable),
        _borrow(o_kmin),
        n_iso,
        _borrow_each(out),
        _borrow_each(nws),
        _borrow_each(sws),
        _borrow_each(st),
        (_borrow_bool(fl[0]), _borrow_bool(fl[1])),
    )
    # the owners stay referenced until here, after the borrowed views are done
    _keep((out, nws, sws, st, fl, params, pw, alphas, loads))
    _keep((o_q, o_lam, o_mu, o_delta, o_x, o_g, o_active, o_status, o_iter, o_res))
    _keep((o_stable, o_kmin))


@jit
def _keep(owners):
    """A use of its argument (keeps array owners alive up to the call)."""
    return None


@jit
def solve_batch(
    params_all,
    alphas,
    loads,
    max_step,
    min_step,
    jump_mm,
    jump_mm_per_rad,
    o_q,
    o_lam,
    o_mu,
    o_delta,
    o_x,
    o_g,
    o_active,
    o_status,
    o_iter,
    o_res,
    o_stable,
    o_kmin,
):
    """Every model of ``params_all`` along the same grid (sequential, one core);
    ``loads[m]`` is model m's load table (n_frames x 8, or no rows)."""
    for m in range(params_all.shape[0]):
        solve_path(
            params_all[m],
            alphas,
            loads[m],
            max_step,
            min_step,
            jump_mm,
            jump_mm_per_rad,
            o_q[m],
            o_lam[m],
            o_mu[m],
            o_delta[m],
            o_x[m],
            o_g[m],
            o_active[m],
            o_status[m],
            o_iter[m],
            o_res[m],
            o_stable[m],
            o_kmin[m],
        )
