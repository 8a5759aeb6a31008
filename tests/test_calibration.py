"""Calibration recovers known parameters; fit uncertainty propagates into bands."""

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from condyle.calibration import (
    calibrate,
    parse_bounds,
    propagate_fit_uncertainty,
    read_target,
)
from condyle.config import ConfigError
from condyle.model import load_model
from condyle.solver import solve

ROOT = Path(__file__).resolve().parents[1]
FLEX = np.linspace(0.0, 50.0, 26)


@pytest.fixture(scope="module")
def knee_a():
    return load_model(ROOT / "studies" / "models" / "knee_a.toml")


def _target(model, noise_deg, seed, offset_deg=3.0):
    k = solve(model, FLEX)
    assert k.converged.all()
    rng = np.random.default_rng(seed)
    return {
        "internal_rotation_deg": k.internal_rotation_deg
        + offset_deg
        + noise_deg * rng.standard_normal(len(FLEX)),
        "adduction_deg": k.adduction_deg
        - 1.0
        + noise_deg * rng.standard_normal(len(FLEX)),
    }


def test_recovers_known_parameters_within_reported_uncertainty(knee_a):
    flat = knee_a.to_flat_dict()
    truth = {
        "lateral.xc_mm": flat["lateral.xc_mm"] + 1.2,
        "lateral.a_mm": flat["lateral.a_mm"] - 0.8,
    }
    target = _target(knee_a.with_params(**truth), noise_deg=0.05, seed=3)
    bounds = {n: (flat[n] - 3.0, flat[n] + 3.0) for n in truth}
    res = calibrate(
        knee_a, FLEX, target, bounds, outputs=("internal_rotation_deg", "adduction_deg")
    )
    assert res.success and res.identifiable and not any(res.at_bound)
    for n, fitted, se in zip(res.names, res.fitted, res.stderr, strict=True):
        assert 0 < se < 0.5, (n, se)
        # within 4 standard errors of the truth (the constant offsets were free)
        assert abs(fitted - truth[n]) < 4 * se, (n, fitted, truth[n], se)
    # the residual is the noise level (0.05 deg), far below the starting misfit
    assert res.rms_deg < 0.08 < res.rms_initial_deg
    assert res.table()["parameter"].tolist() == list(res.names)


def test_noise_free_target_recovered_exactly(knee_a):
    flat = knee_a.to_flat_dict()
    truth = {"lateral.theta_deg": flat["lateral.theta_deg"] + 4.0}
    target = _target(knee_a.with_params(**truth), noise_deg=0.0, seed=0, offset_deg=-7.0)
    bounds = {
        "lateral.theta_deg": (
            flat["lateral.theta_deg"] - 10,
            flat["lateral.theta_deg"] + 10,
        )
    }
    res = calibrate(knee_a, FLEX, target, bounds)
    assert res.fitted[0] == pytest.approx(truth["lateral.theta_deg"], abs=1e-3)
    assert res.rms_deg < 1e-4


def test_moving_both_centres_together_is_reported_not_identifiable(knee_a):
    flat = knee_a.to_flat_dict()
    # invariance: a common shift of both condyle centres is a femur translation
    shifted = knee_a.with_params(
        **{
            "lateral.xc_mm": flat["lateral.xc_mm"] + 1.0,
            "medial.xc_mm": flat["medial.xc_mm"] + 1.0,
        }
    )
    k0, k1 = solve(knee_a, FLEX), solve(shifted, FLEX)
    np.testing.assert_allclose(
        k1.internal_rotation_deg, k0.internal_rotation_deg, atol=1e-7
    )
    np.testing.assert_allclose(k1.adduction_deg, k0.adduction_deg, atol=1e-7)
    target = _target(
        knee_a.with_params(**{"lateral.xc_mm": flat["lateral.xc_mm"] + 0.5}), 0.0, 0
    )
    names = ("lateral.xc_mm", "medial.xc_mm")
    bounds = {n: (flat[n] - 3.0, flat[n] + 3.0) for n in names}
    res = calibrate(knee_a, FLEX, target, bounds)
    assert not res.identifiable
    assert any("not identifiable" in n and "medial.xc_mm" in n for n in res.notes)
    assert np.all(np.isinf(res.stderr))
    # the curve is still matched: only the difference of the centres is determined
    assert res.rms_deg < 1e-3
    assert res.fitted[0] - res.fitted[1] == pytest.approx(
        flat["lateral.xc_mm"] + 0.5 - flat["medial.xc_mm"], abs=1e-3
    )


