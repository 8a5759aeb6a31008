"""The loaded squat (:mod:`condyle.solver.squat`): the ground reaction's geometry
against its closed form, the flexion moment against the derivative of the solved
potential (the envelope theorem), every frame balanced with its root bracketed, the
mirror, and the errors."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from condyle._paths import repo_root
from condyle.model import JointLoad, load_model
from condyle.solver import solve, solve_squat
from condyle.solver import squat as SQ
from condyle.solver.sliding import pack_sliding
from condyle.testing import mirrored_ligament_model

FLEX = [0.0, 20.0, 45.0, 70.0, 90.0]
HIP = (0.0, 380.0, 0.0)
ANKLE = (0.0, -420.0, 0.0)


@pytest.fixture(scope="module")
def lenhart_patella():
    from condyle.anatomy.lenhart_model import build_lenhart_model

    return build_lenhart_model(patella=True)


@pytest.fixture(scope="module")
def squat(lenhart_patella):
    return solve_squat(
        lenhart_patella, FLEX, body_weight_n=700.0, hip_mm=HIP, ankle_mm=ANKLE
    )


def test_ground_reaction_points_at_the_hip_with_the_closed_form_moment():
    w, l1, l2 = 500.0, 380.0, 420.0
    flex = np.array([0.0, 30.0, 90.0, 120.0])
    loads = SQ.squat_loads(flex, w, HIP, ANKLE)
    m = SQ._external_moment_nm(loads)
    for i, f in enumerate(flex):
        th = math.radians(f)
        # the hip in the tibial frame: the femur turned back by the flexion
        hip_t = np.array([-l1 * math.sin(th), l1 * math.cos(th), 0.0])
        d = hip_t - np.asarray(ANKLE)
        np.testing.assert_allclose(loads.force_n[i], w * d / np.linalg.norm(d), atol=1e-9)
        np.testing.assert_allclose(loads.point_mm[i], ANKLE)
        # the knee's distance from the ankle-hip line, times the weight: it flexes
        arm = l1 * l2 * math.sin(th) / np.linalg.norm(d)
        assert m[i] == pytest.approx(w * arm / 1000.0, abs=1e-9)
    assert m[0] == pytest.approx(0.0, abs=1e-12)


def test_mirrored_points_give_the_mirrored_ground_reaction():
    hip = (5.0, 380.0, 7.0)
    right = SQ.squat_loads([10.0, 60.0], 350.0, hip, ANKLE)
    mirrored = SQ.squat_loads([10.0, 60.0], 350.0, (5.0, 380.0, -7.0), ANKLE)
    np.testing.assert_allclose(mirrored.force_n[:, :2], right.force_n[:, :2], atol=1e-12)
    np.testing.assert_allclose(mirrored.force_n[:, 2], -right.force_n[:, 2], atol=1e-12)
    assert abs(right.force_n[0, 2]) > 1.0


def test_flexion_moment_is_the_derivative_of_the_solved_potential(lenhart_patella):
    """R at the solved pose (a partial derivative, q held) is the total derivative of
    the minimised potential along the path (envelope theorem). Here the potential is
    the solver's own, with the model's load in the flexed frame (put back into the
    balance's parameters; no ground reaction is passed)."""
    fq, a_deg, h_deg = 300.0, 60.0, 0.05
    pat = replace(lenhart_patella.patella, quadriceps_force_n=fq)
    m = lenhart_patella.replace(patella=pat, load=JointLoad.compressive(100.0))
    flex = [0.0, 30.0, a_deg - h_deg, a_deg, a_deg + h_deg]
    kin = solve(m, flex)
    assert kin.converged.all()
    bal = SQ._Balance(m)
    bal.params[bal.h_fq] = fq
    s = SQ._sliding.S_LOAD
    bal.params[s : s + 8] = pack_sliding(m)[s : s + 8]
    zero = np.zeros(3)
    energies, r_partial = [], None
    for i in (2, 3, 4):
        t = kin.translation_mm[i]
        q = np.array(
            [
                math.radians(kin.adduction_deg[i]),
                math.radians(kin.internal_rotation_deg[i]),
                *t,
            ]
        )
        uw = bal.uw0.copy()
        a = math.radians(flex[i])
        (r,) = bal.moments_nmm(a, q, zero, zero, (fq,), uw)
        energies.append(bal._energy(a, q, uw))
        if i == 3:
            r_partial = r
    total = (energies[2] - energies[0]) / (2 * math.radians(h_deg))
    assert abs(r_partial) > 1000.0  # N mm: the quadriceps resists flexion
    assert r_partial == pytest.approx(total, rel=2e-4)


def test_ground_reaction_moment_enters_the_balance_exactly(lenhart_patella):
    bal = SQ._Balance(lenhart_patella)
    loads = SQ.squat_loads([40.0], 350.0, HIP, ANKLE)
    q = np.zeros(5)
    a = math.radians(40.0)
    zero = np.zeros(3)
    (r_loaded,) = bal.moments_nmm(
        a, q, loads.force_n[0], loads.point_mm[0], (0.0,), bal.uw0.copy()
    )
    (r_free,) = bal.moments_nmm(a, q, zero, zero, (0.0,), bal.uw0.copy())
    m_ext = SQ._external_moment_nm(loads)[0]
    assert r_loaded - r_free == pytest.approx(-1000.0 * m_ext, rel=1e-6)


def test_every_frame_balanced_with_its_root_bracketed(lenhart_patella, squat):
    assert squat.balanced.all()
    assert np.abs(squat.residual_nm).max() < SQ.TOL_NM
    fq = squat.quadriceps_force_n
    assert np.all(np.diff(fq[1:]) > 0)  # the moment grows with flexion
    df = squat.to_dataframe()
    ratio = df["patellar_tendon_force_n"].values[1:] / fq[1:]
    assert np.all((ratio > 0.4) & (ratio < 1.2))
    # a root: 3% more quadriceps extends the knee (R > 0), 3% less lets it flex
    # (on the squat's own 2-deg path: the frames asked are among its knots)
    fine = np.union1d(FLEX, np.arange(0.0, 90.0, SQ.GRID_DEG))
    at = np.searchsorted(fine, FLEX)
    loads = SQ.squat_loads(fine, 350.0, HIP, ANKLE)
    bal = SQ._Balance(lenhart_patella)
    for scale, sign in ((1.03, 1.0), (0.97, -1.0)):
        f = np.interp(fine, FLEX, fq) * scale
        table = tuple(zip(fine, f, strict=True))
        pat = replace(lenhart_patella.patella, quadriceps_table=table)
        kin = solve(lenhart_patella.replace(patella=pat), fine, loads=loads)
        r, _ = SQ._residuals(bal, kin, loads, f)
        assert np.all(sign * r[at][2:] > 0), (scale, r[at])


def test_more_weight_needs_more_quadriceps(lenhart_patella, squat):
    heavy = solve_squat(
        lenhart_patella, FLEX, body_weight_n=1000.0, hip_mm=HIP, ankle_mm=ANKLE
    )
    assert heavy.balanced.all()
    ratio = heavy.quadriceps_force_n[2:] / squat.quadriceps_force_n[2:]
    assert np.all((ratio > 1.2) & (ratio < 1.6))  # about 1000/700, not exactly


def test_left_knee_squat_is_the_mirror(lenhart_patella, squat):
    left = solve_squat(
        mirrored_ligament_model(lenhart_patella),
        FLEX,
        body_weight_n=700.0,
        hip_mm=HIP,
        ankle_mm=ANKLE,
    )
    np.testing.assert_allclose(
        left.quadriceps_force_n, squat.quadriceps_force_n, rtol=1e-6, atol=1e-6
    )
    a, b = left.kinematics, squat.kinematics
    np.testing.assert_allclose(
        a.internal_rotation_deg, b.internal_rotation_deg, atol=1e-6
    )
    np.testing.assert_allclose(a.translation_mm[:, 2], -b.translation_mm[:, 2], atol=1e-6)


def test_a_knee_that_extends_on_its_own_is_reported_not_raised(lenhart_patella):
    """The hip in front of the knee: near extension the load extends it, and no
    quadriceps force balances that (it would take a flexor)."""
    hip = (60.0, 380.0, 0.0)
    with pytest.warns(UserWarning, match=r"0, 5 deg extend with the quadriceps"):
        res = solve_squat(lenhart_patella, [0.0, 5.0, 30.0], hip_mm=hip, ankle_mm=ANKLE)
    assert res.balanced.tolist() == [False, False, True]
    assert np.all(res.external_moment_nm[:2] < 0)  # extending
    assert np.all(res.quadriceps_force_n[:2] == SQ.MIN_TONE_N)
    assert np.all(res.residual_nm[:2] > SQ.TOL_NM)
    df = res.to_dataframe()
    assert df["squat_balanced"].tolist() == [False, False, True]
    assert np.isfinite(df["internal_rotation_deg"]).all()  # nothing computed is lost


def test_iterations_that_run_out_are_reported(lenhart_patella):
    with pytest.warns(UserWarning, match="not balanced when the iterations ran out"):
        res = solve_squat(lenhart_patella, [0.0, 30.0, 60.0], max_iter=1)
    assert res.iterations == 1
    assert not res.balanced[1:].any()
    assert res.kinematics.converged.all()


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"flexion_deg": [30.0, 10.0]}, "must increase"),
        ({"flexion_deg": [0.0, float("nan")]}, "sequence of numbers"),
        ({"body_weight_n": -1.0}, "body_weight_n"),
        ({"legs": 3}, "legs"),
        ({"hip_mm": (0.0, 0.374, 0.0)}, "unit slip"),
        ({"ankle_mm": (0.0, 430.0, 0.0)}, "ankle"),
    ],
)
def test_bad_arguments_name_the_problem(lenhart_patella, kw, match):
    args = {"flexion_deg": [0.0, 30.0], **kw}
    flex = args.pop("flexion_deg")
    with pytest.raises(ValueError, match=match):
        solve_squat(lenhart_patella, flex, **args)


def test_a_knee_without_its_patella_is_refused():
    base = load_model(repo_root() / "studies" / "models" / "lenhart2015.toml")
    with pytest.raises(ValueError, match="needs contact='ligament' and a patella"):
        solve_squat(base, [0.0, 30.0])
    paper = load_model(repo_root() / "studies" / "models" / "knee_a.toml")
    with pytest.raises(ValueError, match="patella"):
        solve_squat(paper, [0.0, 30.0])


@pytest.mark.parametrize("name", ["lenhart2015.toml", "knee_a.toml"])
def test_batch_frames_are_the_rows_of_the_whole_batch(name):
    from condyle.solver import solve_batch

    m = load_model(repo_root() / "studies" / "models" / name)
    batch = solve_batch([m], [0.0, 10.0, 20.0, 30.0])
    sub = batch.frames([1, 3])[0].to_dataframe()
    whole = batch[0].to_dataframe().iloc[[1, 3]].reset_index(drop=True)
    assert sub.equals(whole)
