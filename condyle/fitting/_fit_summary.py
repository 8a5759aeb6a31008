"""The fitted parameters' covariances and the arc's angular span."""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.fitting._fit_base import _cholesky_factor, _cholesky_subst
from condyle.fitting._fit_conic import conic_to_params


# --------------------------------------------------------------- summary numbers
@jit
def covariance_from_normal(jtj, s2, cov):
    """``cov = s2 * jtj^-1``; a parameter with no information (theta of a circle)
    gets infinite variance and no covariance."""
    cov[:, :] = 0.0
    trace = 0.0
    for k in range(5):
        trace += jtj[k, k]
    free_theta = jtj[4, 4] > 1e-10 * trace
    nk = 5 if free_theta else 4
    sub = np.empty((nk, nk))
    for k in range(nk):
        for l in range(nk):
            sub[k, l] = jtj[k, l]
    evals, evecs = np.linalg.eigh(sub)
    emax = evals[nk - 1]
    for k in range(nk):
        for l in range(nk):
            acc = 0.0
            for e in range(nk):
                if evals[e] > 1e-13 * emax:
                    acc += evecs[k, e] * evecs[l, e] / evals[e]
                elif k == l:
                    acc = np.inf
            cov[k, l] = s2 * acc
    if not free_theta:
        cov[4, 4] = np.inf


@jit
def _params_near(c, ref, out):
    """(xc, yc, a, b, theta) of conic c with the labelling closest to ``ref``.

    ``a`` is the semi-axis whose direction is nearest ``ref[4]``, and theta is taken
    within pi/2 of it, so that the parameters vary smoothly with c (for derivatives).
    """
    xc, yc, a, b, th, ok = conic_to_params(c)
    d = th - ref[4]
    d = d - math.pi * math.floor(d / math.pi + 0.5)
    if abs(d) > 0.25 * math.pi:
        a, b = b, a
        d = d + 0.5 * math.pi
        d = d - math.pi * math.floor(d / math.pi + 0.5)
    out[0] = xc
    out[1] = yc
    out[2] = a
    out[3] = b
    out[4] = ref[4] + d
    return ok


@jit
def _spd_inverse_6(nmat):
    """Inverse of a symmetric positive definite 6x6 matrix by Cholesky (no LAPACK
    call: this runs once per fit); where Cholesky fails (a numerically singular
    matrix), the pseudo-inverse over the eigenvalues above 1e-14 of the largest."""
    n = 6
    lo = nmat.copy()
    inv = np.zeros((n, n))
    if _cholesky_factor(lo, n, 1e-14):
        e = np.zeros(n)
        for col in range(n):  # columns of L^-T L^-1
            e[col] = 1.0
            inv[:, col] = _cholesky_subst(lo, e, n)
            e[col] = 0.0
        return inv
    evals, evecs = np.linalg.eigh(nmat)
    emax = evals[n - 1]
    for e in range(n):
        if evals[e] > 1e-14 * emax:
            for k in range(n):
                for l in range(n):
                    inv[k, l] += evecs[k, e] * evecs[l, e] / evals[e]
    return inv


@jit
def covariance_conic(c, jtj6, s2, p, cov):
    """Covariance of (xc, yc, a, b, theta) from a fit in conic coefficients.

    ``cov_c = s2 N^+`` on the unit sphere of coefficients, obtained as
    ``(N + tr(N) c c^T)^-1`` (N c = 0: the gauge direction), mapped by the delta method
    ``cov = G cov_c G^T`` with ``G = dp/dc`` by central differences; ``G c = 0`` (the
    parameters do not depend on the scale of c) removes the gauge term exactly.
    """
    nmat = np.empty((6, 6))
    tr = 0.0
    for k in range(6):
        tr += jtj6[k, k]
    for k in range(6):
        for l in range(k, 6):
            v = jtj6[k, l] + tr * c[k] * c[l]
            nmat[k, l] = v
            nmat[l, k] = v
    inv = _spd_inverse_6(nmat)
    gmat = np.empty((5, 6))
    cp = np.empty(6)
    pp = np.empty(5)
    pm = np.empty(5)
    h = 1e-6
    for k in range(6):
        cp[:] = c
        cp[k] += h
        _params_near(cp, p, pp)
        cp[k] -= 2.0 * h
        _params_near(cp, p, pm)
        for j in range(5):
            gmat[j, k] = (pp[j] - pm[j]) / (2.0 * h)
    for i in range(5):
        for j in range(5):
            acc = 0.0
            for k in range(6):
                gk = gmat[i, k]
                if gk == 0.0:
                    continue
                for l in range(6):
                    acc += gk * inv[k, l] * gmat[j, l]
            cov[i, j] = s2 * acc


