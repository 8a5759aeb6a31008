"""The fit covariance is right, not only present: Monte-Carlo coverage on one arc.

Over many noisy draws of the same well-determined arc (180 deg, 150 points, 0.1 mm
noise), the Mahalanobis distance of the true parameters under each fit's covariance
is chi-square with 5 degrees of freedom to first order: its mean is 5 and the true
parameters fall inside the 95% ellipsoid in 95% of the draws. 800 draws give a
binomial SD of 0.8% on the coverage and 0.11 on the mean; a covariance scaled by 1.5
(coverage 99%, mean 3.4) or by 1/1.5 (coverage 85%, mean 7.7) fails. The measured
values at this seed: coverage 0.954, mean 5.12 (the small excess over 5 is the fit's
curvature, not noise in the covariance).
"""

import numpy as np
import pytest
from scipy.stats import chi2

from condyle.fitting import fit_ellipse, fit_ellipses
from condyle.geometry import Ellipse
from condyle.testing import noisy_arc

TRUE = Ellipse(a=26.0, b=22.0, xc=3.0, yc=-2.0, theta=0.3)


def _mahalanobis(fits) -> np.ndarray:
    truth = np.array([TRUE.xc, TRUE.yc, TRUE.a, TRUE.b, TRUE.theta])
    out = []
    for f in fits:
        r = np.asarray(f.params) - truth
        r[4] = (r[4] + np.pi / 2) % np.pi - np.pi / 2  # theta is defined modulo pi
        out.append(r @ np.linalg.solve(f.cov, r))
    return np.array(out)


@pytest.fixture(scope="module")
def draws():
    rng = np.random.default_rng(7)
    return [
        noisy_arc(TRUE, span_deg=180, n=150, sigma=0.1, start_deg=200, rng=rng)[0]
        for _ in range(800)
    ]


def test_covariance_coverage(draws):
    fits = fit_ellipses(draws)
    assert all(f.success for f in fits)
    d2 = _mahalanobis(fits)
    coverage = float(np.mean(d2 < chi2.ppf(0.95, 5)))
    assert 0.93 <= coverage <= 0.97
    assert 4.6 <= float(np.mean(d2)) <= 5.6


def test_standard_errors_are_the_covariance_diagonal_and_single_equals_batch(draws):
    batch = fit_ellipses(draws[:20])
    for pts, fb in zip(draws[:20], batch, strict=True):
        fs = fit_ellipse(pts)
        assert fs.cov == pytest.approx(fb.cov, rel=1e-6, abs=1e-12)
        assert np.asarray(fs.stderr) == pytest.approx(np.sqrt(np.diag(fs.cov)), rel=1e-12)
