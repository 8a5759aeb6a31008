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
    from the better of the direct fit and a circle fit, with an optional robust loss and
    optional bounds or a Gaussian prior on the semi-axes. See
    :mod:`condyle.fitting._kernels` for the stages.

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
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from condyle._typing import ArrayLike, BoolArray, FloatArray
from condyle.fitting import _kernels as _k
from condyle.fitting._status import STATUS_MESSAGES, SUCCESS_CODES
from condyle.geometry.ellipse import Ellipse

__all__ = [
    "EllipseFit",
    "EllipseFitBatch",
    "Plane",
    "fit_ellipse",
    "fit_ellipses",
    "fit_plane",
]

PARAM_NAMES = ("xc", "yc", "a", "b", "theta")
_METHODS = {
    "algebraic": _k.METHOD_ALGEBRAIC,
    "direct": _k.METHOD_DIRECT,
    "geometric": _k.METHOD_GEOMETRIC,
}
_LOSSES = {"linear": _k.LOSS_LINEAR, "soft_l1": _k.LOSS_SOFT_L1, "huber": _k.LOSS_HUBER}


# ----------------------------------------------------------------------------- plane
@dataclass(frozen=True, slots=True, kw_only=True)
class Plane:
    """A plane with an in-plane frame: ``x3d = origin + s u + t v``.

    ``normal = u x v``; ``rms`` is the RMS out-of-plane distance of the points the
    plane was fitted to.
    """

    origin: FloatArray
    u: FloatArray
    v: FloatArray
    normal: FloatArray
    rms: float = 0.0

    def to_plane(self, points: ArrayLike) -> FloatArray:
        """In-plane coordinates ``(s, t)`` of 3-D points, shape (n, 2)."""
        p = np.asarray(points, dtype=float) - self.origin
        return np.stack([p @ self.u, p @ self.v], axis=-1)

    def to_3d(self, points: ArrayLike) -> FloatArray:
        """3-D points from in-plane coordinates, shape (n, 3)."""
        q = np.asarray(points, dtype=float)
        return self.origin + q[..., :1] * self.u + q[..., 1:2] * self.v

    def to_dict(self) -> dict[str, object]:
        """Plain-data form for JSON."""
        return {
            "origin": self.origin.tolist(),
            "u": self.u.tolist(),
            "v": self.v.tolist(),
            "normal": self.normal.tolist(),
            "rms": self.rms,
        }


def fit_plane(points: ArrayLike) -> Plane:
    """Least-squares plane through 3-D points (total least squares, via the SVD).

    ``u`` is the direction of largest spread, ``v = normal x u``. Raises ``ValueError``
    for fewer than 3 points, non-finite values, or points that do not span a plane
    (coincident or collinear).
    """
    p = _validate_points(points, dims=(3,), min_points=3)
    origin = p.mean(axis=0)
    _, s, vt = np.linalg.svd(p - origin, full_matrices=False)
    if s[0] <= 0.0 or s[1] <= 1e-12 * s[0]:
        raise ValueError("points are coincident or collinear: they do not span a plane")
    u = vt[0]
    normal = np.cross(vt[0], vt[1])
    normal /= np.linalg.norm(normal)
    v = np.cross(normal, u)
    rms = float(np.sqrt(np.mean(((p - origin) @ normal) ** 2)))
    return Plane(origin=origin, u=u, v=v, normal=normal, rms=rms)