@jit
def _pseudo_angle(v, u):
    """Monotone stand-in for atan2(v, u) on [0, 4) (the 'diamond angle')."""
    if v >= 0.0:
        if u >= 0.0:
            return v / (u + v) if u + v > 0.0 else 0.0
        return 1.0 - u / (v - u)
    if u < 0.0:
        return 2.0 - v / (-u - v)
    return 3.0 + u / (u - v)


@jit
def _pseudo_to_angle(q):
    """Inverse of the diamond angle, in radians on [0, 2 pi)."""
    if q < 1.0:
        u, v = 1.0 - q, q
    elif q < 2.0:
        u, v = 1.0 - q, 2.0 - q
    elif q < 3.0:
        u, v = q - 3.0, 2.0 - q
    else:
        u, v = q - 3.0, q - 4.0
    t = math.atan2(v, u)
    return t + 2.0 * math.pi if t < 0.0 else t


_N_BUCKETS = 512


@jit
def arc_span(p, x, y, w):
    """Angular extent (radians) of the points along the ellipse.

    Uses the eccentric anomaly of each point's projection through the centre (equal to
    that of its foot point to first order for points near the curve). The largest
    empty gap is found with buckets on the diamond angle (no sort, no atan2 per point):
    the two widest gaps in that measure are converted to true angles and the wider one
    taken. A gap narrower than one bucket (0.7 degree) is not resolved, which only
    matters for data covering the whole ellipse.
    """
    c = math.cos(p[4])
    s = math.sin(p[4])
    ia = 1.0 / p[2]
    ib = 1.0 / p[3]
    lo = np.full(_N_BUCKETS, np.inf)
    hi = np.full(_N_BUCKETS, -np.inf)
    m = 0
    for i in range(x.shape[0]):
        if w[i] == 0.0:
            continue
        dx = x[i] - p[0]
        dy = y[i] - p[1]
        q = _pseudo_angle((-s * dx + c * dy) * ib, (c * dx + s * dy) * ia)
        k = min(int(q * (_N_BUCKETS / 4.0)), _N_BUCKETS - 1)
        if q < lo[k]:
            lo[k] = q
        if q > hi[k]:
            hi[k] = q
        m += 1
    if m < 2:
        return 0.0
    # Gaps between consecutive occupied buckets and the wrap-around gap (last to
    # first, shifted by a full turn of 4). The diamond angle's rate is within [1/2, 1]
    # of the true angle's, so only gaps wider than half the widest (in pseudo-angle)
    # can be the widest in angle: convert those.
    widest = 0.0
    best = 0.0
    for sweep in range(2):
        first = -1
        prev = -1
        for k in range(_N_BUCKETS + 1):
            if k < _N_BUCKETS:
                if lo[k] == np.inf:
                    continue
                if first < 0:
                    first = k
                    prev = k
                    continue
                g_lo = hi[prev]
                g_hi = lo[k]
                prev = k
            else:
                g_lo = hi[prev]
                g_hi = lo[first] + 4.0
            gap = g_hi - g_lo
            if sweep == 0:
                widest = max(widest, gap)
            elif gap >= 0.5 * widest:
                a0 = _pseudo_to_angle(g_lo)
                if g_hi >= 4.0:
                    a1 = _pseudo_to_angle(g_hi - 4.0) + 2.0 * math.pi
                else:
                    a1 = _pseudo_to_angle(g_hi)
                if a1 < a0:
                    a1 += 2.0 * math.pi
                best = max(best, a1 - a0)
    return 2.0 * math.pi - best
