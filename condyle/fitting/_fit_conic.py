"""Conic <-> parameter conversions, circle fits (Kasa's algebraic circle, then a robust
orthogonal-distance circle) and the direct ellipse fit (Halir & Flusser's stable form
of Fitzgibbon's): stages 1 and 2 of :mod:`condyle.fitting._kernels`."""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.fitting._fit_base import (
    _FAST_SUMS,
    NOT_ELLIPSE,
    NUMERICAL,
    OK,
    _cholesky_solve,
    _irls_weights,
    wrap_pi,
)


# ---------------------------------------------------------------- conic conversions
@jit
def conic_to_params(c):
    """(xc, yc, a, b, theta, ok) of conic c (any scale); ok False if not a real ellipse.

    The returned form is canonical (a >= b, theta in [0, pi)).
    """
    A, B, C, D, E, F = c[0], c[1], c[2], c[3], c[4], c[5]
    disc = B * B - 4.0 * A * C
    scale = max(A * A, B * B, C * C)
    if not (disc < -1e-14 * scale) or not math.isfinite(disc):
        return 0.0, 0.0, 0.0, 0.0, 0.0, False
    if A + C < 0.0:
        A, B, C, D, E, F = -A, -B, -C, -D, -E, -F
    det = A * C - 0.25 * B * B
    xc = (-0.5 * D * C + 0.25 * B * E) / det
    yc = (-0.5 * E * A + 0.25 * B * D) / det
    f0 = F + 0.5 * (D * xc + E * yc)
    if not f0 < 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, False
    # eigen-decomposition of [[A, B/2], [B/2, C]]
    half = 0.5 * (A - C)
    rad = math.hypot(half, 0.5 * B)
    mid = 0.5 * (A + C)
    l_small = mid - rad
    l_big = mid + rad
    if not l_small > 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, False
    a = math.sqrt(-f0 / l_small)
    b = math.sqrt(-f0 / l_big)
    # eigenvector of the smaller eigenvalue: direction of the major axis
    theta = wrap_pi(0.5 * math.atan2(-B, C - A))
    return xc, yc, a, b, theta, True


@jit
def params_to_conic(xc, yc, a, b, theta, out):
    c = math.cos(theta)
    s = math.sin(theta)
    a2 = a * a
    b2 = b * b
    A = a2 * s * s + b2 * c * c
    B = 2.0 * (b2 - a2) * s * c
    C = a2 * c * c + b2 * s * s
    out[0] = A
    out[1] = B
    out[2] = C
    out[3] = -2.0 * A * xc - B * yc
    out[4] = -B * xc - 2.0 * C * yc
    out[5] = A * xc * xc + B * xc * yc + C * yc * yc - a2 * b2
    nrm = 0.0
    for k in range(6):
        nrm += out[k] * out[k]
    nrm = math.sqrt(nrm)
    for k in range(6):
        out[k] /= nrm


@jit
def _is_ellipse(c):
    return conic_to_params(c)[5]


# -------------------------------------------------------------------- circle fits
@jit
def _circle_kasa(x, y):
    """Algebraic circle (Kasa); returns cx, cy, r, ok."""
    n = x.shape[0]
    m = np.zeros((3, 3))
    v = np.zeros(3)
    for i in range(n):
        xi = x[i]
        yi = y[i]
        zi = xi * xi + yi * yi
        m[0, 0] += xi * xi
        m[0, 1] += xi * yi
        m[0, 2] += xi
        m[1, 1] += yi * yi
        m[1, 2] += yi
        m[2, 2] += 1.0
        v[0] -= xi * zi
        v[1] -= yi * zi
        v[2] -= zi
    m[1, 0] = m[0, 1]
    m[2, 0] = m[0, 2]
    m[2, 1] = m[1, 2]
    sol, ok = _cholesky_solve(m, v, 3)
    if not ok:
        return 0.0, 0.0, 0.0, False
    cx = -0.5 * sol[0]
    cy = -0.5 * sol[1]
    r2 = cx * cx + cy * cy - sol[2]
    if not r2 > 0.0:
        return 0.0, 0.0, 0.0, False
    return cx, cy, math.sqrt(r2), True