# ---------------------------------------------------------------------------- result
def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, slots=True, kw_only=True)
class EllipseFit:
    """The result of an ellipse fit.

    A fit is truthy when it succeeded (``bool(fit) == fit.success``). A failed fit has
    ``ellipse = None``, NaN parameters and a ``message`` saying why.

    Attributes
    ----------
    ellipse : Ellipse or None
        The fitted ellipse in canonical form (``a >= b``, ``theta`` in ``[0, pi)``).
    success, status, message
        Outcome; ``status`` codes are listed in :data:`condyle.fitting.STATUS_MESSAGES`.
    method, loss : str
        How it was fitted.
    rms : float
        RMS orthogonal residual of the points used in the final fit (the inliers).
    rms_all : float
        RMS orthogonal residual over all points.
    cov : (5, 5) ndarray
        Covariance of ``(xc, yc, a, b, theta)`` (data units; theta in radians), from the
        orthogonal-distance Jacobian at the solution and the residual variance. For the
        algebraic and direct methods it is the covariance a geometric fit would have at
        that ellipse (a guide, not the method's own sampling variance).
    n_points, n_inliers, n_iter : int
    arc_span_deg : float
        Angular extent of the data along the ellipse (eccentric anomaly of the foot
        points), degrees.
    short_arc : bool
        True when the semi-axes are individually poorly determined: a relative standard
        error of ``a`` or ``b`` above ``short_arc_rel_se`` (default 5%), or an arc span
        below 45 degrees. The curve itself can still be well determined.
    inliers : (n,) bool ndarray
        Points used in the final (trimmed) fit.
    plane : Plane or None
        For 3-D input, the plane the ellipse lies in; parameters are in its ``(u, v)``
        coordinates.
    """

    ellipse: Ellipse | None
    success: bool
    status: int
    message: str
    method: str
    loss: str
    rms: float
    rms_all: float
    cov: FloatArray
    n_points: int
    n_inliers: int
    n_iter: int
    arc_span_deg: float
    short_arc: bool
    inliers: BoolArray = field(repr=False)
    plane: Plane | None = None

    def __bool__(self) -> bool:
        return bool(self.success)

    def _p(self, i: int) -> float:
        return float("nan") if self.ellipse is None else float(self.ellipse.params[i])

    @property
    def xc(self) -> float:
        """Centre x."""
        return self._p(0)

    @property
    def yc(self) -> float:
        """Centre y."""
        return self._p(1)

    @property
    def a(self) -> float:
        """Semi-axis along theta (the major one)."""
        return self._p(2)

    @property
    def b(self) -> float:
        """Minor semi-axis."""
        return self._p(3)

    @property
    def theta(self) -> float:
        """Rotation of the a axis, radians, in [0, pi)."""
        return self._p(4)

    @property
    def params(self) -> FloatArray:
        """``(xc, yc, a, b, theta)``."""
        return np.array([self._p(i) for i in range(5)])

    @property
    def stderr(self) -> FloatArray:
        """Standard errors of ``(xc, yc, a, b, theta)``."""
        return np.sqrt(np.diag(self.cov))

    def to_dict(self) -> dict[str, object]:
        """Plain-data form (JSON-ready; theta also given in degrees)."""
        se = self.stderr
        d: dict[str, object] = {
            "success": self.success,
            "status": self.status,
            "message": self.message,
            "method": self.method,
            "loss": self.loss,
        }
        for name, val, err in zip(PARAM_NAMES, self.params, se, strict=True):
            d[name] = _json_float(val)
            d[f"se_{name}"] = _json_float(err)
        d["theta_deg"] = _json_float(math.degrees(self.theta))
        d["se_theta_deg"] = _json_float(math.degrees(se[4]))
        d.update(
            {
                "rms": _json_float(self.rms),
                "rms_all": _json_float(self.rms_all),
                "cov": [[_json_float(v) for v in row] for row in self.cov],
                "n_points": self.n_points,
                "n_inliers": self.n_inliers,
                "n_iter": self.n_iter,
                "arc_span_deg": _json_float(self.arc_span_deg),
                "short_arc": self.short_arc,
            }
        )
        if self.plane is not None:
            d["plane"] = self.plane.to_dict()
        return d

    def summary(self) -> str:
        """Human-readable multi-line summary with standard errors."""
        if not self.success:
            return f"ellipse fit failed ({self.method}): {self.message}"
        se = self.stderr
        lines = [
            f"ellipse fit ({self.method}, loss={self.loss}): {self.message}",
            f"  xc    = {self.xc:12.4f} +- {se[0]:.4f}",
            f"  yc    = {self.yc:12.4f} +- {se[1]:.4f}",
            f"  a     = {self.a:12.4f} +- {se[2]:.4f}",
            f"  b     = {self.b:12.4f} +- {se[3]:.4f}",
            f"  theta = {math.degrees(self.theta):12.4f} +- "
            f"{math.degrees(se[4]):.4f} deg",
            f"  rms = {self.rms:.4g} (all points {self.rms_all:.4g}); "
            f"{self.n_inliers}/{self.n_points} points used; "
            f"arc {self.arc_span_deg:.1f} deg",
        ]
        if self.short_arc:
            lines.append(
                "  note: short arc - a and b are poorly determined individually; "
                "the fitted curve is still good"
            )
        if self.plane is not None:
            lines.append(
                f"  plane: normal {np.round(self.plane.normal, 4).tolist()}, "
                f"out-of-plane rms {self.plane.rms:.4g}"
            )
        return "\n".join(lines)


