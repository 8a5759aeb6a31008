"""One point set through every stage (:func:`fit_one`; the stages:
:mod:`condyle.fitting._kernels`)."""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.fitting._fit_base import (
    _DIVERGE,
    _EXACT,
    _LOSS_AUTO_ROBUST,
    _LOSS_AUTO_SHAPE,
    _PLAIN,
    _ROBUST,
    _ROBUST_SHAPE,
    _THIN,
    BOUNDED,
    COLLINEAR,
    DIVERGED,
    LOSS_AUTO,
    LOSS_LINEAR,
    LOSS_SOFT_L1,
    MAX_ITER,
    METHOD_ALGEBRAIC,
    METHOD_GEOMETRIC,
    NOT_ELLIPSE,
    NUMERICAL,
    OK,
    RES_ALGEBRAIC,
    RES_ORTHOGONAL,
    TOO_FEW_DISTINCT,
    _median_abs,
    _robust_scale,
    has_distinct,
    wrap_pi,
)
from condyle.fitting._fit_bounded import (
    _bounded_lm,
    _capped_concentrate,
    _n_in,
    _pick_bounded,
    _pick_median,
)
from condyle.fitting._fit_conic import (
    _circle_kasa,
    _circle_lm,
    _is_ellipse,
    conic_to_params,
    direct_fit,
    params_to_conic,
)
from condyle.fitting._fit_geometric import _param_pass, param_lm
from condyle.fitting._fit_inliers import _has_outliers, _inlier_fit, _outliers_seen, _trim
from condyle.fitting._fit_sampson import _conic_exact_pass, _sampson_pass, conic_lm
from condyle.fitting._fit_subsets import (
    _arc_order,
    _centroid_scatter,
    _folds,
    _subset_compete,
)
from condyle.fitting._fit_summary import (
    arc_span,
    covariance_conic,
    covariance_from_normal,
)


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
