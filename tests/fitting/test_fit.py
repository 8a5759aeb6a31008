"""condyle.fitting: known answers, uncertainty calibration, robustness, error paths."""

import json
import math

import numpy as np
import pytest

from condyle.fitting import STATUS_MESSAGES, fit_ellipse, fit_ellipses, fit_plane
from condyle.geometry import Ellipse
from condyle.testing import noisy_arc

TRUTH = Ellipse(xc=3.0, yc=-8.0, a=26.0, b=21.0, theta=0.35)


def profile_error(fit, truth, t0, span):
    ref = truth.points(np.linspace(t0, t0 + span, 300))
    return float(np.sqrt(np.mean(fit.ellipse.signed_distance(ref) ** 2)))


class TestExactData:
    @pytest.mark.parametrize("method", ["geometric", "direct", "algebraic"])
    @pytest.mark.parametrize("theta", [0.0, 0.7, 1.5707963, 2.6])
    @pytest.mark.parametrize("ratio", [1.0, 0.8, 0.3])
    @pytest.mark.parametrize("span_deg", [90.0, 180.0, 360.0])
    def test_round_trip(self, method, theta, ratio, span_deg):
        e = Ellipse(xc=-5.0, yc=12.0, a=25.0, b=25.0 * ratio, theta=theta)
        t = np.radians(np.linspace(10.0, 10.0 + span_deg, 80, endpoint=span_deg < 360))
        fit = fit_ellipse(e.points(t), method=method)
        assert fit, fit.message
        assert fit.a == pytest.approx(e.a, rel=1e-7)
        assert fit.b == pytest.approx(e.b, rel=1e-7)
        assert fit.xc == pytest.approx(e.xc, abs=1e-6)
        assert fit.yc == pytest.approx(e.yc, abs=1e-6)
        if ratio < 1.0:
            assert math.sin(fit.theta - e.theta) == pytest.approx(0.0, abs=1e-7)
        assert fit.rms < 1e-7
        assert fit.a >= fit.b and 0.0 <= fit.theta < math.pi

    def test_circle_theta_is_undetermined(self):
        e = Ellipse(xc=0.0, yc=0.0, a=10.0, b=10.0, theta=0.0)
        rng = np.random.default_rng(1)
        p, _, _ = noisy_arc(e, span_deg=200, sigma=0.05, rng=rng)
        fit = fit_ellipse(p)
        assert fit
        assert fit.a == pytest.approx(10.0, abs=0.1)
        assert fit.stderr[4] > 0.05  # theta barely determined for a near-circle


class TestNoisyData:
    def test_covariance_is_calibrated(self):
        """Standardised errors (fit - truth) / se have unit spread over repeats."""
        rng = np.random.default_rng(7)
        z = []
        for _ in range(300):
            p, _, _ = noisy_arc(
                TRUTH, span_deg=160, sigma=0.2, n=150, rng=rng, start_deg=200
            )
            fit = fit_ellipse(p)
            assert fit
            diff = fit.params - TRUTH.params
            diff[4] = (diff[4] + math.pi / 2) % math.pi - math.pi / 2
            z.append(diff / fit.stderr)
        sd = np.std(np.array(z), axis=0)
        assert np.all((sd > 0.8) & (sd < 1.25)), sd
        mean = np.mean(np.array(z), axis=0)
        assert np.all(np.abs(mean) < 0.3), mean

    def test_geometric_beats_algebraic_methods_on_partial_arcs(self):
        rng = np.random.default_rng(3)
        errs = {"geometric": [], "direct": []}
        for _ in range(40):
            p, _, _ = noisy_arc(TRUTH, span_deg=110, sigma=0.3, rng=rng, start_deg=180)
            for m in errs:
                f = fit_ellipse(p, method=m)
                errs[m].append(profile_error(f, TRUTH, math.pi, np.radians(110)))
        assert np.median(errs["geometric"]) < 0.7 * np.median(errs["direct"])

    def test_rms_matches_noise(self):
        p, _, _ = noisy_arc(
            TRUTH, span_deg=180, sigma=0.25, n=2000, rng=np.random.default_rng(4)
        )
        fit = fit_ellipse(p)
        assert fit.rms == pytest.approx(0.25, rel=0.06)
        assert fit.rms == pytest.approx(fit.rms_all)
        assert fit.n_inliers == fit.n_points == 2000