@jit(fastmath=_FAST_SUMS)
def _circle_pass(x, y, w, cx, cy, r, loss, s2, jtj, g):
    """Cost, J^T W J (full) and J^T W r of the orthogonal circle residuals."""
    cost = 0.0
    h00 = h01 = h02 = h11 = h12 = h22 = 0.0
    g0 = g1 = g2 = 0.0
    n = x.shape[0]
    ds = np.empty(n)
    ws = np.empty(n)
    for i in range(n):
        dx = x[i] - cx
        dy = y[i] - cy
        rr = math.sqrt(dx * dx + dy * dy)
        ds[i] = rr - r
        # a point at the centre has no direction: weight 0
        ws[i] = w[i] if rr > 0.0 else 0.0
    wts = np.empty(n)
    cost = _irls_weights(loss, s2, ds, ws, wts)
    for i in range(n):
        dx = x[i] - cx
        dy = y[i] - cy
        d = ds[i]
        wt = wts[i]
        irr = 1.0 / max(d + r, 1e-300)
        j0 = -dx * irr
        j1 = -dy * irr
        h00 += wt * j0 * j0
        h01 += wt * j0 * j1
        h02 -= wt * j0
        h11 += wt * j1 * j1
        h12 -= wt * j1
        h22 += wt
        g0 += wt * j0 * d
        g1 += wt * j1 * d
        g2 -= wt * d
    jtj[0, 0] = h00
    jtj[0, 1] = jtj[1, 0] = h01
    jtj[0, 2] = jtj[2, 0] = h02
    jtj[1, 1] = h11
    jtj[1, 2] = jtj[2, 1] = h12
    jtj[2, 2] = h22
    g[0] = g0
    g[1] = g1
    g[2] = g2
    return cost


@jit
def _circle_lm(x, y, w, cx, cy, r, loss, s2, max_iter):
    """Orthogonal-distance circle by LM with IRLS weights (a starting guess only)."""
    jtj = np.zeros((3, 3))
    g = np.zeros(3)
    jtj_n = np.zeros((3, 3))
    g_n = np.zeros(3)
    a = np.empty((3, 3))
    mu = 1e-3
    cost = _circle_pass(x, y, w, cx, cy, r, loss, s2, jtj, g)
    for _ in range(max_iter):
        for k in range(3):
            for l in range(3):
                a[k, l] = jtj[k, l]
            a[k, k] += mu * (jtj[k, k] + 1e-12)
        step, ok = _cholesky_solve(a, -g, 3)
        if not ok:
            mu *= 10.0
            continue
        nr = r + step[2]
        if not nr > 0.0:
            mu *= 4.0
            continue
        ncost = _circle_pass(
            x, y, w, cx + step[0], cy + step[1], nr, loss, s2, jtj_n, g_n
        )
        if ncost <= cost:
            rel = (cost - ncost) / max(cost, 1e-300)
            cx += step[0]
            cy += step[1]
            r = nr
            cost = ncost
            jtj[:, :] = jtj_n
            g[:] = g_n
            mu = max(mu / 3.0, 1e-12)
            if rel < 1e-6:
                break
        else:
            mu *= 4.0
    return cx, cy, r


# ----------------------------------------------------------------- direct ellipse
@jit
def _null_vector_3(k):
    """Unit vector spanning the (numerical) null space of a rank-2 3x3 matrix."""
    best = np.zeros(3)
    bn = -1.0
    for i in range(3):
        for j in range(i + 1, 3):
            v0 = k[i, 1] * k[j, 2] - k[i, 2] * k[j, 1]
            v1 = k[i, 2] * k[j, 0] - k[i, 0] * k[j, 2]
            v2 = k[i, 0] * k[j, 1] - k[i, 1] * k[j, 0]
            nn = v0 * v0 + v1 * v1 + v2 * v2
            if nn > bn:
                bn = nn
                best[0] = v0
                best[1] = v1
                best[2] = v2
    if bn <= 0.0:
        return best, False
    best /= math.sqrt(bn)
    return best, True


@jit
def _cubic_real_roots(a2, a1, a0, out):
    """Real roots of x^3 + a2 x^2 + a1 x + a0 (1 or 3 of them, Newton-polished)."""
    p = a1 - a2 * a2 / 3.0
    q = 2.0 * a2 * a2 * a2 / 27.0 - a2 * a1 / 3.0 + a0
    shift = -a2 / 3.0
    disc = q * q / 4.0 + p * p * p / 27.0
    if disc > 0.0:
        sq = math.sqrt(disc)
        u = -0.5 * q + sq
        v = -0.5 * q - sq
        cu = math.copysign(abs(u) ** (1.0 / 3.0), u)
        cv = math.copysign(abs(v) ** (1.0 / 3.0), v)
        out[0] = cu + cv + shift
        m = 1
    elif p == 0.0:
        out[0] = shift
        m = 1
    else:
        r = 2.0 * math.sqrt(-p / 3.0)
        arg = 3.0 * q / (p * r)
        arg = min(1.0, max(-1.0, arg))
        phi = math.acos(arg) / 3.0
        for k in range(3):
            out[k] = r * math.cos(phi - 2.0 * math.pi * k / 3.0) + shift
        m = 3
    for k in range(m):
        x = out[k]
        for _ in range(3):
            f = ((x + a2) * x + a1) * x + a0
            df = (3.0 * x + 2.0 * a2) * x + a1
            if df == 0.0:
                break
            x -= f / df
        out[k] = x
    return m


