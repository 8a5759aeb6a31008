"""Results of the ellipse fits (:class:`EllipseFit`, :class:`EllipseFitBatch`) and the
plane of 3-D profile points (:func:`fit_plane`)."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from condyle._typing import ArrayLike, BoolArray, FloatArray
from condyle.fitting import _kernels as _k
from condyle.fitting._status import STATUS_MESSAGES, SUCCESS_CODES
from condyle.geometry.ellipse import Ellipse

__all__ = ["PARAM_NAMES", "EllipseFit", "EllipseFitBatch", "Plane", "fit_plane"]

PARAM_NAMES = ("xc", "yc", "a", "b", "theta")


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
        error of ``a`` or ``b`` above ``short_arc_rel_se`` (default 5%), an arc span
        below 45 degrees, or a capped fit. The curve itself can still be well determined.
    capped : bool
        No finite least-squares ellipse exists (status 2: the ellipse is the best one
        within the size bound) or no ellipse fit converged at all (status 3: the best
        circle); truthy unless the fit was asked to be ``strict``.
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
    capped: bool = False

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
                "capped": self.capped,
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
        if self.capped:
            lines.append(
                "  note: capped - no finite least-squares ellipse; the size is set by "
                "the bound, not by the data"
            )
        elif self.short_arc:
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

    def _repr_html_(self) -> str:
        from condyle._display import table

        if not self.success:
            return table(
                [], caption=f"ellipse fit failed ({self.method}): {self.message}"
            )
        se = self.stderr
        rows = [
            (n, v, e)
            for n, v, e in zip(PARAM_NAMES[:4], self.params[:4], se[:4], strict=True)
        ]
        rows.append(("theta (deg)", math.degrees(self.theta), math.degrees(se[4])))
        rows += [
            ("rms (inliers / all)", f"{self.rms:.4g} / {self.rms_all:.4g}", ""),
            ("points used", f"{self.n_inliers} of {self.n_points}", ""),
            ("arc span (deg)", self.arc_span_deg, ""),
        ]
        notes = []
        if self.capped:
            notes.append(
                "capped: no finite least-squares ellipse; the bound sets the size"
            )
        elif self.short_arc:
            notes.append("short arc: a and b poorly determined individually")
        return table(
            rows,
            caption=f"ellipse fit ({self.method}, loss={self.loss}): {self.message}",
            header=("", "value", "standard error"),
            notes=notes,
        )

    def plot(self, points: ArrayLike | None = None, *, residuals: bool = True):
        """The fit in one call: the points (if given) with the fitted ellipse and, with
        ``residuals``, the residuals along the arc. Returns the figure."""
        from condyle.plots.fits import plot_ellipse_fit, plot_fit_figure

        if points is not None and residuals:
            return plot_fit_figure(points, self)
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(5.5, 4.2), layout="constrained")
        plot_ellipse_fit(points, self, ax=ax)
        return fig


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
        switched: BoolArray | None = None,
        strict: bool = False,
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
        self.switched = (
            np.zeros(len(status), dtype=bool) if switched is None else switched
        )
        self.capped = np.isin(status, (_k.BOUNDED, _k.CIRCLE))
        ok_codes = list(SUCCESS_CODES) + ([] if strict else [_k.BOUNDED, _k.CIRCLE])
        self.success = np.isin(status, ok_codes)
        with np.errstate(invalid="ignore", divide="ignore"):
            rel_a = np.sqrt(cov[:, 2, 2]) / params[:, 2]
            rel_b = np.sqrt(cov[:, 3, 3]) / params[:, 3]
        self.short_arc = self.capped | (
            self.success
            & (
                (rel_a > short_arc_rel_se)
                | (rel_b > short_arc_rel_se)
                | (arc_span_deg < 45.0)
            )
        )

    def losses(self) -> list[str]:
        """The loss each fit used (``"auto"`` resolves to linear or soft_l1)."""
        if self.loss != "auto":
            return [self.loss] * len(self)
        return ["soft_l1" if s else "linear" for s in self.switched]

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
            if ok or st in (_k.MAX_ITER, _k.BOUNDED, _k.CIRCLE)
            else None
        )
        return EllipseFit(
            ellipse=ellipse,
            success=ok,
            status=st,
            message=STATUS_MESSAGES[st],
            method=self.method,
            loss=("soft_l1" if self.switched[i] else "linear")
            if self.loss == "auto"
            else self.loss,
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
            capped=bool(self.capped[i]),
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

    def __repr__(self) -> str:
        ok = int(np.sum(self.success))
        return f"<EllipseFitBatch: {len(self)} fits ({self.method}), {ok} succeeded>"

    def _repr_html_(self) -> str:
        from condyle._display import frame_html

        cols = ["xc", "yc", "a", "b", "theta", "se_a", "se_b", "rms", "n_inliers"]
        cols += ["n_points", "arc_span_deg", "message"]
        ok = int(np.sum(self.success))
        return frame_html(
            self.to_dataframe()[cols],
            f"{len(self)} ellipse fits ({self.method}), {ok} succeeded",
        )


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
