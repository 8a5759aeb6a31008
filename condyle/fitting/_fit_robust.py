"""The robust stage of :func:`condyle.fitting._fit_one.fit_one` (geometric method, a
robust loss with the trimmed refit): the inliers' fit, the starts competing where the
robust conic is a hyperbola, the weak restart, and the minimal subsets; and
``LOSS_AUTO``'s hand-back where the residuals show no outliers."""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.fitting._fit_base import (
    _EXACT,
    _PLAIN,
    LOSS_LINEAR,
    OK,
    _median_abs,
)
from condyle.fitting._fit_conic import (
    _circle_lm,
    _is_ellipse,
    conic_to_params,
    direct_fit,
    params_to_conic,
)
from condyle.fitting._fit_inliers import _inlier_fit, _outliers_seen, _trim
from condyle.fitting._fit_sampson import _sampson_pass
from condyle.fitting._fit_stages import Starts
from condyle.fitting._fit_subsets import _arc_order, _subset_compete


@jit
def _inliers_of(wk, pl, c, w, res, inmask):
    """The inliers' fit of ``c`` with weights ``w`` and residuals ``res`` (in place).
    Returns the iterations."""
    return _inlier_fit(
        c,
        wk.x,
        wk.y,
        w,
        res,
        wk.allmask,
        inmask,
        pl.max_iter,
        (wk.jtj6, wk.dummy6, wk.dummyg),
    )


@jit
def _compete_starts(wk, pl, c, st, inmask):
    """The inliers' fits from the circle and direct starts compete on the median
    absolute residual of every point; the best goes to ``c`` (its weights and
    residuals to ``wk``). Returns (best median, iterations)."""
    n = wk.x.shape[0]
    w_k = np.empty(n)
    res_k = np.empty(n)
    best = np.inf
    n_iter = 0
    for k_start in range(2):
        if (k_start == 0 and not st.ok_circ) or (k_start == 1 and not st.ok_dir):
            continue
        ck = st.c_circ.copy() if k_start == 0 else st.c_dir.copy()
        for i in range(n):
            w_k[i] = 1.0
        _sampson_pass(
            ck, wk.x, wk.y, w_k, LOSS_LINEAR, 1.0, res_k, wk.dummy6, wk.dummyg, False
        )
        n_iter += _inliers_of(wk, pl, ck, w_k, res_k, inmask)
        if not _is_ellipse(ck):
            continue
        crit = _median_abs(res_k, wk.allmask)
        if crit < best:
            best = crit
            c[:] = ck
            wk.w[:] = w_k
            wk.res[:] = res_k
    return best, n_iter


@jit
def _weak_restart(wk, c, cu, st, best):
    """No candidate follows the points within twice the hyperbola's median residual.
    On short noisy arcs the best ellipse may be the capped one, which the candidates'
    ellipse-only Sampson steps do not reach: go on from the best candidate's inliers
    (where no candidate is an ellipse, the hyperbola's: every point within 3 robust SD
    of it) to the polish and its bounded search, whose starts (fitted to every point,
    so drawn towards the outliers) are fitted again to those inliers. Returns the
    starts, refitted."""
    x, y, w, res = wk.x, wk.y, wk.w, wk.res
    if best == np.inf:
        _sampson_pass(cu, x, y, w, LOSS_LINEAR, 1.0, res, wk.dummy6, wk.dummyg, False)
        _trim(res, w, wk.allmask)
    ok_dir = st.ok_dir
    ck = np.empty(6)
    if direct_fit(x, y, w, ck) == OK:
        st.c_dir[:] = ck
        ok_dir = True
    if st.ok_circ:
        pk = conic_to_params(st.c_circ)
        cx2, cy2, r2 = _circle_lm(x, y, w, pk[0], pk[1], pk[2], LOSS_LINEAR, 1.0, 8)
        if r2 > 0.0 and math.isfinite(r2):
            params_to_conic(cx2, cy2, r2, r2, 0.0, st.c_circ)
    c[:] = st.c_dir if ok_dir else st.c_circ
    _sampson_pass(c, x, y, w, LOSS_LINEAR, 1.0, res, wk.dummy6, wk.dummyg, False)
    return Starts(st.st_dir, ok_dir, st.c_dir, st.ok_circ, st.c_circ, st.cx, st.cy)


@jit
def robust_stage(wk, pl, c, cu, valid, typ_u, st):
    """From the Sampson stage's conic ``cu`` to the robust fit in ``c`` (see the
    module docstring). Returns (status, starts, weak, switched, iterations): status
    ``_PLAIN`` where ``LOSS_AUTO``'s robust pass sees no outliers, ``weak`` where no
    ellipse candidate passed the hyperbola test."""
    c[:] = cu
    n_iter = 0
    weak = False
    if not (pl.robust and pl.trim):
        if pl.auto_robust and not _outliers_seen(wk.res, wk.allmask, pl.loose):
            return _PLAIN, st, weak, 0, n_iter
        return OK, st, weak, 1 if pl.auto_robust else 0, n_iter
    inmask = np.empty(wk.x.shape[0], dtype=np.bool_)
    best = np.inf
    if valid:
        n_iter += _inliers_of(wk, pl, c, wk.w, wk.res, inmask)
        best = _median_abs(wk.res, wk.allmask)
    # auto: every point's residual from the inliers' fit (neither pulled towards the
    # outliers, as least-squares residuals are, nor loosened by the robust loss);
    # without outliers the fit goes on as plain least squares on every point
    if pl.auto_robust and valid and not _outliers_seen(wk.res, wk.allmask, pl.loose):
        return _PLAIN, st, weak, 0, n_iter
    if not valid:
        best, it = _compete_starts(wk, pl, c, st, inmask)
        n_iter += it
        if best == np.inf or best > 2.0 * typ_u + _EXACT:
            weak = True
            st = _weak_restart(wk, c, cu, st, best)
    # the minimal subsets compete with the inliers' fit (either branch)
    _arc_order(wk.x, wk.y, st.cx, st.cy, wk.arc_u)
    n_iter += _subset_compete(
        c,
        wk.w,
        wk.res,
        wk.x,
        wk.y,
        wk.arc_u,
        wk.allmask,
        inmask,
        pl.max_iter,
        (wk.jtj6, wk.dummy6, wk.dummyg),
    )
    return OK, st, weak, 1 if pl.auto_robust else 0, n_iter
