"""The first stages of :func:`condyle.fitting._fit_one.fit_one`: normalising the points,
the pass's plan, the starting conics, the Sampson stage and the hyperbola test.

Each stage takes the normalised data and scratch as one :data:`Work` tuple and the
pass's settings as one :data:`Plan`; results come back as values (the arrays in
``Work`` are the only state shared between stages)."""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from condyle._numba import jit
from condyle.fitting._fit_base import (
    _EXACT,
    _ROBUST,
    _ROBUST_SHAPE,
    _THIN,
    COLLINEAR,
    LOSS_AUTO,
    LOSS_LINEAR,
    LOSS_SOFT_L1,
    METHOD_GEOMETRIC,
    MODE_FIRST,
    MODE_PLAIN,
    MODE_ROBUST,
    MODE_ROBUST_SHAPE,
    NOT_ELLIPSE,
    OK,
    TOO_FEW_DISTINCT,
    _median_abs,
    _robust_scale,
    has_distinct,
)
from condyle.fitting._fit_conic import (
    _circle_kasa,
    _circle_lm,
    _is_ellipse,
    conic_to_params,
    direct_fit,
    params_to_conic,
)
from condyle.fitting._fit_inliers import _has_outliers
from condyle.fitting._fit_sampson import _sampson_pass, conic_lm
from condyle.fitting._fit_subsets import _centroid_scatter

# the normalised points, their weights and residuals, and the scratch every stage uses
Work = namedtuple(
    "Work", ("x", "y", "w", "res", "allmask", "jtj6", "dummy6", "dummyg", "arc_u")
)
# one pass's settings: the loss it fits with and what LOSS_AUTO asks of it
Plan = namedtuple(
    "Plan",
    (
        "method",
        "loss",
        "robust",  # a robust loss (not plain least squares)
        "auto",  # LOSS_AUTO's plain pass: hand off on outliers or a needle
        "auto_robust",  # LOSS_AUTO's robust pass: hand back where none are seen
        "loose",  # ... after a needle or hyperbola (the looser test)
        "fixed_s2",  # the given robust scale squared, normalised; -1: estimate it
        "trim",
        "max_iter",
    ),
)
# the starting conics: the direct fit and (geometric) the robust circle
Starts = namedtuple(
    "Starts", ("st_dir", "ok_dir", "c_dir", "ok_circ", "c_circ", "cx", "cy")
)


@jit
def normalise(x_in, y_in, size_bound):
    """Centre the points and scale them to unit RMS radius. Returns (status, x, y,
    mx, my, scale, cap), ``cap`` the size bound in normalised units; the status is
    ``TOO_FEW_DISTINCT`` or ``COLLINEAR`` where no ellipse can be fitted."""
    n = x_in.shape[0]
    mx, my, sxx, syy, sxy = _centroid_scatter(x_in, y_in)
    scale = math.sqrt((sxx + syy) / n)
    x = np.empty(n)
    y = np.empty(n)
    if not scale > 0.0:
        return TOO_FEW_DISTINCT, x, y, mx, my, scale, 0.0
    for i in range(n):
        x[i] = (x_in[i] - mx) / scale
        y[i] = (y_in[i] - my) / scale
    if not has_distinct(x, y, 1e-12, 5):
        return TOO_FEW_DISTINCT, x, y, mx, my, scale, 0.0
    r_max = 0.0
    for i in range(n):
        r_max = max(r_max, x[i] * x[i] + y[i] * y[i])
    cap = size_bound * 2.0 * math.sqrt(r_max)  # the size bound, normalised units
    # collinearity: smallest eigenvalue of the 2x2 scatter (normalised, trace = 1)
    tr = (sxx + syy) / (n * scale * scale)
    det = (sxx * syy - sxy * sxy) / (n * scale * scale) ** 2
    lam_min = 0.5 * tr - math.sqrt(max(0.25 * tr * tr - det, 0.0))
    if lam_min < 1e-12:
        return COLLINEAR, x, y, mx, my, scale, cap
    return OK, x, y, mx, my, scale, cap


@jit
def make_work(x, y):
    n = x.shape[0]
    return Work(
        x,
        y,
        np.ones(n),
        np.empty(n),
        np.ones(n, dtype=np.bool_),
        np.zeros((6, 6)),
        np.empty((6, 6)),
        np.empty(6),
        np.empty(n),
    )


@jit
def make_plan(opts, mode, scale):
    """The pass's plan. ``LOSS_AUTO`` fits by plain least squares (the direct and
    algebraic methods always); its robust passes by soft-L1."""
    auto = (
        opts.loss == LOSS_AUTO and opts.method == METHOD_GEOMETRIC and mode == MODE_FIRST
    )
    auto_robust = mode == MODE_ROBUST or mode == MODE_ROBUST_SHAPE
    loss = opts.loss
    if auto_robust:
        loss = LOSS_SOFT_L1
    elif loss == LOSS_AUTO or mode == MODE_PLAIN:
        loss = LOSS_LINEAR
    fixed_s2 = (opts.f_scale / scale) ** 2 if opts.f_scale > 0.0 else -1.0
    return Plan(
        opts.method,
        loss,
        loss != LOSS_LINEAR,
        auto,
        auto_robust,
        mode == MODE_ROBUST_SHAPE,
        fixed_s2,
        opts.trim,
        opts.max_iter,
    )


