"""The paper-mode solver's packed layout, borrowed array views, small linear algebra,
rotations and the condyles' ellipsoids (the equations:
:mod:`condyle.solver._kernels`)."""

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


def _borrow_each(t):
    """Borrowed views (``_borrow``) of every array of the tuple ``t``, as a tuple of
    the same kind (a named tuple stays one)."""
    views = tuple(_borrow(a) for a in t)
    return type(t)(*views) if hasattr(t, "_fields") else views


@overload(_borrow_each)
def _borrow_each_impl(t):
    # a tuple of differently shaped arrays cannot be looped over in compiled code: the
    # implementation is written out for the tuple's length
    body = ", ".join(f"_borrow(t[{i}])" for i in range(len(t)))
    if isinstance(t, types.BaseNamedTuple):
        ns = {"_borrow": _borrow, "cls": t.instance_class}
        exec(f"def impl(t):\n    return cls({body})\n", ns)
    else:
        ns = {"_borrow": _borrow}
        exec(f"def impl(t):\n    return ({body},)\n", ns)
    return ns["impl"]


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
def _point_derivs(p, rot, t, x, dx, ddx):
    """x = R p + t; dx[:, j] = dx/dq_j (3x5); ddx[:, i, j] only for the rotations.
    ``rot`` is (R, dR/dbeta, dR/dgamma, and the second derivatives bb, bg, gg)."""
    r, rb, rg, rbb, rbg, rgg = rot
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


@jit(inline="always")
def rotated_diagonal(th, d0, d1, d2, mat):
    """``R D R^T`` into ``mat`` (3 x 3), with ``R`` the rotation by ``th`` about z and
    ``D = diag(d0, d1, d2)``: a condyle's ellipsoid in the femoral frame, as its quadric
    (``d = 1/a^2, 1/b^2, 1/c^2``: :func:`condyle_matrix`) or its dual (``d = a^2, b^2,
    c^2``: the support points of the ligament knee's contact)."""
    ct, st = math.cos(th), math.sin(th)
    mat[0, 0] = ct * ct * d0 + st * st * d1
    mat[0, 1] = ct * st * (d0 - d1)
    mat[1, 0] = mat[0, 1]
    mat[1, 1] = st * st * d0 + ct * ct * d1
    mat[0, 2] = 0.0
    mat[1, 2] = 0.0
    mat[2, 0] = 0.0
    mat[2, 1] = 0.0
    mat[2, 2] = d2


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
    rotated_diagonal(th, 1.0 / (a * a), 1.0 / (b * b), 1.0 / (c * c), mat)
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