def _json_float(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


# ----------------------------------------------------------------------------- batch
class EllipseFitBatch(Sequence[EllipseFit]):
    """Results of :func:`fit_ellipses`, stored as arrays; indexing gives EllipseFit."""

    def __init__(
        self,
        *,
        params: FloatArray,
        cov: FloatArray,
        status: np.ndarray,
        n_iter: np.ndarray,
        rms: FloatArray,
        rms_all: FloatArray,
        arc_span_deg: FloatArray,
        n_points: np.ndarray,
        n_inliers: np.ndarray,
        inliers: BoolArray,
        offsets: np.ndarray,
        method: str,
        loss: str,
        short_arc_rel_se: float,
        planes: list[Plane | None] | None = None,
    ):
        self.params = params
        self.cov = cov
        self.status = status
        self.n_iter = n_iter
        self.rms = rms
        self.rms_all = rms_all
        self.arc_span_deg = arc_span_deg
        self.n_points = n_points
        self.n_inliers = n_inliers
        self.inliers = inliers
        self.offsets = offsets
        self.method = method
        self.loss = loss
        self.planes = planes
        self.success = np.isin(status, list(SUCCESS_CODES))
        with np.errstate(invalid="ignore", divide="ignore"):
            rel_a = np.sqrt(cov[:, 2, 2]) / params[:, 2]
            rel_b = np.sqrt(cov[:, 3, 3]) / params[:, 3]
        self.short_arc = self.success & (
            (rel_a > short_arc_rel_se)
            | (rel_b > short_arc_rel_se)
            | (arc_span_deg < 45.0)
        )

    def __len__(self) -> int:
        return int(self.params.shape[0])

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        i = int(i)
        if i < 0:
            i += len(self)
        if not 0 <= i < len(self):
            raise IndexError(i)
        ok = bool(self.success[i])
        st = int(self.status[i])
        ellipse = (
            Ellipse.from_params(self.params[i])
            if ok or st in (_k.MAX_ITER, _k.BOUNDED)
            else None
        )
        return EllipseFit(
            ellipse=ellipse,
            success=ok,
            status=st,
            message=STATUS_MESSAGES[st],
            method=self.method,
            loss=self.loss,
            rms=float(self.rms[i]),
            rms_all=float(self.rms_all[i]),
            cov=_readonly(self.cov[i]),
            n_points=int(self.n_points[i]),
            n_inliers=int(self.n_inliers[i]),
            n_iter=int(self.n_iter[i]),
            arc_span_deg=float(self.arc_span_deg[i]),
            short_arc=bool(self.short_arc[i]),
            inliers=_readonly(self.inliers[self.offsets[i] : self.offsets[i + 1]]),
            plane=None if self.planes is None else self.planes[i],
        )

    def __iter__(self) -> Iterator[EllipseFit]:
        for i in range(len(self)):
            yield self[i]

    def to_dataframe(self):
        """One row per point set: parameters, standard errors, status and diagnostics."""
        import pandas as pd

        se = np.sqrt(np.diagonal(self.cov, axis1=1, axis2=2))
        data: dict[str, object] = {}
        for j, name in enumerate(PARAM_NAMES):
            data[name] = self.params[:, j]
            data[f"se_{name}"] = se[:, j]
        data.update(
            {
                "success": self.success,
                "status": self.status,
                "message": [STATUS_MESSAGES[int(s)] for s in self.status],
                "rms": self.rms,
                "rms_all": self.rms_all,
                "n_points": self.n_points,
                "n_inliers": self.n_inliers,
                "n_iter": self.n_iter,
                "arc_span_deg": self.arc_span_deg,
                "short_arc": self.short_arc,
            }
        )
        return pd.DataFrame(data)


# ------------------------------------------------------------------------ validation
def _validate_points(
    points: ArrayLike,
    *,
    dims: tuple[int, ...] = (2, 3),
    min_points: int = 5,
    name: str = "points",
) -> FloatArray:
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"{name} must be numeric, shape (n, 2) or (n, 3): {exc}"
        ) from None
    if p.ndim != 2 or p.shape[1] not in dims:
        want = " or ".join(f"(n, {d})" for d in dims)
        raise ValueError(f"{name} must have shape {want}, got {p.shape}")
    if p.shape[0] < min_points:
        raise ValueError(
            f"{name}: need at least {min_points} points, got {p.shape[0]}"
            + (" (an ellipse has 5 parameters)" if min_points == 5 else "")
        )
    bad = ~np.isfinite(p).all(axis=1)
    if bad.any():
        rows = np.flatnonzero(bad)
        shown = ", ".join(str(r) for r in rows[:5]) + (", ..." if rows.size > 5 else "")
        raise ValueError(f"{name} contain NaN or inf (rows {shown})")
    return p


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
    loss: str = "linear",
    f_scale: float | None = None,
    trim: bool = True,
    max_iter: int = 100,
    semi_axis_bounds: tuple[float, float] | None = None,
    semi_axis_prior: tuple[tuple[float, float], tuple[float, float]] | None = None,
    short_arc_rel_se: float = 0.05,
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
    loss : {"linear", "soft_l1", "huber"}
        Loss on the residuals. A robust loss down-weights outliers; with ``trim`` the
        fit is then repeated by plain least squares on the points within three robust
        standard deviations.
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

    Returns
    -------
    EllipseFit
        Truthy on success. Degenerate data (fewer than 5 distinct points, collinear
        points, points on a hyperbola or parabola) give a failed fit with a message,
        never a wrong ellipse.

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
    batch = _fit_arrays(
        [np.ascontiguousarray(p)],
        method,
        loss,
        f_scale,
        trim,
        max_iter,
        semi_axis_bounds,
        semi_axis_prior,
        short_arc_rel_se,
        [plane] if plane is not None else None,
    )
    return batch[0]


