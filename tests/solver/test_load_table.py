"""Per-frame loads through the solvers: known answers (condyle.model.loads with
condyle.solver.solve, both contact modes)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from condyle.examples import resolve
from condyle.model import JointLoad, load_model
from condyle.model.loads import LoadTable, LoadTableError
from condyle.solver import laxity_envelope, solve, solve_batch
from condyle.solver.outputs import STATUS


@pytest.fixture(scope="module")
def paper():
    return load_model(resolve("knee_a", "model"))


@pytest.fixture(scope="module")
def lenhart():
    return load_model(resolve("lenhart2015", "model"))


def _same(a, b):
    for name in ("internal_rotation_deg", "adduction_deg", "translation_mm"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_array_equal(a.status, b.status)


@pytest.mark.parametrize("which", ["paper", "lenhart"])
def test_a_constant_table_is_the_constant_load_solve(which, request):
    m = request.getfixturevalue(which)
    flex = np.arange(0.0, 91.0, 10.0)
    a = solve(m, flex)
    b = solve(m, flex, loads=LoadTable.constant(m.load, len(flex)))
    _same(a, b)  # bit for bit: an unchanged load adds no load step
    assert a.converged.all()


@pytest.mark.parametrize(("which", "tol_deg"), [("paper", 1e-8), ("lenhart", 1e-5)])
def test_load_path_reaches_each_frames_own_equilibrium(which, tol_deg, request):
    """Loads that change at one flexion, then with the flexion: each frame equals the
    constant-load solve under that frame's load (a unique equilibrium branch)."""
    m = request.getfixturevalue(which)
    base = m.load.force_n[1]
    loads = [
        JointLoad(
            force_n=(10.0 * i, base + 150.0 * i, 0.0),
            adduction_moment_nmm=-400.0 * i,
            internal_rotation_moment_nmm=600.0 * i,
        )
        for i in range(5)
    ]
    flex = np.array([30.0, 30.0, 30.0, 40.0, 45.0])
    kin = solve(m, flex, loads=loads)
    assert kin.converged.all(), kin.messages
    for i in range(5):
        one = solve(m.replace(load=loads[i]), [flex[i]])
        assert abs(one.internal_rotation_deg[0] - kin.internal_rotation_deg[i]) < tol_deg
        assert abs(one.adduction_deg[0] - kin.adduction_deg[i]) < tol_deg
        assert np.abs(one.translation_mm[0] - kin.translation_mm[i]).max() < 10 * tol_deg
    # the loads travel with the table of results, in N and N m
    df = kin.to_dataframe()
    np.testing.assert_allclose(df["load_force_y_n"], [base + 150.0 * i for i in range(5)])
    np.testing.assert_allclose(
        df["load_internal_rotation_moment_nm"], [0.6 * i for i in range(5)]
    )


def test_a_pure_moment_gives_the_laxity_envelopes_rotation(lenhart):
    """3 N m of internal-rotation moment added at 30 deg by the table gives the
    envelope's internal rotation there (the envelope holds it from 0 deg: the same
    equilibrium)."""
    env = laxity_envelope(lenhart, [30.0])
    plus = replace(
        lenhart.load,
        internal_rotation_moment_nmm=lenhart.load.internal_rotation_moment_nmm + 3000.0,
    )
    kin = solve(lenhart, [30.0, 30.0], loads=[lenhart.load, plus])
    assert kin.converged.all()
    assert abs(kin.internal_rotation_deg[0] - env["ir_neutral_deg"][0]) < 1e-9
    assert abs(kin.internal_rotation_deg[1] - env["ir_internal_deg"][0]) < 1e-5
    assert env["ir_internal_deg"][0] - env["ir_neutral_deg"][0] > 1.0  # it did turn


def test_left_knee_mirrors_the_table(paper):
    """The mirror image of the right knee under the mirror image of its table (z
    negated: every table is in its knee's own frame, z to the right) gives the right
    knee's angles, and its translations mirrored."""
    from condyle.testing import mirrored_paper_model

    left = mirrored_paper_model(paper)
    flex = np.array([10.0, 20.0, 20.0])
    loads = [
        JointLoad(force_n=(0, 700, 0)),
        JointLoad(force_n=(0, 900, 30.0), point_mm=(0, 0, 5.0)),
        JointLoad(force_n=(0, 900, 30.0), adduction_moment_nmm=2000.0),
    ]
    mirrored = [
        replace(
            ld,
            force_n=(ld.force_n[0], ld.force_n[1], -ld.force_n[2]),
            point_mm=(ld.point_mm[0], ld.point_mm[1], -ld.point_mm[2]),
        )
        for ld in loads
    ]
    r = solve(paper, flex, loads=loads)
    lk = solve(left, flex, loads=mirrored)
    assert r.converged.all() and lk.converged.all()
    assert lk.internal_rotation_deg == pytest.approx(r.internal_rotation_deg, abs=1e-9)
    assert lk.adduction_deg == pytest.approx(r.adduction_deg, abs=1e-9)
    assert lk.translation_mm[:, 2] == pytest.approx(-r.translation_mm[:, 2], abs=1e-9)
    # the z force turns the knee: the test is not blind to z
    assert abs(r.translation_mm[1, 2] - r.translation_mm[0, 2]) > 1e-3


