"""Study designs: the cases each design makes, deterministic given the seed."""

import numpy as np
import pytest

from condyle.study import (
    load_study,
    make_design,
)

from ._study_files import OAT, write_study


def test_oat_design_is_the_hand_written_list(tmp_path):
    spec = load_study(write_study(tmp_path, OAT))
    d = make_design(spec)
    a0 = spec.base_model.lateral.a_mm
    t0 = spec.base_model.medial.theta_deg
    expected = [
        (a0, t0),
        (25.0, t0),
        (26.0, t0),
        (a0, t0 - 2.0),
        (a0, t0),
        (a0, t0 + 2.0),
    ]
    assert d.names == ("lateral.a_mm", "medial.theta_deg")
    assert np.allclose(d.values, expected)
    assert d.varied == (
        "",
        "lateral.a_mm",
        "lateral.a_mm",
        "medial.theta_deg",
        "medial.theta_deg",
        "medial.theta_deg",
    )
    assert list(d.level) == [-1, 0, 1, 0, 1, 2]
    # seeds come from the study seed, one per case, reproducibly
    assert np.array_equal(d.seeds, make_design(spec).seeds) and len(set(d.seeds)) == 6


def test_grid_lhs_sobol_designs(tmp_path):
    body = OAT.replace('kind = "oat"', 'kind = "grid"')
    assert make_design(load_study(write_study(tmp_path, body))).n_cases == 6
    body = OAT.replace('kind = "oat"', 'kind = "lhs"\nn = 20')
    d = make_design(load_study(write_study(tmp_path, body)))
    assert d.n_cases == 20
    assert d.values[:, 0].min() >= 25.0 and d.values[:, 0].max() <= 26.0
    body = OAT.replace('kind = "oat"', 'kind = "sobol"\nn = 16')
    assert make_design(load_study(write_study(tmp_path, body))).n_cases == 16


def _spec(tmp_path, kind_lines, ranges):
    body = OAT.replace('kind = "oat"', kind_lines).replace(
        '"lateral.a_mm" = { levels = [25.0, 26.0] }', ranges
    )
    return load_study(write_study(tmp_path, body))


def test_morris_design_is_one_at_a_time_trajectories(tmp_path):
    pytest.importorskip("SALib")
    spec = _spec(
        tmp_path,
        'kind = "morris"\nn = 5\nlevels = 4',
        '"lateral.a_mm" = { range = [25.0, 27.0] }',
    )
    d = make_design(spec)
    k = len(spec.parameters)
    assert d.values.shape == (5 * (k + 1), k)
    lo = np.array([p.low for p in spec.parameters])
    hi = np.array([p.high for p in spec.parameters])
    u = (d.values - lo) / (hi - lo)
    grid = np.arange(4) / 3  # 4 levels in the unit interval
    assert np.all(np.min(np.abs(u[..., None] - grid), axis=-1) < 1e-12)
    for t in range(5):  # each step of a trajectory moves one parameter by 4/(2*3)
        steps = np.diff(u[t * (k + 1) : (t + 1) * (k + 1)], axis=0)
        moved = np.abs(steps) > 1e-12
        assert np.all(moved.sum(axis=1) == 1) and np.all(moved.sum(axis=0) == 1)
        assert np.abs(steps[moved]) == pytest.approx(np.full(k, 2 / 3))


def test_sobol_indices_design_is_saltelli_sampling(tmp_path):
    pytest.importorskip("SALib")
    from SALib.sample import sobol as sobol_sample

    from condyle.study.designs import salib_problem

    spec = _spec(
        tmp_path,
        'kind = "sobol_indices"\nn = 8',
        '"lateral.a_mm" = { range = [25.0, 27.0] }',
    )
    d = make_design(spec)
    k = len(spec.parameters)
    assert d.values.shape == (8 * (k + 2), k)
    ref = sobol_sample.sample(salib_problem(spec), 8, calc_second_order=False, seed=3)
    assert d.values == pytest.approx(ref)
    # A and B blocks, then AB_i = A with column i from B
    blocks = d.values.reshape(8, k + 2, k)
    a_blk, b_blk = blocks[:, 0], blocks[:, -1]
    for i in range(k):
        ab = blocks[:, 1 + i]
        assert ab[:, i] == pytest.approx(b_blk[:, i])
        others = [j for j in range(k) if j != i]
        assert ab[:, others] == pytest.approx(a_blk[:, others])
