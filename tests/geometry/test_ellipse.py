"""condyle.geometry.ellipse: canonical form, conics, points and exact distances."""

import itertools
import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from condyle.geometry import (
    Ellipse,
    canonical_ellipse_params,
    conic_to_ellipse_params,
    ellipse_params_to_conic,
)


def brute_force_distance(e: Ellipse, p: np.ndarray) -> float:
    """Distance by dense sampling of the curve, refined with a bounded 1-D search."""
    t = np.linspace(0.0, 2 * np.pi, 20001)
    q = e.points(t)
    k = int(np.argmin(np.linalg.norm(q - p, axis=1)))
    step = t[1] - t[0]
    res = minimize_scalar(
        lambda s: float(np.linalg.norm(e.points([s])[0] - p)),
        bounds=(t[k] - step, t[k] + step),
        method="bounded",
        options={"xatol": 1e-13},
    )
    return min(res.fun, float(np.linalg.norm(q[k] - p)))


class TestCanonicalForm:
    def test_swaps_axes_and_turns_theta(self):
        e = Ellipse(xc=1.0, yc=2.0, a=3.0, b=5.0, theta=0.2)
        assert (e.a, e.b) == (5.0, 3.0)
        assert e.theta == pytest.approx(0.2 + math.pi / 2)

    @pytest.mark.parametrize(
        "theta", [-7.0, -math.pi, -1e-12, 0.0, math.pi, 3 * math.pi + 0.1]
    )
    def test_theta_wrapped_into_zero_pi(self, theta):
        e = Ellipse(xc=0.0, yc=0.0, a=2.0, b=1.0, theta=theta)
        assert 0.0 <= e.theta < math.pi
        assert math.sin(2 * (e.theta - theta)) == pytest.approx(0.0, abs=1e-12)

    def test_same_curve_after_canonicalisation(self):
        raw = (0.5, -0.3, 2.0, 7.0, 2.5)
        e = Ellipse(xc=raw[0], yc=raw[1], a=raw[2], b=raw[3], theta=raw[4])
        t = np.linspace(0, 2 * np.pi, 50)
        c, s = math.cos(raw[4]), math.sin(raw[4])
        pts = np.c_[
            raw[0] + c * raw[2] * np.cos(t) - s * raw[3] * np.sin(t),
            raw[1] + s * raw[2] * np.cos(t) + c * raw[3] * np.sin(t),
        ]
        assert np.max(np.abs(e.signed_distance(pts))) < 1e-12

    def test_canonical_params_reports_swap(self):
        *_, swapped = canonical_ellipse_params(0, 0, 1.0, 2.0, 0.0)
        assert swapped

    @pytest.mark.parametrize(
        "bad",
        [dict(a=0.0), dict(b=-1.0), dict(a=np.nan), dict(theta=np.inf), dict(xc=np.nan)],
    )
    def test_invalid_parameters_raise(self, bad):
        kw = dict(xc=0.0, yc=0.0, a=2.0, b=1.0, theta=0.0) | bad
        with pytest.raises(ValueError, match="Ellipse"):
            Ellipse(**kw)


