"""The robust fit's minimal-subset competitor and the arc-fold test
(condyle.fitting._kernels: _conic_through_5, _arc_order, _folds, _subset_compete)."""

import sys
from pathlib import Path

import numpy as np
import pytest

from condyle.fitting import _kernels as K
from condyle.fitting import fit_ellipse, fit_ellipses
from condyle.geometry import Ellipse

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))


def _conic(params):
    c = np.empty(6)
    K.params_to_conic(*params, c)
    return c


def test_conic_through_five_points_is_the_ellipse_through_them():
    e = (0.3, -0.2, 1.4, 0.6, 0.7)
    t = np.array([0.2, 0.9, 1.7, 2.2, 2.9])
    pts = Ellipse.from_params(e).points(t)
    out = np.empty(6)
    assert K._conic_through_5(
        pts[:, 0].copy(), pts[:, 1].copy(), out, np.empty(6), np.empty(6)
    )
    xc, yc, a, b, th, ok = K.conic_to_params(out)
    assert ok
    assert np.allclose([xc, yc, a, b, th], e, atol=1e-10)
    assert np.isclose(np.linalg.norm(out), 1.0)
    # five collinear points fix no conic
    s = np.linspace(0, 1, 5)
    assert not K._conic_through_5(s, 2 * s + 1, out, np.empty(6), np.empty(6))


@pytest.mark.parametrize("start_deg", [0.0, 150.0, 300.0])
def test_arc_order_runs_from_zero_to_one_along_the_arc(start_deg):
    """Shuffled points on a 110-degree arc (across the angle's branch cut for some
    starts): their places along the arc rise with the arc's parameter, from exactly
    0 at its first point to 1 at its last."""
    rng = np.random.default_rng(4)
    t = np.radians(start_deg + np.sort(rng.uniform(0, 110, 150)))
    pts = np.c_[2.0 * np.cos(t) + 0.3, 2.0 * np.sin(t) - 0.1]
    perm = rng.permutation(150)
    u = np.empty(150)
    K._arc_order(pts[perm, 0].copy(), pts[perm, 1].copy(), 0.3, -0.1, u)
    back = np.empty(150)
    back[perm] = u
    assert np.all(np.diff(back) > 0)
    assert back[0] == 0.0 and back[-1] == 1.0


def test_true_ellipses_never_fold_their_arcs():
    """Over a benchmark grid (45-360 deg, noise 0-1 mm, outliers 0-20%, uniform and
    uneven sampling) every set's own true ellipse maps its arc in order."""
    from _arcs import make_grid

    for c in make_grid(2, 11):
        p = c["points"]
        m = p.mean(axis=0)
        sc = np.sqrt(((p - m) ** 2).sum(axis=1).mean())
        x, y = (p[:, 0] - m[0]) / sc, (p[:, 1] - m[1]) / sc
        cx, cy, _, _ = K._circle_kasa(x, y)
        u = np.empty(len(x))
        K._arc_order(x, y, cx, cy, u)
        e = c["truth"]
        truth = ((e.xc - m[0]) / sc, (e.yc - m[1]) / sc, e.a / sc, e.b / sc, e.theta)
        assert not K._folds(_conic(truth), x, y, np.ones(len(x)), u), c["span_deg"]


def test_a_needle_straddling_the_arc_folds_it():
    """A 60-degree arc that crosses the x axis twice, and a needle (b = 1.5, a = 300)
    lying along that axis: its two long sides take the arc's ends and its middle, so
    the arc runs down one side and back: a fold. A wide ellipse along the arc does not."""
    t = np.radians(np.linspace(60, 120, 120))
    x, y = 25 * np.cos(t), -23 + 25 * np.sin(t)
    assert (y[0] < 0) and (y[60] > 0) and (y[-1] < 0)
    u = np.empty(len(x))
    K._arc_order(x, y, 0.0, -23.0, u)
    w = np.ones(len(x))
    assert K._folds(_conic((-250.0, 0.0, 300.0, 1.5, 0.0)), x, y, w, u)
    assert not K._folds(_conic((0.0, -23.0, 25.0, 24.0, 0.0)), x, y, w, u)


