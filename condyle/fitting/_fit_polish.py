"""The last stages of :func:`condyle.fitting._fit_one.fit_one`: the polish on exact
orthogonal distances (in conic coefficients, or in (xc, yc, a, b, theta) where priors
or bounds act on the semi-axes), the bounded search where the least-squares ellipse
runs off to infinite size, and the summary (residuals, covariance, span) written out
in data units."""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from condyle._numba import jit
from condyle.fitting._fit_base import (
    _DIVERGE,
    _EXACT,
    _ROBUST,
    _ROBUST_SHAPE,
    _THIN,
    BOUNDED,
    DIVERGED,
    LOSS_LINEAR,
    MAX_ITER,
    METHOD_ALGEBRAIC,
    METHOD_GEOMETRIC,
    NOT_ELLIPSE,
    NUMERICAL,
    OK,
    RES_ALGEBRAIC,
    RES_ORTHOGONAL,
    _median_abs,
    wrap_pi,
)
from condyle.fitting._fit_bounded import (
    _bounded_lm,
    _capped_concentrate,
    _n_in,
    _pick_bounded,
    _pick_median,
)
from condyle.fitting._fit_conic import conic_to_params
from condyle.fitting._fit_geometric import _param_pass, param_lm
from condyle.fitting._fit_inliers import _has_outliers
from condyle.fitting._fit_sampson import _conic_exact_pass, conic_lm
from condyle.fitting._fit_subsets import _arc_order, _folds
from condyle.fitting._fit_summary import (
    arc_span,
    covariance_conic,
    covariance_from_normal,
)

# the polished fit: parameters (normalised), the normal matrices, the flags
Polished = namedtuple(
    "Polished",
    ("p", "c", "jtj", "converged", "capped", "conic_polish", "final_loss", "m_w"),
)


@jit
def _params(c):
    p = np.empty(5)
    xc, yc, a, b, th, ok = conic_to_params(c)
    p[0] = xc
    p[1] = yc
    p[2] = a
    p[3] = b
    p[4] = th
    return p, ok


@jit
def _bounded_search(wk, pl, c_pre, st, fit, weak):
    """On short noisy arcs the least-squares problem can descend towards a parabola
    (its infimum lies at infinite size) while a finite local minimum exists near the
    data: look for it from three starts (circle, direct, the polish's own start),
    each fitted within the size bound ``fit[2]``. Returns (conic, converged,
    iterations); the conic is empty where no start gives an ellipse."""
    final_loss, final_s2, cap, m_w = fit
    x, y, w, res = wk.x, wk.y, wk.w, wk.res
    cand_c = np.empty((3, 6))
    cand_cost = np.empty(3)
    cand_unf = np.zeros(3, dtype=np.bool_)
    cand_int = np.zeros(3, dtype=np.bool_)
    cand_conv = np.zeros(3, dtype=np.bool_)
    cand_med = np.empty(3)
    n_cand = 0
    n_iter = 0
    arc_done = pl.robust and pl.trim  # the robust stage ordered the arc
    for k_start in range(3):
        if k_start == 0:
            cs = st.c_circ.copy()
            if not st.ok_circ:
                continue
        elif k_start == 1:
            cs = st.c_dir.copy()
            if not st.ok_dir:
                continue
        else:
            cs = c_pre.copy()
            pk = conic_to_params(cs)
            if not pk[5] or pk[2] > cap:
                continue
        cs, itk, costk, convk = _bounded_lm(
            cs, x, y, w, final_loss, final_s2, pl.max_iter, res, wk.jtj6, cap
        )
        n_iter += itk
        pk = conic_to_params(cs)
        if not pk[5]:
            continue
        if not arc_done:
            _arc_order(x, y, st.cx, st.cy, wk.arc_u)
            arc_done = True
        cand_c[n_cand, :] = cs
        cand_cost[n_cand] = costk
        cand_unf[n_cand] = not _folds(cs, x, y, w, wk.arc_u)
        cand_int[n_cand] = pk[2] < 0.9 * cap and convk
        cand_conv[n_cand] = convk
        if weak:
            cand_med[n_cand] = _median_abs(res, wk.allmask)
        n_cand += 1
    if weak:
        pick = _pick_median(cand_cost, cand_med, n_cand)
    else:
        pick = _pick_bounded(cand_cost, cand_unf, cand_int, n_cand, m_w)
    if pick < 0 or cand_cost[pick] == np.inf:
        return np.empty(0), False, n_iter
    return cand_c[pick, :].copy(), cand_conv[pick], n_iter


