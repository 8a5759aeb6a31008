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

from condyle._numba import kernels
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


def _run_kernel(arrays, mcode, lcode, fs, trim, mi, prior, bounds, size_bound) -> dict:
    """The compiled batch fit of ``arrays``; its outputs by name."""
    n_sets = len(arrays)
    sizes = np.array([a.shape[0] for a in arrays], dtype=np.int64)
    offsets = np.zeros(n_sets + 1, dtype=np.int64)
    np.cumsum(sizes, out=offsets[1:])
    allp = np.concatenate(arrays, axis=0)
    o = {
        "params": np.empty((n_sets, 5)),
        "cov": np.empty((n_sets, 5, 5)),
        "status": np.empty(n_sets, dtype=np.int64),
        "n_iter": np.empty(n_sets, dtype=np.int64),
        "rms": np.empty(n_sets),
        "span": np.empty(n_sets),
        "n_in": np.empty(n_sets, dtype=np.int64),
        "rms_all": np.empty(n_sets),
        "inliers": np.ones(allp.shape[0], dtype=np.bool_),
        "switched": np.zeros(n_sets, dtype=np.int64),
        "sizes": sizes,
        "offsets": offsets,
    }
    kernels(_k).fit_batch(
        np.ascontiguousarray(allp[:, 0]),
        np.ascontiguousarray(allp[:, 1]),
        offsets,
        mcode,
        lcode,
        fs,
        bool(trim and lcode != _k.LOSS_LINEAR),
        mi,
        prior,
        bounds,
        float(size_bound),
        o["params"],
        o["cov"],
        o["status"],
        o["n_iter"],
        o["rms"],
        o["span"],
        o["n_in"],
        o["rms_all"],
        o["inliers"],
        o["switched"],
    )
    return o


def _copy_set(o: dict, i: int, r: dict, j: int) -> None:
    """Set ``i`` of the outputs ``o`` from set ``j`` of the outputs ``r``."""
    for key in ("params", "cov", "status", "n_iter", "rms", "span", "n_in", "rms_all"):
        o[key][i] = r[key][j]
    o["switched"][i] = r["switched"][j]
    lo, hi = o["offsets"][i], o["offsets"][i + 1]
    o["inliers"][lo:hi] = r["inliers"][r["offsets"][j] : r["offsets"][j + 1]]


def _circle(points: FloatArray, o: dict, i: int) -> None:
    """The best-fitting circle (orthogonal distances, Gauss-Newton from Kasa's fit) as
    set ``i`` of ``o``, status CIRCLE; theta is undetermined (infinite variance)."""
    c0 = points.mean(axis=0)
    q = points - c0
    sc = float(np.sqrt(np.mean(np.sum(q * q, axis=1))))
    q = q / sc
    a = np.c_[q, np.ones(len(q))]
    sol = np.linalg.lstsq(a, np.sum(q * q, axis=1), rcond=None)[0]
    cx, cy = sol[0] / 2, sol[1] / 2
    r = float(np.sqrt(max(sol[2] + cx * cx + cy * cy, 1e-12)))
    for _ in range(50):
        d = q - np.array([cx, cy])
        dist = np.hypot(d[:, 0], d[:, 1])
        jac = np.c_[-d / dist[:, None], -np.ones(len(q))]
        step = np.linalg.lstsq(jac, -(dist - r), rcond=None)[0]
        cx, cy, r = cx + step[0], cy + step[1], r + step[2]
        if np.max(np.abs(step)) < 1e-12:
            break
    d = q - np.array([cx, cy])
    dist = np.hypot(d[:, 0], d[:, 1])
    res = (dist - r) * sc
    jac = np.c_[-d / dist[:, None], -np.ones(len(q))]
    s2 = float(res @ res) / max(len(q) - 3, 1)
    # (xc, yc, a, b) = M (cx, cy, r): a = b = r; the orientation of a circle is free
    m = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0, 0, 1.0], [0, 0, 0]])
    cov = m @ (s2 * np.linalg.pinv(jac.T @ jac)) @ m.T
    cov[4, 4] = np.inf
    o["params"][i] = (c0[0] + sc * cx, c0[1] + sc * cy, sc * r, sc * r, 0.0)
    o["cov"][i] = cov
    o["status"][i] = _k.CIRCLE
    o["rms"][i] = o["rms_all"][i] = float(np.sqrt(np.mean(res * res)))
    ang = np.unwrap(np.sort(np.arctan2(d[:, 1], d[:, 0])))
    gaps = np.diff(np.r_[ang, ang[0] + 2 * np.pi])
    o["span"][i] = 2 * np.pi - float(gaps.max())
    o["n_in"][i] = len(q)
    o["n_iter"][i] = 0
    lo, hi = o["offsets"][i], o["offsets"][i + 1]
    o["inliers"][lo:hi] = True


