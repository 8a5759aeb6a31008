"""The default fit: plain least squares unless the residuals show outliers, and a
bounded, flagged answer where no finite least-squares ellipse exists."""

import sys
from pathlib import Path

import numpy as np
import pytest

from condyle.fitting import fit_ellipse, fit_ellipses
from condyle.geometry import Ellipse
from condyle.testing import noisy_arc

TRUTH = Ellipse(a=26.0, b=21.0, xc=3.0, yc=-8.0, theta=0.35)
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))


def _shape_error(fit, span_deg, start_deg):
    t = np.radians(np.linspace(start_deg, start_deg + span_deg, 400))
    return float(np.sqrt(np.mean(fit.ellipse.signed_distance(TRUTH.points(t)) ** 2)))


def test_clean_data_get_the_plain_least_squares_fit():
    rng = np.random.default_rng(2)
    sets = [noisy_arc(TRUTH, span_deg=120, sigma=0.2, rng=rng)[0] for _ in range(300)]
    auto = fit_ellipses(sets)
    plain = fit_ellipses(sets, loss="linear")
    switched = np.asarray(auto.switched)
    # the false-alarm rate of the outlier test on Gaussian residuals is ~1e-3
    assert switched.mean() < 0.02
    keep = ~switched
    assert np.array_equal(auto.params[keep], plain.params[keep])
    assert {auto[i].loss for i in np.flatnonzero(keep)} == {"linear"}


@pytest.mark.parametrize("fraction", [0.1, 0.2])
def test_outliers_switch_to_the_robust_fit(fraction):
    rng = np.random.default_rng(5)
    p, _, out = noisy_arc(
        TRUTH, span_deg=140, sigma=0.2, start_deg=190, outlier_fraction=fraction, rng=rng
    )
    fit = fit_ellipse(p)
    robust = fit_ellipse(p, loss="soft_l1")
    assert fit.loss == "soft_l1" and fit.n_inliers < fit.n_points
    assert np.array_equal(fit.params, robust.params)
    assert not np.any(fit.inliers[out])  # every outlier was left out
    assert _shape_error(fit, 140, 190) < 0.1
    # about as good as least squares told which points are outliers, and well clear of
    # plain least squares on every point
    oracle = fit_ellipse(p[~out], loss="linear")
    assert _shape_error(fit, 140, 190) < 2 * _shape_error(oracle, 140, 190)
    plain = fit_ellipse(p, loss="linear")
    assert _shape_error(plain, 140, 190) > 2 * _shape_error(fit, 140, 190)


def test_batch_and_single_agree_on_the_switch():
    rng = np.random.default_rng(9)
    sets = [
        noisy_arc(TRUTH, span_deg=150, sigma=0.1, outlier_fraction=f, rng=rng)[0]
        for f in (0.0, 0.1, 0.0, 0.2)
    ]
    batch = fit_ellipses(sets)
    for pts, fb in zip(sets, batch, strict=True):
        fs = fit_ellipse(pts)
        assert fs.loss == fb.loss and np.array_equal(fs.params, fb.params)
    assert [f.loss for f in batch] == ["linear", "soft_l1", "linear", "soft_l1"]


def test_short_noisy_arcs_get_a_bounded_flagged_answer():
    rng = np.random.default_rng(11)
    capped = 0
    for _ in range(40):
        p, _, _ = noisy_arc(TRUTH, span_deg=60, sigma=1.0, start_deg=200, rng=rng)
        fit = fit_ellipse(p)
        assert fit, fit.message  # never "no result"
        assert _shape_error(fit, 60, 200) < 1.0 + 0.25
        if fit.capped:
            capped += 1
            assert fit.short_arc and "bound" in fit.message
            extent = 2 * np.max(np.hypot(*(p - p.mean(0)).T))
            assert max(fit.a, fit.b) <= 10.0 * extent * (1 + 1e-9)
            # the data do not determine the size: its standard error says so
            assert fit.stderr[2] > 0.05 * fit.a
            assert not fit_ellipse(p, strict=True)
    assert capped > 0


