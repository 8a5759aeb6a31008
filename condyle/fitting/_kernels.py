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
(:func:`fit_one`; the passes and retries: :func:`condyle.fitting.retry.fit_auto`).

Robust losses are applied by iteratively reweighted least squares: weights
``rho'(r^2 / s^2)`` with soft-L1 ``rho(z) = 2 (sqrt(1 + z) - 1)`` or Huber, and the scale
``s`` re-estimated between stages as 1.4826 x the median absolute residual.
"""

from __future__ import annotations

from condyle.fitting._fit_base import (
    _PLAIN,
    _ROBUST,
    _ROBUST_SHAPE,
    BOUNDED,
    CIRCLE,
    COLLINEAR,
    DIVERGED,
    LOSS_AUTO,
    LOSS_HUBER,
    LOSS_LINEAR,
    LOSS_SOFT_L1,
    MAX_ITER,
    METHOD_ALGEBRAIC,
    METHOD_DIRECT,
    METHOD_GEOMETRIC,
    MODE_FIRST,
    MODE_PLAIN,
    MODE_ROBUST,
    MODE_ROBUST_SHAPE,
    NOT_ELLIPSE,
    NUMERICAL,
    OK,
    TOO_FEW_DISTINCT,
    FitOptions,
    _median_abs,
)
from condyle.fitting._fit_bounded import _pick_bounded, _pick_median
from condyle.fitting._fit_conic import _circle_kasa, conic_to_params, params_to_conic
from condyle.fitting._fit_inliers import _has_outliers, _suspect
from condyle.fitting._fit_one import fit_auto, fit_batch, fit_one
from condyle.fitting._fit_subsets import _arc_order, _conic_through_5, _folds
from condyle.fitting._fit_summary import _spd_inverse_6
from condyle.geometry._ellipse_kernels import foot_points_batch

# the kernels' API: the codes, the batch fit, and the stages the tests reach
__all__ = [
    "BOUNDED",
    "CIRCLE",
    "COLLINEAR",
    "DIVERGED",
    "LOSS_AUTO",
    "LOSS_HUBER",
    "LOSS_LINEAR",
    "LOSS_SOFT_L1",
    "MAX_ITER",
    "METHOD_ALGEBRAIC",
    "METHOD_DIRECT",
    "METHOD_GEOMETRIC",
    "MODE_FIRST",
    "MODE_PLAIN",
    "MODE_ROBUST",
    "MODE_ROBUST_SHAPE",
    "NOT_ELLIPSE",
    "NUMERICAL",
    "OK",
    "TOO_FEW_DISTINCT",
    "_PLAIN",
    "_ROBUST",
    "_ROBUST_SHAPE",
    "FitOptions",
    "_arc_order",
    "_circle_kasa",
    "_conic_through_5",
    "_folds",
    "_has_outliers",
    "_median_abs",
    "_pick_bounded",
    "_pick_median",
    "_spd_inverse_6",
    "_suspect",
    "conic_to_params",
    "fit_auto",
    "fit_batch",
    "fit_one",
    "foot_points_batch",
    "params_to_conic",
]
