"""LOSS_AUTO's passes (fitting/_fit_one.py: fit_auto) and the retries around the
compiled fit (fitting/retry.py: fit_auto): hand-offs between the passes, never seen by
a caller."""

from __future__ import annotations

import numpy as np
import pytest

from condyle._numba import kernels
from condyle.fitting import _kernels as K
from condyle.fitting import fit_ellipses
from condyle.fitting.retry import fit_auto, kernel_options
from condyle.geometry import Ellipse
from condyle.testing import noisy_arc

E = Ellipse(xc=2.0, yc=-1.0, a=24.0, b=19.0, theta=0.4)
NO_PRIOR = np.zeros(4)
NO_BOUNDS = np.array([0.0, np.inf])


def _sets():
    rng = np.random.default_rng(7)
    clean = noisy_arc(E, span_deg=150, n=120, sigma=0.05, rng=rng)[0]
    dirty = clean.copy()
    dirty[::10] += 4.0  # 12 gross outliers
    return [clean, dirty]


def _opts(loss=K.LOSS_AUTO):
    return kernel_options(K.METHOD_GEOMETRIC, loss, 0.0, True, 100, 10.0)


def _pass(points, mode, opts=None, auto=False):
    """One compiled pass (or, ``auto``, the whole sequence) on one set."""
    k = kernels(K)
    p, cov, inl = np.empty(5), np.empty((5, 5)), np.ones(len(points), bool)
    x, y = np.ascontiguousarray(points[:, 0]), np.ascontiguousarray(points[:, 1])
    opts = opts or _opts()
    if auto:
        r = k.fit_auto(x, y, opts, NO_PRIOR, NO_BOUNDS, p, cov, inl)
    else:
        r = k.fit_one(x, y, opts, mode, NO_PRIOR, NO_BOUNDS, p, cov, inl)
    return dict(
        zip(("status", "n_iter", "rms", "span", "n_in", "rms_all", "sw"), r, strict=True)
    ), p


def test_the_plain_pass_hands_outliers_to_the_robust_pass():
    clean, dirty = _sets()
    first, p_first = _pass(clean, K.MODE_FIRST)
    assert first["status"] == K.OK and first["sw"] == 0
    hand, _ = _pass(dirty, K.MODE_FIRST)
    assert hand["status"] == K._ROBUST  # a hand-off, not an answer
    robust, p_robust = _pass(dirty, K.MODE_ROBUST)
    auto, p_auto = _pass(dirty, None, auto=True)
    assert auto["status"] == robust["status"] == K.OK and auto["sw"] == 1
    np.testing.assert_array_equal(p_auto, p_robust)
    assert auto["n_iter"] == hand["n_iter"] + robust["n_iter"]  # both passes count
    o = fit_auto(_sets(), _opts(), NO_PRIOR, NO_BOUNDS, rescue=True)
    np.testing.assert_array_equal(o["params"][0], p_first)  # clean: the plain answer
    np.testing.assert_array_equal(o["params"][1], p_robust)
    assert np.count_nonzero(~o["inliers"][o["offsets"][1] : o["offsets"][2]]) >= 12


def test_a_robust_pass_that_sees_no_outliers_hands_back_to_plain_least_squares():
    clean = _sets()[0]
    r, _ = _pass(clean, K.MODE_ROBUST)
    assert r["status"] == K._PLAIN
    _, p_plain = _pass(clean, K.MODE_PLAIN)
    _, p_linear = _pass(clean, K.MODE_FIRST, opts=_opts(K.LOSS_LINEAR))
    np.testing.assert_array_equal(p_plain, p_linear)


@pytest.mark.parametrize("loss", ["auto", "soft_l1", "huber", "linear"])
def test_no_hand_off_code_reaches_the_caller(loss):
    rng = np.random.default_rng(11)
    sets = []
    for k in range(40):
        p = noisy_arc(E, span_deg=rng.uniform(30, 300), n=60, sigma=0.2, rng=rng)[0]
        p[:: 4 + k % 7] += rng.normal(0, 4.0, 2)
        sets.append(p)
    b = fit_ellipses(sets, loss=loss)
    assert not set(np.asarray(b.status)) & {K._ROBUST, K._PLAIN, K._ROBUST_SHAPE}


def test_the_options_are_typed_once():
    o = kernel_options(2, 3, 1, 1, 50, 10)
    assert [type(v) for v in o] == [int, int, float, bool, int, float]
    assert kernel_options(2, K.LOSS_LINEAR, 0.0, True, 50, 10.0).trim is False