@jit
def _inv3(m):
    det = (
        m[0, 0] * (m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1])
        - m[0, 1] * (m[1, 0] * m[2, 2] - m[1, 2] * m[2, 0])
        + m[0, 2] * (m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0])
    )
    inv = np.empty((3, 3))
    inv[0, 0] = m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1]
    inv[0, 1] = m[0, 2] * m[2, 1] - m[0, 1] * m[2, 2]
    inv[0, 2] = m[0, 1] * m[1, 2] - m[0, 2] * m[1, 1]
    inv[1, 0] = m[1, 2] * m[2, 0] - m[1, 0] * m[2, 2]
    inv[1, 1] = m[0, 0] * m[2, 2] - m[0, 2] * m[2, 0]
    inv[1, 2] = m[0, 2] * m[1, 0] - m[0, 0] * m[1, 2]
    inv[2, 0] = m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0]
    inv[2, 1] = m[0, 1] * m[2, 0] - m[0, 0] * m[2, 1]
    inv[2, 2] = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
    return inv / det, det


@jit
def direct_fit(x, y, w, out):
    """Halir & Flusser's direct least-squares ellipse on (weighted) points.

    Writes unit-norm conic coefficients into ``out``. Returns OK, NUMERICAL when the
    scatter matrices are singular, or NOT_ELLIPSE when no eigenvector satisfies the
    ellipse constraint (exact parabolas and hyperbolas).
    """
    s1 = np.zeros((3, 3))
    s2 = np.zeros((3, 3))
    s3 = np.zeros((3, 3))
    d1 = np.empty(3)
    d2 = np.empty(3)
    for i in range(x.shape[0]):
        wi = w[i]
        if wi == 0.0:
            continue
        xi = x[i]
        yi = y[i]
        d1[0] = xi * xi
        d1[1] = xi * yi
        d1[2] = yi * yi
        d2[0] = xi
        d2[1] = yi
        d2[2] = 1.0
        for k in range(3):
            for l in range(3):
                s1[k, l] += wi * d1[k] * d1[l]
                s2[k, l] += wi * d1[k] * d2[l]
                s3[k, l] += wi * d2[k] * d2[l]
    inv3, det3 = _inv3(s3)
    if not abs(det3) > 1e-14 or not math.isfinite(det3):
        return NUMERICAL
    # T = -S3^-1 S2^T
    t = np.zeros((3, 3))
    for k in range(3):
        for l in range(3):
            acc = 0.0
            for m in range(3):
                acc -= inv3[k, m] * s2[l, m]
            t[k, l] = acc
    mm = s1.copy()
    for k in range(3):
        for l in range(3):
            acc = 0.0
            for m in range(3):
                acc += s2[k, m] * t[m, l]
            mm[k, l] += acc
    # premultiply by C1^-1: rows (m2 / 2, -m1, m0 / 2)
    mp = np.empty((3, 3))
    for l in range(3):
        mp[0, l] = 0.5 * mm[2, l]
        mp[1, l] = -mm[1, l]
        mp[2, l] = 0.5 * mm[0, l]
    tr = mp[0, 0] + mp[1, 1] + mp[2, 2]
    c1 = (
        mp[0, 0] * mp[1, 1]
        - mp[0, 1] * mp[1, 0]
        + mp[0, 0] * mp[2, 2]
        - mp[0, 2] * mp[2, 0]
        + mp[1, 1] * mp[2, 2]
        - mp[1, 2] * mp[2, 1]
    )
    det = (
        mp[0, 0] * (mp[1, 1] * mp[2, 2] - mp[1, 2] * mp[2, 1])
        - mp[0, 1] * (mp[1, 0] * mp[2, 2] - mp[1, 2] * mp[2, 0])
        + mp[0, 2] * (mp[1, 0] * mp[2, 1] - mp[1, 1] * mp[2, 0])
    )
    roots = np.empty(3)
    n_roots = _cubic_real_roots(-tr, c1, -det, roots)
    best_cost = np.inf
    found = False
    k = np.empty((3, 3))
    for ri in range(n_roots):
        lr = roots[ri]
        for p in range(3):
            for q in range(3):
                k[p, q] = mp[p, q]
            k[p, p] -= lr
        v, ok = _null_vector_3(k)
        if not ok:
            continue
        cond = 4.0 * v[0] * v[2] - v[1] * v[1]
        if cond <= 0.0:
            continue
        # algebraic cost a1^T M a1 / (a1^T C1 a1)
        num = 0.0
        for p in range(3):
            for q in range(3):
                num += v[p] * mm[p, q] * v[q]
        cost = num / cond
        if cost < best_cost:
            best_cost = cost
            found = True
            out[0] = v[0]
            out[1] = v[1]
            out[2] = v[2]
            for p in range(3):
                acc = 0.0
                for q in range(3):
                    acc += t[p, q] * v[q]
                out[3 + p] = acc
    if not found:
        return NOT_ELLIPSE
    nrm = 0.0
    for p in range(6):
        nrm += out[p] * out[p]
    nrm = math.sqrt(nrm)
    for p in range(6):
        out[p] /= nrm
    return OK