class TestAlgebraicMethod:
    """Paper 001 eq. 1: sum_j (Q_j)^2, Q = (u/a)^2 + (v/b)^2 - 1."""

    @staticmethod
    def cost(params, p):
        return float(np.sum(Ellipse.from_params(params).algebraic_residual(p) ** 2))

    def test_minimises_the_papers_cost(self):
        p, _, _ = noisy_arc(TRUTH, span_deg=360, sigma=0.2, rng=np.random.default_rng(5))
        fit = fit_ellipse(p, method="algebraic")
        assert fit, fit.message
        c0 = self.cost(fit.params, p)
        # gradient vanishes (central differences) ...
        for k in range(5):
            h = 1e-6 * (1.0 if k == 4 else fit.a)
            dp = np.zeros(5)
            dp[k] = h
            g = (self.cost(fit.params + dp, p) - self.cost(fit.params - dp, p)) / (2 * h)
            assert abs(g) < 1e-6 * c0 / h * h * 1e3 + 1e-9
        # ... and random perturbations only increase it
        rng = np.random.default_rng(0)
        for _ in range(50):
            dp = rng.normal(size=5) * np.r_[0.05, 0.05, 0.05, 0.05, 0.002]
            assert self.cost(fit.params + dp, p) >= c0
        # the geometric fit does not minimise it
        geo = fit_ellipse(p)
        assert self.cost(geo.params, p) > c0

    def test_biased_towards_large_ellipses_on_partial_arcs(self):
        """On short noisy arcs the paper's residual drifts to large ellipses."""
        rng = np.random.default_rng(11)
        bigger = 0
        trials = 20
        for _ in range(trials):
            p, _, _ = noisy_arc(TRUTH, span_deg=90, sigma=0.3, rng=rng, start_deg=200)
            alg = fit_ellipse(p, method="algebraic")
            geo = fit_ellipse(p)
            if not alg or alg.a * alg.b > geo.a * geo.b:
                bigger += 1
        assert bigger >= 0.75 * trials


class TestRobust:
    @pytest.mark.parametrize("loss", ["soft_l1", "huber"])
    def test_outliers_are_rejected(self, loss):
        rng = np.random.default_rng(21)
        p, t, out = noisy_arc(
            TRUTH, span_deg=140, sigma=0.2, rng=rng, outlier_fraction=0.1, start_deg=190
        )
        lin = fit_ellipse(p, loss="linear")
        rob = fit_ellipse(p, loss=loss)
        span = (t[0], t[-1] - t[0])
        assert profile_error(rob, TRUTH, *span) < 0.15
        assert profile_error(rob, TRUTH, *span) < 0.5 * profile_error(lin, TRUTH, *span)
        # the trimmed fit used the inliers: nearly all outliers out, nearly all in kept
        assert np.mean(rob.inliers[out]) < 0.1
        assert np.mean(rob.inliers[~out]) > 0.95
        assert rob.rms < 0.25 < rob.rms_all

    def test_fixed_scale_and_no_trim(self):
        rng = np.random.default_rng(22)
        p, t, _out = noisy_arc(
            TRUTH, span_deg=140, sigma=0.2, rng=rng, outlier_fraction=0.1, start_deg=190
        )
        fit = fit_ellipse(p, loss="soft_l1", f_scale=0.3, trim=False)
        assert fit and fit.inliers.all()
        assert profile_error(fit, TRUTH, t[0], t[-1] - t[0]) < 0.2


