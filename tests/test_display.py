"""Results in notebooks: short reprs, HTML summaries holding the numbers, one-call plots."""

import re

import matplotlib.pyplot as plt
import numpy as np
import pytest

import condyle
from condyle.calibration import calibrate
from condyle.fitting import fit_ellipse, fit_ellipses
from condyle.solver import solve_batch
from condyle.study import load_study, run_study
from condyle.testing import symmetric_model

from .study._study_files import OAT, write_study


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _arc(rng, n=60, noise=0.1):
    t = np.linspace(0.3, 2.5, n)
    return np.c_[20 * np.cos(t) + 1.0, 12 * np.sin(t) - 2.0] + rng.normal(
        0, noise, (n, 2)
    )


def _cells(html):
    return [re.sub(r"<[^>]+>", "", c) for c in re.findall(r"<td[^>]*>.*?</td>", html)]


def test_fit_html_shows_parameters_with_their_standard_errors(rng):
    pts = _arc(rng)
    fit = fit_ellipse(pts)
    cells = _cells(fit._repr_html_())
    for name, v, se in zip(("a", "b"), fit.params[2:4], fit.stderr[2:4], strict=True):
        i = cells.index(name)
        assert cells[i + 1] == f"{v:.4g}" and cells[i + 2] == f"{se:.4g}"
    assert f"{fit.n_inliers} of {fit.n_points}" in cells
    failed = fit_ellipse(np.c_[np.arange(10.0), np.arange(10.0)])
    assert not failed and failed.message in failed._repr_html_()


def test_fit_plot_in_one_call(rng):
    pts = _arc(rng)
    fit = fit_ellipse(pts)
    fig = fit.plot(pts)
    assert len(fig.axes) == 2  # the fit and its residuals
    assert fit.plot().axes[0].get_legend_handles_labels()[1] == [
        f"fit: a={fit.a:.2f}, b={fit.b:.2f} mm"
    ]


def test_fit_batch_summary(rng):
    b = fit_ellipses([_arc(rng), _arc(rng, n=30)])
    assert repr(b) == "<EllipseFitBatch: 2 fits (geometric), 2 succeeded>"
    html = b._repr_html_()
    assert html.count("<tr") == 3 and f"<td>{b[1].a:.4g}</td>" in html


def test_kinematics_repr_summary_html_and_plot():
    kin = condyle.solve(symmetric_model(), np.arange(0.0, 121.0, 10.0))
    assert repr(kin).startswith("<Kinematics: right knee, paper contact: 13 frames")
    assert len(repr(kin)) < 200  # not the arrays
    lo, hi = np.nanmin(kin.anterior_drawer_mm), np.nanmax(kin.anterior_drawer_mm)
    line = next(ln for ln in kin.summary().splitlines() if "anterior_drawer_mm" in ln)
    assert line.split()[1:] == [f"{lo:.3f}", "to", f"{hi:.3f}"]
    cells = _cells(kin._repr_html_())
    i = cells.index("anterior_drawer_mm")
    assert cells[i + 1 : i + 3] == [f"{lo:.4g}", f"{hi:.4g}"]
    # the rows at 0, 30, 60, 90, 120 deg
    assert [c for c in cells if c in ("0", "30", "60", "90", "120")] == [
        "0",
        "30",
        "60",
        "90",
        "120",
    ]
    fig = kin.plot(title="t")
    assert len(fig.axes) == 2 and fig._suptitle.get_text() == "t"


def test_kinematics_html_names_failed_frames():
    import dataclasses

    from condyle.solver.outputs import ST_FOLD, STATUS

    kin = condyle.solve(symmetric_model(), [0.0, 30.0])
    k2 = dataclasses.replace(
        kin, converged=np.array([True, False]), status=np.array([kin.status[0], ST_FOLD])
    )
    assert f"failed frames: {STATUS[ST_FOLD][1]}" in k2._repr_html_()
    assert f"failed frames: {STATUS[ST_FOLD][1]}" in k2.summary()
    assert "1 converged" in repr(k2)


def test_batch_repr():
    kb = solve_batch([symmetric_model()] * 2, [0.0, 30.0])
    assert repr(kb) == (
        "<KinematicsBatch: 2 models x 2 frames, paper contact, 4 of 4 frames converged>"
    )
    assert kb._repr_html_().count("<tr>") == 3


def test_study_result_html_summary_and_plot(tmp_path):
    res = run_study(load_study(write_study(tmp_path, OAT)), output=tmp_path / "r")
    html = res._repr_html_()
    assert "6 of 6 done, 0 failed" in html and "lateral.a_mm" in html
    s = res.summary()
    assert len(s) == 6 and "internal_rotation_range_deg" in s
    fig = res.plot("adduction_deg")
    assert [a.get_title() for a in fig.axes if a.get_visible()] == [
        "lateral.a_mm",
        "medial.theta_deg",
    ]
    with pytest.raises(ValueError, match="output must be one of"):
        res.plot("rotation")


def test_calibration_html_and_plot():
    from condyle._paths import repo_root

    model = condyle.load_model(repo_root() / "studies/models/knee_a.toml")
    flex = np.linspace(0.0, 40.0, 9)
    flat = model.to_flat_dict()
    truth = model.with_params(**{"lateral.theta_deg": flat["lateral.theta_deg"] + 3.0})
    target = {"internal_rotation_deg": condyle.solve(truth, flex).internal_rotation_deg}
    n = "lateral.theta_deg"
    res = calibrate(model, flex, target, {n: (flat[n] - 6, flat[n] + 6)})
    cells = _cells(res._repr_html_())
    i = cells.index(n)
    assert cells[i + 2] == f"{res.fitted[0]:.4g}"
    assert f"{res.rms_deg:.4g} deg after" in res._repr_html_()
    fig = res.plot()
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert labels == ["target", "model before", "model after"]