class TestConic:
    @pytest.mark.parametrize(
        "a,ratio,theta",
        list(
            itertools.product(
                [0.01, 1.0, 30.0, 1e4],
                [1.0, 0.999, 0.5, 1e-3],
                [0.0, 0.4, math.pi / 2, 2.9],
            )
        ),
    )
    def test_round_trip(self, a, ratio, theta):
        e = Ellipse(xc=3.0 * a, yc=-2.0 * a, a=a, b=a * ratio, theta=theta)
        back = Ellipse.from_conic(e.to_conic())
        assert back.a == pytest.approx(e.a, rel=1e-9)
        assert back.b == pytest.approx(e.b, rel=1e-9)
        assert back.xc == pytest.approx(e.xc, rel=1e-9, abs=1e-9 * a)
        assert back.yc == pytest.approx(e.yc, rel=1e-9, abs=1e-9 * a)
        if ratio < 0.999:  # the angle of a circle is not defined
            assert math.sin(back.theta - e.theta) == pytest.approx(0.0, abs=1e-7)

    def test_conic_is_unit_norm_and_negative_inside(self):
        e = Ellipse(xc=1.0, yc=1.0, a=3.0, b=2.0, theta=0.7)
        c = e.to_conic()
        assert np.linalg.norm(c) == pytest.approx(1.0)
        assert e.conic_value([[1.0, 1.0]])[0] < 0
        assert e.conic_value([[10.0, 1.0]])[0] > 0

    def test_scale_invariant(self):
        e = Ellipse(xc=1.0, yc=1.0, a=3.0, b=2.0, theta=0.7)
        p = conic_to_ellipse_params(-17.0 * e.to_conic())
        assert p == pytest.approx(e.params.tolist(), rel=1e-12)

    def test_hyperbola_parabola_imaginary_refused(self):
        with pytest.raises(ValueError, match="hyperbola"):
            conic_to_ellipse_params([1.0, 0.0, -1.0, 0.0, 0.0, -1.0])
        with pytest.raises(ValueError, match="parabola"):
            conic_to_ellipse_params([1.0, 0.0, 0.0, 0.0, -1.0, 0.0])
        with pytest.raises(ValueError, match="imaginary"):
            conic_to_ellipse_params([1.0, 0.0, 1.0, 0.0, 0.0, 1.0])
        with pytest.raises(ValueError, match="6 entries"):
            conic_to_ellipse_params([1.0, 2.0])
        with pytest.raises(ValueError, match="NaN"):
            conic_to_ellipse_params([1.0, 0.0, 1.0, 0.0, np.nan, -1.0])

    def test_params_to_conic_matches_method(self):
        e = Ellipse(xc=-4.0, yc=2.0, a=9.0, b=3.0, theta=1.1)
        assert np.allclose(ellipse_params_to_conic(*e.params), e.to_conic())


