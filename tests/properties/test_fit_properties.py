"""Property tests: the geometric fit is equivariant and canonical; conics round-trip."""

import math

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from condyle.fitting import fit_ellipse  # noqa: E402
from condyle.geometry import Ellipse  # noqa: E402
from condyle.testing import ellipse_strategy, noisy_arc  # noqa: E402


def _curve_distance(e1: Ellipse, e2: Ellipse) -> float:
    t = np.linspace(0, 2 * np.pi, 400)
    return float(np.max(np.abs(e2.signed_distance(e1.points(t)))))


def _stopping_tolerance(rms: float, n: int) -> float:
    """How far two fits of the same data may stop apart.

    The fit stops when the predicted decrease is below 1e-4 residual variances, i.e.
    with a remaining step of ~1e-2 standard errors. The curve's standard error is
    ~rms * sqrt(5 / n) (five parameters over n points), so two fits of the same data,
    each within 1e-2 standard errors of the optimum, lie within ~2e-2 curve standard
    errors of each other; 4e-2 leaves a factor of two for the curve's largest excursion.
    (Over 1,500 random cases the largest separation seen was 2e-2 curve standard errors.)
    """
    return 4e-2 * rms * math.sqrt(5.0 / n)


@given(
    ellipse_strategy(),
    st.floats(-np.pi, np.pi),
    st.floats(-50, 50),
    st.floats(-50, 50),
    st.floats(0.05, 20.0),
    st.integers(0, 10_000),
)
def test_equivariant_under_rigid_motion_and_scaling(e, rot, tx, ty, scale, seed):
    rng = np.random.default_rng(seed)
    p, _, _ = noisy_arc(e, span_deg=200, sigma=0.01 * e.b, n=60, rng=rng)
    fit = fit_ellipse(p)
    c, s = math.cos(rot), math.sin(rot)
    q = scale * p @ np.array([[c, -s], [s, c]]).T + np.array([tx, ty])
    fit2 = fit_ellipse(q)
    assert fit and fit2
    expected = fit.ellipse.transformed(rotation=rot, translation=(tx, ty), scale=scale)
    tol = _stopping_tolerance(fit2.rms, len(q)) + 1e-9 * scale * e.a
    assert _curve_distance(expected, fit2.ellipse) < tol
    assert fit2.rms == pytest.approx(scale * fit.rms, rel=1e-5, abs=1e-12)


@given(ellipse_strategy(), st.integers(0, 10_000))
def test_invariant_to_point_order_and_canonical(e, seed):
    rng = np.random.default_rng(seed)
    p, _, _ = noisy_arc(e, span_deg=180, sigma=0.02 * e.b, n=50, rng=rng)
    f1 = fit_ellipse(p)
    f2 = fit_ellipse(p[rng.permutation(len(p))])
    assert f1 and f2
    tol = _stopping_tolerance(f1.rms, len(p)) + 1e-9 * e.a
    assert _curve_distance(f1.ellipse, f2.ellipse) < tol
    for f in (f1, f2):
        assert f.a >= f.b > 0 and 0.0 <= f.theta < math.pi


@given(ellipse_strategy())
def test_conic_round_trip(e):
    back = Ellipse.from_conic(e.to_conic())
    assert _curve_distance(e, back) < 1e-8 * e.a