@jit
def starts(wk, pl):
    """The direct fit and (geometric method) Kasa's circle refined by a few robust
    orthogonal-distance steps."""
    x, y, w, res = wk.x, wk.y, wk.w, wk.res
    c_dir = np.zeros(6)
    st_dir = direct_fit(x, y, w, c_dir)
    c_circ = np.zeros(6)
    ok_circ = False
    cx = 0.0
    cy = 0.0
    if pl.method == METHOD_GEOMETRIC:
        cx, cy, r, ok_circ = _circle_kasa(x, y)
        if ok_circ:
            s2c = 1.0
            if pl.robust:
                for i in range(x.shape[0]):
                    dx = x[i] - cx
                    dy = y[i] - cy
                    res[i] = math.sqrt(dx * dx + dy * dy) - r
                s2c = (
                    pl.fixed_s2
                    if pl.fixed_s2 > 0.0
                    else _robust_scale(res, wk.allmask) ** 2
                )
            cx, cy, r = _circle_lm(x, y, w, cx, cy, r, pl.loss, s2c, 4)
            params_to_conic(cx, cy, r, r, 0.0, c_circ)
            ok_circ = r > 0.0 and math.isfinite(r)
    return Starts(st_dir, st_dir == OK, c_dir, ok_circ, c_circ, cx, cy)


@jit
def pick_start(wk, pl, st):
    """The robust scale both starts share, and the start with the lower Sampson cost.
    Returns (s2, c)."""
    x, y, w, res = wk.x, wk.y, wk.w, wk.res
    s2 = 1.0
    if pl.robust:
        if pl.fixed_s2 > 0.0:
            s2 = pl.fixed_s2
        else:
            cref = st.c_circ if st.ok_circ else st.c_dir
            _sampson_pass(
                cref, x, y, w, LOSS_LINEAR, 1.0, res, np.empty((6, 6)), np.empty(6), False
            )
            s2 = _robust_scale(res, wk.allmask) ** 2
    c = np.empty(6)
    if st.ok_dir and st.ok_circ:
        cost_d = _sampson_pass(
            st.c_dir, x, y, w, pl.loss, s2, res, wk.dummy6, wk.dummyg, False
        )
        cost_c = _sampson_pass(
            st.c_circ, x, y, w, pl.loss, s2, res, wk.dummy6, wk.dummyg, False
        )
        c[:] = st.c_dir if cost_d <= cost_c else st.c_circ
    elif st.ok_dir:
        c[:] = st.c_dir
    else:
        c[:] = st.c_circ
    return s2, c


@jit
def sampson_stage(wk, pl, c, s2):
    """LM on the Sampson distance from ``c``; with a robust loss and an estimated scale,
    fitted again while the fit's own scale is much smaller (at most four times; an
    ellipse is not given up for a hyperbola on the way). Under ``LOSS_AUTO``'s plain
    pass, hands off (``_ROBUST_SHAPE``, ``_ROBUST``) on a needle, a hyperbola or
    outliers. Returns (status, conic, s2, iterations)."""
    x, y, w, res, jtj6 = wk.x, wk.y, wk.w, wk.res, wk.jtj6
    cu = c.copy()
    # with a robust loss only the inlier split depends on this stage: 0.3 SE suffices
    tol = 1e-1 if pl.robust else 1e-4
    cu, n_iter, _, _ = conic_lm(
        cu, (x, y, w), (pl.loss, s2, pl.max_iter, False, tol, False, np.inf), res, jtj6
    )
    if pl.auto:
        pu = conic_to_params(cu)
        if not pu[5] or pu[3] < _THIN * pu[2]:
            return _ROBUST_SHAPE, cu, s2, n_iter
        if _has_outliers(res, wk.allmask):
            return _ROBUST, cu, s2, n_iter
    if pl.robust and pl.fixed_s2 <= 0.0:
        # the scale of the start's residuals counts the outliers' pull
        c_prev = np.empty(6)
        for _ in range(4):
            s2n = _robust_scale(res, wk.allmask) ** 2
            if not s2n < 0.25 * s2:
                break
            c_prev[:] = cu
            cu, it1, _, _ = conic_lm(
                cu,
                (x, y, w),
                (pl.loss, s2n, pl.max_iter, False, 1e-1, False, np.inf),
                res,
                jtj6,
            )
            n_iter += it1
            if _is_ellipse(c_prev) and not _is_ellipse(cu):
                cu[:] = c_prev
                _sampson_pass(cu, x, y, w, pl.loss, s2, res, wk.dummy6, wk.dummyg, False)
                break
            s2 = s2n
    return OK, cu, s2, n_iter


@jit
def hyperbola_test(wk, pl, cu, c_start, s2):
    """Where the best conic is a hyperbola or parabola: is the best ellipse much worse
    (median absolute residual over twice the conic's)? Returns (status, conic,
    valid, typ_u, iterations): ``valid`` False where the robust candidates may still
    find an ellipse (robust, trimmed, geometric), ``NOT_ELLIPSE`` where they may not."""
    valid = True
    typ_u = 0.0
    n_iter = 0
    if _is_ellipse(cu):
        return OK, cu, valid, typ_u, n_iter
    res = wk.res
    typ_u = _median_abs(res, wk.allmask)
    ce = c_start.copy()
    ce, n_iter, _, _ = conic_lm(
        ce,
        (wk.x, wk.y, wk.w),
        (pl.loss, s2, pl.max_iter, True, 1e-4, False, np.inf),
        res,
        wk.jtj6,
    )
    typ_e = _median_abs(res, wk.allmask)
    if not _is_ellipse(ce) or typ_e > 2.0 * typ_u + _EXACT:
        if not (pl.robust and pl.trim and pl.method == METHOD_GEOMETRIC):
            return NOT_ELLIPSE, cu, valid, typ_u, n_iter
        valid = False  # the other candidates may still find an ellipse
        return OK, cu, valid, typ_u, n_iter
    return OK, ce, valid, typ_u, n_iter