class TestPointsAndDistances:
    def test_points_on_curve_and_foot_parameters(self):
        e = Ellipse(xc=2.0, yc=-1.0, a=25.0, b=20.0, theta=0.3)
        t = np.linspace(-3, 3, 41)
        p = e.points(t)
        assert np.max(np.abs(e.algebraic_residual(p))) < 1e-12
        _foot, d, tf = e.foot_points(p)
        assert np.max(np.abs(d)) < 1e-10
        assert np.allclose(np.cos(tf), np.cos(t)) and np.allclose(np.sin(tf), np.sin(t))

    def test_normals_orthogonal_to_tangents_and_outward(self):
        e = Ellipse(xc=0.0, yc=0.0, a=5.0, b=2.0, theta=0.9)
        t = np.linspace(0, 6, 30)
        assert np.max(np.abs(np.sum(e.normals(t) * e.tangents(t), axis=1))) < 1e-12
        out = e.points(t) + 0.1 * e.normals(t)
        assert np.all(e.signed_distance(out) > 0)
        assert np.allclose(e.signed_distance(out), 0.1)

    def test_curvature_at_vertices(self):
        e = Ellipse(xc=0.0, yc=0.0, a=4.0, b=2.0, theta=0.0)
        assert e.curvature([0.0])[0] == pytest.approx(4.0 / 4.0)  # a / b^2
        assert e.curvature([np.pi / 2])[0] == pytest.approx(2.0 / 16.0)  # b / a^2

    @pytest.mark.parametrize(
        "a,b",
        [
            (25.0, 20.0),
            (30.0, 0.5),
            (1000.0, 1.0),
            (10.0, 10.0),
            (10.0, 10.0 * (1 - 1e-10)),
            (1.0, 1e-4),
        ],
    )
    def test_against_brute_force(self, a, b, rng):
        e = Ellipse(xc=1.5, yc=-0.5, a=a, b=b, theta=0.7)
        pts = [e.centre]
        for scale in (0.01, 0.3, 0.9, 1.0, 1.1, 3.0):
            pts.extend(e.centre + rng.normal(size=(8, 2)) * a * scale)
        # points on and near both axes, inside and outside
        for s in (0.0, 1e-12, 1e-6, 0.2, 0.8, 1.0, 1.5):
            for axis in (e.rotation[:, 0] * a, e.rotation[:, 1] * b):
                pts.append(e.centre + s * axis)
                pts.append(e.centre - s * axis + 1e-9 * e.rotation[:, 1])
        pts = np.array(pts)
        d = e.distance(pts)
        bf = np.array([brute_force_distance(e, p) for p in pts])
        assert np.all(d <= bf + 1e-9 * a)  # never longer than a sampled distance
        assert np.max(np.abs(d - bf)) < 1e-7 * a

    def test_foot_points_on_curve_and_along_normal(self, rng):
        e = Ellipse(xc=0.0, yc=0.0, a=30.0, b=3.0, theta=2.0)
        p = rng.normal(size=(500, 2)) * 20
        foot, d, t = e.foot_points(p)
        assert np.max(np.abs(e.algebraic_residual(foot))) < 1e-12
        assert np.allclose(foot, e.points(t), atol=1e-9)
        n = e.normals(t)
        assert np.allclose(p - foot, d[:, None] * n, atol=1e-8)

    def test_inside_sign_and_centre(self):
        e = Ellipse(xc=1.0, yc=1.0, a=4.0, b=2.0, theta=0.0)
        assert e.signed_distance([[1.0, 1.0]])[0] == pytest.approx(-2.0)
        assert bool(e.contains([[1.0, 1.0]])[0])

    def test_distance_invariant_under_rigid_motion_and_scaling(self, rng):
        e = Ellipse(xc=1.0, yc=-2.0, a=7.0, b=3.0, theta=0.4)
        p = rng.normal(size=(50, 2)) * 8
        rot, shift, scale = 1.3, np.array([5.0, -3.0]), 2.5
        c, s = math.cos(rot), math.sin(rot)
        q = scale * p @ np.array([[c, -s], [s, c]]).T + shift
        e2 = e.transformed(rotation=rot, translation=shift, scale=scale)
        assert np.allclose(e2.signed_distance(q), scale * e.signed_distance(p), atol=1e-9)

    def test_bad_point_shape(self):
        e = Ellipse(xc=0.0, yc=0.0, a=2.0, b=1.0, theta=0.0)
        with pytest.raises(ValueError, match=r"shape \(n, 2\)"):
            e.distance(np.zeros((3, 3)))
        with pytest.raises(ValueError, match="scale"):
            e.transformed(scale=0.0)