def _conic_rms(points: FloatArray) -> float:
    """RMS Sampson distance of the points to their best general conic (algebraic fit on
    normalised data: the smallest right singular vector)."""
    q = points - points.mean(axis=0)
    sc = float(np.sqrt(np.mean(np.sum(q * q, axis=1))))
    x, y = q[:, 0] / sc, q[:, 1] / sc
    d = np.c_[x * x, x * y, y * y, x, y, np.ones_like(x)]
    c = np.linalg.svd(d, full_matrices=False)[2][-1]
    f = d @ c
    gx = 2 * c[0] * x + c[1] * y + c[3]
    gy = c[1] * x + 2 * c[2] * y + c[4]
    return float(np.sqrt(np.mean(f * f / np.maximum(gx * gx + gy * gy, 1e-300)))) * sc


def _rescue(arrays, o: dict, codes, opts: _FitOptions) -> None:
    """Geometric fits that found no ellipse (and, under the default loss, fits that
    reached the iteration limit): the other loss (plain least squares after a robust
    fit, soft-L1 after a plain one) gets a chance; default fits still at the iteration
    limit then run for ten times as many iterations; for a fit that diverges (not for
    points on a hyperbola), the best circle is the bounded answer."""
    mcode, lcode, fs, mi, prior, bounds = codes
    bad = [_k.NOT_ELLIPSE, _k.DIVERGED] + ([_k.MAX_ITER] if lcode == _k.LOSS_AUTO else [])
    failed = np.flatnonzero(np.isin(o["status"], bad))
    robust_first = (lcode not in (_k.LOSS_LINEAR, _k.LOSS_AUTO)) | (o["switched"] > 0)
    for alt in (_k.LOSS_LINEAR, _k.LOSS_SOFT_L1):
        sel = [i for i in failed if robust_first[i] == (alt == _k.LOSS_LINEAR)]
        if not sel:
            continue
        r = _run_kernel(
            [arrays[i] for i in sel],
            mcode,
            alt,
            fs,
            True,
            mi,
            prior,
            bounds,
            opts.size_bound,
        )
        for j, i in enumerate(sel):
            done = (_k.OK, _k.BOUNDED)
            if r["status"][j] in done or (
                r["status"][j] == _k.MAX_ITER and o["status"][i] != _k.MAX_ITER
            ):
                _copy_set(o, i, r, j)
                o["switched"][i] = int(alt != _k.LOSS_LINEAR)
            elif o["status"][i] == _k.DIVERGED and r["status"][j] == _k.DIVERGED:
                _circle(arrays[i], o, i)
    if lcode == _k.LOSS_AUTO:
        # where both losses stopped at the iteration limit (slow progress along a
        # valley, on short noisy arcs), the default fit goes on for ten times as long
        still = np.flatnonzero(o["status"] == _k.MAX_ITER)
        if still.size:
            r = _run_kernel(
                [arrays[i] for i in still],
                mcode,
                lcode,
                fs,
                True,
                10 * mi,
                prior,
                bounds,
                opts.size_bound,
            )
            for j, i in enumerate(still):
                if r["status"][j] in (_k.OK, _k.BOUNDED):
                    _copy_set(o, i, r, j)
    for i in np.flatnonzero(o["status"] == _k.NOT_ELLIPSE):
        # the verdict "hyperbola" stands when the best circle (an ellipse too) fits
        # more than twice as badly as the best conic, the kernel's own rule; otherwise
        # (short noisy arcs, where the ellipse-only search stalled) the circle is the
        # bounded answer
        keep = {k: o[k][i].copy() for k in ("params", "cov", "status", "span", "rms")}
        _circle(arrays[i], o, i)
        if o["rms"][i] > 2.0 * _conic_rms(arrays[i]):
            for k, v in keep.items():
                o[k][i] = v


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
    o = _run_kernel(
        arrays, mcode, lcode, fs, opts.trim, mi, prior, bounds, opts.size_bound
    )
    user_bounded = opts.semi_axis_bounds is not None or opts.semi_axis_prior is not None
    if mcode == _k.METHOD_GEOMETRIC and not user_bounded:
        _rescue(arrays, o, codes, opts)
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
