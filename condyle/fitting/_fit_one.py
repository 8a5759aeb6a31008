"""One point set through every stage (:func:`fit_one`), and the batch loop over sets
(:func:`fit_batch`); the stages: :mod:`condyle.fitting._fit_stages`,
:mod:`condyle.fitting._fit_robust`, :mod:`condyle.fitting._fit_polish` (the overview:
:mod:`condyle.fitting._kernels`)."""

from __future__ import annotations

import numpy as np

from condyle._numba import jit
from condyle.fitting._fit_base import (
    _PLAIN,
    _ROBUST,
    _ROBUST_SHAPE,
    BOUNDED,
    MAX_ITER,
    METHOD_ALGEBRAIC,
    METHOD_GEOMETRIC,
    MODE_FIRST,
    MODE_PLAIN,
    MODE_ROBUST,
    MODE_ROBUST_SHAPE,
    NOT_ELLIPSE,
    OK,
)
from condyle.fitting._fit_bounded import _n_in
from condyle.fitting._fit_polish import (
    Polished,
    _params,
    final_checks,
    polish_conic,
    polish_params,
    write_summary,
)
from condyle.fitting._fit_robust import robust_stage
from condyle.fitting._fit_stages import (
    hyperbola_test,
    make_plan,
    make_work,
    normalise,
    pick_start,
    sampson_stage,
    starts,
)


@jit
def _failed(status, n_iter, switched):
    return status, n_iter, np.nan, np.nan, 0, np.nan, switched


@jit
def _scaled_limits(prior_in, bounds_in, scale):
    """The semi-axis prior (means and SDs; the fifth slot: its weight, set by the
    polish) and bounds in normalised units."""
    prior = np.zeros(5)
    for k in range(4):
        prior[k] = prior_in[k] / scale
    bounds = np.empty(2)
    bounds[0] = bounds_in[0] / scale
    bounds[1] = bounds_in[1] / scale
    return prior, bounds


@jit
def fit_one(x_in, y_in, opts, mode, prior_in, bounds_in, params_out, cov_out, inlier_out):
    """Fit one point set. Returns (status, n_iter, rms, span, n_inliers, rms_all,
    switched).

    ``opts`` is a :data:`~condyle.fitting._fit_base.FitOptions`; ``mode`` the pass.
    Under ``LOSS_AUTO`` (geometric method; the others fit by plain least squares) the
    first pass (``MODE_FIRST``) is plain least squares and hands off with
    ``_ROBUST_SHAPE`` where the Sampson stage's conic or the finished ellipse is a
    hyperbola or a needle (b < ``_THIN`` a), and with ``_ROBUST`` where the Sampson
    residuals (cheap: most contaminated sets stop there) or the exact orthogonal
    residuals of the finished fit show outliers; the caller then fits again in
    ``MODE_ROBUST_SHAPE`` or ``MODE_ROBUST``: the robust stages, which hand back with
    ``_PLAIN`` (fit again in ``MODE_PLAIN``) where the residuals of every point from the
    inliers' fit show no outliers (the looser test after a needle or hyperbola), and
    otherwise go on robustly and return ``switched = 1``. The caller:
    :func:`fit_auto`.

    ``opts.size_bound``: where the least-squares ellipse runs off to infinite size, the
    semi-axes are held below ``size_bound`` times the extent of the points (twice the
    largest distance from their centroid) and the result is flagged ``BOUNDED``.

    ``params_out`` receives (xc, yc, a, b, theta) in data units, canonical;
    ``cov_out`` the 5x5 covariance; ``inlier_out`` the points used in the final fit.
    ``opts.f_scale <= 0`` means: estimate the robust scale from the data.
    """
    for k in range(5):
        params_out[k] = np.nan
    cov_out[:, :] = np.nan
    inlier_out[:] = True
    status, x, y, mx, my, scale, cap = normalise(x_in, y_in, opts.size_bound)
    if status != OK:
        return _failed(status, 0, 0)
    wk = make_work(x, y)
    prior, bounds = _scaled_limits(prior_in, bounds_in, scale)
    pl = make_plan(opts, mode, scale)
    st = starts(wk, pl)
    if not st.ok_dir and not st.ok_circ:
        return _failed(st.st_dir, 0, 0)
    s2, c = pick_start(wk, pl, st)
    c_start = c.copy()
    status, cu, s2, n_iter = sampson_stage(wk, pl, c, s2)
    if status != OK:
        return _failed(status, n_iter, 0)
    status, cu, valid, typ_u, it = hyperbola_test(wk, pl, cu, c_start, s2)
    n_iter += it
    if status != OK:
        return _failed(status, n_iter, 0)
    weak = False
    switched = 0
    if pl.method == METHOD_GEOMETRIC:
        status, st, weak, switched, it = robust_stage(wk, pl, c, cu, valid, typ_u, st)
        n_iter += it
        if status != OK:
            return _failed(status, n_iter, switched)
    elif not st.ok_dir:
        return _failed(st.st_dir, n_iter, 0)
    else:
        c[:] = st.c_dir
    p, ok = _params(c)
    if not ok:
        return _failed(NOT_ELLIPSE, n_iter, switched)
    has_limits = prior[1] > 0.0 or prior[3] > 0.0 or bounds[0] > 0.0 or bounds[1] < np.inf
    conic_polish = pl.method == METHOD_GEOMETRIC and not has_limits
    m_w = _n_in(wk.w)
    jtj = np.zeros((5, 5))
    converged = True
    capped = False
    final_loss = pl.loss
    if conic_polish:
        status, c, converged, capped, final_loss, m_w, it = polish_conic(
            wk, pl, c, s2, st, cap, weak
        )
        n_iter += it
        if status != OK:
            return _failed(status, n_iter, switched)
        p, _ = _params(c)
    elif pl.method == METHOD_GEOMETRIC or pl.method == METHOD_ALGEBRAIC:
        p, jtj, converged, final_loss, it = polish_params(wk, pl, p, s2, prior, bounds)
        n_iter += it
    pol = Polished(p, c, jtj, converged, capped, conic_polish, final_loss, m_w)
    status = final_checks(wk, pl, pol, weak, typ_u)
    if status != OK and status != MAX_ITER and status != BOUNDED:
        return _failed(status, n_iter, switched)
    rms, span, m, rms_all = write_summary(
        wk, pol, (mx, my, scale), params_out, cov_out, inlier_out
    )
    return status, n_iter, rms, span, m, rms_all, switched