def fit_ellipses(
    point_sets: Sequence[ArrayLike] | np.ndarray,
    *,
    method: str = "geometric",
    loss: str = "linear",
    f_scale: float | None = None,
    trim: bool = True,
    max_iter: int = 100,
    semi_axis_bounds: tuple[float, float] | None = None,
    semi_axis_prior: tuple[tuple[float, float], tuple[float, float]] | None = None,
    short_arc_rel_se: float = 0.05,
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
    return _fit_arrays(
        arrays,
        method,
        loss,
        f_scale,
        trim,
        max_iter,
        semi_axis_bounds,
        semi_axis_prior,
        short_arc_rel_se,
        planes if any3d else None,
        no_plane,
    )


def _fit_arrays(
    arrays: list[FloatArray],
    method,
    loss,
    f_scale,
    trim,
    max_iter,
    semi_axis_bounds,
    semi_axis_prior,
    short_arc_rel_se,
    planes,
    no_plane=(),
) -> EllipseFitBatch:
    mcode, lcode, fs, mi, prior, bounds = _options(
        method, loss, f_scale, max_iter, semi_axis_bounds, semi_axis_prior
    )
    if not (math.isfinite(short_arc_rel_se) and short_arc_rel_se > 0):
        raise ValueError(f"short_arc_rel_se must be > 0, got {short_arc_rel_se}")
    n_sets = len(arrays)
    sizes = np.array([a.shape[0] for a in arrays], dtype=np.int64)
    offsets = np.zeros(n_sets + 1, dtype=np.int64)
    np.cumsum(sizes, out=offsets[1:])
    allp = np.concatenate(arrays, axis=0)
    xs = np.ascontiguousarray(allp[:, 0])
    ys = np.ascontiguousarray(allp[:, 1])
    params = np.empty((n_sets, 5))
    covs = np.empty((n_sets, 5, 5))
    status = np.empty(n_sets, dtype=np.int64)
    n_iter = np.empty(n_sets, dtype=np.int64)
    rms = np.empty(n_sets)
    span = np.empty(n_sets)
    n_in = np.empty(n_sets, dtype=np.int64)
    rms_all = np.empty(n_sets)
    inliers = np.ones(allp.shape[0], dtype=np.bool_)
    _k.fit_batch(
        xs,
        ys,
        offsets,
        mcode,
        lcode,
        fs,
        bool(trim and lcode != 0),
        mi,
        prior,
        bounds,
        params,
        covs,
        status,
        n_iter,
        rms,
        span,
        n_in,
        rms_all,
        inliers,
    )
    for i in no_plane:  # 3-D sets that do not span a plane
        status[i] = _k.COLLINEAR
        params[i] = np.nan
    return EllipseFitBatch(
        params=params,
        cov=covs,
        status=status,
        n_iter=n_iter,
        rms=rms,
        rms_all=rms_all,
        arc_span_deg=np.degrees(span),
        n_points=sizes,
        n_inliers=n_in,
        inliers=inliers,
        offsets=offsets,
        method=method,
        loss=loss,
        short_arc_rel_se=short_arc_rel_se,
        planes=planes,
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
