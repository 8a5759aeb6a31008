"""The figures draw what they are given: fit curves and residuals, kinematics with their
unstable frames, the limb curves, and the one saving path with its style."""

from __future__ import annotations

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest

from condyle._paths import repo_root
from condyle.fitting import fit_ellipse
from condyle.geometry import Ellipse
from condyle.limb.squat import SquatSubject, quasi_static
from condyle.limb.starting import PAPER000_TABLES, simulate
from condyle.limb.starting_file import paper000_setup
from condyle.model import load_model
from condyle.plots.fits import plot_ellipse_fit, plot_fit_figure
from condyle.plots.kinematics import plot_kinematics
from condyle.plots.limb import plot_squat, plot_starting_motion
from condyle.plots.output import figure_session, save_figure
from condyle.plots.style import PAPER_RC, paper_style
from condyle.solver import solve
from condyle.testing import noisy_arc

TRUE = Ellipse(xc=3.0, yc=-2.0, a=30.0, b=20.0, theta=0.3)


def _lines(ax, label_start):
    return [ln for ln in ax.get_lines() if ln.get_label().startswith(label_start)]


def test_fit_figure_draws_the_fitted_ellipse_the_points_and_the_residuals():
    pts, _, _ = noisy_arc(
        TRUE, span_deg=140, n=120, sigma=0.05, rng=np.random.default_rng(1)
    )
    pts[::20] += 3.0  # six gross outliers, which the robust fit rejects
    fit = fit_ellipse(pts)
    n_rejected = int((~np.asarray(fit.inliers)).sum())
    assert n_rejected >= 6
    fig = plot_fit_figure(pts, fit)
    ax, axr = fig.axes
    (curve,) = _lines(ax, "fit: ")
    e = fit.ellipse
    assert curve.get_label() == f"fit: a={e.a:.2f}, b={e.b:.2f} mm"
    # the solid arc lies on the fitted ellipse
    xy = curve.get_xydata()
    _, d, _ = e.foot_points(xy)
    assert np.max(np.abs(d)) < 1e-6
    (inl,) = _lines(ax, "points")
    (rej,) = _lines(ax, "rejected")
    assert len(inl.get_xdata()) == len(pts) - n_rejected
    assert len(rej.get_xdata()) == n_rejected
    # residuals: one marker per point, the signed distances of the fit
    resid = np.concatenate([ln.get_ydata() for ln in axr.get_lines()[1:]])
    _, d_all, _ = e.foot_points(pts)
    assert np.sort(resid) == pytest.approx(np.sort(d_all))
    assert axr.get_title() == f"residuals: rms {fit.rms:.3g} mm"
    plt.close(fig)


def test_fit_figure_without_points_draws_the_whole_ellipse():
    fit = fit_ellipse(
        noisy_arc(TRUE, span_deg=200, n=80, rng=np.random.default_rng(2))[0]
    )
    ax = plot_ellipse_fit(None, fit, units="cm", title="only the curve")
    (curve,) = _lines(ax, "fit: ")
    assert curve.get_label().endswith(" cm") and ax.get_title() == "only the curve"
    xy = curve.get_xydata()
    _, d, _ = fit.ellipse.foot_points(xy)
    assert np.max(np.abs(d)) < 1e-6
    assert xy[0] == pytest.approx(xy[-1])  # closed: the whole ellipse
    plt.close(ax.figure)


def test_kinematics_figure_plots_the_solved_curves_and_marks_unstable_frames():
    model = load_model(repo_root() / "studies" / "models" / "knee_a.toml")
    kin = solve(model, np.linspace(0.0, 60.0, 13))
    fig = plot_kinematics(kin, title="knee A")
    ax0, ax1 = fig.axes
    (ir,) = _lines(ax0, "internal rotation")
    assert ir.get_ydata() == pytest.approx(kin.internal_rotation_deg)
    assert ir.get_xdata() == pytest.approx(kin.flexion_deg)
    n_unstable = int((kin.converged & ~kin.stable).sum())
    assert len(_lines(ax0, "unstable")) == (1 if n_unstable else 0)
    # translations are drawn about their means
    for ln in ax1.get_lines():
        assert np.nanmean(ln.get_ydata()) == pytest.approx(0.0, abs=1e-9)
    assert fig.get_suptitle() == "knee A"
    plt.close(fig)


def test_limb_figures_draw_the_simulation_and_the_papers_tables():
    df = simulate(paper000_setup(), times_s=PAPER000_TABLES["time_s"])
    fig = plot_starting_motion(df)
    assert len(fig.axes) == 4
    for ax in fig.axes:
        sim, table = ax.get_lines()
        assert sim.get_label() == "simulation" and table.get_label().startswith(
            "paper 000"
        )
        assert len(table.get_xdata()) == len(PAPER000_TABLES["time_s"])
    knee = fig.axes[2].get_lines()[0]
    assert knee.get_ydata() == pytest.approx(df["knee_angle_rad"].to_numpy())
    plt.close(fig)
    curve = quasi_static(SquatSubject(), [90.0, 0.0, 45.0])
    fig = plot_squat(curve)
    tf = _lines(fig.axes[0], "this model, tibiofemoral")[0]
    assert list(tf.get_xdata()) == [0.0, 45.0, 90.0]  # sorted by angle
    order = np.argsort(curve["squat_angle_deg"].to_numpy())
    assert tf.get_ydata() == pytest.approx(
        curve["tibiofemoral_force_n"].to_numpy()[order]
    )
    plt.close(fig)


def test_save_figure_writes_each_format_makes_the_folder_and_closes(tmp_path):
    with figure_session():
        assert matplotlib.rcParams["font.size"] == PAPER_RC["font.size"]
        fig = plt.figure()
        fig.add_subplot().plot([0, 1], [0, 1])
        out = save_figure(fig, tmp_path / "a" / "b" / "fig.png", formats=["png", "svg"])
    assert out == [tmp_path / "a/b/fig.png", tmp_path / "a/b/fig.svg"]
    assert out[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out[1].read_text().lstrip().startswith("<?xml")
    assert not plt.fignum_exists(fig.number)


def test_the_style_is_applied_inside_its_block_only():
    before = matplotlib.rcParams["axes.spines.top"]
    with paper_style():
        assert matplotlib.rcParams["axes.spines.top"] is False
        assert matplotlib.rcParams["savefig.bbox"] == "tight"
    assert matplotlib.rcParams["axes.spines.top"] == before
