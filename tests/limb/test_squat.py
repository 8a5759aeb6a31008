"""Paper 002's squat: pose, inverse dynamics against hand statics, Table 1 arithmetic."""

import math

import numpy as np
import pytest

from condyle.limb.squat import (
    SquatSubject,
    quasi_static,
    squat_inverse_dynamics,
    squat_motion,
    squat_pose,
    table1_comparison,
)
from condyle.limb.starting import LimbStudyError


def test_pose_keeps_the_hip_over_the_ankle_and_derivatives_are_right():
    l1, l2 = 0.43, 0.43 * 0.9
    a = np.linspace(0.01, 2.3, 50)
    th1, d1, d2 = squat_pose(a, l1, l2)
    hip_x = l1 * np.cos(th1) + l2 * np.cos(th1 + a)
    np.testing.assert_allclose(hip_x, 0.0, atol=1e-12)
    assert squat_pose(0.0, l1, l2)[0] == pytest.approx(math.pi / 2)
    h = 1e-5
    fd1 = (squat_pose(a + h, l1, l2)[0] - squat_pose(a - h, l1, l2)[0]) / (2 * h)
    fd2 = (squat_pose(a + h, l1, l2)[1] - squat_pose(a - h, l1, l2)[1]) / (2 * h)
    np.testing.assert_allclose(d1, fd1, atol=1e-8)
    np.testing.assert_allclose(d2, fd2, atol=1e-7)


def test_quasi_static_knee_moment_equals_hand_statics():
    s = SquatSubject()
    limb = s.limb()
    qs = quasi_static(s, [0.0, 30.0, 60.0, 90.0])
    for _, r in qs.iterrows():
        a = math.radians(r["squat_angle_deg"])
        th1 = squat_pose(a, limb.l1_m, limb.l2_m)[0]
        knee_x = limb.l1_m * math.cos(th1)
        # thigh (+ half the upper body at the hip, x = 0) about the knee
        m_t, m_hat = 0.100 * s.body_mass_kg, 0.5 * 0.678 * s.body_mass_kg
        lc_t = 0.567 * limb.l2_m
        com_t_x = knee_x + lc_t * math.cos(th1 + a)
        moment = s.g_m_s2 * (m_t * (com_t_x - knee_x) + m_hat * (0.0 - knee_x))
        assert r["knee_torque_nm"] == pytest.approx(moment, abs=1e-9)
        # the axial force is the weight above the knee projected on the tibia
        axial = s.g_m_s2 * (m_t + m_hat) * math.sin(th1)
        assert r["tibiofemoral_force_n"] == pytest.approx(
            axial + r["patellar_tendon_force_n"], rel=1e-12
        )
    # standing: no knee moment, the knee carries half the upper body and a thigh
    assert qs["knee_extensor_moment_nm"].iloc[0] == pytest.approx(0.0, abs=1e-9)
    assert qs["tibiofemoral_force_n"].iloc[0] == pytest.approx(
        9.81 * 75 * (0.339 + 0.100), rel=1e-12
    )
    # deeper squat, more force
    assert np.all(np.diff(qs["tibiofemoral_force_n"]) > 0)


def test_dynamic_squat_differs_from_quasi_static_by_the_inertia_only():
    s = SquatSubject()
    t, a, ad, add = squat_motion(90.0, 4.0, 401, "cycle")
    dyn = squat_inverse_dynamics(s, t, a, ad, add)
    slow = squat_inverse_dynamics(s, t * 100, a, ad / 100, add / 1e4)
    qs = quasi_static(s, np.degrees(a))
    np.testing.assert_allclose(slow["knee_torque_nm"], qs["knee_torque_nm"], atol=2e-3)
    assert np.max(np.abs(dyn["knee_torque_nm"] - qs["knee_torque_nm"])) > 0.05
    # spline derivatives give the same answer as the analytic ones
    spl = squat_inverse_dynamics(s, t, a)
    np.testing.assert_allclose(
        spl["knee_torque_nm"][5:-5], dyn["knee_torque_nm"][5:-5], atol=0.02
    )


def test_table1_rows_consistent_where_the_arithmetic_holds():
    c = table1_comparison()
    assert c["arithmetic_consistent"].tolist() == [True, True, False, False]
    np.testing.assert_allclose(c["force_over_area_mpa"], [23.56, 35.97, 40.975, 48.625])
    np.testing.assert_allclose(c["force_implied_by_stress_n"][2:], [2741.6, 3807.6])
    np.testing.assert_allclose(
        c["area_implied_by_stress_mm2"][2:], [23.913, 20.433], atol=1e-3
    )
    assert c["model_force_n"].iloc[0] == pytest.approx(9.81 * 75 * 0.439)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"height_m": 175.0}, "not in metres"),
        ({"body_mass_kg": -3}, "positive"),
        ({"patellar_moment_arm_m": 45.0}, "not in metres"),
    ],
)
def test_bad_subject(kw, match):
    with pytest.raises(ValueError, match=match):
        SquatSubject(**kw)


def test_bad_motion():
    with pytest.raises(ValueError, match="max_angle_deg"):
        squat_motion(200.0)
    with pytest.raises(ValueError, match=r"within 0\.\.150 deg"):
        squat_inverse_dynamics(SquatSubject(), [0, 1], [0, 90.0])  # degrees given


def test_load_squat_errors(tmp_path):
    from condyle.limb.squat import load_squat

    with pytest.raises(LimbStudyError, match="not found"):
        load_squat(tmp_path / "x.toml")
    p = tmp_path / "s.toml"
    p.write_text("[motion]\nprofile = 'jump'\n")
    with pytest.raises(LimbStudyError, match="profile"):
        load_squat(p)


def test_subject_segments_follow_the_anthropometric_table():
    """Shank 0.246 H and thigh 0.245 H long, 4.65% and 10.0% of body mass (Winter,
    Biomechanics and Motor Control of Human Movement, table 4.1)."""
    s = SquatSubject(body_mass_kg=80.0, height_m=1.8)
    limb = s.limb()
    assert limb.l1_m == pytest.approx(0.246 * 1.8)
    assert limb.l2_m == pytest.approx(0.245 * 1.8)
    assert limb.m1_kg == pytest.approx(0.0465 * 80.0)


def test_table1_comparison_rows_are_the_paper_angles_and_ratios_to_standing():
    c = table1_comparison()
    assert c["squat_angle_deg"].tolist() == [0.0, 30.0, 60.0, 90.0]
    qs = quasi_static(SquatSubject(), [0.0, 30.0, 60.0, 90.0])
    np.testing.assert_allclose(c["model_force_n"], qs["tibiofemoral_force_n"], rtol=1e-12)
    np.testing.assert_allclose(
        c["paper_force_over_standing"], np.array([942.4, 1438.8, 1639.0, 1945.0]) / 942.4
    )
    np.testing.assert_allclose(
        c["model_force_over_standing"],
        qs["tibiofemoral_force_n"] / qs["tibiofemoral_force_n"].iloc[0],
        rtol=1e-12,
    )


def test_frame_count_limit():
    assert len(squat_motion(frames=1_000_000)[0]) == 1_000_000
    with pytest.raises(ValueError, match="frames"):
        squat_motion(frames=1_000_001)