def test_size_bound_is_the_cap():
    s = np.linspace(-2, 2, 60)
    parabola = np.c_[10 * s, 10 * s**2]
    extent = 2 * np.max(np.hypot(*(parabola - parabola.mean(0)).T))
    for bound in (3.0, 10.0):
        fit = fit_ellipse(parabola, size_bound=bound)
        assert fit.capped and max(fit.a, fit.b) <= bound * extent * (1 + 1e-9)
    with pytest.raises(ValueError, match="size_bound must be a number >= 1"):
        fit_ellipse(parabola, size_bound=0.5)


def test_gross_rate_zero_on_long_arcs_with_up_to_ten_percent_outliers():
    """The benchmark's grid (benchmarks/_arcs.py), smaller: arcs of 90-360 deg, noise
    0-1 mm, 0 and 10% outliers, uniform and uneven sampling, b/a 0.5-1."""
    from _arcs import make_grid, shape_error

    cases = [c for c in make_grid(12, 3) if c["span_deg"] >= 90 and c["outliers"] <= 0.1]
    fits = fit_ellipses([c["points"] for c in cases])
    err = np.array(
        [
            shape_error(c, fits.params[i]) if fits.success[i] else np.inf
            for i, c in enumerate(cases)
        ]
    )
    gross = [i for i, c in enumerate(cases) if err[i] > c["sigma"] + 0.25]
    assert len(cases) == 5 * 4 * 2 * 12 and gross == []


@pytest.mark.parametrize(
    "femur", ["mskt_kneeA_R_femur_bone.ply", "gias_LLP26mean_L_distal_femur.ply"]
)
def test_shipped_condyle_profiles_keep_the_plain_fit(femur):
    """Real profiles are not exact ellipses (knee A's medial profile has 4 of 140 points
    just beyond 3 robust SDs at its anterior end): that is no outlier, and the shipped
    knees' fits stay the plain least-squares fits."""
    from condyle._paths import repo_root
    from condyle.anatomy import femur_frame, load_mesh, sagittal_profile

    mesh = load_mesh(repo_root() / "meshes" / femur)
    frame = femur_frame(mesh)
    local = frame.transform.apply(mesh.vertices_mm)
    for side in ("medial", "lateral"):
        pts = sagittal_profile(local, mesh.faces, frame.plane_z_mm[side]).points_mm
        auto, plain = fit_ellipse(pts), fit_ellipse(pts, loss="linear")
        assert auto.loss == "linear" and not auto.capped
        assert np.array_equal(auto.params, plain.params)


@pytest.mark.parametrize("span_deg", [90, 120, 180])
def test_exact_points_among_outliers_give_the_exact_ellipse(span_deg):
    """Noise-free arcs with a fifth of their points pushed 1-5 mm off: the default finds
    every outlier and returns the true ellipse to rounding, where least squares on every
    point misses by a tenth of a millimetre or more."""
    for seed in range(3):
        rng = np.random.default_rng(seed)
        p, _, out = noisy_arc(
            TRUTH,
            span_deg=span_deg,
            sigma=0.0,
            start_deg=190,
            outlier_fraction=0.2,
            rng=rng,
        )
        fit = fit_ellipse(p)
        assert fit.loss == "soft_l1"
        assert np.array_equal(fit.inliers, ~out)
        assert _shape_error(fit, span_deg, 190) < 1e-9
        assert np.allclose(fit.params, [3.0, -8.0, 26.0, 21.0, 0.35], atol=1e-9)
        assert _shape_error(fit_ellipse(p, loss="linear"), span_deg, 190) > 0.1


def test_a_robust_fit_at_the_iteration_limit_falls_back_to_least_squares():
    """A short noisy arc of the benchmark grid (60 deg, 1 mm noise, 10% outliers) on
    which the robust stages reach the iteration limit: the default returns the
    bounded least-squares answer instead of no result."""
    from _arcs import make_grid, shape_error

    case = make_grid(40, 1)[886]
    assert (case["span_deg"], case["sigma"], case["outliers"]) == (60, 1.0, 0.1)
    assert not fit_ellipse(case["points"], loss="soft_l1")  # the iteration limit
    fit = fit_ellipse(case["points"])
    assert fit and fit.loss == "linear" and fit.capped and "bound" in fit.message
    assert shape_error(case, fit.params) < case["sigma"] + 0.25
