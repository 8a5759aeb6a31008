"""Paper 000's starting motion: the setup, the identified hinges against Tables 5-8, the
tables' own consistency, and bad study files."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from condyle.limb.starting import (
    FORCE_FUNCTIONS,
    Hinges,
    LimbStudyError,
    simulate,
)
from condyle.limb.starting_file import load_starting_motion, paper000_setup

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "studies" / "starting_motion.toml"


def test_shipped_study_file_is_the_paper_setup():
    setup, ident = load_starting_motion(STUDY)
    ref = paper000_setup()
    assert setup.limb == ref.limb
    assert len(setup.muscles) == 5
    for a, b in zip(setup.muscles, ref.muscles, strict=True):
        np.testing.assert_allclose(a.unit_direction, b.unit_direction, atol=1e-15)
        assert (
            a.segment,
            a.point_m,
            a.k,
            a.fmax_n,
            a.f0_n,
            a.force_function,
            a.active_s,
        ) == (b.segment, b.point_m, b.k, b.fmax_n, b.f0_n, b.force_function, b.active_s)
    assert ident["parameters"][:2] == (
        "hip_stiffness_nm_per_rad",
        "hip_damping_nms_per_rad",
    )
    # Table 2 with the centres of mass measured from the distal points (Table 1)
    assert setup.limb.lc1_m == pytest.approx(0.48 - 0.247)
    assert setup.limb.lc2_m == pytest.approx(0.362 - 0.19)


def test_muscle_schedule_and_force_law():
    m = paper000_setup().muscles
    # eq. 16: muscle 1 on throughout, muscle 2 never, 3-5 after 0.2 s
    assert [mu.activation(0.1) for mu in m] == [1, 0, 0, 0, 0]
    assert [mu.activation(0.3) for mu in m] == [1, 0, 1, 1, 1]
    # eq. 15 at theta1 = 0.5, theta2 = 0.6, t = 0.3
    t1, t2 = 0.5, 0.6
    f21 = math.sin(t1) * math.exp(t1 - math.pi / 2)
    assert m[0].force(0.3, t1, t2) == pytest.approx(0.5 * 4680 * f21 + 200)
    e2 = math.exp(t2 - math.pi / 2)
    assert m[3].force(0.3, t1, t2) == pytest.approx(
        0.1 * 1500 * (e2 + math.exp(t1 - math.pi / 2) * e2) + 20
    )
    assert FORCE_FUNCTIONS["f25"](t1, t2) == pytest.approx(
        math.exp(t1 - math.pi / 2) * e2
    )
    # a muscle never pushes: muscle 2's law k Fmax sin(theta1) + F0 < 0 at theta1 = -1
    m2 = dataclasses.replace(m[1], active_s=((0.0, 0.4),))
    assert 0.5 * 1050 * math.sin(-1.0) + 100 < 0
    assert m2.force(0.1, -1.0, 0.0) == 0.0
    assert m2.force(0.1, 1.0, 0.0) == pytest.approx(0.5 * 1050 * math.sin(1.0) + 100)
    # the "unit" vector (sqrt 2, sqrt 2) is normalised
    np.testing.assert_allclose(m[0].unit_direction, [1 / math.sqrt(2)] * 2)


def test_knee_force_at_rest_is_the_hanging_shank():
    df = simulate(paper000_setup(), times_s=[0.0])
    # at t = 0 nothing moves yet; no muscle acts on the shank: the knee holds its weight
    assert df["knee_compression_n"].iloc[0] == pytest.approx(-3.149 * 9.81, rel=1e-9)


def test_hyperextension_stop_holds_the_knee():
    setup = paper000_setup()
    quad = dataclasses.replace(setup.muscles[2], active_s=((0.0, 0.4),))
    setup = dataclasses.replace(setup, muscles=(quad,), initial_angles_rad=(0.0, 0.3))
    free = dataclasses.replace(
        setup, hinges=Hinges(stop_stiffness_nm_per_rad=0.0, stop_damping_nms_per_rad=0.0)
    )
    knee_stop = simulate(setup)["knee_angle_rad"].to_numpy()
    knee_free = simulate(free)["knee_angle_rad"].to_numpy()
    assert knee_free.min() < -0.3  # without the stop the quadriceps hyperextends it
    # the stop catches it (a small overshoot on impact) and holds it near full extension,
    # where its 500 N m/rad balance the ~9 N m of the quadriceps' F3 * 0.081 m
    assert knee_stop.min() > -0.08
    assert -0.03 < knee_stop[-1] < 0.0


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda t: t.replace("l1_m = 0.48", "l1_m = 480"), "not metres"),
        (lambda t: t.replace('force_function = "f21"', 'force_function = "f29"'), "f29"),
        (
            lambda t: t.replace("[simulation]", "[simulation]\nspeed = 1"),
            "unknown key 'speed'",
        ),
        (lambda t: t.replace("m1_kg = 7.727\n", ""), "missing \\['m1_kg'\\]"),
        (lambda t: t.replace('"knee_damping_nms_per_rad"]', '"knee_mass"]'), "knee_mass"),
        (lambda t: t.replace("point_m = [0.0, 0.15]", "point_m = [0.0, 150.0]"), "mm"),
        (lambda t: t.replace("k = 0.5\n", "k = -0.5\n", 1), "k must be finite and >= 0"),
        (lambda t: t.replace("l2_m = 0.362", "l2_m = 0.362 0.1"), "not valid TOML"),
    ],
)
def test_bad_study_files(tmp_path, edit, match):
    p = tmp_path / "s.toml"
    p.write_text(edit(STUDY.read_text()))
    with pytest.raises(LimbStudyError, match=match):
        load_starting_motion(p)


def test_knee_force_with_shank_muscles_is_newton_on_the_shank():
    """The knee force against Newton's law on the shank, its centre of mass
    accelerated as the simulated motion says (finite differences of the output)."""
    setup = paper000_setup()
    limb = setup.limb
    h = 1e-3
    t = np.array([0.3 - h, 0.3, 0.3 + h])
    df = simulate(setup, times_s=t, rtol=1e-12, atol=1e-14)
    q = df[["hip_angle_rad", "knee_angle_rad"]].to_numpy()
    com = np.array([limb.point(qi, 2, (0.0, 0.0)) for qi in q])
    a2 = (com[2] - 2 * com[1] + com[0]) / h**2
    qm = q[1]
    xb, yb = limb.body_axes(qm, 2)
    muscles = 0.0
    for m in setup.muscles:
        if m.segment == "shank":
            f = m.force(0.3, qm[0], qm[1])
            assert f > 0.0  # all three shank muscles act at 0.3 s
            muscles = muscles + f * (m.unit_direction[0] * xb + m.unit_direction[1] * yb)
    weight = np.array([0.0, -limb.m2_kg * limb.g_m_s2])
    knee = limb.m2_kg * a2 - muscles - weight
    got = df[["knee_force_x_n", "knee_force_y_n"]].to_numpy()[1]
    np.testing.assert_allclose(got, knee, atol=0.05, rtol=1e-4)
    assert np.abs(muscles).max() > 100.0  # the muscles matter in this balance


def test_knee_force_at_rest_is_vertical():
    df = simulate(paper000_setup(), times_s=[0.0])
    assert df["knee_force_x_n"].iloc[0] == pytest.approx(0.0, abs=1e-9)
    assert df["knee_force_y_n"].iloc[0] == pytest.approx(3.149 * 9.81, rel=1e-9)


def test_hinge_torques_and_the_default_hyperextension_stop():
    """The stop (500 N m/rad, 5 N m s/rad by default) acts in hyperextension only and
    damps only the motion into it."""
    hinges = Hinges(
        hip_stiffness_nm_per_rad=10.0,
        hip_damping_nms_per_rad=1.0,
        knee_stiffness_nm_per_rad=4.0,
        knee_damping_nms_per_rad=0.5,
        hip_neutral_rad=0.1,
        knee_neutral_rad=0.2,
    )
    m0, m1, mp = hinges.torques((0.3, -0.1), (0.5, -0.4))
    assert m0 == pytest.approx(10.0 * 0.2 + 0.5)
    assert m1 == pytest.approx(4.0 * -0.3 + 0.5 * -0.4)
    assert mp == pytest.approx(500.0 * -0.1 + 5.0 * -0.4)
    assert hinges.torques((0.3, -0.1), (0.5, 0.4))[2] == pytest.approx(-50.0)
    assert hinges.torques((0.3, 0.1), (0.5, -0.4))[2] == 0.0
    assert FORCE_FUNCTIONS["one"](0.3, 1.2) == 1.0


@pytest.mark.parametrize("name", ["hip_damping_nms_per_rad", "stop_stiffness_nm_per_rad"])
def test_negative_or_infinite_hinge_constants_are_refused(name):
    for bad in (-1.0, math.inf):
        with pytest.raises(LimbStudyError, match=f"{name} must be finite and >= 0"):
            Hinges(**{name: bad})


def test_starting_file_defaults(tmp_path):
    """What a study file may leave out: the simulation starts at rest in the zero pose,
    and the identification weights velocities by 0.05 s."""
    text = STUDY.read_text()
    start = text.index("[simulation]")
    end = text.index("\n[", start + 1)
    lines = [
        ln
        for ln in text[start:end].splitlines()
        if not ln.startswith(("initial_angles_rad", "initial_velocities_rad_s"))
    ]
    text = text[:start] + "\n".join(lines) + text[end:]
    text = "\n".join(
        ln for ln in text.splitlines() if not ln.startswith("velocity_weight_s")
    )
    p = tmp_path / "s.toml"
    p.write_text(text)
    setup, ident = load_starting_motion(p)
    assert setup.initial_angles_rad == (0.0, 0.0)
    assert setup.initial_velocities_rad_s == (0.0, 0.0)
    assert ident["velocity_weight_s"] == 0.05