def test_a_frame_without_equilibrium_is_recorded_and_keeps_the_earlier(paper):
    """A distraction load that lifts the femur off: the frame fails with its status,
    the frames before it keep their answers, the rest are marked not reached."""
    flex = np.array([10.0, 20.0, 20.0, 30.0])
    loads = [
        JointLoad(force_n=(0, 700, 0)),
        JointLoad(force_n=(0, 700, 0)),
        JointLoad(force_n=(0, -700, 0)),  # pulls the tibia away: no contact holds it
        JointLoad(force_n=(0, 700, 0)),
    ]
    kin = solve(paper, flex, loads=loads)
    ref = solve(paper, flex[:2])
    np.testing.assert_array_equal(
        kin.internal_rotation_deg[:2], ref.internal_rotation_deg
    )
    assert kin.converged[:2].all() and not kin.converged[2:].any()
    assert STATUS[int(kin.status[3])][0] == "not_reached"
    assert STATUS[int(kin.status[2])][0] in ("fold", "lost_contact", "no_convergence")


def test_table_length_must_match_the_path(paper):
    with pytest.raises(LoadTableError, match="2 frames but the flexion path has 3"):
        solve(paper, [0.0, 10.0, 20.0], loads=[paper.load, paper.load])


def test_batch_solves_every_model_under_the_table(paper):
    flex = np.array([0.0, 15.0, 15.0, 30.0])
    loads = [JointLoad.compressive(700.0 + 200.0 * i) for i in range(4)]
    other = paper.replace(lateral=replace(paper.lateral, a_mm=paper.lateral.a_mm + 2.0))
    batch = solve_batch([paper, other], flex, loads=loads)
    for i, m in enumerate((paper, other)):
        _same(batch[i], solve(m, flex, loads=loads))
    assert not np.array_equal(
        batch[0].internal_rotation_deg, batch[1].internal_rotation_deg
    )


def test_batch_with_one_table_per_model(paper, lenhart):
    flex = np.array([0.0, 15.0, 30.0])
    t1 = LoadTable.from_loads(
        [JointLoad.compressive(700.0 + 100.0 * i) for i in range(3)]
    )
    t2 = LoadTable.from_loads(
        [
            JointLoad(force_n=(0, 700, 0), internal_rotation_moment_nmm=500.0 * i)
            for i in range(3)
        ]
    )
    for m in (paper, lenhart):
        batch = solve_batch([m, m], flex, loads=[t1, t2])
        _same(batch[0], solve(m, flex, loads=t1))
        _same(batch[1], solve(m, flex, loads=t2))
        assert batch[1].loads is t2
    with pytest.raises(ValueError, match="2 load tables for 3 models"):
        solve_batch([paper] * 3, flex, loads=[t1, t2])


@pytest.mark.parametrize(
    ("column", "change", "substeps"),
    [
        (0, 120.0, 3),  # force: 50 N per substep
        (2, -50.0, 1),
        (3, 5.0, 3),  # the load's point: 2 mm per substep
        (5, -4.0, 2),
        (6, 2500.0, 3),  # moments: 1000 N mm per substep
        (7, 900.0, 1),
    ],
)
def test_load_substeps_bound_each_change(column, change, substeps):
    """Each packed load value's change is cut into substeps of at most 50 N, 2 mm or
    1000 N mm (``_solver_loads``); equal rows need none; the largest change rules."""
    from condyle.solver import _solver_loads as SL

    rows = np.zeros((3, 8))
    rows[1, column] = change
    assert SL.load_substeps(rows, 0, 1) == substeps
    assert SL.load_substeps(rows, 0, 2) == 0
    rows[1, 1] = 1.0  # a 1 N change alongside: still the larger one's count
    assert SL.load_substeps(rows, 0, 1) == substeps
    params = np.full(12, -1.0)
    SL.set_frame_load(params, 2, rows, 0, 1, 0.25)
    np.testing.assert_array_equal(params[2:10], 0.25 * rows[1])
    assert params[0] == params[1] == params[10] == -1.0
