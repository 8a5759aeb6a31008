"""Figures of ellipse fits: points, fitted curve, residuals."""

from __future__ import annotations

import numpy as np

from condyle._typing import ArrayLike


def plot_ellipse_fit(
    points: ArrayLike,
    fit,  # an EllipseFit (not imported: the fitting package draws with this module)
    *,
    ax=None,
    ax_residuals=None,
    title: str | None = None,
    units: str = "mm",
):
    """Plot points, the fitted ellipse (solid over the data's arc) and residuals.

    Parameters
    ----------
    points : (n, 2) array_like or None
        The fitted points (in-plane coordinates for a 3-D fit); None draws the ellipse
        alone.
    fit : EllipseFit
    ax, ax_residuals : matplotlib Axes, optional
        Where to draw the curve and (if given) the residuals against the angle.

    Returns
    -------
    ax : Axes
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots()
    if points is None:
        if fit.ellipse is not None:
            e = fit.ellipse
            full = e.points(np.linspace(0, 2 * np.pi, 400))
            ax.plot(
                full[:, 0],
                full[:, 1],
                "-",
                color="#1f4e79",
                label=f"fit: a={e.a:.2f}, b={e.b:.2f} {units}",
            )
            ax.plot([e.xc], [e.yc], "+", color="#1f4e79")
        _label(ax, fit, title, units)
        if fit.ellipse is not None:
            ax.legend(loc="best")
        return ax
    p = np.asarray(points, dtype=float)
    if fit.plane is not None and p.shape[1] == 3:
        p = fit.plane.to_plane(p)
    inl = np.asarray(fit.inliers, dtype=bool)
    ax.plot(p[inl, 0], p[inl, 1], ".", ms=3, color="0.45", label="points")
    if (~inl).any():
        ax.plot(p[~inl, 0], p[~inl, 1], "x", ms=4, color="#c0392b", label="rejected")
    if fit.ellipse is not None:
        e = fit.ellipse
        _, _, t = e.foot_points(p[inl])
        tt = np.linspace(0, 2 * np.pi, 400)
        full = e.points(tt)
        ax.plot(
            full[:, 0],
            full[:, 1],
            "--",
            lw=0.8,
            color="#1f4e79",
            alpha=0.5,
            label="ellipse (extrapolated)",
        )
        # solid over the data's arc: unwrap the foot-point anomalies around their mean
        tm = np.angle(np.mean(np.exp(1j * t)))
        rel = np.angle(np.exp(1j * (t - tm)))
        arc = e.points(np.linspace(tm + rel.min(), tm + rel.max(), 200))
        ax.plot(
            arc[:, 0],
            arc[:, 1],
            "-",
            color="#1f4e79",
            label=f"fit: a={e.a:.2f}, b={e.b:.2f} {units}",
        )
        ax.plot([e.xc], [e.yc], "+", color="#1f4e79")
        if ax_residuals is not None:
            _draw_residuals(ax_residuals, fit, p, inl, tm, units)
    _label(ax, fit, title, units)
    ax.legend(loc="best")
    return ax


def _label(ax, fit, title, units) -> None:
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"x ({units})")
    ax.set_ylabel(f"y ({units})")
    ax.set_title(title or (f"{fit.method} fit" if fit else f"fit failed: {fit.message}"))


def _draw_residuals(ax, fit, p, inl, tm, units) -> None:
    """Signed distances against the position along the ellipse (anomaly about the
    data's mean ``tm``), rejected points marked."""
    _, d, tf = fit.ellipse.foot_points(p)
    ang = np.degrees(np.angle(np.exp(1j * (tf - tm))))
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.plot(ang[inl], d[inl], ".", ms=3, color="0.35")
    if (~inl).any():
        ax.plot(ang[~inl], d[~inl], "x", ms=4, color="#c0392b")
    ax.set_xlabel("position along the ellipse (deg of eccentric anomaly)")
    ax.set_ylabel(f"signed distance ({units})")
    ax.set_title(f"residuals: rms {fit.rms:.3g} {units}")


def plot_fit_figure(points, fit):
    """A two-panel figure: the points with the fitted ellipse, and the residuals."""
    import matplotlib.pyplot as plt

    fig, (ax0, ax1) = plt.subplots(
        1,
        2,
        figsize=(10, 4.2),
        layout="constrained",
        gridspec_kw={"width_ratios": [1.1, 1]},
    )
    plot_ellipse_fit(points, fit, ax=ax0, ax_residuals=ax1)
    return fig
