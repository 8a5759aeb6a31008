"""Outlier tests, trimming, re-admission and the inliers' fit: stage 5 of
:mod:`condyle.fitting._kernels`."""

from __future__ import annotations

import math

from condyle._numba import jit
from condyle.fitting._fit_base import (
    _EXACT,
    LOSS_LINEAR,
    OUTLIER_Z,
    _median_abs,
    _robust_scale,
)
from condyle.fitting._fit_conic import _is_ellipse
from condyle.fitting._fit_sampson import _sampson_pass, conic_lm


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
def _inlier_fit(c, x, y, w, res, allmask, inmask, max_iter, scr):
    """From conic ``c`` (``res``: every point's Sampson residual from it): drop the
    points beyond 3 robust SD, fit the rest by plain least squares (Sampson, ellipses
    only: on flat arcs the inliers' best conic may be a hyperbola, and the polish that
    follows is over ellipses), then concentration steps (the inlier set within 2.5
    robust SD of the inliers' own fit, at most three) and a reweighting step (every
    point within 3 robust SD). ``c``, ``w`` and ``res`` (every point's residual
    from the returned conic) are updated in place. Returns the iteration count."""
    jtj6, dummy6, dummyg = scr  # scratch
    n_iter = 0
    c0 = c.copy()
    if _trim(res, w, allmask) == res.shape[0]:
        return 0  # no point beyond: the fit stands
    c, it, _, _ = conic_lm(
        c, (x, y, w), (LOSS_LINEAR, 1.0, max_iter, True, 1e-2, False, math.inf), res, jtj6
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
            c,
            (x, y, w),
            (LOSS_LINEAR, 1.0, max_iter, True, 1e-2, False, math.inf),
            res,
            jtj6,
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
            c,
            (x, y, w),
            (LOSS_LINEAR, 1.0, max_iter, True, 1e-2, False, math.inf),
            res,
            jtj6,
        )
        n_iter += it
        if not _is_ellipse(c):
            c[:] = c0
            _sampson_pass(c, x, y, w, LOSS_LINEAR, 1.0, res, dummy6, dummyg, False)
    return n_iter