@jit
def polish_conic(wk, pl, c, s2, st, cap, weak):
    """The geometric polish in conic coefficients (no priors or bounds): exact
    orthogonal distances, no valley; the bounded search where the ellipse leaves the
    size bound. Returns (status, conic, converged, capped, final loss, m_w,
    iterations)."""
    x, y, w, res = wk.x, wk.y, wk.w, wk.res
    final_loss = LOSS_LINEAR if pl.robust and pl.trim else pl.loss
    final_s2 = 1.0 if pl.robust and pl.trim else s2
    m_w = _n_in(w)
    c_pre = c.copy()
    c, n_iter, _cost, converged = conic_lm(
        c,
        (x, y, w),
        (final_loss, final_s2, pl.max_iter, True, 1e-4, True, np.inf),
        res,
        wk.jtj6,
    )
    pc = conic_to_params(c)
    a, ok = pc[2], pc[5]
    capped = False
    if not ok or a > cap:
        c_best, converged, it = _bounded_search(
            wk, pl, c_pre, st, (final_loss, final_s2, cap, m_w), weak
        )
        n_iter += it
        if c_best.shape[0] == 0:
            return DIVERGED, c, converged, capped, final_loss, m_w, n_iter
        if weak:
            n_iter += _capped_concentrate(
                c_best, x, y, w, res, pl.max_iter, cap, wk.jtj6, wk.dummyg
            )
            m_w = _n_in(w)
        c[:] = c_best
        # recompute res and jtj6 at the chosen conic
        _conic_exact_pass(c, x, y, w, final_loss, final_s2, res, wk.jtj6, wk.dummyg)
        pc = conic_to_params(c)
        a, ok = pc[2], pc[5]
        # a minimum on the trust-region boundary is no finite minimum: the capped
        # ellipse is returned, flagged (not a success)
        capped = ok and a >= 0.9 * cap
    if not ok:
        return NOT_ELLIPSE, c, converged, capped, final_loss, m_w, n_iter
    return OK, c, converged, capped, final_loss, m_w, n_iter


@jit
def polish_params(wk, pl, p, s2, prior, bounds):
    """The polish in (xc, yc, a, b, theta): geometric with priors or bounds on the
    semi-axes (orthogonal distances), or the algebraic method (paper 001 eq. 1). Returns
    (p, jtj, converged, final loss, iterations)."""
    x, y, w, res = wk.x, wk.y, wk.w, wk.res
    jtj = np.zeros((5, 5))
    if pl.method == METHOD_ALGEBRAIC:
        s2a = s2 if pl.robust else 1.0
        p, n_iter, _, converged = param_lm(
            p,
            (x, y, w),
            (pl.loss, s2a, RES_ALGEBRAIC, pl.max_iter),
            prior,
            bounds,
            res,
            jtj,
        )
        return p, jtj, converged, pl.loss, n_iter
    final_loss = LOSS_LINEAR if pl.robust and pl.trim else pl.loss
    final_s2 = 1.0 if pl.robust and pl.trim else s2
    for k in range(2, 4):
        p[k] = min(max(p[k], bounds[0]), bounds[1])
    ss = 0.0
    for i in range(x.shape[0]):
        if w[i] > 0.0:
            ss += res[i] * res[i]
    prior[4] = ss / max(_n_in(w) - 5, 1)  # prior weight: the data's noise variance
    p, n_iter, _, converged = param_lm(
        p,
        (x, y, w),
        (final_loss, final_s2, RES_ORTHOGONAL, pl.max_iter),
        prior,
        bounds,
        res,
        jtj,
    )
    return p, jtj, converged, final_loss, n_iter


