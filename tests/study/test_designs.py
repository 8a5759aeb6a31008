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


@pytest.mark.parametrize("kind", ["lhs", "sobol"])
def test_sampling_designs_are_seeded_stratified_and_labelled(tmp_path, kind):
    body = OAT.replace('kind = "oat"', f'kind = "{kind}"\nn = 16').replace(
        '"lateral.a_mm" = { levels = [25.0, 26.0] }',
        '"lateral.a_mm" = { range = [25.0, 27.0] }',
    )
    spec = load_study(write_study(tmp_path, body))
    d = make_design(spec)
    again = make_design(spec)
    assert np.array_equal(d.values, again.values)  # deterministic given the seed
    other = make_design(
        load_study(write_study(tmp_path, body.replace("seed = 3", "seed = 4"), "o"))
    )
    assert not np.array_equal(d.values, other.values)
    lo = np.array([p.low for p in spec.parameters])
    hi = np.array([p.high for p in spec.parameters])
    u = (d.values - lo) / (hi - lo)
    assert d.values.shape == (16, 2) and np.all((u >= 0) & (u <= 1))
    if kind == "lhs":  # a Latin hypercube: one point in each of the 16 strata per axis
        for j in range(2):
            assert sorted(np.floor(u[:, j] * 16).astype(int)) == list(range(16))
    else:  # a scrambled Sobol' net is balanced in every dyadic interval of 1/16 too,
        # and scrambling moves it off the unscrambled points
        for j in range(2):
            assert sorted(np.floor(u[:, j] * 16).astype(int)) == list(range(16))
        from scipy.stats import qmc

        plain = qmc.Sobol(d=2, scramble=False).random(16)
        assert not np.allclose(u, plain)
    assert d.varied == ("",) * 16 and list(d.level) == [-1] * 16
    ref = [s.generate_state(1)[0] for s in np.random.SeedSequence(3).spawn(16)]
    assert d.seeds.dtype == np.uint32 and list(d.seeds) == ref
    assert d.values.dtype == np.float64 and d.names == (
        "lateral.a_mm",
        "medial.theta_deg",
    )


def test_grid_design_is_the_product_of_levels(tmp_path):
    body = OAT.replace('kind = "oat"', 'kind = "grid"')
    spec = load_study(write_study(tmp_path, body))
    d = make_design(spec)
    a_levels = [25.0, 26.0]
    t_levels = list(spec.parameters[1].levels)
    expected = [[a, t] for a in a_levels for t in t_levels]
    assert d.values.tolist() == expected
    assert d.varied == ("",) * 6 and list(d.level) == [-1] * 6


def test_salib_designs_say_what_to_install(tmp_path, monkeypatch):
    import builtins

    from condyle.study import designs

    real_import = builtins.__import__

    def no_salib(name, *a, **k):
        if name.startswith("SALib"):
            raise ImportError("no SALib")
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_salib)
    with pytest.raises(
        ImportError, match=r"designs need SALib: pip install 'condyle\[sa\]'"
    ):
        designs._need_salib()


def test_sampling_designs_are_the_seeded_samplers_themselves(tmp_path):
    from scipy.stats import qmc

    for kind, make in (
        ("lhs", lambda rng: qmc.LatinHypercube(d=2, seed=rng)),
        ("sobol", lambda rng: qmc.Sobol(d=2, scramble=True, seed=rng)),
    ):
        body = OAT.replace('kind = "oat"', f'kind = "{kind}"\nn = 8').replace(
            '"lateral.a_mm" = { levels = [25.0, 26.0] }',
            '"lateral.a_mm" = { range = [25.0, 27.0] }',
        )
        spec = load_study(write_study(tmp_path, body, kind))
        lo = np.array([p.low for p in spec.parameters])
        hi = np.array([p.high for p in spec.parameters])
        ref = qmc.scale(make(np.random.default_rng(spec.seed)).random(8), lo, hi)
        assert make_design(spec).values == pytest.approx(ref, abs=0, rel=1e-15)


def test_morris_design_is_salibs_seeded_sample(tmp_path):
    pytest.importorskip("SALib")
    from SALib.sample import morris

    from condyle.study.designs import salib_problem

    body = OAT.replace('kind = "oat"', 'kind = "morris"\nn = 3\nlevels = 6').replace(
        '"lateral.a_mm" = { levels = [25.0, 26.0] }',
        '"lateral.a_mm" = { range = [25.0, 27.0] }',
    )
    spec = load_study(write_study(tmp_path, body))
    ref = morris.sample(salib_problem(spec), 3, num_levels=6, seed=3)
    assert make_design(spec).values == pytest.approx(ref, abs=0, rel=1e-15)
