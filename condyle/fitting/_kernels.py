"""Compiled kernels for ellipse fitting (one point set per call; a batch loop on top).

Everything runs on normalised data (centred, unit RMS radius) so that conic
coefficients, semi-axes and the angle are all of order one.

The geometric fit runs in stages, each cheap and each started from the previous one:

1. circle fit: Kasa's algebraic circle, then a robust orthogonal-distance circle;
2. direct ellipse fit (Halir & Flusser's stable form of Fitzgibbon's fit);
3. Levenberg-Marquardt on the *Sampson* distance ``F / |grad F|`` (the first-order
   orthogonal distance) with the step taken in the six conic coefficients (unit norm,
   gauge fixed); this avoids the curved valley of the (xc, yc, a, b, theta) coordinates
   on short arcs;
4. Levenberg-Marquardt on the *exact* orthogonal distances in (xc, yc, a, b, theta), with
   the analytic Jacobian ``d(dist)/dp = -n . dX/dp`` at the foot points (the foot point
   itself is stationary); priors and bounds on the semi-axes act here;
5. with a robust loss: the scale re-estimated from the robust fit's own residuals
   (at most four times), then the inliers' fit (:func:`_inlier_fit`): plain least
   squares on the points within three robust standard deviations, concentration
   steps at 2.5 and a reweighting step at 3 (full efficiency on the inliers); where
   the robust conic is a hyperbola, inliers' fits from the circle and direct starts
   compete on the median absolute residual of every point (least median of squares);
   then ellipses through minimal subsets, stratified along the arc, compete with the
   result (:func:`_subset_compete`: a dense stretch or a band of outliers can hold
   the inliers' fit on a wrong curve), and a fit that folds the arc (a needle whose
   two sides straddle the points, :func:`_folds`) gives way;
6. where the least-squares ellipse runs off to infinite size: the best ellipse within
   the size bound, from three starts (a curve that does not fold the arc preferred,
   then an interior minimum to one on the bound), flagged ``BOUNDED``.

``LOSS_AUTO`` (the default loss) fits by plain least squares and hands the set to the
robust stages when the least-squares fit is a needle or hyperbola or its residuals
show outliers; the robust stages hand it back (``_PLAIN``) when the residuals of every
point from the inliers' fit show none, so that clean data get exactly the plain fit
(:func:`fit_one`, :func:`fit_batch`).

Robust losses are applied by iteratively reweighted least squares: weights
``rho'(r^2 / s^2)`` with soft-L1 ``rho(z) = 2 (sqrt(1 + z) - 1)`` or Huber, and the scale
``s`` re-estimated between stages as 1.4826 x the median absolute residual.
"""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.geometry._ellipse_kernels import foot_points_batch, rotate_into

# status codes (messages in condyle.fitting._status)
OK = 0
MAX_ITER = 1
BOUNDED = 2
TOO_FEW_DISTINCT = -1
COLLINEAR = -2
NOT_ELLIPSE = -3
DIVERGED = -4
NUMERICAL = -5
CIRCLE = 3  # set by condyle.fitting.ellipse_fit: no ellipse fit converged, best circle
_ROBUST = 9  # internal (fit_one -> fit_batch): outliers in the residuals, fit robustly
_PLAIN = 10  # internal (fit_one -> fit_batch): no outliers after all, fit plainly
_ROBUST_SHAPE = 11  # internal (fit_one -> fit_batch): a needle or hyperbola, ditto

LOSS_LINEAR = 0
LOSS_SOFT_L1 = 1
LOSS_HUBER = 2
LOSS_AUTO = 3  # linear, switching to soft-L1 when the residuals show outliers
_LOSS_AUTO_ROBUST = 4  # internal: LOSS_AUTO's robust stages (fit_one's docstring)
_LOSS_AUTO_SHAPE = 5  # internal: the same, after a least-squares needle or hyperbola

# the outlier test of LOSS_AUTO: a residual beyond OUTLIER_Z robust standard deviations
# (1.4826 x the median absolute residual); for 200 Gaussian residuals the chance of a
# false alarm is about 1e-4
OUTLIER_Z = 5.0
# residuals below this (in units of the data's RMS radius, ~1e-5 mm on a condyle) are
# exact for the outlier test and for the hyperbola-or-ellipse comparison
_EXACT = 1.0e-6

METHOD_ALGEBRAIC = 0
METHOD_DIRECT = 1
METHOD_GEOMETRIC = 2

RES_ORTHOGONAL = 0
RES_ALGEBRAIC = 1

_DIVERGE = 1.0e3  # semi-axis in units of the data's RMS radius
# LOSS_AUTO hands a least-squares conic thinner than this (b/a), or not an ellipse, to
# the robust stages: a least-squares ellipse that bends to meet outliers on a short
# noisy arc turns into a needle whose residuals look clean
_THIN = 0.35

# The passes over the points accumulate normal matrices: letting LLVM reassociate those
# sums lets it vectorise them. Results stay deterministic (same code, same order) but
# are not bit-identical to a strictly sequential sum.
_FAST_SUMS = {"reassoc", "contract", "nsz"}


# --------------------------------------------------------------------------- helpers
@jit
def wrap_pi(theta: float) -> float:
    """theta modulo pi, in [0, pi)."""
    t = theta - math.pi * math.floor(theta / math.pi)
    if t >= math.pi or t < 0.0:
        t = 0.0
    return t


@jit
def _rho(loss: int, z: float):
    """Robust loss value and IRLS weight at z = (r/s)^2."""
    if loss == LOSS_LINEAR:
        return z, 1.0
    if loss == LOSS_SOFT_L1:
        q = math.sqrt(1.0 + z)
        return 2.0 * (q - 1.0), 1.0 / q
    if z <= 1.0:
        return z, 1.0
    q = math.sqrt(z)
    return 2.0 * q - 1.0, 1.0 / q


@jit(fastmath=_FAST_SUMS)
def _irls_weights(loss, s2, res, w, wt):
    """IRLS weights ``w * rho'(r^2 / s2)`` into ``wt`` and the cost
    ``sum w s2 rho(r^2 / s2)`` (:func:`_rho`), one loop per loss (no branch inside:
    the loops vectorise)."""
    n = res.shape[0]
    cost = 0.0
    if loss == LOSS_LINEAR:
        for i in range(n):
            r = res[i]
            cost += w[i] * (r * r)
            wt[i] = w[i]
    elif loss == LOSS_SOFT_L1:
        inv = 1.0 / s2
        for i in range(n):
            r = res[i]
            q = math.sqrt(1.0 + r * r * inv)
            cost += w[i] * (2.0 * s2) * (q - 1.0)
            wt[i] = w[i] / q
    else:
        inv = 1.0 / s2
        for i in range(n):
            r = res[i]
            z = r * r * inv
            q = math.sqrt(max(z, 1.0))
            rho = z if z <= 1.0 else 2.0 * q - 1.0
            cost += w[i] * s2 * rho
            wt[i] = w[i] / q
    return cost


@jit
def _cholesky_factor(a, n, rel_tol):
    """Cholesky factor L of SPD a (n x n) into its lower triangle, in place; False
    where a pivot is not above ``rel_tol`` times its diagonal entry."""
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= a[j, k] * a[j, k]
        if not s > rel_tol * a[j, j]:
            return False
        d = math.sqrt(s)
        a[j, j] = d
        for i in range(j + 1, n):
            s2 = a[i, j]
            for k in range(j):
                s2 -= a[i, k] * a[j, k]
            a[i, j] = s2 / d
    return True


