"""Status, loss and method codes of the fitting kernels, and their small numerical
helpers: robust weights, Cholesky, order statistics (the stages:
:mod:`condyle.fitting._kernels`)."""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from condyle._numba import jit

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
# hand-offs between LOSS_AUTO's passes (fit_one -> the batch loop; never returned)
_ROBUST = 9  # outliers in the residuals: fit again in MODE_ROBUST
_PLAIN = 10  # no outliers after all: fit again in MODE_PLAIN
_ROBUST_SHAPE = 11  # a needle or hyperbola: fit again in MODE_ROBUST_SHAPE

LOSS_LINEAR = 0
LOSS_SOFT_L1 = 1
LOSS_HUBER = 2
LOSS_AUTO = 3  # linear, switching to soft-L1 when the residuals show outliers

# fit_one's pass (LOSS_AUTO's sequence: fit_one's docstring)
MODE_FIRST = 0  # the loss as given; under LOSS_AUTO the plain pass that may hand off
MODE_ROBUST = 1  # LOSS_AUTO's robust stages, after the plain pass saw outliers
MODE_ROBUST_SHAPE = 2  # the same, after a least-squares needle or hyperbola
MODE_PLAIN = 3  # plain least squares: LOSS_AUTO's answer where no outliers were seen

# the options of a fit, as the kernels take them (ellipse_fit builds them)
FitOptions = namedtuple(
    "FitOptions", ("method", "loss", "f_scale", "trim", "max_iter", "size_bound")
)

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