class TestCanonicalAndConicKnownAnswers:
    def test_canonical_form(self):
        from condyle.geometry.ellipse import canonical_ellipse_params

        pi = math.pi
        assert canonical_ellipse_params(1, 2, 5, 3, 0.25) == (
            1.0,
            2.0,
            5.0,
            3.0,
            0.25,
            False,
        )
        # b > a: the axes are exchanged and theta turns by +pi/2
        assert canonical_ellipse_params(0, 0, 3, 5, 0.25) == pytest.approx(
            (0.0, 0.0, 5.0, 3.0, 0.25 + pi / 2, True)
        )
        assert canonical_ellipse_params(0, 0, 3, 5, 2.0)[4] == pytest.approx(
            2.0 + pi / 2 - pi
        )
        # a circle is not swapped
        assert canonical_ellipse_params(0, 0, 4, 4, 0.1)[5] is False
        # theta is wrapped into [0, pi): negative angles, pi itself, several turns
        assert canonical_ellipse_params(0, 0, 5, 3, -0.25)[4] == pytest.approx(pi - 0.25)
        assert canonical_ellipse_params(0, 0, 5, 3, pi)[4] == 0.0
        assert canonical_ellipse_params(0, 0, 5, 3, 3 * pi + 0.5)[4] == pytest.approx(0.5)
        assert canonical_ellipse_params(0, 0, 5, 3, 0.5)[4] == 0.5
        assert canonical_ellipse_params(0, 0, 5, 3, 0.0)[4] == 0.0
        # -1e-18 wraps to pi - 1e-18, which rounds to pi: the rounding branch gives 0
        assert canonical_ellipse_params(0, 0, 5, 3, -1e-18)[4] == 0.0

    def test_conic_known_answers_and_refusals(self):
        from condyle.geometry.ellipse import conic_to_ellipse_params

        # x^2/25 + y^2/9 - 1 = 0, scaled: a circle-free known answer
        assert conic_to_ellipse_params([9, 0, 25, 0, 0, -225]) == pytest.approx(
            (0.0, 0.0, 5.0, 3.0, 0.0)
        )
        # the same with the sign flipped (negative outside) and as a column
        assert conic_to_ellipse_params(np.array([[-9], [0], [-25], [0], [0], [225]])) == (
            pytest.approx((0.0, 0.0, 5.0, 3.0, 0.0))
        )
        # x^2 - 4 xy ... : B^2 - 4AC = 16 - 4 = 12 > 0
        with pytest.raises(
            ValueError, match=r"conic is a hyperbola \(B\^2 - 4AC = 12 >= 0\)"
        ):
            conic_to_ellipse_params([1, 4, 1, 0, 0, -1])
        # B^2 = 4AC exactly: a parabola
        with pytest.raises(
            ValueError, match=r"conic is a parabola \(B\^2 - 4AC = 0 >= 0\)"
        ):
            conic_to_ellipse_params([1, 2, 1, 0, 1, 0])
        # just inside the ellipses (B^2 - 4AC = -0.04): an ellipse, not a hyperbola
        assert conic_to_ellipse_params([1, 1.98, 1, 0, 0, -1])[2] > 0
        with pytest.raises(ValueError, match="an imaginary or point ellipse"):
            conic_to_ellipse_params([1, 0, 1, 0, 0, 1])
        with pytest.raises(ValueError, match="an imaginary or point ellipse"):
            conic_to_ellipse_params([1, 0, 1, 0, 0, 0])
        with pytest.raises(ValueError, match="conic coefficients contain NaN or inf"):
            conic_to_ellipse_params([1, 0, np.nan, 0, 0, -1])
        with pytest.raises(ValueError, match=r"must have 6 entries, got shape \(5,\)"):
            conic_to_ellipse_params([1, 0, 1, 0, 0])

    def test_one_point_and_integer_points(self):
        e = Ellipse(xc=0.0, yc=0.0, a=5.0, b=3.0, theta=0.0)
        assert e.signed_distance([5, 0]) == pytest.approx([0.0])
        assert e.signed_distance(np.array([[6, 0], [0, 2]])) == pytest.approx([1.0, -1.0])
        assert e.conic_value([0, 0]) < 0 < e.conic_value([10, 0])
        with pytest.raises(ValueError, match=r"must have shape \(n, 2\), got \(3,\)"):
            e.signed_distance([1.0, 2.0, 3.0])
        with pytest.raises(ValueError, match=r"got \(2, 3\)"):
            e.signed_distance(np.zeros((2, 3)))


def test_contains_is_strict_and_eccentricity_known():
    e = Ellipse(xc=1.0, yc=-2.0, a=5.0, b=3.0, theta=0.0)
    inside = np.array([[1.0, -2.0], [5.9, -2.0], [1.0, 0.9]])
    outside = np.array([[6.1, -2.0], [1.0, 1.1], [6.0, -2.0]])  # the last on the curve
    assert e.contains(inside).all()
    assert not e.contains(outside).any()
    assert e.eccentricity == pytest.approx(0.8)  # sqrt(1 - 9/25)
    assert Ellipse(xc=0.0, yc=0.0, a=4.0, b=4.0, theta=0.0).eccentricity == 0.0