def _grid_case(seed, index, cell):
    """Set ``index`` of the benchmark grid drawn with ``seed``, checked to lie in
    ``cell`` (span deg, noise mm, outlier share)."""
    from _arcs import make_grid

    case = make_grid(40, seed)[index]
    assert (case["span_deg"], case["sigma"], case["outliers"]) == cell
    return case


# sets of the benchmark grid (seed, index) that the robust fit missed before the
# competitor: wrong curves held by a dense stretch (1243, 1657, 1059) and needles
# straddling noisy 90-degree arcs (1401, 1405, 1409)
MISSED = [
    (20261220, 1401, (90, 1.0, 0.2)),
    (2, 1243, (90, 0.3, 0.1)),
    (3, 1405, (90, 1.0, 0.2)),
    (3, 1657, (120, 0.1, 0.2)),
    (6, 1059, (90, 0.0, 0.2)),
    (7, 1409, (90, 1.0, 0.2)),
]


@pytest.mark.parametrize("seed,index,cell", MISSED)
def test_sets_the_inliers_fit_alone_missed_now_follow_the_arc(seed, index, cell):
    from _arcs import shape_error

    case = _grid_case(seed, index, cell)
    fit = fit_ellipse(case["points"])
    assert fit and fit.loss == "soft_l1"
    assert shape_error(case, fit.params) < case["sigma"] + 0.25
    again = fit_ellipse(case["points"])  # the subsets are drawn by a seeded generator
    assert np.array_equal(fit.params, again.params)


def test_gross_rate_zero_on_long_arcs_with_a_fifth_of_outliers():
    """The benchmark's grid, smaller and on another seed: every set of 90-360 deg, with
    0, 10 and 20% outliers, follows its arc."""
    from _arcs import make_grid, shape_error

    cases = [c for c in make_grid(12, 5) if c["span_deg"] >= 90]
    fits = fit_ellipses([c["points"] for c in cases])
    gross = [
        i
        for i, c in enumerate(cases)
        if not fits.success[i] or shape_error(c, fits.params[i]) > c["sigma"] + 0.25
    ]
    assert len(cases) == 5 * 4 * 3 * 12 and gross == []


def test_short_arc_at_the_iteration_limit_is_fitted_longer():
    """A clean 45-degree arc (0.3 mm noise) whose least-squares fit creeps along a
    valley past the iteration limit under both losses: the default goes on (ten times
    the limit) and returns the converged fit instead of no result."""
    from _arcs import make_grid, shape_error

    case = make_grid(40, 7)[263]
    assert (case["span_deg"], case["sigma"], case["outliers"]) == (45, 0.3, 0.0)
    for loss in ("linear", "soft_l1"):
        assert not fit_ellipse(case["points"], loss=loss)
    fit = fit_ellipse(case["points"])
    assert fit and fit.n_iter > 100
    assert shape_error(case, fit.params) < case["sigma"] + 0.25


def test_bounded_search_picks_interior_minima_unless_the_data_reject_them():
    """_pick_bounded: unfolded before folded; an interior minimum before one on the
    bound while it costs at most 9 residual variances more; else the lowest cost."""
    m_w = 105  # 100 residual degrees of freedom: a residual variance is cost / 100
    unf = np.array([True, True, False])
    interior = np.array([False, True, True])
    # the interior minimum costs 5 variances more than the bound's: it is kept
    assert K._pick_bounded(np.array([10.0, 10.5, 1.0]), unf, interior, 3, m_w) == 1
    # it costs 20 variances more: the data reject it for the bounded answer
    assert K._pick_bounded(np.array([10.0, 12.0, 1.0]), unf, interior, 3, m_w) == 0
    # a folded candidate is never taken while an unfolded one exists, however cheap
    assert K._pick_bounded(np.array([10.0, 12.0, 0.1]), unf, interior, 3, m_w) == 0
    # all folded: the same rules among them
    folded = np.zeros(3, dtype=bool)
    assert K._pick_bounded(np.array([3.0, 2.0, 2.01]), folded, interior, 3, m_w) == 1
    assert K._pick_bounded(np.array([5.0]), unf[:1], interior[:1], 1, m_w) == 0


