"""The best ellipse within the size bound, from three starts: stage 6 of
:mod:`condyle.fitting._kernels`."""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.fitting._fit_base import LOSS_LINEAR, _median_abs
from condyle.fitting._fit_inliers import _retrim
from condyle.fitting._fit_sampson import _conic_exact_pass, conic_lm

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
    return conic_lm(c, (x, y, w), (loss, s2, max_iter, True, 1e-4, True, cap), res, jtj6)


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