@jit
def _cholesky_subst(a, b, n):
    """x with L L^T x = b, L the lower triangle of ``a`` (:func:`_cholesky_factor`)."""
    x = b.copy()
    for i in range(n):
        s = x[i]
        for k in range(i):
            s -= a[i, k] * x[k]
        x[i] = s / a[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= a[k, i] * x[k]
        x[i] = s / a[i, i]
    return x


@jit
def _cholesky_solve(a, b, n):
    """Solve a x = b for SPD a (n x n, overwritten); returns (x, ok)."""
    if not _cholesky_factor(a, n, 0.0):
        return b.copy(), False
    return _cholesky_subst(a, b, n), True


@jit
def _kth_smallest(a, m, k):
    """The k-th smallest of a[:m] (0-based), by Hoare's selection in place (a[:m] is
    left partitioned about it: a[:k] <= a[k] <= a[k+1:m])."""
    lo = 0
    hi = m - 1
    while lo < hi:
        pivot = a[(lo + hi) // 2]
        i = lo
        j = hi
        while i <= j:
            while a[i] < pivot:
                i += 1
            while pivot < a[j]:
                j -= 1
            if i <= j:
                t = a[i]
                a[i] = a[j]
                a[j] = t
                i += 1
                j -= 1
        if j < k:
            lo = i
        if k < i:
            hi = j
    return a[k]


@jit
def _median_abs(r, mask):
    """Median of |r| over the masked entries (the mean of the two middle values for
    an even count, as numpy's median)."""
    m = 0
    tmp = np.empty(r.shape[0])
    for i in range(r.shape[0]):
        if mask[i]:
            tmp[m] = abs(r[i])
            m += 1
    if m == 0:
        return 0.0
    h = m // 2
    upper = _kth_smallest(tmp, m, h)
    if m % 2 == 1:
        return upper
    lower = tmp[0]
    for i in range(1, h):
        lower = max(lower, tmp[i])
    return 0.5 * (lower + upper)


@jit
def _robust_scale(r, mask):
    s = 1.4826 * _median_abs(r, mask)
    return max(s, 1e-9)


@jit
def has_distinct(x, y, tol, need):
    """True when the points contain at least ``need`` distinct ones (within tol).

    Stops as soon as ``need`` distinct points are found, so ordinary data cost a few
    comparisons; only degenerate sets scan everything.
    """
    kx = np.empty(need)
    ky = np.empty(need)
    m = 0
    for i in range(x.shape[0]):
        new = True
        for j in range(m):
            if abs(x[i] - kx[j]) <= tol and abs(y[i] - ky[j]) <= tol:
                new = False
                break
        if new:
            kx[m] = x[i]
            ky[m] = y[i]
            m += 1
            if m >= need:
                return True
    return False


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


# ------------------------------------------------------------ Sampson distance LM
@jit(fastmath=_FAST_SUMS)
def _sampson_pass(c, x, y, w, loss, s2, res, jtj, g, want_jac):
    """Residuals into res; cost; and (want_jac) J^T W J (upper) and J^T W r.

    Three loops without branches (they vectorise): residuals, IRLS weights
    (:func:`_irls_weights`), and the normal-matrix sums, written out as scalars (kept
    in registers instead of a heap array).
    """
    c0, c1, c2, c3, c4, c5 = c[0], c[1], c[2], c[3], c[4], c[5]
    n = x.shape[0]
    igs = np.empty(n)
    for i in range(n):
        xi = x[i]
        yi = y[i]
        f = c0 * xi * xi + c1 * xi * yi + c2 * yi * yi + c3 * xi + c4 * yi + c5
        fx = 2.0 * c0 * xi + c1 * yi + c3
        fy = c1 * xi + 2.0 * c2 * yi + c4
        ig = 1.0 / max(math.sqrt(fx * fx + fy * fy), 1e-12)
        igs[i] = ig
        res[i] = f * ig
    wts = np.empty(n)
    cost = _irls_weights(loss, s2, res, w, wts)
    if not want_jac:
        return cost
    g0 = 0.0
    g1 = 0.0
    g2 = 0.0
    g3 = 0.0
    g4 = 0.0
    g5 = 0.0
    h00 = 0.0
    h01 = 0.0
    h02 = 0.0
    h03 = 0.0
    h04 = 0.0
    h05 = 0.0
    h11 = 0.0
    h12 = 0.0
    h13 = 0.0
    h14 = 0.0
    h15 = 0.0
    h22 = 0.0
    h23 = 0.0
    h24 = 0.0
    h25 = 0.0
    h33 = 0.0
    h34 = 0.0
    h35 = 0.0
    h44 = 0.0
    h45 = 0.0
    h55 = 0.0
    for i in range(n):
        xi = x[i]
        yi = y[i]
        fx = 2.0 * c0 * xi + c1 * yi + c3
        fy = c1 * xi + 2.0 * c2 * yi + c4
        ig = igs[i]
        r = res[i]
        wt = wts[i]
        q = r * ig * ig
        j0 = xi * xi * ig - q * (fx * 2.0 * xi)
        j1 = xi * yi * ig - q * (fx * yi + fy * xi)
        j2 = yi * yi * ig - q * (fy * 2.0 * yi)
        j3 = xi * ig - q * fx
        j4 = yi * ig - q * fy
        j5 = ig
        wk = wt * j0
        g0 += wk * r
        h00 += wk * j0
        h01 += wk * j1
        h02 += wk * j2
        h03 += wk * j3
        h04 += wk * j4
        h05 += wk * j5
        wk = wt * j1
        g1 += wk * r
        h11 += wk * j1
        h12 += wk * j2
        h13 += wk * j3
        h14 += wk * j4
        h15 += wk * j5
        wk = wt * j2
        g2 += wk * r
        h22 += wk * j2
        h23 += wk * j3
        h24 += wk * j4
        h25 += wk * j5
        wk = wt * j3
        g3 += wk * r
        h33 += wk * j3
        h34 += wk * j4
        h35 += wk * j5
        wk = wt * j4
        g4 += wk * r
        h44 += wk * j4
        h45 += wk * j5
        wk = wt * j5
        g5 += wk * r
        h55 += wk * j5
    g[0] = g0
    jtj[0, 0] = h00
    jtj[0, 1] = h01
    jtj[0, 2] = h02
    jtj[0, 3] = h03
    jtj[0, 4] = h04
    jtj[0, 5] = h05
    g[1] = g1
    jtj[1, 1] = h11
    jtj[1, 2] = h12
    jtj[1, 3] = h13
    jtj[1, 4] = h14
    jtj[1, 5] = h15
    g[2] = g2
    jtj[2, 2] = h22
    jtj[2, 3] = h23
    jtj[2, 4] = h24
    jtj[2, 5] = h25
    g[3] = g3
    jtj[3, 3] = h33
    jtj[3, 4] = h34
    jtj[3, 5] = h35
    g[4] = g4
    jtj[4, 4] = h44
    jtj[4, 5] = h45
    g[5] = g5
    jtj[5, 5] = h55
    return cost


@jit(fastmath=_FAST_SUMS)
def _conic_exact_pass(c, x, y, w, loss, s2, res, jtj, g):
    """Exact signed distances to the conic ``c`` (an ellipse) and their Jacobian.

    For the implicit curve ``F(x; c) = 0`` a change ``dc`` moves the curve along its
    outward normal by ``-z(x_f) . dc / |grad F(x_f)|`` at the foot point ``x_f``
    (``z = (x^2, xy, y^2, x, y, 1)``), so ``d(dist)/dc = z(x_f) / |grad F(x_f)|``: the
    foot point itself is stationary. Returns the cost (inf when c is not an ellipse).
    """
    xc, yc, a, b, th, ok = conic_to_params(c)
    if not ok:
        return np.inf
    sgn = 1.0 if c[0] + c[2] > 0.0 else -1.0  # F < 0 inside, F > 0 outside
    c0, c1, c2, c3, c4 = sgn * c[0], sgn * c[1], sgn * c[2], sgn * c[3], sgn * c[4]
    cth = math.cos(th)
    sth = math.sin(th)
    n = x.shape[0]
    uu = np.empty(n)
    vv = np.empty(n)
    rotate_into(x, y, xc, yc, cth, sth, uu, vv)
    fus = np.empty(n)
    fvs = np.empty(n)
    foot_points_batch(a, b, uu, vv, fus, fvs, res)
    cost = 0.0
    g0 = 0.0
    g1 = 0.0
    g2 = 0.0
    g3 = 0.0
    g4 = 0.0
    g5 = 0.0
    h00 = 0.0
    h01 = 0.0
    h02 = 0.0
    h03 = 0.0
    h04 = 0.0
    h05 = 0.0
    h11 = 0.0
    h12 = 0.0
    h13 = 0.0
    h14 = 0.0
    h15 = 0.0
    h22 = 0.0
    h23 = 0.0
    h24 = 0.0
    h25 = 0.0
    h33 = 0.0
    h34 = 0.0
    h35 = 0.0
    h44 = 0.0
    h45 = 0.0
    h55 = 0.0
    wts = np.empty(n)
    cost = _irls_weights(loss, s2, res, w, wts)
    for i in range(n):
        r = res[i]
        wt = wts[i]
        fu = fus[i]
        fv = fvs[i]
        xf = xc + cth * fu - sth * fv
        yf = yc + sth * fu + cth * fv
        gx = 2.0 * c0 * xf + c1 * yf + c3
        gy = c1 * xf + 2.0 * c2 * yf + c4
        ig = sgn / math.sqrt(gx * gx + gy * gy)
        j0 = xf * xf * ig
        j1 = xf * yf * ig
        j2 = yf * yf * ig
        j3 = xf * ig
        j4 = yf * ig
        j5 = ig
        wk = wt * j0
        g0 += wk * r
        h00 += wk * j0
        h01 += wk * j1
        h02 += wk * j2
        h03 += wk * j3
        h04 += wk * j4
        h05 += wk * j5
        wk = wt * j1
        g1 += wk * r
        h11 += wk * j1
        h12 += wk * j2
        h13 += wk * j3
        h14 += wk * j4
        h15 += wk * j5
        wk = wt * j2
        g2 += wk * r
        h22 += wk * j2
        h23 += wk * j3
        h24 += wk * j4
        h25 += wk * j5
        wk = wt * j3
        g3 += wk * r
        h33 += wk * j3
        h34 += wk * j4
        h35 += wk * j5
        wk = wt * j4
        g4 += wk * r
        h44 += wk * j4
        h45 += wk * j5
        wk = wt * j5
        g5 += wk * r
        h55 += wk * j5
    g[0] = g0
    jtj[0, 0] = h00
    jtj[0, 1] = h01
    jtj[0, 2] = h02
    jtj[0, 3] = h03
    jtj[0, 4] = h04
    jtj[0, 5] = h05
    g[1] = g1
    jtj[1, 1] = h11
    jtj[1, 2] = h12
    jtj[1, 3] = h13
    jtj[1, 4] = h14
    jtj[1, 5] = h15
    g[2] = g2
    jtj[2, 2] = h22
    jtj[2, 3] = h23
    jtj[2, 4] = h24
    jtj[2, 5] = h25
    g[3] = g3
    jtj[3, 3] = h33
    jtj[3, 4] = h34
    jtj[3, 5] = h35
    g[4] = g4
    jtj[4, 4] = h44
    jtj[4, 5] = h45
    g[5] = g5
    jtj[5, 5] = h55
    return cost


@jit
def conic_lm(
    c, x, y, w, loss, s2, max_iter, ellipse_only, res, tol, exact, jtj, max_axis=np.inf
):
    """LM in conic coefficients on Sampson or (``exact``) orthogonal distances.

    Returns (c, n_iter, cost, converged). The coefficients are kept at unit norm; the
    gauge direction (c itself, along which the residuals do not change) is removed by
    adding ``trace * c c^T`` to the normal matrix. With ``ellipse_only`` a step leaving
    the ellipses is refused (exact distances exist for ellipses only, so ``exact``
    implies it). Iteration stops when the predicted decrease is below ``tol`` residual
    variances (a remaining step of ~sqrt(tol) standard errors). A step that makes a
    semi-axis exceed ``max_axis`` is refused (a trust region against the descent to
    infinite ellipses). On return ``res`` and ``jtj`` (upper triangle) belong to the
    returned c.
    """
    g = np.zeros(6)
    jtj_n = np.zeros((6, 6))
    g_n = np.zeros(6)
    a = np.empty((6, 6))
    cn = np.empty(6)
    res_n = np.empty(res.shape[0])
    m_w = 0
    for i in range(w.shape[0]):
        if w[i] > 0.0:
            m_w += 1
    tol_pred = tol / max(m_w - 5, 1)
    mu = 1e-4
    if exact:
        cost = _conic_exact_pass(c, x, y, w, loss, s2, res, jtj, g)
    else:
        cost = _sampson_pass(c, x, y, w, loss, s2, res, jtj, g, True)
    it = 0
    converged = False
    while it < max_iter:
        it += 1
        trace = 0.0
        for k in range(6):
            trace += jtj[k, k]
        for k in range(6):
            for l in range(k, 6):
                v = jtj[k, l] + trace * c[k] * c[l]
                a[k, l] = v
                a[l, k] = v
            a[k, k] += mu * (jtj[k, k] + 1e-12 * trace)
        step, ok = _cholesky_solve(a, -g, 6)
        if not ok:
            mu *= 10.0
            continue
        pred = 0.0
        for k in range(6):
            acc = 0.0
            for l in range(6):
                jkl = jtj[k, l] if l >= k else jtj[l, k]
                acc += jkl * step[l]
            pred -= step[k] * (g[k] + 0.5 * acc)
        if pred <= tol_pred * cost + 1e-300:
            converged = True
            break
        nrm = 0.0
        for k in range(6):
            cn[k] = c[k] + step[k]
            nrm += cn[k] * cn[k]
        nrm = math.sqrt(nrm)
        for k in range(6):
            cn[k] /= nrm
        if ellipse_only or exact or max_axis < np.inf:
            pk = conic_to_params(cn)
            if not pk[5] or pk[2] > max_axis:
                mu *= 4.0
                if mu > 1e12:
                    break
                continue
        if exact:
            ncost = _conic_exact_pass(cn, x, y, w, loss, s2, res_n, jtj_n, g_n)
        else:
            ncost = _sampson_pass(cn, x, y, w, loss, s2, res_n, jtj_n, g_n, True)
        if ncost <= cost:
            rel = (cost - ncost) / max(cost, 1e-300)
            c[:] = cn
            res[:] = res_n
            jtj[:, :] = jtj_n
            g[:] = g_n
            cost = ncost
            mu = max(mu / 3.0, 1e-12)
            if rel < 1e-13:
                converged = True
                break
        else:
            mu *= 4.0
            if mu > 1e12:
                converged = True  # no decrease possible: a minimum to working precision
                break
    return c, it, cost, converged


# ---------------------------------------------------- exact distances, geometric LM
@jit(fastmath=_FAST_SUMS)
def _param_pass(p, x, y, w, loss, s2, kind, prior, res, jtj, g):
    """Residuals, cost, J^T W J (upper) and J^T W r at p (prior terms included).

    Orthogonal residuals are computed in the ellipse's canonical frame (major axis
    first) with the per-ellipse constants hoisted out of the loop; the normal-matrix
    sums are scalars (hot loop).
    """
    xc, yc, a, b, th = p[0], p[1], p[2], p[3], p[4]
    cth = math.cos(th)
    sth = math.sin(th)
    swap = a < b
    if swap:
        aa, bb, cc, ss = b, a, -sth, cth
    else:
        aa, bb, cc, ss = a, b, cth, sth
    ia = 1.0 / aa
    ib = 1.0 / bb
    ia2 = ia * ia
    ib2 = ib * ib
    n = x.shape[0]
    fus = np.empty(n)
    fvs = np.empty(n)
    if kind == RES_ORTHOGONAL:
        uu = np.empty(n)
        vv = np.empty(n)
        rotate_into(x, y, xc, yc, cc, ss, uu, vv)
        foot_points_batch(aa, bb, uu, vv, fus, fvs, res)
    inv_a = 1.0 / a
    inv_b = 1.0 / b
    cost = 0.0
    g0 = 0.0
    g1 = 0.0
    g2 = 0.0
    g3 = 0.0
    g4 = 0.0
    h00 = 0.0
    h01 = 0.0
    h02 = 0.0
    h03 = 0.0
    h04 = 0.0
    h11 = 0.0
    h12 = 0.0
    h13 = 0.0
    h14 = 0.0
    h22 = 0.0
    h23 = 0.0
    h24 = 0.0
    h33 = 0.0
    h34 = 0.0
    h44 = 0.0
    for i in range(x.shape[0]):
        dx = x[i] - xc
        dy = y[i] - yc
        if kind == RES_ORTHOGONAL:
            fu = fus[i]
            fv = fvs[i]
            r = res[i]
            nu = fu * ia2
            nv = fv * ib2
            nn = math.sqrt(nu * nu + nv * nv)
            if nn == 0.0:
                nu, nv = 1.0, 0.0
            else:
                inn = 1.0 / nn
                nu *= inn
                nv *= inn
            j0 = -(cc * nu - ss * nv)
            j1 = -(ss * nu + cc * nv)
            jaa = -nu * fu * ia
            jbb = -nv * fv * ib
            if swap:
                j2, j3 = jbb, jaa
            else:
                j2, j3 = jaa, jbb
            j4 = nu * fv - nv * fu
        else:
            u = cth * dx + sth * dy
            v = -sth * dx + cth * dy
            ua = u * inv_a
            vb = v * inv_b
            r = ua * ua + vb * vb - 1.0
            j0 = -2.0 * (ua * cth * inv_a - vb * sth * inv_b)
            j1 = -2.0 * (ua * sth * inv_a + vb * cth * inv_b)
            j2 = -2.0 * ua * ua * inv_a
            j3 = -2.0 * vb * vb * inv_b
            j4 = 2.0 * u * v * (inv_a * inv_a - inv_b * inv_b)
        res[i] = r
        wi = w[i]
        if wi == 0.0:
            continue
        rho, wt = _rho(loss, r * r / s2)
        cost += wi * s2 * rho
        wt *= wi
        wk = wt * j0
        g0 += wk * r
        h00 += wk * j0
        h01 += wk * j1
        h02 += wk * j2
        h03 += wk * j3
        h04 += wk * j4
        wk = wt * j1
        g1 += wk * r
        h11 += wk * j1
        h12 += wk * j2
        h13 += wk * j3
        h14 += wk * j4
        wk = wt * j2
        g2 += wk * r
        h22 += wk * j2
        h23 += wk * j3
        h24 += wk * j4
        wk = wt * j3
        g3 += wk * r
        h33 += wk * j3
        h34 += wk * j4
        wk = wt * j4
        g4 += wk * r
        h44 += wk * j4
    g[0] = g0
    jtj[0, 0] = h00
    jtj[0, 1] = h01
    jtj[0, 2] = h02
    jtj[0, 3] = h03
    jtj[0, 4] = h04
    g[1] = g1
    jtj[1, 1] = h11
    jtj[1, 2] = h12
    jtj[1, 3] = h13
    jtj[1, 4] = h14
    g[2] = g2
    jtj[2, 2] = h22
    jtj[2, 3] = h23
    jtj[2, 4] = h24
    g[3] = g3
    jtj[3, 3] = h33
    jtj[3, 4] = h34
    g[4] = g4
    jtj[4, 4] = h44
    # prior: prior = (a0, sd_a, b0, sd_b, weight); inactive where sd <= 0
    for j in range(2):
        sd = prior[2 * j + 1]
        if sd > 0.0:
            wpr = prior[4] / (sd * sd)
            dev = p[2 + j] - prior[2 * j]
            cost += wpr * dev * dev
            g[2 + j] += wpr * dev
            jtj[2 + j, 2 + j] += wpr
    return cost


@jit
def param_lm(p, x, y, w, loss, s2, kind, max_iter, prior, bounds, res, jtj):
    """LM in (xc, yc, a, b, theta) on orthogonal or algebraic residuals.

    ``prior = (a0, sd_a, b0, sd_b, weight)`` adds ``weight ((a - a0)/sd_a)^2`` (and the
    same for b); ``bounds = (lo, hi)`` box-constrains both semi-axes by projection.
    On return ``res`` and ``jtj`` (full, symmetric) belong to the returned p.
    Returns (p, n_iter, cost, converged).
    """
    g = np.zeros(5)
    jtj_n = np.zeros((5, 5))
    g_n = np.zeros(5)
    a = np.empty((5, 5))
    pn = np.empty(5)
    res_n = np.empty(res.shape[0])
    m_w = 0
    for i in range(w.shape[0]):
        if w[i] > 0.0:
            m_w += 1
    tol_pred = 1e-4 / max(m_w - 5, 1)
    mu = 1e-4
    cost = _param_pass(p, x, y, w, loss, s2, kind, prior, res, jtj, g)
    it = 0
    converged = False
    while it < max_iter:
        it += 1
        trace = 0.0
        for k in range(5):
            trace += jtj[k, k]
        for k in range(5):
            for l in range(k, 5):
                a[k, l] = jtj[k, l]
                a[l, k] = jtj[k, l]
            a[k, k] += mu * (jtj[k, k] + 1e-12 * trace) + 1e-15 * trace
        step, ok = _cholesky_solve(a, -g, 5)
        if not ok:
            mu *= 10.0
            continue
        for k in range(5):
            pn[k] = p[k] + step[k]
        for k in range(2, 4):
            if pn[k] < bounds[0]:
                pn[k] = bounds[0]
            if pn[k] > bounds[1]:
                pn[k] = bounds[1]
            step[k] = pn[k] - p[k]
        pred = 0.0
        for k in range(5):
            acc = 0.0
            for l in range(5):
                jkl = jtj[k, l] if l >= k else jtj[l, k]
                acc += jkl * step[l]
            pred -= step[k] * (g[k] + 0.5 * acc)
        # predicted decrease below 1e-4 residual variances: the remaining step is
        # ~1e-2 standard errors (statistically converged; exact data iterate on to
        # machine precision because their cost is ~0)
        if pred <= tol_pred * cost + 1e-300:
            converged = True
            break
        if not (pn[2] > 0.0 and pn[3] > 0.0):
            mu *= 4.0
            continue
        ncost = _param_pass(pn, x, y, w, loss, s2, kind, prior, res_n, jtj_n, g_n)
        if ncost <= cost:
            rel = (cost - ncost) / max(cost, 1e-300)
            p[:] = pn
            res[:] = res_n
            jtj[:, :] = jtj_n
            g[:] = g_n
            cost = ncost
            mu = max(mu / 3.0, 1e-12)
            if rel < 1e-13:
                converged = True
                break
        else:
            mu *= 4.0
            if mu > 1e12:
                converged = True  # no decrease possible: a minimum to working precision
                break
    for k in range(5):
        for l in range(k):
            jtj[k, l] = jtj[l, k]
    return p, it, cost, converged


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


# ------------------------------------------------------------------- one point set
@jit
def _has_outliers(res, mask):
    """Outliers in the residuals of a plain least-squares fit: one beyond OUTLIER_Z
    robust SDs (1.4826 x the median absolute residual), 3% (and at least 6) beyond 3
    robust SDs (a Gaussian sample of 200 has 0.5 such points on average: P(>= 6) is
    about 1e-4; a real condyle profile, which is not exactly an ellipse, has a few
    points just beyond: knee A's medial profile has 4 of 140), or an RMS residual
    above 1.5 robust SDs (1.0 for Gaussian
    residuals, with a sampling SD of about 0.05 at 200 points): outliers that pull the
    fit far enough to hide among the residuals still inflate their RMS. Residuals below
    the exact-data floor never count."""
    sd = 1.4826 * _median_abs(res, mask)
    thr_far = max(OUTLIER_Z * sd, _EXACT)
    thr = max(3.0 * sd, _EXACT)
    m = 0
    beyond = 0
    ss = 0.0
    for i in range(res.shape[0]):
        if mask[i]:
            m += 1
            r = abs(res[i])
            ss += r * r
            if r > thr_far:
                return True
            if r > thr:
                beyond += 1
    if beyond >= max(6, 0.03 * m):
        return True
    return math.sqrt(ss / max(m, 1)) > max(1.5 * sd, _EXACT)


@jit
def _suspect(res, mask):
    """Residuals that may hide outliers: a looser test than :func:`_has_outliers`. One beyond max(4.5, sqrt(2 ln n) + 1.3) robust SDs; more beyond 3
    robust SDs than max(5, e + 4 sqrt(e)), e = 0.0027 n the Gaussian expectation (0.54
    at 200 points); or an RMS above 1.25 robust SDs. About 1% of clean Gaussian sets
    of 200 to 2000 points are false alarms (5% at 50 points, where the RMS test is
    noisy). Used after a least-squares needle or hyperbola, where a false alarm keeps
    the robust fit."""
    m = 0
    for i in range(res.shape[0]):
        if mask[i]:
            m += 1
    sd = 1.4826 * _median_abs(res, mask)
    thr_far = max(max(4.5, math.sqrt(2.0 * math.log(max(m, 2))) + 1.3) * sd, _EXACT)
    thr = max(3.0 * sd, _EXACT)
    e = 0.0027 * m
    need = max(5.0, e + 4.0 * math.sqrt(e))
    m = 0
    beyond = 0
    ss = 0.0
    for i in range(res.shape[0]):
        if mask[i]:
            m += 1
            r = abs(res[i])
            ss += r * r
            if r > thr_far:
                return True
            if r > thr:
                beyond += 1
    if beyond >= need:
        return True
    return math.sqrt(ss / max(m, 1)) > max(1.25 * sd, _EXACT)


@jit
def _outliers_seen(res, mask, loose):
    """:func:`_suspect` if ``loose``, else :func:`_has_outliers`."""
    if loose:
        return _suspect(res, mask)
    return _has_outliers(res, mask)


@jit
def _trim(res, w, allmask):
    """Keep points within 3 robust SD (w = 1), drop the rest (w = 0); returns count."""
    thr = max(3.0 * _robust_scale(res, allmask), _EXACT)
    m_in = 0
    for i in range(res.shape[0]):
        if abs(res[i]) <= thr:
            w[i] = 1.0
            m_in += 1
        else:
            w[i] = 0.0
    if m_in < 6:
        for i in range(res.shape[0]):
            w[i] = 1.0
        m_in = res.shape[0]
    return m_in


@jit
def _retrim(res, w, inmask):
    """A concentration step: keep every point within 2.5 robust SD of the current
    inliers' residuals. Returns whether the inlier set changed (it is left as it was
    when fewer than 6 points would remain)."""
    for i in range(res.shape[0]):
        inmask[i] = w[i] > 0.0
    thr = max(2.5 * _robust_scale(res, inmask), _EXACT)
    m_in = 0
    for i in range(res.shape[0]):
        if abs(res[i]) <= thr:
            m_in += 1
    if m_in < 6:
        return False
    changed = False
    for i in range(res.shape[0]):
        keep = abs(res[i]) <= thr
        if keep != inmask[i]:
            changed = True
        w[i] = 1.0 if keep else 0.0
    return changed


@jit
def _readmit(res, w, inmask):
    """Keep every point within 3 robust SD of the inliers' residuals; returns whether
    the inlier set changed."""
    for i in range(res.shape[0]):
        inmask[i] = w[i] > 0.0
    thr = max(3.0 * _robust_scale(res, inmask), _EXACT)
    changed = False
    for i in range(res.shape[0]):
        keep = abs(res[i]) <= thr
        if keep != inmask[i]:
            changed = True
        w[i] = 1.0 if keep else 0.0
    return changed


@jit
def _inlier_fit(c, x, y, w, res, allmask, inmask, max_iter, jtj6, dummy6, dummyg):
    """From conic ``c`` (``res``: every point's Sampson residual from it): drop the
    points beyond 3 robust SD, fit the rest by plain least squares (Sampson, ellipses
    only: on flat arcs the inliers' best conic may be a hyperbola, and the polish that
    follows is over ellipses), then concentration steps (the inlier set within 2.5
    robust SD of the inliers' own fit, at most three) and a reweighting step (every
    point within 3 robust SD). ``c``, ``w`` and ``res`` (every point's residual
    from the returned conic) are updated in place. Returns the iteration count."""
    n_iter = 0
    c0 = c.copy()
    if _trim(res, w, allmask) == res.shape[0]:
        return 0  # no point beyond: the fit stands
    c, it, _, _ = conic_lm(
        c, x, y, w, LOSS_LINEAR, 1.0, max_iter, True, res, 1e-2, False, jtj6
    )
    n_iter += it
    if not _is_ellipse(c):
        c[:] = c0
        _sampson_pass(c, x, y, w, LOSS_LINEAR, 1.0, res, dummy6, dummyg, False)
        return n_iter
    for _ in range(3):
        if not _retrim(res, w, inmask):
            break
        c0[:] = c
        c, it, _, _ = conic_lm(
            c, x, y, w, LOSS_LINEAR, 1.0, max_iter, True, res, 1e-2, False, jtj6
        )
        n_iter += it
        if not _is_ellipse(c):
            c[:] = c0
            _sampson_pass(c, x, y, w, LOSS_LINEAR, 1.0, res, dummy6, dummyg, False)
            return n_iter
    # the reweighting step: the concentration steps' tighter cut (2.5 SD) drops a few
    # inliers (the ends of an arc among them); take back every point within 3 SD
    if _readmit(res, w, inmask):
        c0[:] = c
        c, it, _, _ = conic_lm(
            c, x, y, w, LOSS_LINEAR, 1.0, max_iter, True, res, 1e-2, False, jtj6
        )
        n_iter += it
        if not _is_ellipse(c):
            c[:] = c0
            _sampson_pass(c, x, y, w, LOSS_LINEAR, 1.0, res, dummy6, dummyg, False)
    return n_iter


_GATE = 1.05  # _subset_compete's bar: this times the current fit's median distance
_N_REFINE = 3  # of the subsets' ellipses, this many contenders are refined
_N_SUBSETS = 24  # minimal subsets drawn by _subset_compete
_N_STRATA = 5  # one point per stratum of the arc
_N_SCORE = 48  # at most this many points score each subset's conic


@jit
def _line_pair(x1, y1, x2, y2, x3, y3, x4, y4, out):
    """The degenerate conic (line 1-2) x (line 3-4), coefficients into ``out``."""
    la = y1 - y2
    lb = x2 - x1
    lc = x1 * y2 - x2 * y1
    ma = y3 - y4
    mb = x4 - x3
    mc = x3 * y4 - x4 * y3
    out[0] = la * ma
    out[1] = la * mb + lb * ma
    out[2] = lb * mb
    out[3] = la * mc + lc * ma
    out[4] = lb * mc + lc * mb
    out[5] = lc * mc


@jit
def _conic_through_5(px, py, out, l1, l2):
    """The conic through five points (unit norm into ``out``): of the pencil of conics
    through the first four, spanned by the line pairs (12)(34) and (13)(24), the one
    through the fifth. ``l1``, ``l2`` (6) are work arrays. Returns False where the
    points do not fix one conic (the fifth on both line pairs: collinear or repeated
    points)."""
    _line_pair(px[0], py[0], px[1], py[1], px[2], py[2], px[3], py[3], l1)
    _line_pair(px[0], py[0], px[2], py[2], px[1], py[1], px[3], py[3], l2)
    x5 = px[4]
    y5 = py[4]
    z0 = x5 * x5
    z1 = x5 * y5
    z2 = y5 * y5
    e1 = l1[0] * z0 + l1[1] * z1 + l1[2] * z2 + l1[3] * x5 + l1[4] * y5 + l1[5]
    e2 = l2[0] * z0 + l2[1] * z1 + l2[2] * z2 + l2[3] * x5 + l2[4] * y5 + l2[5]
    nrm = 0.0
    for j in range(6):
        v = e2 * l1[j] - e1 * l2[j]
        out[j] = v
        nrm += v * v
    nrm = math.sqrt(nrm)
    if not (nrm > 1e-300 and math.isfinite(nrm)):
        return False
    for j in range(6):
        out[j] /= nrm
    return True


@jit(fastmath=_FAST_SUMS)
def _median_below(c, x, y, idx, m, d2, bound):
    """The median |Sampson distance| of points idx[:m] from conic c where it is below
    ``bound``, else inf; stops as soon as more than half the points are at or beyond
    the bound (most subsets' conics are rejected after a fraction of the points).
    Squared distances, no square root per point."""
    c0, c1, c2, c3, c4, c5 = c[0], c[1], c[2], c[3], c[4], c[5]
    h = m // 2
    allowed = m - h - 1  # points at or beyond the bound that still leave a median below
    b2 = bound * bound
    beyond = 0
    for k in range(m):
        i = idx[k]
        xi = x[i]
        yi = y[i]
        f = c0 * xi * xi + c1 * xi * yi + c2 * yi * yi + c3 * xi + c4 * yi + c5
        fx = 2.0 * c0 * xi + c1 * yi + c3
        fy = c1 * xi + 2.0 * c2 * yi + c4
        g2 = max(fx * fx + fy * fy, 1e-24)
        f2 = f * f
        if not f2 < b2 * g2:
            beyond += 1
            if beyond > allowed:
                return np.inf
        d2[k] = f2 / g2
    return math.sqrt(_kth_smallest(d2, m, h))


@jit
def _msac(res, thr):
    """Truncated quadratic cost: sum of min(r^2, thr^2) over every point."""
    t2 = thr * thr
    acc = 0.0
    for i in range(res.shape[0]):
        acc += min(res[i] * res[i], t2)
    return acc


@jit
def _centroid_scatter(x, y):
    """The points' centroid and their scatter about it: (mx, my, sxx, syy, sxy)."""
    n = x.shape[0]
    mx = 0.0
    my = 0.0
    for i in range(n):
        mx += x[i]
        my += y[i]
    mx /= n
    my /= n
    sxx = 0.0
    syy = 0.0
    sxy = 0.0
    for i in range(n):
        dx = x[i] - mx
        dy = y[i] - my
        sxx += dx * dx
        syy += dy * dy
        sxy += dx * dy
    return mx, my, sxx, syy, sxy


@jit
def _arc_order(x, y, cx, cy, u):
    """Each point's place along the arc the points cover: ``u[i]`` in [0, 1] from the
    arc's start to its end.

    Seen from (cx, cy) (a circle's centre), the arc is the complement of the widest
    empty gap in angle (its open side); angles are diamond angles
    (:func:`_pseudo_angle`: monotone in the true angle, no atan2), the gaps are found
    with buckets (as :func:`arc_span`), so no sort. Where the points do not form one
    arc about (cx, cy) (a second gap wider than 0.6 diamond units, 35-70 degrees, or
    an RMS of the distances from it above 0.4 of their mean: a short flat arc, whose
    best circle can collapse onto the points' centroid, from which the arc's two
    halves lie on opposite sides), the place is the projection on the points'
    principal axis instead (monotone along any arc of up to 180 degrees). Returns
    True where the angles were used."""
    n = x.shape[0]
    lo = np.full(_N_BUCKETS, np.inf)
    hi = np.full(_N_BUCKETS, -np.inf)
    sd = 0.0
    sd2 = 0.0
    for i in range(n):
        dx = x[i] - cx
        dy = y[i] - cy
        d = math.sqrt(dx * dx + dy * dy)
        sd += d
        sd2 += d * d
        q = _pseudo_angle(dy, dx)
        u[i] = q
        k = min(int(q * (_N_BUCKETS / 4.0)), _N_BUCKETS - 1)
        if q < lo[k]:
            lo[k] = q
        if q > hi[k]:
            hi[k] = q
    first = -1
    prev = -1
    widest = -1.0
    second = -1.0
    start = 0.0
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
        if gap > widest:
            second = widest
            widest = gap
            start = lo[k] if k < _N_BUCKETS else lo[first]  # exactly a point's angle
        elif gap > second:
            second = gap
    mean_d = sd / n
    one_arc = second <= 0.6 and (
        math.sqrt(max(sd2 / n - mean_d * mean_d, 0.0)) <= 0.4 * mean_d
    )
    if one_arc:
        span = max(4.0 - widest, 1e-300)
        for i in range(n):
            d = u[i] - start
            if d < 0.0:
                d += 4.0
            u[i] = min(max(d / span, 0.0), 1.0)
        return True
    # the principal axis of the points
    mx, my, sxx, syy, sxy = _centroid_scatter(x, y)
    phi = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    ex = math.cos(phi)
    ey = math.sin(phi)
    lo_p = np.inf
    hi_p = -np.inf
    for i in range(n):
        q = (x[i] - mx) * ex + (y[i] - my) * ey
        u[i] = q
        lo_p = min(lo_p, q)
        hi_p = max(hi_p, q)
    width = max(hi_p - lo_p, 1e-300)
    for i in range(n):
        u[i] = (u[i] - lo_p) / width
    return False


_N_FOLD_CHUNKS = 8
_FOLD_RAD = 0.35  # _folds: both ways by more than this (20 degrees)


@jit
def _folds(c, x, y, w, u):
    """Whether ellipse ``c`` folds the arc: taken in order along the arc (``u``,
    :func:`_arc_order`) in eight runs of equal angle, the points' mean eccentric
    anomalies on the ellipse move both ways, by more than 20 degrees each (the
    anomalies of points off the curve, taken through the centre, scatter by a few
    degrees on eccentric ellipses). A genuine fit maps the arc onto
    its curve in order; a needle whose two long sides straddle a noisy arc (the
    least-squares optimum of some contaminated sets: the band between the sides takes
    points, outliers among them, on both) maps runs of the arc to alternate sides.
    Only points with ``w > 0`` count (at most 128 of them, evenly strided); a run
    with fewer than three is skipped."""
    xc, yc, a, b, th, ok = conic_to_params(c)
    if not ok:
        return False
    cs = math.cos(th)
    sn = math.sin(th)
    sum_c = np.zeros(_N_FOLD_CHUNKS)
    sum_s = np.zeros(_N_FOLD_CHUNKS)
    count = np.zeros(_N_FOLD_CHUNKS, dtype=np.int64)
    n = x.shape[0]
    for i in range(0, n, 1 + n // 128):  # at most 128 points: means of many
        if w[i] == 0.0:
            continue
        dx = x[i] - xc
        dy = y[i] - yc
        uu = (cs * dx + sn * dy) / a
        vv = (-sn * dx + cs * dy) / b
        r = math.sqrt(uu * uu + vv * vv)
        if r > 0.0:
            k = min(int(u[i] * _N_FOLD_CHUNKS), _N_FOLD_CHUNKS - 1)
            sum_c[k] += uu / r
            sum_s[k] += vv / r
            count[k] += 1
    prev = 0.0
    have_prev = False
    fwd = 0.0
    back = 0.0
    for k in range(_N_FOLD_CHUNKS):
        if count[k] < 3 or (sum_c[k] == 0.0 and sum_s[k] == 0.0):
            continue
        t = math.atan2(sum_s[k], sum_c[k])
        if have_prev:
            d = t - prev  # the step, in [-pi, pi)
            if d >= math.pi:
                d -= 2.0 * math.pi
            elif d < -math.pi:
                d += 2.0 * math.pi
            if d > 0.0:
                fwd += d
            else:
                back -= d
        prev = t
        have_prev = True
    return min(fwd, back) > _FOLD_RAD


@jit
def _is_needle(c):
    """An ellipse thinner than ``_THIN`` (b < _THIN a)."""
    pk = conic_to_params(c)
    return pk[3] < _THIN * pk[2]


@jit
def _subset_compete(c, w, res, x, y, u, allmask, inmask, max_iter, jtj6, dummy6, dummyg):
    """Least median of squares over minimal subsets, as a competitor of the robust
    fit ``c`` (``w`` its inliers, ``res`` every point's Sampson residual from it;
    replaced in place where a competitor wins).

    The arc the points cover (``u``: :func:`_arc_order`) is cut into five strata of
    equal angle; each of ``_N_SUBSETS`` subsets takes one point from each stratum (a
    seeded generator: the same set gives the same draw), so that its conic spans the
    arc instead of following a dense stretch; at a fifth of outliers a subset is
    outlier-free with probability 0.8^5 = 0.33 (none of 24: 6e-5; at a tenth, 5e-10).
    The bar is the median Sampson distance of ``c`` over the same (at most
    ``_N_SCORE``) points times ``_GATE`` (a subset's conic is noisier than a fit to
    every inlier, hence the margin), or none where ``c`` folds the arc
    (:func:`_folds`). The ``_N_REFINE`` ellipses through subsets with the smallest
    medians below the bar are refined by the inliers' fit (:func:`_inlier_fit`);
    refined ellipses that fold the arc or are needles drop out, and the one with
    the lowest truncated quadratic cost (MSAC: sum of min(r^2, t^2) over every point,
    t = 2.5 robust SD of the best of the fits) replaces ``c`` where ``c`` folds the
    arc or costs more. Most sets stop at the bar (no refinement): the stage then
    costs about a tenth of the robust fit. Returns the iteration count.
    """
    n = x.shape[0]
    # the points grouped by stratum (a counting sort on u); where a stratum is empty
    # (a gap in the arc), strata of equal count along the arc instead
    lo = np.zeros(_N_STRATA + 1, dtype=np.int64)
    strat = np.empty(n, dtype=np.int64)
    for i in range(n):
        j = min(int(u[i] * _N_STRATA), _N_STRATA - 1)
        strat[i] = j
        lo[j + 1] += 1
    empty = False
    for j in range(_N_STRATA):
        if lo[j + 1] == 0:
            empty = True
        lo[j + 1] += lo[j]
    idx = np.empty(n, dtype=np.int64)
    if empty:
        order = np.argsort(u)
        for k in range(n):
            idx[k] = order[k]
        for j in range(_N_STRATA + 1):
            lo[j] = (n * j) // _N_STRATA
    else:
        fill = lo[:_N_STRATA].copy()
        for i in range(n):
            idx[fill[strat[i]]] = i
            fill[strat[i]] += 1
    m_sc = min(n, _N_SCORE)
    sc_idx = np.empty(m_sc, dtype=np.int64)
    for k in range(m_sc):
        sc_idx[k] = (k * n) // m_sc
    px = np.empty(5)
    py = np.empty(5)
    ck = np.empty(6)
    dist = np.empty(m_sc)
    state = (n * 2654435761 + 12345) % 2147483648
    # the bar: the current fit's median over the same points (times _GATE), unless
    # it folds the arc; only a subset's ellipse below it is refined (the costly part)
    folded = _folds(c, x, y, w, u)
    best = np.inf
    if not folded:
        best = _GATE * _median_below(c, x, y, sc_idx, m_sc, dist, np.inf)
    top_c = np.empty((_N_REFINE, 6))
    top_med = np.empty(_N_REFINE)
    n_top = 0
    l1 = np.empty(6)
    l2 = np.empty(6)
    for _ in range(_N_SUBSETS):
        for j in range(_N_STRATA):
            state = (state * 1103515245 + 12345) % 2147483648
            width = lo[j + 1] - lo[j]
            i = idx[lo[j] + (state >> 8) % width]
            px[j] = x[i]
            py[j] = y[i]
        if not _conic_through_5(px, py, ck, l1, l2):
            continue
        if not ck[1] * ck[1] < 4.0 * ck[0] * ck[2]:
            continue  # not elliptic (the full test below, for contenders only)
        # the bar for a new contender: the gate, or the worst of a full list
        bar = best if n_top < _N_REFINE else min(best, top_med[n_top - 1])
        med = _median_below(ck, x, y, sc_idx, m_sc, dist, bar)
        if med < bar and _is_ellipse(ck):
            # insert into the list of contenders, kept in order of median
            k = min(n_top, _N_REFINE - 1)
            while k > 0 and top_med[k - 1] > med:
                top_med[k] = top_med[k - 1]
                top_c[k, :] = top_c[k - 1, :]
                k -= 1
            top_med[k] = med
            top_c[k, :] = ck
            n_top = min(n_top + 1, _N_REFINE)
    if n_top == 0:
        return 0
    # each contender refined by the inliers' fit; those that fold the arc or are
    # needles drop out. (The robust fit before the polish may itself be long and
    # thin: on short arcs it is often a near-parabola that the bounded polish then
    # settles; it is not judged by its shape.)
    res_top = np.empty((n_top, n))
    w_top = np.empty((n_top, n))
    valid = np.zeros(n_top, dtype=np.bool_)
    n_iter = 0
    s = _robust_scale(res, allmask)
    for k in range(n_top):
        ck[:] = top_c[k, :]
        for i in range(n):
            w_top[k, i] = 1.0
        res_k = res_top[k]
        w_k = w_top[k]
        _sampson_pass(ck, x, y, w_k, LOSS_LINEAR, 1.0, res_k, dummy6, dummyg, False)
        n_iter += _inlier_fit(
            ck, x, y, w_k, res_k, allmask, inmask, max_iter, jtj6, dummy6, dummyg
        )
        top_c[k, :] = ck
        if _is_ellipse(ck) and not _folds(ck, x, y, w_k, u) and not _is_needle(ck):
            valid[k] = True
            s = min(s, _robust_scale(res_k, allmask))
    # the one with the lowest truncated quadratic cost (MSAC, threshold 2.5 robust SD
    # of the best of the fits) replaces the fit where that folds the arc or costs more
    thr = max(2.5 * s, _EXACT)
    best_cost = np.inf if folded else _msac(res, thr)
    pick = -1
    for k in range(n_top):
        if valid[k]:
            cost = _msac(res_top[k], thr)
            if cost < best_cost:
                best_cost = cost
                pick = k
    if pick >= 0:
        c[:] = top_c[pick, :]
        w[:] = w_top[pick, :]
        res[:] = res_top[pick, :]
    return n_iter


_INTERIOR_SLACK = 9.0  # _pick_bounded: residual variances an interior minimum may cost


@jit
def _pick_bounded(cost, unfolded, interior, n_cand, m_w):
    """The bounded search's choice among its ``n_cand`` candidates (their ``cost``,
    whether each follows the arc in order, whether each is a finite local minimum
    inside the size bound): a curve that follows the arc in order before one that
    folds it (a needle straddling the points); among those, the interior minimum
    with the lowest cost, unless a candidate on the bound costs less by more than
    ``_INTERIOR_SLACK`` residual variances (cost / (m_w - 5)): the data then reject
    the interior minimum (on noisy arcs of 90-120 degrees, a thin ellipse whose
    sharp ends bend round the arc's ends); else the lowest cost. Returns the index, or
    -1 where no candidate has a finite cost."""
    any_unf = False
    for k in range(n_cand):
        any_unf = any_unf or unfolded[k]
    c_min = np.inf
    for k in range(n_cand):
        if unfolded[k] == any_unf and cost[k] < c_min:
            c_min = cost[k]
    slack = _INTERIOR_SLACK * c_min / max(m_w - 5, 1)
    pick = -1
    for k in range(n_cand):
        if unfolded[k] != any_unf or not interior[k] or not cost[k] <= c_min + slack:
            continue
        if pick < 0 or cost[k] < cost[pick]:
            pick = k
    if pick >= 0:
        return pick
    for k in range(n_cand):
        if unfolded[k] != any_unf or not cost[k] < np.inf:
            continue
        if pick < 0 or cost[k] < cost[pick]:
            pick = k
    return pick


@jit
def _n_in(w):
    """The number of points with w > 0 (the fit's inliers)."""
    m = 0
    for i in range(w.shape[0]):
        if w[i] > 0.0:
            m += 1
    return m


@jit
def _bounded_lm(c, x, y, w, loss, s2, max_iter, res, jtj6, cap):
    """The bounded search's fit: :func:`conic_lm` on exact distances over ellipses
    whose semi-axes stay below ``cap``."""
    return conic_lm(c, x, y, w, loss, s2, max_iter, True, res, 1e-4, True, jtj6, cap)


@jit
def _pick_median(cost, med, n_cand):
    """The candidate with the least median absolute residual among those with a
    finite cost (least median of squares); -1 when there is none."""
    pick = -1
    for k in range(n_cand):
        if math.isfinite(cost[k]) and (pick < 0 or med[k] < med[pick]):
            pick = k
    return pick


@jit
def _capped_concentrate(c, x, y, w, res, max_iter, cap, jtj6, g):
    """Concentration steps on exact distances within the size bound: the inlier set
    becomes every point within 2.5 robust SD of the current ellipse's inliers, and
    the ellipse is fitted again to it (at most three times). ``c`` and ``w`` are
    updated in place; a step whose ellipse has a larger median absolute residual of
    all points is not taken. Returns the iteration count."""
    n = x.shape[0]
    allmask = np.ones(n, dtype=np.bool_)
    inmask = np.empty(n, dtype=np.bool_)
    w_prev = w.copy()
    n_iter = 0
    _conic_exact_pass(c, x, y, w, LOSS_LINEAR, 1.0, res, jtj6, g)
    med = _median_abs(res, allmask)
    for _ in range(3):
        w_prev[:] = w
        if not _retrim(res, w, inmask):
            break
        cn, it, _, _ = _bounded_lm(
            c.copy(), x, y, w, LOSS_LINEAR, 1.0, max_iter, res, jtj6, cap
        )
        n_iter += it
        med_n = _median_abs(res, allmask)
        if not med_n < med:
            w[:] = w_prev
            break
        c[:] = cn
        med = med_n
    return n_iter


@jit
def fit_one(
    x_in,
    y_in,
    method,
    loss,
    f_scale,
    trim,
    max_iter,
    prior_in,
    bounds_in,
    size_bound,
    params_out,
    cov_out,
    inlier_out,
    switched_out,
):
    """Fit one point set. Returns (status, n_iter, rms, span, n_inliers, rms_all).

    ``LOSS_AUTO`` (geometric method; the others fit by plain least squares): a plain
    least-squares fit that ends with ``_ROBUST_SHAPE`` where the Sampson stage's conic
    or the finished ellipse is a hyperbola or a needle (b < ``_THIN`` a), and with
    ``_ROBUST`` where the Sampson residuals (cheap: most contaminated sets stop there)
    or the exact orthogonal residuals of the finished fit show outliers
    (:func:`_has_outliers`); the caller then fits again with ``_LOSS_AUTO_SHAPE`` or
    ``_LOSS_AUTO_ROBUST``: the robust stages, which end with ``_PLAIN`` (the caller
    fits by plain least squares) where the residuals of every point from the inliers'
    fit show no outliers (:func:`_suspect` after a needle or hyperbola, the stricter
    :func:`_has_outliers` otherwise), and otherwise go on robustly and set
    ``switched_out[0] = 1``.

    ``size_bound``: where the
    least-squares ellipse runs off to infinite size, the semi-axes are held below
    ``size_bound`` times the extent of the points (twice the largest distance from their
    centroid) and the result is flagged ``BOUNDED``.

    ``params_out`` receives (xc, yc, a, b, theta) in data units, canonical;
    ``cov_out`` the 5x5 covariance; ``inlier_out`` the points used in the final fit.
    ``f_scale <= 0`` means: estimate the robust scale from the data.
    """
    n = x_in.shape[0]
    for k in range(5):
        params_out[k] = np.nan
    cov_out[:, :] = np.nan
    inlier_out[:] = True
    # --- normalise
    mx, my, sxx, syy, sxy = _centroid_scatter(x_in, y_in)
    scale = math.sqrt((sxx + syy) / n)
    if not scale > 0.0:
        return TOO_FEW_DISTINCT, 0, np.nan, np.nan, 0, np.nan
    x = np.empty(n)
    y = np.empty(n)
    for i in range(n):
        x[i] = (x_in[i] - mx) / scale
        y[i] = (y_in[i] - my) / scale
    if not has_distinct(x, y, 1e-12, 5):
        return TOO_FEW_DISTINCT, 0, np.nan, np.nan, 0, np.nan
    r_max = 0.0
    for i in range(n):
        r_max = max(r_max, x[i] * x[i] + y[i] * y[i])
    cap = size_bound * 2.0 * math.sqrt(r_max)  # the size bound, normalised units
    # collinearity: smallest eigenvalue of the 2x2 scatter (normalised, trace = 1)
    tr = (sxx + syy) / (n * scale * scale)
    det = (sxx * syy - sxy * sxy) / (n * scale * scale) ** 2
    lam_min = 0.5 * tr - math.sqrt(max(0.25 * tr * tr - det, 0.0))
    if lam_min < 1e-12:
        return COLLINEAR, 0, np.nan, np.nan, 0, np.nan
    w = np.ones(n)
    res = np.empty(n)
    allmask = np.ones(n, dtype=np.bool_)
    prior = np.zeros(5)
    for k in range(4):
        prior[k] = prior_in[k] / scale
    bounds = np.empty(2)
    bounds[0] = bounds_in[0] / scale
    bounds[1] = bounds_in[1] / scale
    # LOSS_AUTO and its two robust continuations: see the docstring. The direct and
    # algebraic methods fit by plain least squares under LOSS_AUTO.
    auto = loss == LOSS_AUTO and method == METHOD_GEOMETRIC
    auto_robust = loss == _LOSS_AUTO_ROBUST or loss == _LOSS_AUTO_SHAPE
    # after suspect residuals the inliers' fit must show outliers to go on robustly;
    # after a needle or hyperbola it must look clean to go back to least squares
    loose = loss == _LOSS_AUTO_SHAPE
    switched_out[0] = 0
    if auto_robust:
        loss = LOSS_SOFT_L1
    elif loss == LOSS_AUTO:
        loss = LOSS_LINEAR
    robust = loss != LOSS_LINEAR
    fixed_s2 = (f_scale / scale) ** 2 if f_scale > 0.0 else -1.0
    n_iter = 0
    # --- starting conics: direct fit, and (geometric) a robust circle
    c_dir = np.zeros(6)
    st_dir = direct_fit(x, y, w, c_dir)
    ok_dir = st_dir == OK
    c_circ = np.zeros(6)
    ok_circ = False
    cx = 0.0
    cy = 0.0
    if method == METHOD_GEOMETRIC:
        cx, cy, r, ok_circ = _circle_kasa(x, y)
        if ok_circ:
            s2c = 1.0
            if robust:
                for i in range(n):
                    dx = x[i] - cx
                    dy = y[i] - cy
                    res[i] = math.sqrt(dx * dx + dy * dy) - r
                s2c = fixed_s2 if fixed_s2 > 0.0 else _robust_scale(res, allmask) ** 2
            cx, cy, r = _circle_lm(x, y, w, cx, cy, r, loss, s2c, 4)
            params_to_conic(cx, cy, r, r, 0.0, c_circ)
            ok_circ = r > 0.0 and math.isfinite(r)
    if not ok_dir and not ok_circ:
        return st_dir, 0, np.nan, np.nan, 0, np.nan
    # the points in order along their arc (about the robust circle's centre, else
    # the centroid): for _subset_compete and _folds
    # (computed where first needed)
    arc_u = np.empty(n)
    arc_done = False
    # --- robust scale common to both candidates
    s2 = 1.0
    if robust:
        if fixed_s2 > 0.0:
            s2 = fixed_s2
        else:
            cref = c_circ if ok_circ else c_dir
            _sampson_pass(
                cref, x, y, w, LOSS_LINEAR, 1.0, res, np.empty((6, 6)), np.empty(6), False
            )
            s2 = _robust_scale(res, allmask) ** 2
    c = np.empty(6)
    dummy6 = np.empty((6, 6))
    dummyg = np.empty(6)
    if ok_dir and ok_circ:
        cost_d = _sampson_pass(c_dir, x, y, w, loss, s2, res, dummy6, dummyg, False)
        cost_c = _sampson_pass(c_circ, x, y, w, loss, s2, res, dummy6, dummyg, False)
        c[:] = c_dir if cost_d <= cost_c else c_circ
    elif ok_dir:
        c[:] = c_dir
    else:
        c[:] = c_circ
    c_start = c.copy()
    # --- Sampson stage; it also checks (every method) that the best conic is an ellipse
    jtj6 = np.zeros((6, 6))
    cu = c.copy()
    # with a robust loss only the inlier split depends on this stage: 0.3 SE suffices
    cu, it1, _, _ = conic_lm(
        cu, x, y, w, loss, s2, max_iter, False, res, 1e-1 if robust else 1e-4, False, jtj6
    )
    n_iter += it1
    if auto:
        pu = conic_to_params(cu)
        if not pu[5] or pu[3] < _THIN * pu[2]:
            return _ROBUST_SHAPE, n_iter, np.nan, np.nan, 0, np.nan
        if _has_outliers(res, allmask):
            return _ROBUST, n_iter, np.nan, np.nan, 0, np.nan
    if robust and fixed_s2 <= 0.0:
        # the scale of the start's residuals counts the outliers' pull: while the fit's
        # own robust scale is much smaller, fit again with it (at most four times)
        # (an ellipse is not given up for a hyperbola on the way)
        c_prev = np.empty(6)
        for _ in range(4):
            s2n = _robust_scale(res, allmask) ** 2
            if not s2n < 0.25 * s2:
                break
            c_prev[:] = cu
            cu, it1, _, _ = conic_lm(
                cu, x, y, w, loss, s2n, max_iter, False, res, 1e-1, False, jtj6
            )
            n_iter += it1
            if _is_ellipse(c_prev) and not _is_ellipse(cu):
                cu[:] = c_prev
                _sampson_pass(cu, x, y, w, loss, s2, res, dummy6, dummyg, False)
                break
            s2 = s2n
    # with a robust loss and the trimmed refit, candidates from the other starts
    # compete with this one on the median absolute residual of all points (least
    # median of squares): the robust stage can settle on a wrong curve (a hyperbola
    # through most of the points, a flat curve on short noisy arcs)
    consensus = robust and trim
    valid_a = True
    weak = False  # no ellipse candidate passed the hyperbola test (see below)
    typ_u = 0.0
    if not _is_ellipse(cu):
        # the best conic is a hyperbola or parabola: is the best ellipse much worse?
        typ_u = _median_abs(res, allmask)
        ce = c_start.copy()
        ce, it2, _, _ = conic_lm(
            ce, x, y, w, loss, s2, max_iter, True, res, 1e-4, False, jtj6
        )
        n_iter += it2
        typ_e = _median_abs(res, allmask)
        if not _is_ellipse(ce) or typ_e > 2.0 * typ_u + _EXACT:
            if not (consensus and method == METHOD_GEOMETRIC):
                return NOT_ELLIPSE, n_iter, np.nan, np.nan, 0, np.nan
            valid_a = False  # the other candidates may still find an ellipse
        else:
            cu = ce
    if method == METHOD_GEOMETRIC:
        c[:] = cu
        if consensus:
            inmask = np.empty(n, dtype=np.bool_)
            best = np.inf
            if valid_a:
                n_iter += _inlier_fit(
                    c, x, y, w, res, allmask, inmask, max_iter, jtj6, dummy6, dummyg
                )
                best = _median_abs(res, allmask)
            # auto: every point's residual from the inliers' fit (neither pulled
            # towards the outliers, as least-squares residuals are, nor loosened by
            # the robust loss); without outliers the fit goes on as plain least
            # squares on every point
            if auto_robust and valid_a and not _outliers_seen(res, allmask, loose):
                return _PLAIN, n_iter, np.nan, np.nan, 0, np.nan
            if auto_robust:
                switched_out[0] = 1
            if not valid_a:
                w_k = np.empty(n)
                res_k = np.empty(n)
                for k_start in range(2):
                    if (k_start == 0 and not ok_circ) or (k_start == 1 and not ok_dir):
                        continue
                    ck = c_circ.copy() if k_start == 0 else c_dir.copy()
                    for i in range(n):
                        w_k[i] = 1.0
                    _sampson_pass(
                        ck, x, y, w_k, LOSS_LINEAR, 1.0, res_k, dummy6, dummyg, False
                    )
                    n_iter += _inlier_fit(
                        ck,
                        x,
                        y,
                        w_k,
                        res_k,
                        allmask,
                        inmask,
                        max_iter,
                        jtj6,
                        dummy6,
                        dummyg,
                    )
                    if not _is_ellipse(ck):
                        continue
                    crit = _median_abs(res_k, allmask)
                    if crit < best:
                        best = crit
                        c[:] = ck
                        w[:] = w_k
                        res[:] = res_k
                if best == np.inf or best > 2.0 * typ_u + _EXACT:
                    # no candidate follows the points within twice the hyperbola's
                    # median residual. On short noisy arcs the best ellipse may be
                    # the capped one, which the candidates' ellipse-only Sampson
                    # steps do not reach: go on from the best candidate's inliers
                    # (where no candidate is an ellipse, the hyperbola's: every point
                    # within 3 robust SD of it) to the polish and its bounded search,
                    # whose starts (fitted to every point, so drawn towards the
                    # outliers) are fitted again to those inliers; the finished
                    # ellipse is put to the same test (below)
                    weak = True
                    if best == np.inf:
                        _sampson_pass(
                            cu, x, y, w, LOSS_LINEAR, 1.0, res, dummy6, dummyg, False
                        )
                        _trim(res, w, allmask)
                    ck = np.empty(6)
                    if direct_fit(x, y, w, ck) == OK:
                        c_dir[:] = ck
                        ok_dir = True
                    if ok_circ:
                        pk = conic_to_params(c_circ)
                        cx2, cy2, r2 = _circle_lm(
                            x, y, w, pk[0], pk[1], pk[2], LOSS_LINEAR, 1.0, 8
                        )
                        if r2 > 0.0 and math.isfinite(r2):
                            params_to_conic(cx2, cy2, r2, r2, 0.0, c_circ)
                    c[:] = c_dir if ok_dir else c_circ
                    _sampson_pass(
                        c, x, y, w, LOSS_LINEAR, 1.0, res, dummy6, dummyg, False
                    )
            # the minimal subsets compete with the inliers' fit (either branch)
            if not arc_done:
                _arc_order(x, y, cx, cy, arc_u)
                arc_done = True
            n_iter += _subset_compete(
                c,
                w,
                res,
                x,
                y,
                arc_u,
                allmask,
                inmask,
                max_iter,
                jtj6,
                dummy6,
                dummyg,
            )
        elif auto_robust:
            if not _outliers_seen(res, allmask, loose):
                return _PLAIN, n_iter, np.nan, np.nan, 0, np.nan
            switched_out[0] = 1
    else:
        if not ok_dir:
            return st_dir, n_iter, np.nan, np.nan, 0, np.nan
        c[:] = c_dir
    xc, yc, a, b, th, ok = conic_to_params(c)
    if not ok:
        return NOT_ELLIPSE, n_iter, np.nan, np.nan, 0, np.nan
    p = np.empty(5)
    p[0] = xc
    p[1] = yc
    p[2] = a
    p[3] = b
    p[4] = th
    m_w = _n_in(w)
    has_prior = prior[1] > 0.0 or prior[3] > 0.0
    has_bounds = bounds[0] > 0.0 or bounds[1] < np.inf
    conic_polish = method == METHOD_GEOMETRIC and not has_prior and not has_bounds
    capped = False
    jtj = np.zeros((5, 5))
    converged = True
    final_loss = loss
    final_s2 = s2
    if method == METHOD_GEOMETRIC:
        if robust and trim:
            final_loss = LOSS_LINEAR
            final_s2 = 1.0
        if conic_polish:
            # exact orthogonal distances, steps in conic coefficients (no valley)
            c_pre = c.copy()
            c, it3, _cost3, converged = conic_lm(
                c, x, y, w, final_loss, final_s2, max_iter, True, res, 1e-4, True, jtj6
            )
            n_iter += it3
            xc, yc, a, b, th, ok = conic_to_params(c)
            if not ok or a > cap:
                # On short noisy arcs the least-squares problem can descend towards a
                # parabola (its infimum lies at infinite size) while a finite local
                # minimum exists near the data: look for it from the other starts.
                c_best = c.copy()
                cand_c = np.empty((3, 6))
                cand_cost = np.empty(3)
                cand_unf = np.zeros(3, dtype=np.bool_)
                cand_int = np.zeros(3, dtype=np.bool_)
                cand_conv = np.zeros(3, dtype=np.bool_)
                cand_med = np.empty(3)
                n_cand = 0
                for k_start in range(3):
                    if k_start == 0:
                        cs = c_circ.copy()
                        if not ok_circ:
                            continue
                    elif k_start == 1:
                        cs = c_dir.copy()
                        if not ok_dir:
                            continue
                    else:
                        cs = c_pre.copy()
                        pk = conic_to_params(cs)
                        if not pk[5] or pk[2] > cap:
                            continue
                    cs, itk, costk, convk = _bounded_lm(
                        cs, x, y, w, final_loss, final_s2, max_iter, res, jtj6, cap
                    )
                    n_iter += itk
                    pk = conic_to_params(cs)
                    if not pk[5]:
                        continue
                    if not arc_done:
                        _arc_order(x, y, cx, cy, arc_u)
                        arc_done = True
                    cand_c[n_cand, :] = cs
                    cand_cost[n_cand] = costk
                    cand_unf[n_cand] = not _folds(cs, x, y, w, arc_u)
                    cand_int[n_cand] = pk[2] < 0.9 * cap and convk
                    cand_conv[n_cand] = convk
                    if weak:
                        cand_med[n_cand] = _median_abs(res, allmask)
                    n_cand += 1
                best = np.inf
                if weak:
                    pick = _pick_median(cand_cost, cand_med, n_cand)
                else:
                    pick = _pick_bounded(cand_cost, cand_unf, cand_int, n_cand, m_w)
                if pick >= 0:
                    best = cand_cost[pick]
                    c_best[:] = cand_c[pick, :]
                    converged = cand_conv[pick]
                if best == np.inf:
                    return DIVERGED, n_iter, np.nan, np.nan, 0, np.nan
                if weak:
                    n_iter += _capped_concentrate(
                        c_best, x, y, w, res, max_iter, cap, jtj6, dummyg
                    )
                    m_w = _n_in(w)
                c[:] = c_best
                # recompute res and jtj6 at the chosen conic
                _conic_exact_pass(c, x, y, w, final_loss, final_s2, res, jtj6, dummyg)
                xc, yc, a, b, th, ok = conic_to_params(c)
                # a minimum on the trust-region boundary is no finite minimum: the
                # capped ellipse is returned, flagged (not a success)
                capped = ok and a >= 0.9 * cap
            if not ok:
                return NOT_ELLIPSE, n_iter, np.nan, np.nan, 0, np.nan
            p[0] = xc
            p[1] = yc
            p[2] = a
            p[3] = b
            p[4] = th
        else:
            # priors and bounds act on the semi-axes: polish in (xc, yc, a, b, theta)
            for k in range(2, 4):
                p[k] = min(max(p[k], bounds[0]), bounds[1])
            ss = 0.0
            for i in range(n):
                if w[i] > 0.0:
                    ss += res[i] * res[i]
            prior[4] = ss / max(m_w - 5, 1)  # prior weight: the data's noise variance
            p, it3, _, converged = param_lm(
                p,
                x,
                y,
                w,
                final_loss,
                final_s2,
                RES_ORTHOGONAL,
                max_iter,
                prior,
                bounds,
                res,
                jtj,
            )
            n_iter += it3
    elif method == METHOD_ALGEBRAIC:
        p, it3, _, converged = param_lm(
            p,
            x,
            y,
            w,
            loss,
            s2 if robust else 1.0,
            RES_ALGEBRAIC,
            max_iter,
            prior,
            bounds,
            res,
            jtj,
        )
        n_iter += it3
    for k in range(5):
        if not math.isfinite(p[k]):
            return NUMERICAL, n_iter, np.nan, np.nan, 0, np.nan
    if max(p[2], p[3]) > _DIVERGE or min(p[2], p[3]) <= 0.0:
        return DIVERGED, n_iter, np.nan, np.nan, 0, np.nan
    status = OK if converged else MAX_ITER
    if conic_polish and capped:
        status = BOUNDED
    plain = method == METHOD_GEOMETRIC and final_loss == LOSS_LINEAR
    if not plain:
        # orthogonal residuals and the unweighted normal matrix at the returned ellipse
        g = np.zeros(5)
        nopr = np.zeros(5)
        _param_pass(p, x, y, w, LOSS_LINEAR, 1.0, RES_ORTHOGONAL, nopr, res, jtj, g)
        for k in range(5):
            for l in range(k):
                jtj[k, l] = jtj[l, k]
    if weak and _median_abs(res, allmask) > 2.0 * typ_u + _EXACT:
        return NOT_ELLIPSE, n_iter, np.nan, np.nan, 0, np.nan
    if auto and (p[3] < _THIN * p[2] or p[2] < _THIN * p[3]):
        return _ROBUST_SHAPE, n_iter, np.nan, np.nan, 0, np.nan  # a needle
    if auto and _has_outliers(res, allmask):
        return _ROBUST, n_iter, np.nan, np.nan, 0, np.nan  # exact residuals: outliers
    ss = 0.0
    ss_all = 0.0
    for i in range(n):
        r2 = res[i] * res[i]
        ss_all += r2
        if w[i] > 0.0:
            ss += r2
    rms = math.sqrt(ss / max(m_w, 1))
    cov = np.empty((5, 5))
    s2v = ss / max(m_w - 5, 1)
    if plain and conic_polish:
        covariance_conic(c, jtj6, s2v, p, cov)
    else:
        covariance_from_normal(jtj, s2v, cov)
    span = arc_span(p, x, y, w)
    # denormalise and canonicalise
    xc = mx + scale * p[0]
    yc = my + scale * p[1]
    a = scale * p[2]
    b = scale * p[3]
    th = p[4]
    perm = np.arange(5)
    if b > a:
        a, b = b, a
        th += 0.5 * math.pi
        perm[2] = 3
        perm[3] = 2
    params_out[0] = xc
    params_out[1] = yc
    params_out[2] = a
    params_out[3] = b
    params_out[4] = wrap_pi(th)
    sc = np.array([scale, scale, scale, scale, 1.0])
    for k in range(5):
        for l in range(5):
            cov_out[k, l] = cov[perm[k], perm[l]] * sc[k] * sc[l]
    for i in range(n):
        inlier_out[i] = w[i] > 0.0
    return status, n_iter, rms * scale, span, m_w, math.sqrt(ss_all / n) * scale


@jit
def fit_batch(
    xs,
    ys,
    offsets,
    method,
    loss,
    f_scale,
    trim,
    max_iter,
    prior,
    bounds,
    size_bound,
    params,
    covs,
    status,
    n_iter,
    rms,
    span,
    n_in,
    rms_all,
    inliers,
    switched,
):
    """Fit every set ``xs[offsets[k]:offsets[k+1]]`` (one core, sequential).

    ``LOSS_AUTO``: a plain least-squares fit; where it ends with ``_ROBUST`` or
    ``_ROBUST_SHAPE``, the robust stages, and where those end with ``_PLAIN``, the
    plain least-squares fit on every point (:func:`fit_one`); ``switched[k] = 1`` where
    the returned fit is the robust one.
    """
    for k in range(offsets.shape[0] - 1):
        lo = offsets[k]
        hi = offsets[k + 1]
        x = xs[lo:hi]
        y = ys[lo:hi]
        st, it, r, sp, m, ra = fit_one(
            x,
            y,
            method,
            loss,
            f_scale,
            trim,
            max_iter,
            prior,
            bounds,
            size_bound,
            params[k],
            covs[k],
            inliers[lo:hi],
            switched[k : k + 1],
        )
        if st == _ROBUST or st == _ROBUST_SHAPE:
            st, it2, r, sp, m, ra = fit_one(
                x,
                y,
                method,
                _LOSS_AUTO_ROBUST if st == _ROBUST else _LOSS_AUTO_SHAPE,
                f_scale,
                trim,
                max_iter,
                prior,
                bounds,
                size_bound,
                params[k],
                covs[k],
                inliers[lo:hi],
                switched[k : k + 1],
            )
            it += it2
        if st == _PLAIN:
            st, it2, r, sp, m, ra = fit_one(
                x,
                y,
                method,
                LOSS_LINEAR,
                f_scale,
                trim,
                max_iter,
                prior,
                bounds,
                size_bound,
                params[k],
                covs[k],
                inliers[lo:hi],
                switched[k : k + 1],
            )
            it += it2
        status[k] = st
        n_iter[k] = it
        rms[k] = r
        span[k] = sp
        n_in[k] = m
        rms_all[k] = ra