# noisy 90-120 degree arcs (1 mm) whose least squares runs to infinite size: the
# bounded search used to return a thin interior minimum (b/a about 0.2, its sharp
# ends bent round the arc's ends) at 16-26% more cost than the capped ellipse
CAPPED = [
    (17, 1399, (90, 1.0, 0.1)),
    (19, 1892, (120, 1.0, 0.2)),
    (21, 1411, (90, 1.0, 0.2)),
]


@pytest.mark.parametrize("seed,index,cell", CAPPED)
def test_noisy_arcs_get_the_capped_ellipse_not_a_costlier_thin_one(seed, index, cell):
    from _arcs import shape_error

    case = _grid_case(seed, index, cell)
    fit = fit_ellipse(case["points"])
    assert fit and fit.capped and fit.short_arc and "bound" in fit.message
    assert fit.b > 0.15 * fit.a
    assert shape_error(case, fit.params) < case["sigma"] + 0.25
    assert not fit_ellipse(case["points"], strict=True)


def test_bounded_search_never_picks_a_candidate_without_a_finite_cost():
    unf = np.array([True, True])
    interior = np.array([True, False])
    assert K._pick_bounded(np.array([np.nan, 3.0]), unf, interior, 2, 50) == 1
    assert K._pick_bounded(np.array([np.nan, np.inf]), unf, interior, 2, 50) == -1
    assert K._pick_bounded(np.empty(3), unf, interior, 0, 50) == -1


def test_short_arc_whose_ellipse_candidates_stall_gets_the_capped_ellipse():
    """Held-out grid set (45 deg, 0.1 mm, 10% outliers): the robust conic is a
    hyperbola, and the ellipse candidates' steps (ellipses only, Sampson distances)
    stall at more than twice its median residual, which used to end in "not an
    ellipse". The true ellipse fits as well as that hyperbola (median Sampson
    residual 0.030 against 0.029 in normalised units), and the best ellipse within
    the size bound follows the arc: that capped, flagged ellipse is returned, with
    the outliers left out."""
    from _arcs import shape_error

    case = _grid_case(30, 175, (45, 0.1, 0.1))
    fit = fit_ellipse(case["points"])
    assert fit and fit.capped and fit.short_arc and "bound" in fit.message
    assert shape_error(case, fit.params) < case["sigma"] + 0.25
    far = np.abs(case["truth"].signed_distance(case["points"])) > 0.9
    assert far.sum() == 20 and not fit.inliers[far].any()
    assert not fit_ellipse(case["points"], strict=True)


def test_hyperbola_with_outliers_is_still_not_an_ellipse():
    """The capped ellipse is put to the same test as the candidates: on a hyperbola's
    arm with a tenth of outliers it fits far worse than the hyperbola, and the fit
    reports that the points are no ellipse."""
    rng = np.random.default_rng(7)
    s = np.linspace(-2.5, 2.5, 200)
    pts = np.c_[10 * np.cosh(s), 10 * np.sinh(s)] + rng.normal(scale=0.05, size=(200, 2))
    idx = rng.choice(200, 20, replace=False)
    pts[idx, 0] += rng.uniform(1.0, 5.0, 20) * rng.choice([-1.0, 1.0], 20)
    fit = fit_ellipse(pts)
    assert not fit and fit.status == -3


def test_median_pick_takes_the_least_median_among_finite_costs():
    cost = np.array([1.0, 5.0, np.nan, 2.0])
    med = np.array([0.3, 0.1, 0.01, 0.2])
    assert K._pick_median(cost, med, 4) == 1
    assert K._pick_median(cost, med, 1) == 0
    assert K._pick_median(np.array([np.inf, np.nan]), med, 2) == -1
