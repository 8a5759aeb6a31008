"""The small compiled helpers under the fits: the quickselect median, the 6x6 inverse
of the conic covariance, and the outlier tests of the default loss."""

import numpy as np
import pytest

from condyle.fitting import _kernels as k


@pytest.mark.parametrize("n", [1, 2, 5, 6, 199, 200])
def test_median_abs_is_the_median_of_the_masked_absolute_values(n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        r = rng.standard_t(3, n)
        r[rng.random(n) < 0.1] = 0.0  # ties
        mask = rng.random(n) < 0.7
        mask[0] = True
        assert k._median_abs(r, mask) == np.median(np.abs(r[mask]))
    r = np.array([3.0, -1.0, 2.0, 2.0, -2.0])
    assert k._median_abs(r, np.ones(5, dtype=bool)) == 2.0
    assert k._median_abs(r, np.array([True, True, False, False, False])) == 2.0


def test_spd_inverse_matches_numpy_and_survives_a_singular_matrix():
    rng = np.random.default_rng(3)
    for _ in range(50):
        a = rng.normal(size=(6, 6))
        m = a @ a.T + 1e-3 * np.eye(6)
        assert np.allclose(k._spd_inverse_6(m), np.linalg.inv(m), rtol=1e-8, atol=1e-8)
    # rank 5 (a conic's gauge direction): no NaN, and the inverse on the range
    u = np.linalg.qr(rng.normal(size=(6, 6)))[0]
    m = u @ np.diag([5.0, 4.0, 3.0, 2.0, 1.0, 0.0]) @ u.T
    inv = k._spd_inverse_6(m)
    assert np.all(np.isfinite(inv))
    v = u[:, :5]
    assert np.allclose(v.T @ inv @ v, np.diag(1 / np.array([5.0, 4, 3, 2, 1])), atol=1e-6)


@pytest.mark.parametrize(("n", "loose_rate"), [(50, 0.08), (200, 0.02), (2000, 0.02)])
def test_outlier_tests_on_gaussian_residuals_rarely_fire(n, loose_rate):
    rng = np.random.default_rng(n)
    mask = np.ones(n, dtype=bool)
    sets = rng.normal(size=(1000, n))
    strict = np.mean([k._has_outliers(r, mask) for r in sets])
    loose = np.mean([k._suspect(r, mask) for r in sets])
    # the loose test's thresholds grow with n: its false-alarm rate stays near 1% from
    # a few hundred points (its RMS test is noisy on small sets: ~5% at 50 points)
    assert loose < loose_rate
    assert strict <= loose + 0.01
    assert strict < 0.01


def test_outlier_tests_see_one_far_point_and_a_cluster_of_moderate_ones():
    rng = np.random.default_rng(1)
    mask = np.ones(200, dtype=bool)
    r = rng.normal(size=200)
    r[r > 3] = 3.0
    r[r < -3] = -3.0
    assert not k._has_outliers(r, mask)
    far = r.copy()
    far[7] = 7.0
    assert k._has_outliers(far, mask) and k._suspect(far, mask)
    # eight points at 3.5 SD: no single one is far, but the count is (Gaussian: 0.1)
    cluster = r.copy()
    cluster[:8] = 3.5
    assert k._has_outliers(cluster, mask) and k._suspect(cluster, mask)
    # a masked-out far point does not count
    mask_far = mask.copy()
    mask_far[7] = False
    assert not k._has_outliers(far, mask_far)
