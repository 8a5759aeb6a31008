"""Ellipses through minimal subsets stratified along the arc, competing with the
inliers' fit, and the fold test: stage 5 of :mod:`condyle.fitting._kernels`."""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.fitting._fit_base import (
    _EXACT,
    _FAST_SUMS,
    _THIN,
    LOSS_LINEAR,
    _kth_smallest,
    _robust_scale,
)
from condyle.fitting._fit_conic import _is_ellipse, conic_to_params
from condyle.fitting._fit_inliers import _inlier_fit
from condyle.fitting._fit_sampson import _sampson_pass
from condyle.fitting._fit_summary import _N_BUCKETS, _pseudo_angle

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
def _subset_compete(c, w, res, x, y, u, allmask, inmask, max_iter, scr):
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
    jtj6, dummy6, dummyg = scr  # scratch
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
            ck, x, y, w_k, res_k, allmask, inmask, max_iter, (jtj6, dummy6, dummyg)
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