def test_parameter_pushed_to_bound_has_no_standard_error(knee_a):
    flat = knee_a.to_flat_dict()
    target = _target(
        knee_a.with_params(**{"lateral.xc_mm": flat["lateral.xc_mm"] + 2.0}), 0.0, 0
    )
    bounds = {"lateral.xc_mm": (flat["lateral.xc_mm"] - 1.0, flat["lateral.xc_mm"] + 1.0)}
    res = calibrate(knee_a, FLEX, target, bounds)
    assert res.at_bound == (True,)
    assert res.fitted[0] == pytest.approx(flat["lateral.xc_mm"] + 1.0, abs=1e-6)
    assert math.isnan(res.stderr[0])
    assert "bound" in res.notes[0]


@pytest.mark.parametrize(
    ("bounds", "match"),
    [
        ({"lateral.zz_mm": (0, 1)}, "unknown model parameter"),
        ({"lateral.xc_mm": (10.0, 12.0)}, "low < start < high"),
    ],
)
def test_bad_calibration_requests(knee_a, bounds, match):
    target = _target(knee_a, 0.0, 0)
    with pytest.raises(ValueError, match=match):
        calibrate(knee_a, FLEX, target, bounds)


def test_target_length_must_match(knee_a):
    flat = knee_a.to_flat_dict()
    bounds = {"lateral.xc_mm": (flat["lateral.xc_mm"] - 1, flat["lateral.xc_mm"] + 1)}
    with pytest.raises(ValueError, match="one value per flexion"):
        calibrate(knee_a, FLEX, {"internal_rotation_deg": np.zeros(3)}, bounds)


def test_uncertainty_bands_grow_with_fit_covariance(knee_a_geometry):
    from condyle.model import model_from_geometry

    geometry = knee_a_geometry
    knee_a = model_from_geometry(geometry)
    small = propagate_fit_uncertainty(
        knee_a, geometry, FLEX, n_samples=100, seed=2, scale=1.0
    )
    big = propagate_fit_uncertainty(
        knee_a, geometry, FLEX, n_samples=100, seed=2, scale=2.0
    )
    assert small["n_solved"] == 100
    w_small = small["internal_rotation_deg"][2] - small["internal_rotation_deg"][0]
    w_big = big["internal_rotation_deg"][2] - big["internal_rotation_deg"][0]
    assert np.all(w_small >= 0)
    # same seed, same normal draws: to first order twice the SD gives twice the band
    assert w_big.max() / w_small.max() == pytest.approx(2.0, rel=0.15)
    base = solve(knee_a, FLEX).internal_rotation_deg
    assert np.all(small["internal_rotation_deg"][0] <= base + 1e-9)
    assert np.all(small["internal_rotation_deg"][2] >= base - 1e-9)


def test_read_target_and_parse_bounds(tmp_path):
    flex, curves = read_target("gray2019")
    assert len(flex) == len(curves["internal_rotation_deg"]) == 124
    assert set(curves) == {"internal_rotation_deg", "adduction_deg"}
    csv = tmp_path / "t.csv"
    pd.DataFrame(
        {"flexion_deg": [0.0, 10.0], "internal_rotation_deg": [1.0, 2.0]}
    ).to_csv(csv, index=False)
    flex, curves = read_target(str(csv))
    assert list(flex) == [0.0, 10.0] and list(curves) == ["internal_rotation_deg"]
    pd.DataFrame({"flexion_deg": [0.0], "adduction_deg": [1.0]}).to_csv(csv, index=False)
    with pytest.raises(ConfigError, match="needs a column internal_rotation_deg"):
        read_target(str(csv))
    with pytest.raises(ConfigError, match="target file not found"):
        read_target(str(tmp_path / "nope.csv"))
    assert parse_bounds(["lateral.xc_mm=-1:4", "medial.theta_deg=0:20"]) == {
        "lateral.xc_mm": (-1.0, 4.0),
        "medial.theta_deg": (0.0, 20.0),
    }
    with pytest.raises(ConfigError, match="needs low < high"):
        parse_bounds(["lateral.xc_mm=4:-1"])
    with pytest.raises(ConfigError, match="expected name=low:high"):
        parse_bounds(["lateral.xc_mm"])