class TestShortArcAndPriors:
    def test_short_arc_flag(self):
        rng = np.random.default_rng(31)
        short, _, _ = noisy_arc(TRUTH, span_deg=60, sigma=0.3, rng=rng)
        long_, _, _ = noisy_arc(TRUTH, span_deg=300, sigma=0.1, rng=rng)
        assert fit_ellipse(short).short_arc
        assert not fit_ellipse(long_).short_arc
        # the span is measured along the fitted ellipse: check it on a precise fit
        precise = TRUTH.points(np.radians(np.linspace(30.0, 90.0, 100)))
        assert fit_ellipse(precise).arc_span_deg == pytest.approx(60.0, abs=0.8)

    def test_bounds_are_respected(self):
        rng = np.random.default_rng(32)
        p, _, _ = noisy_arc(TRUTH, span_deg=70, sigma=0.3, rng=rng)
        fit = fit_ellipse(p, semi_axis_bounds=(20.0, 24.0))
        assert fit
        assert 20.0 - 1e-9 <= fit.b <= fit.a <= 24.0 + 1e-9

    def test_prior_pulls_semi_axes(self):
        rng = np.random.default_rng(33)
        p, _, _ = noisy_arc(TRUTH, span_deg=60, sigma=0.3, rng=rng)
        free = fit_ellipse(p)
        prior = fit_ellipse(p, semi_axis_prior=((26.0, 0.5), (21.0, 0.5)))
        assert abs(prior.a - 26.0) < abs(free.a - 26.0) + 1e-9
        assert prior.stderr[2] < free.stderr[2]


class TestThreeD:
    def test_plane_then_ellipse(self):
        rng = np.random.default_rng(41)
        p2, _, _ = noisy_arc(TRUTH, span_deg=150, sigma=0.0, rng=rng)
        normal = np.array([0.2, -0.3, 0.93])
        normal /= np.linalg.norm(normal)
        u = np.cross(normal, [1.0, 0.0, 0.0])
        u /= np.linalg.norm(u)
        v = np.cross(normal, u)
        origin = np.array([10.0, -4.0, 7.0])
        p3 = (
            origin
            + p2[:, :1] * u
            + p2[:, 1:] * v
            + 1e-3 * rng.normal(size=(200, 1)) * normal
        )
        fit = fit_ellipse(p3)
        assert fit
        assert abs(abs(fit.plane.normal @ normal) - 1.0) < 1e-6
        assert fit.a == pytest.approx(TRUTH.a, rel=1e-4)
        assert fit.b == pytest.approx(TRUTH.b, rel=1e-4)
        centre3 = fit.plane.to_3d(np.array([[fit.xc, fit.yc]]))[0]
        true3 = origin + TRUTH.xc * u + TRUTH.yc * v
        assert np.linalg.norm(centre3 - true3) < 1e-2
        assert fit.plane.rms == pytest.approx(1e-3, rel=0.2)

    def test_plane_errors(self):
        with pytest.raises(ValueError, match="collinear"):
            fit_plane(np.c_[np.arange(5.0), np.arange(5.0), np.arange(5.0)])
        assert not fit_ellipse(np.c_[np.arange(6.0), 2 * np.arange(6.0), np.zeros(6)])


class TestBatch:
    def test_batch_equals_one_at_a_time(self):
        rng = np.random.default_rng(51)
        sets = []
        for k in range(30):
            p, _, _ = noisy_arc(
                TRUTH.transformed(rotation=0.1 * k),
                span_deg=90 + 3 * k,
                sigma=0.2,
                n=50 + k,
                rng=rng,
                outlier_fraction=0.1,
            )
            sets.append(p)
        for loss in ("linear", "soft_l1"):
            batch = fit_ellipses(sets, loss=loss)
            assert len(batch) == 30
            for i, s in enumerate(sets):
                single = fit_ellipse(s, loss=loss)
                assert np.array_equal(batch[i].params, single.params, equal_nan=True)
                assert np.array_equal(batch[i].cov, single.cov, equal_nan=True)
                assert np.array_equal(batch[i].inliers, single.inliers)
        df = batch.to_dataframe()
        assert list(df.columns[:2]) == ["xc", "se_xc"] and len(df) == 30

    def test_batch_mixed_failures_and_3d(self):
        good, _, _ = noisy_arc(TRUTH, span_deg=120, sigma=0.1)
        line = np.c_[np.arange(10.0), np.arange(10.0)]
        p3 = np.c_[good, np.zeros(len(good))]
        batch = fit_ellipses([good, line, p3])
        assert list(batch.success) == [True, False, True]
        assert batch[1].message == STATUS_MESSAGES[-2]
        assert batch[2].plane is not None and batch[0].plane is None

    def test_batch_names_the_bad_set(self):
        good, _, _ = noisy_arc(TRUTH, span_deg=120, sigma=0.1)
        bad = good.copy()
        bad[3, 1] = np.nan
        with pytest.raises(ValueError, match="point set 1 contain NaN"):
            fit_ellipses([good, bad])
        with pytest.raises(ValueError, match="empty"):
            fit_ellipses([])