@jit
def fit_auto(x, y, opts, prior, bounds, params_out, cov_out, inlier_out):
    """One set through ``LOSS_AUTO``'s passes (:func:`fit_one`'s docstring): the plain
    pass, the robust pass where it hands off, the plain pass again where that hands
    back; iterations add up. Other losses and methods: one pass. The same return
    values as :func:`fit_one`."""
    st, it, r, sp, m, ra, sw = fit_one(
        x, y, opts, MODE_FIRST, prior, bounds, params_out, cov_out, inlier_out
    )
    if st == _ROBUST or st == _ROBUST_SHAPE:
        mode = MODE_ROBUST if st == _ROBUST else MODE_ROBUST_SHAPE
        st, it2, r, sp, m, ra, sw = fit_one(
            x, y, opts, mode, prior, bounds, params_out, cov_out, inlier_out
        )
        it += it2
    if st == _PLAIN:
        st, it2, r, sp, m, ra, sw = fit_one(
            x, y, opts, MODE_PLAIN, prior, bounds, params_out, cov_out, inlier_out
        )
        it += it2
    return st, it, r, sp, m, ra, sw


@jit
def fit_batch(xs, ys, offsets, opts, prior, bounds, out):
    """Fit every set ``xs[offsets[k]:offsets[k+1]]`` (:func:`fit_auto`; one core,
    sequential). ``out`` holds the outputs per set: (params, cov, status, n_iter,
    rms, span, n_in, rms_all, inliers (per point), switched)."""
    params, covs, status, n_iter, rms, span, n_in, rms_all, inliers, switched = out
    for k in range(offsets.shape[0] - 1):
        lo = offsets[k]
        hi = offsets[k + 1]
        st, it, r, sp, m, ra, sw = fit_auto(
            xs[lo:hi], ys[lo:hi], opts, prior, bounds, params[k], covs[k], inliers[lo:hi]
        )
        status[k] = st
        n_iter[k] = it
        rms[k] = r
        span[k] = sp
        n_in[k] = m
        rms_all[k] = ra
        switched[k] = sw