def test_equal_bounds_are_refused():
    with pytest.raises(ConfigError, match="needs low < high"):
        parse_bounds(["lateral.xc_mm=2:2"])


def test_covariance_of_independent_parameters_of_very_different_scales():
    """Column scaling before the SVD: a parameter that moves the curves a million times
    less is still identifiable, and the covariance is s^2 (J^T J)^-1."""
    from condyle.calibration import _covariance

    rng = np.random.default_rng(4)
    jm = rng.standard_normal((30, 2)) * [1.0, 1e-6]
    r = rng.standard_normal(30)
    cov, se, notes = _covariance(jm, r, ("a", "b"), [False, False], 0)
    assert notes == []
    s2 = (r @ r) / (30 - 2)
    np.testing.assert_allclose(cov, s2 * np.linalg.inv(jm.T @ jm), rtol=1e-9)
    np.testing.assert_allclose(se, np.sqrt(np.diag(cov)))


def test_covariance_flags_directions_below_a_relative_singular_value_of_1e_6():
    """Two parameters that move the curves alike: the direction (a - b) has a singular
    value of about eps / sqrt(2) against sqrt(2), so a relative 1e-6 is crossed at
    eps = 2e-6. The note names the combination."""
    from condyle.calibration import _covariance

    rng = np.random.default_rng(5)
    u = rng.standard_normal(40)
    u /= np.linalg.norm(u)
    w = rng.standard_normal(40)
    w -= (w @ u) * u
    w /= np.linalg.norm(w)
    r = rng.standard_normal(40)
    for eps, flagged in ((1.4e-6, True), (3e-6, False)):
        jm = np.column_stack([u, np.cos(eps) * u + np.sin(eps) * w])
        _cov, se, notes = _covariance(jm, r, ("a", "b"), [False, False], 0)
        assert bool(notes) == flagged, eps
        if flagged:
            assert np.all(np.isinf(se))
            assert "+0.71*a + -0.71*b" in notes[0] or "-0.71*a + +0.71*b" in notes[0]
            assert "(fix one of a, b)" in notes[0]


def _linear_objective(lo, hi, steps):
    from condyle.calibration import _Objective

    a = np.array([[2.0, -1.0], [0.5, 3.0], [1.0, 1.0]])
    obj = _Objective(
        None, ("p", "q"), np.zeros(3), None, ("x",), np.asarray(steps), lo, hi
    )
    obj.resid_many = lambda xs: [a @ x + 1.0 for x in xs]
    return obj, a


@pytest.mark.parametrize(
    ("x", "expect"),
    [
        ([0.5, 0.5], [(0.1, 0.1), (0.1, 0.1)]),  # central inside the bounds
        ([0.0, 0.95], [(0.1, 0.0), (0.0, 0.1)]),  # one-sided at a bound
        ([0.0, 1.0], [(0.1, 0.0), (0.0, 0.1)]),
        ([0.55, 0.5], [(0.1, 0.1), (0.1, 0.1)]),
    ],
)
def test_jacobian_steps_stay_inside_the_bounds_and_are_exact_for_linear_curves(x, expect):
    lo, hi = np.array([0.0, 0.0]), np.array([1.0, 1.0])
    obj, a = _linear_objective(lo, hi, [0.1, 0.1])
    x = np.array(x, dtype=float)
    pts, plan = obj._plan(x)
    assert [(hp, hm) for _ip, hp, _im, hm in plan] == expect
    assert all(np.all(p >= lo) and np.all(p <= hi) for p in pts)
    np.testing.assert_allclose(obj.jac(x), a, rtol=1e-12)


def test_jacobian_steps_shrink_where_the_bounds_are_closer_than_the_step():
    lo, hi = np.array([0.0, 0.0]), np.array([0.08, 1.0])
    obj, a = _linear_objective(lo, hi, [0.1, 0.1])
    for x0, half in (
        (0.03, 0.015),
        (0.05, 0.015),
    ):  # half the distance to the nearer bound
        x = np.array([x0, 0.5])
        _pts, plan = obj._plan(x)
        assert plan[0][1] == plan[0][3] == pytest.approx(half)
        np.testing.assert_allclose(obj.jac(x), a, rtol=1e-12)