@jit
def final_checks(wk, pl, pol, weak, typ_u):
    """The finished fit's verdict: ``NUMERICAL``, ``DIVERGED``, ``NOT_ELLIPSE`` after a
    weak robust stage, ``LOSS_AUTO``'s hand-offs (a needle; outliers in the exact
    residuals), else ``OK``, ``MAX_ITER`` or ``BOUNDED``. Leaves the orthogonal
    residuals and the unweighted normal matrix at the ellipse in ``wk.res`` and
    ``pol.jtj`` for the summary."""
    p = pol.p
    for k in range(5):
        if not math.isfinite(p[k]):
            return NUMERICAL
    if max(p[2], p[3]) > _DIVERGE or min(p[2], p[3]) <= 0.0:
        return DIVERGED
    status = OK if pol.converged else MAX_ITER
    if pol.conic_polish and pol.capped:
        status = BOUNDED
    if not (pl.method == METHOD_GEOMETRIC and pol.final_loss == LOSS_LINEAR):
        # orthogonal residuals and the unweighted normal matrix at the returned ellipse
        jtj = pol.jtj
        _param_pass(
            p,
            wk.x,
            wk.y,
            wk.w,
            (LOSS_LINEAR, 1.0),
            RES_ORTHOGONAL,
            np.zeros(5),
            wk.res,
            jtj,
            np.zeros(5),
        )
        for k in range(5):
            for l in range(k):
                jtj[k, l] = jtj[l, k]
    if weak and _median_abs(wk.res, wk.allmask) > 2.0 * typ_u + _EXACT:
        return NOT_ELLIPSE
    if pl.auto and (p[3] < _THIN * p[2] or p[2] < _THIN * p[3]):
        return _ROBUST_SHAPE  # a needle
    if pl.auto and _has_outliers(wk.res, wk.allmask):
        return _ROBUST  # exact residuals: outliers
    return status


@jit
def write_summary(wk, pol, norm, params_out, cov_out, inlier_out):
    """RMS (inliers, all points), covariance and span of the fit, written out in data
    units and canonical form (a >= b, theta in (-pi/2, pi/2]). ``norm`` is (mx, my,
    scale). Returns (rms, span, n_inliers, rms_all)."""
    mx, my, scale = norm
    p, w, res = pol.p, wk.w, wk.res
    n = w.shape[0]
    ss = 0.0
    ss_all = 0.0
    for i in range(n):
        r2 = res[i] * res[i]
        ss_all += r2
        if w[i] > 0.0:
            ss += r2
    m_w = pol.m_w
    rms = math.sqrt(ss / max(m_w, 1))
    cov = np.empty((5, 5))
    s2v = ss / max(m_w - 5, 1)
    if pol.final_loss == LOSS_LINEAR and pol.conic_polish:
        covariance_conic(pol.c, wk.jtj6, s2v, p, cov)
    else:
        covariance_from_normal(pol.jtj, s2v, cov)
    span = arc_span(p, wk.x, wk.y, w)
    a = scale * p[2]
    b = scale * p[3]
    th = p[4]
    perm = np.arange(5)
    if b > a:
        a, b = b, a
        th += 0.5 * math.pi
        perm[2] = 3
        perm[3] = 2
    params_out[0] = mx + scale * p[0]
    params_out[1] = my + scale * p[1]
    params_out[2] = a
    params_out[3] = b
    params_out[4] = wrap_pi(th)
    sc = np.array([scale, scale, scale, scale, 1.0])
    for k in range(5):
        for l in range(5):
            cov_out[k, l] = cov[perm[k], perm[l]] * sc[k] * sc[l]
    for i in range(n):
        inlier_out[i] = w[i] > 0.0
    return rms * scale, span, m_w, math.sqrt(ss_all / n) * scale