class TestErrors:
    @pytest.mark.parametrize(
        "points,match",
        [
            (np.zeros((4, 2)), "at least 5 points"),
            (np.zeros((10, 4)), r"shape \(n, 2\) or \(n, 3\)"),
            (np.zeros(10), "shape"),
            ([["a", "b"]] * 6, "numeric"),
            (np.array([[0.0, 1.0]] * 5 + [[np.inf, 0.0]]), "NaN or inf"),
        ],
    )
    def test_bad_input_raises(self, points, match):
        with pytest.raises(ValueError, match=match):
            fit_ellipse(points)

    def test_nan_rows_named(self):
        p, _, _ = noisy_arc(TRUTH, span_deg=120)
        p[[2, 7]] = np.nan
        with pytest.raises(ValueError, match=r"rows 2, 7"):
            fit_ellipse(p)

    @pytest.mark.parametrize(
        "kw,match",
        [
            (dict(method="ransac"), "method must be one of"),
            (dict(loss="cauchy"), "loss must be one of"),
            (dict(f_scale=-1.0), "f_scale"),
            (dict(max_iter=0), "max_iter"),
            (dict(semi_axis_bounds=(5.0, 1.0)), "semi_axis_bounds"),
            (dict(semi_axis_prior=(1.0, 2.0)), "semi_axis_prior"),
            (dict(method="direct", semi_axis_bounds=(1.0, 5.0)), "geometric method only"),
        ],
    )
    def test_bad_options_raise(self, kw, match):
        p, _, _ = noisy_arc(TRUTH, span_deg=120)
        with pytest.raises(ValueError, match=match):
            fit_ellipse(p, **kw)

    def test_degenerate_data_give_failed_fits(self):
        coincident = np.ones((20, 2))
        four = np.repeat(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 2.0]]), 5, 0)
        collinear = np.c_[np.linspace(0, 1, 20), 3 * np.linspace(0, 1, 20) + 1]
        s = np.linspace(-2, 2, 60)
        hyperbola = np.c_[np.cosh(s), np.sinh(s)]
        parabola = np.c_[s, s**2]
        for pts, codes in [
            (coincident, {-1}),
            (four, {-1}),
            (collinear, {-2}),
            (hyperbola, {-3}),
        ]:
            for method in ("geometric", "direct", "algebraic"):
                fit = fit_ellipse(pts, method=method)
                assert not fit
                assert fit.status in codes, (method, fit.status, fit.message)
                assert fit.ellipse is None and math.isnan(fit.a)
                assert fit.message == STATUS_MESSAGES[fit.status]
        # a parabola has no finite least-squares ellipse: the geometric fit gives the
        # best ellipse within the size bound, flagged; strict makes it a failure
        fit = fit_ellipse(parabola)
        assert fit and fit.capped and fit.short_arc and fit.status in (2, 3)
        assert fit.message == STATUS_MESSAGES[fit.status] and "bound" in fit.message
        strict = fit_ellipse(parabola, strict=True)
        assert not strict and strict.capped and strict.ellipse is not None
        for method in ("direct", "algebraic"):
            assert not fit_ellipse(parabola, method=method)

    def test_noisy_hyperbola_arc_is_not_reported_as_ellipse(self):
        rng = np.random.default_rng(61)
        s = np.linspace(-2.5, 2.5, 200)
        pts = np.c_[10 * np.cosh(s), 10 * np.sinh(s)] + rng.normal(
            scale=0.05, size=(200, 2)
        )
        assert fit_ellipse(pts).status == -3

    def test_result_serialises(self):
        p, _, _ = noisy_arc(TRUTH, span_deg=120, sigma=0.1)
        d = fit_ellipse(p).to_dict()
        text = json.dumps(d)
        assert json.loads(text)["a"] == pytest.approx(d["a"])
        failed = fit_ellipse(np.ones((8, 2))).to_dict()
        assert json.loads(json.dumps(failed))["a"] is None
