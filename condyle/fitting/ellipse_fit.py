"""Least-squares ellipse fits to profile points, with uncertainties.

Three methods:

``"algebraic"``
    Paper 001 eq. 1: minimise ``sum_j ((u_j/a)^2 + (v_j/b)^2 - 1)^2`` over
    ``(xc, yc, a, b, theta)``, where ``(u_j, v_j)`` are the points in the ellipse's frame.
    Kept to reproduce the paper. The residual is the algebraic one, roughly
    ``2 d / R`` for a point at distance ``d`` from a curve of local radius ``R``, so
    points count less the larger the ellipse; on partial, noisy arcs this biases the fit
    towards large ellipses (and, unbounded, it drifts to huge ones). Do not use it for
    measurement.
``"direct"``
    The closed-form ellipse-specific conic fit of Fitzgibbon, Pilu & Fisher (1999) in the
    numerically stable form of Halir & Flusser (1998), on normalised data. Fast, always an
    ellipse, but still algebraic: biased on short noisy arcs and not robust to outliers.
``"geometric"`` (default)
    Orthogonal-distance (maximum-likelihood for isotropic Gaussian noise) fit, started
    from the better of the direct fit and a circle fit, with optional bounds or a
    Gaussian prior on the semi-axes. See :mod:`condyle.fitting._kernels` for the stages.
    Its default loss, ``"auto"``, keeps the plain least-squares fit unless that fit
    shows outliers or comes out a needle or a hyperbola, and the soft-L1 fit with the
    inliers' refit confirms outliers; it then returns the robust fit. Where no finite least-squares ellipse exists (short noisy arcs), the
    result is the best ellipse within a size bound, flagged ``capped``; where no
    ellipse fit converges at all, the best circle, flagged the same way.

References
----------
Fitzgibbon A, Pilu M, Fisher RB (1999) Direct least square fitting of ellipses. IEEE
TPAMI 21(5):476-480. doi:10.1109/34.765658
Halir R, Flusser J (1998) Numerically stable direct least squares fitting of ellipses.
WSCG'98.
Ahn SJ, Rauh W, Warnecke HJ (2001) Least-squares orthogonal distances fitting of circle,
sphere, ellipse, hyperbola, and parabola. Pattern Recognition 34:2283-2303.
doi:10.1016/S0031-3203(00)00152-7
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from condyle._typing import ArrayLike, FloatArray
from condyle.fitting import _kernels as _k
from condyle.fitting._status import STATUS_MESSAGES
from condyle.fitting.results import (
    EllipseFit,
    EllipseFitBatch,
    Plane,
    _readonly,
    _validate_points,
    fit_plane,
)
from condyle.fitting.retry import fit_auto, kernel_options

__all__ = [
    "EllipseFit",
    "EllipseFitBatch",
    "Plane",
    "fit_ellipse",
    "fit_ellipses",
    "fit_plane",
]

_METHODS = {
    "algebraic": _k.METHOD_ALGEBRAIC,
    "direct": _k.METHOD_DIRECT,
    "geometric": _k.METHOD_GEOMETRIC,
}
_LOSSES = {
    "linear": _k.LOSS_LINEAR,
    "soft_l1": _k.LOSS_SOFT_L1,
    "huber": _k.LOSS_HUBER,
    "auto": _k.LOSS_AUTO,
}


# ------------------------------------------------------------------------ validation
def _options(
    method: str,
    loss: str,
    f_scale: float | None,
    max_iter: int,
    semi_axis_bounds,
    semi_axis_prior,
) -> tuple:
    if method not in _METHODS:
        raise ValueError(f"method must be one of {sorted(_METHODS)}, got {method!r}")
    if loss not in _LOSSES:
        raise ValueError(f"loss must be one of {sorted(_LOSSES)}, got {loss!r}")
    if f_scale is not None and not (math.isfinite(f_scale) and f_scale > 0):
        raise ValueError(f"f_scale must be a positive number or None, got {f_scale!r}")
    if int(max_iter) < 1:
        raise ValueError(f"max_iter must be >= 1, got {max_iter}")
    if method != "geometric" and (
        semi_axis_bounds is not None or semi_axis_prior is not None
    ):
        raise ValueError(
            "semi_axis_bounds and semi_axis_prior apply to the geometric "
            f"method only, not {method!r}"
        )
    bounds = np.array([0.0, np.inf])
    if semi_axis_bounds is not None:
        lo, hi = (float(v) for v in semi_axis_bounds)
        if not (0.0 <= lo < hi):
            raise ValueError(
                f"semi_axis_bounds must be (lo, hi) with 0 <= lo < hi, "
                f"got {semi_axis_bounds!r}"
            )
        bounds[:] = lo, hi
    prior = np.zeros(4)
    if semi_axis_prior is not None:
        try:
            (a0, sa), (b0, sb) = semi_axis_prior
        except (TypeError, ValueError):
            raise ValueError(
                "semi_axis_prior must be ((a0, sd_a), (b0, sd_b)) for the "
                "major and minor semi-axes"
            ) from None
        vals = [float(v) for v in (a0, sa, b0, sb)]
        if not all(math.isfinite(v) and v > 0 for v in vals):
            raise ValueError(f"semi_axis_prior values must be finite and > 0, got {vals}")
        prior[:] = vals
    return _METHODS[method], _LOSSES[loss], (f_scale or 0.0), int(max_iter), prior, bounds


# ------------------------------------------------------------------------------- API
def fit_ellipse(
    points: ArrayLike,
    *,
    method: str = "geometric",
    loss: str = "auto",
    f_scale: float | None = None,
    trim: bool = True,
    max_iter: int = 100,
    semi_axis_bounds: tuple[float, float] | None = None,
    semi_axis_prior: tuple[tuple[float, float], tuple[float, float]] | None = None,
    short_arc_rel_se: float = 0.05,
    size_bound: float = 10.0,
    strict: bool = False,
) -> EllipseFit:
    """Fit an ellipse to 2-D points (or to 3-D points lying near a plane).

    Parameters
    ----------
    points : (n, 2) or (n, 3) array_like
        Profile points, n >= 5. 3-D points are first fitted with a plane
        (:func:`fit_plane`); the ellipse is fitted to their in-plane coordinates and the
        plane is returned with the fit.
    method : {"geometric", "direct", "algebraic"}
        See the module docstring. ``"algebraic"`` reproduces paper 001 eq. 1.
    loss : {"auto", "linear", "soft_l1", "huber"}
        Loss on the residuals. A robust loss down-weights outliers; with ``trim`` the
        fit is then repeated by plain least squares on the points within three robust
        standard deviations. ``"auto"`` (default) fits by plain least squares (the
        maximum-likelihood fit for Gaussian noise) unless the residuals of that fit
        show outliers (one beyond five robust standard deviations, 1.4826 x the
        median absolute residual; 3% and at least 6 beyond three; or an RMS above 1.5
        robust standard deviations) or the fit is a needle (b < 0.35 a) or a
        hyperbola. Then it fits with ``"soft_l1"`` and the trimmed refit, and keeps
        that fit where the residuals of every point from the inliers' fit confirm
        outliers; otherwise it returns the plain least-squares fit, bit for bit.
        ``EllipseFit.loss`` says which was used. About 1% of clean sets of 200
        Gaussian points take the robust fit.
    f_scale : float, optional
        Residual scale of the robust loss (data units). Default: estimated from the data
        (1.4826 x median absolute residual, re-estimated between stages).
    trim : bool
        Trimmed refit after a robust fit (ignored for the linear loss).
    max_iter : int
        Iteration limit of each Levenberg-Marquardt stage.
    semi_axis_bounds : (lo, hi), optional
        Box constraint on both semi-axes (geometric method).
    semi_axis_prior : ((a0, sd_a), (b0, sd_b)), optional
        Gaussian prior on the major and minor semi-axes (geometric method); useful on
        short arcs, where the curve is determined but a and b individually are not.
    short_arc_rel_se : float
        Relative standard error of a or b above which ``short_arc`` is set.
    size_bound : float
        Where the least-squares ellipse runs off to infinite size (a nearly straight or
        parabolic arc: short noisy arcs), the fit returns the best ellipse whose
        semi-axes are at most ``size_bound`` times the extent of the points (twice the
        largest distance of a point from their centroid), flagged ``capped=True``,
        ``short_arc=True``, status 2, with a message saying that its size is set by the
        bound. Its covariance, taken at the bound, gives the semi-axes and the centre
        very large standard errors: the data do not determine them. (Geometric method
        without ``semi_axis_bounds``/``semi_axis_prior``, which bound the fit already.)
    strict : bool
        Count a capped fit as a failure (falsy) instead of a bounded answer.

    Returns
    -------
    EllipseFit
        Truthy on success (a capped fit included, unless ``strict``). Degenerate data
        (fewer than 5 distinct points, collinear points, points on a hyperbola) give a
        failed fit with a message, never a wrong ellipse.

    Raises
    ------
    ValueError
        For input that is not a point array: wrong shape, fewer than 5 points, NaN or
        inf, non-numeric values, or unknown options.

    Examples
    --------
    >>> import numpy as np
    >>> from condyle.geometry import Ellipse
    >>> truth = Ellipse(xc=2.0, yc=-1.0, a=25.0, b=20.0, theta=0.3)
    >>> fit = fit_ellipse(truth.points(np.linspace(0.0, 2.5, 60)))
    >>> bool(fit), round(fit.a, 6), round(fit.b, 6)
    (True, 25.0, 20.0)
    >>> fit_ellipse(np.c_[np.arange(10.0), 2 * np.arange(10.0)]).message
    'points are collinear: no ellipse passes through a straight line'
    """
    p = _validate_points(points)
    plane = None
    if p.shape[1] == 3:
        try:
            plane = fit_plane(p)
        except ValueError:
            return _failed(_k.COLLINEAR, method, loss, p.shape[0])
        p = plane.to_plane(p)
    opts = _FitOptions(
        method=method,
        loss=loss,
        f_scale=f_scale,
        trim=trim,
        max_iter=max_iter,
        semi_axis_bounds=semi_axis_bounds,
        semi_axis_prior=semi_axis_prior,
        short_arc_rel_se=short_arc_rel_se,
        size_bound=size_bound,
        strict=strict,
    )
    batch = _fit_arrays([np.ascontiguousarray(p)], opts, [plane] if plane else None)
    return batch[0]


def fit_ellipses(
    point_sets: Sequence[ArrayLike] | np.ndarray,
    *,
    method: str = "geometric",
    loss: str = "auto",
    f_scale: float | None = None,
    trim: bool = True,
    max_iter: int = 100,
    semi_axis_bounds: tuple[float, float] | None = None,
    semi_axis_prior: tuple[tuple[float, float], tuple[float, float]] | None = None,
    short_arc_rel_se: float = 0.05,
    size_bound: float = 10.0,
    strict: bool = False,
) -> EllipseFitBatch:
    """Fit many point sets at once (the fast path); same answers as :func:`fit_ellipse`.

    ``point_sets`` is a sequence of (n_i, 2) or (n_i, 3) arrays, or one
    (n_sets, n, 2|3) array. Options as in :func:`fit_ellipse`. Invalid input in any set
    raises ``ValueError`` naming the set, before anything is fitted.

    Examples
    --------
    >>> import numpy as np
    >>> from condyle.geometry import Ellipse
    >>> t = np.linspace(0.0, 2.0, 40)
    >>> sets = [Ellipse(xc=0.0, yc=0.0, a=20.0 + k, b=15.0, theta=0.1).points(t)
    ...         for k in range(3)]
    >>> [round(f.a, 6) for f in fit_ellipses(sets)]
    [20.0, 21.0, 22.0]
    """
    sets = list(point_sets)
    if not sets:
        raise ValueError("point_sets is empty")
    arrays = []
    planes: list[Plane | None] = []
    no_plane: list[int] = []
    any3d = False
    for i, s in enumerate(sets):
        p = _validate_points(s, name=f"point set {i}")
        if p.shape[1] == 3:
            any3d = True
            try:
                plane = fit_plane(p)
                p = plane.to_plane(p)
            except ValueError:
                plane = None
                no_plane.append(i)
                p = np.zeros((p.shape[0], 2))
            planes.append(plane)
        else:
            planes.append(None)
        arrays.append(np.ascontiguousarray(p))
    opts = _FitOptions(
        method=method,
        loss=loss,
        f_scale=f_scale,
        trim=trim,
        max_iter=max_iter,
        semi_axis_bounds=semi_axis_bounds,
        semi_axis_prior=semi_axis_prior,
        short_arc_rel_se=short_arc_rel_se,
        size_bound=size_bound,
        strict=strict,
    )
    return _fit_arrays(arrays, opts, planes if any3d else None, no_plane)


@dataclass(frozen=True, slots=True, kw_only=True)
class _FitOptions:
    """The options of :func:`fit_ellipse` / :func:`fit_ellipses` (validated by
    :func:`_options`)."""

    method: str
    loss: str
    f_scale: float | None
    trim: bool
    max_iter: int
    semi_axis_bounds: tuple[float, float] | None
    semi_axis_prior: tuple[tuple[float, float], tuple[float, float]] | None
    short_arc_rel_se: float
    size_bound: float
    strict: bool


def _fit_arrays(arrays: list[FloatArray], opts: _FitOptions, planes, no_plane=()):
    codes = _options(
        opts.method,
        opts.loss,
        opts.f_scale,
        opts.max_iter,
        opts.semi_axis_bounds,
        opts.semi_axis_prior,
    )
    if not (math.isfinite(opts.short_arc_rel_se) and opts.short_arc_rel_se > 0):
        raise ValueError(f"short_arc_rel_se must be > 0, got {opts.short_arc_rel_se}")
    if not (math.isfinite(opts.size_bound) and opts.size_bound >= 1.0):
        raise ValueError(f"size_bound must be a number >= 1, got {opts.size_bound}")
    mcode, lcode, fs, mi, prior, bounds = codes
    kopts = kernel_options(mcode, lcode, fs, opts.trim, mi, opts.size_bound)
    user_bounded = opts.semi_axis_bounds is not None or opts.semi_axis_prior is not None
    o = fit_auto(
        arrays,
        kopts,
        prior,
        bounds,
        rescue=mcode == _k.METHOD_GEOMETRIC and not user_bounded,
    )
    for i in no_plane:  # 3-D sets that do not span a plane
        o["status"][i] = _k.COLLINEAR
        o["params"][i] = np.nan
    return EllipseFitBatch(
        params=o["params"],
        cov=o["cov"],
        status=o["status"],
        n_iter=o["n_iter"],
        rms=o["rms"],
        rms_all=o["rms_all"],
        arc_span_deg=np.degrees(o["span"]),
        n_points=o["sizes"],
        n_inliers=o["n_in"],
        inliers=o["inliers"],
        offsets=o["offsets"],
        method=opts.method,
        loss=opts.loss,
        short_arc_rel_se=opts.short_arc_rel_se,
        planes=planes,
        switched=o["switched"].astype(bool),
        strict=opts.strict,
    )


def _failed(status: int, method: str, loss: str, n: int) -> EllipseFit:
    return EllipseFit(
        ellipse=None,
        success=False,
        status=status,
        message=STATUS_MESSAGES[status],
        method=method,
        loss=loss,
        rms=float("nan"),
        rms_all=float("nan"),
        cov=_readonly(np.full((5, 5), np.nan)),
        n_points=n,
        n_inliers=0,
        n_iter=0,
        arc_span_deg=float("nan"),
        short_arc=False,
        inliers=_readonly(np.zeros(n, dtype=bool)),
    )
