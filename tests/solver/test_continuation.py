"""The continuation both solver modes share: state distance, jump test, the Lagrange
predictor and the guard against repeated nodes."""

from __future__ import annotations

import numpy as np
import pytest

from condyle.solver import _continuation as C
from condyle.solver._solver_base import L_SCALE


def test_state_distance_scales_rotations_to_arc_lengths():
    q1 = np.zeros(5)
    q2 = np.array([0.01, -0.002, 0.1, -0.3, 0.05])
    assert C.state_distance(q1, q2) == pytest.approx(0.3)  # a translation dominates
    q2[0] = 0.02  # 0.02 rad at L_SCALE mm
    assert C.state_distance(q1, q2) == pytest.approx(0.02 * L_SCALE)
    assert C.state_distance(q2, q1) == C.state_distance(q1, q2)


def test_jump_threshold_grows_with_the_step():
    q, qp = np.zeros(5), np.array([0.0, 0.0, 0.0, 1.5, 0.0])
    assert C.jumped(q, qp, 0.0, 1.0, 10.0)  # 1.5 mm > 1 mm
    assert not C.jumped(q, qp, 0.06, 1.0, 10.0)  # 1.5 mm < 1 + 10 x 0.06
    assert not C.jumped(q, qp, -0.06, 1.0, 10.0)  # either direction


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_lagrange_predictor_is_exact_for_polynomials_of_its_degree(n):
    rng = np.random.default_rng(n)
    coef = rng.normal(size=(n, 5))
    a = np.array([0.3, 0.25, 0.2, 0.15])[:n]  # newest first, as the paths keep them

    def poly(x):
        return sum(coef[k] * x**k for k in range(n))

    hist = np.array([poly(x) for x in a])
    out = np.empty(5)
    C.predict(a, hist, n, 0.35, out)
    np.testing.assert_allclose(out, poly(0.35), rtol=1e-11, atol=1e-12)
    w = [C.lagrange_weight(a, n, j, 0.35) for j in range(n)]
    assert sum(w) == pytest.approx(1.0)  # the weights reproduce constants


def test_repeated_nodes_are_cut_off_at_the_first_repeat():
    a = np.array([0.3, 0.2, 0.3 + 1e-12, 0.1])  # a reversal revisits 0.3
    assert C.distinct_nodes(a, 4) == 2
    assert C.distinct_nodes(np.array([0.4, 0.3, 0.2, 0.1]), 4) == 4
    assert C.distinct_nodes(a, 1) == 1
