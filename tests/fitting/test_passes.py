"""The fit's passes and retries in one place (fitting/retry.py: fit_auto): LOSS_AUTO's
hand-offs between the compiled passes, never seen by a caller."""

from __future__ import annotations

import numpy as np
import pytest

from condyle.fitting import _kernels as K
from condyle.fitting import fit_ellipses
from condyle.fitting.retry import fit_auto, kernel_options, run_kernel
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


def test_the_plain_pass_hands_outliers_to_the_robust_pass():
    sets = _sets()
    first = run_kernel(sets, _opts(), K.MODE_FIRST, NO_PRIOR, NO_BOUNDS)
    assert first["status"][0] == K.OK and first["switched"][0] == 0
    assert first["status"][1] == K._ROBUST  # a hand-off, not an answer
    robust = run_kernel(sets[1:], _opts(), K.MODE_ROBUST, NO_PRIOR, NO_BOUNDS)
    o = fit_auto(sets, _opts(), NO_PRIOR, NO_BOUNDS, rescue=True)
    assert o["status"][1] == robust["status"][0] == K.OK
    assert o["switched"][1] == 1
    np.testing.assert_array_equal(o["params"][1], robust["params"][0])
    # the iterations of both passes count
    assert o["n_iter"][1] == first["n_iter"][1] + robust["n_iter"][0]
    # the clean set is the plain pass's answer, untouched
    np.testing.assert_array_equal(o["params"][0], first["params"][0])
    assert np.count_nonzero(~o["inliers"][o["offsets"][1] : o["offsets"][2]]) >= 12


def test_a_robust_pass_that_sees_no_outliers_hands_back_to_plain_least_squares():
    clean = _sets()[0]
    r = run_kernel([clean], _opts(), K.MODE_ROBUST, NO_PRIOR, NO_BOUNDS)
    assert r["status"][0] == K._PLAIN
    plain = run_kernel([clean], _opts(), K.MODE_PLAIN, NO_PRIOR, NO_BOUNDS)
    linear = run_kernel([clean], _opts(K.LOSS_LINEAR), K.MODE_FIRST, NO_PRIOR, NO_BOUNDS)
    np.testing.assert_array_equal(plain["params"], linear["params"])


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
