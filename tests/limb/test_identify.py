"""Identifying paper 000's hinge constants (limb/identify.py): known constants recovered from tables the model wrote, the paper's tables, the tables' own consistency."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from condyle.limb.identify import identify_hinges, table_consistency, table_errors
from condyle.limb.starting import (
    PAPER000_TABLES,
    TABLE_NAMES,
    LimbStudyError,
    simulate,
)
from condyle.limb.starting_file import paper000_setup


@pytest.fixture(scope="module")
def identified():
    return identify_hinges(paper000_setup())


def test_identified_hinges_meet_the_table_targets(identified):
    assert identified.success
    assert identified.rms["hip_angle_rad"] <= 0.02  # Table 5
    assert identified.rms["knee_angle_rad"] <= 0.06  # Table 7
    # the velocity tables are reported (they are not targets)
    assert set(identified.rms) == {
        "hip_angle_rad",
        "hip_velocity_rad_s",
        "knee_angle_rad",
        "knee_velocity_rad_s",
    }
    p = identified.parameters
    assert p["hip_stiffness_nm_per_rad"] > 10  # a real hip spring is needed
    # the simulation with those constants reproduces the reported errors
    df = simulate(identified.setup, times_s=PAPER000_TABLES["time_s"])
    e = df["hip_angle_rad"] - PAPER000_TABLES["hip_angle_rad"]
    assert float(np.sqrt(np.mean(e**2))) == pytest.approx(identified.rms["hip_angle_rad"])


def test_velocity_tables_are_rad_per_s_and_only_roughly_the_derivative():
    c = table_consistency()
    for j in ("hip", "knee"):
        # printed velocities are on the scale of d(angle)/dt in rad/s, not rad/min (1/60)
        assert 0.8 < c[j]["scale_printed_over_derivative"] < 1.3
    # the hip table follows its angle table closely, the knee table less so
    assert c["hip"]["rms_vs_finite_difference_rad_s"] < 0.3
    assert (
        c["knee"]["rms_vs_finite_difference_rad_s"]
        > c["hip"]["rms_vs_finite_difference_rad_s"]
    )
    # central difference at 0.05 s: (0.06 - 0.00) / 0.1 = 0.6 rad/s vs the printed 0.65
    assert c["hip"]["finite_difference_rad_s"][1] == pytest.approx(0.6)


def _tables_of(setup) -> dict:
    t = np.asarray(PAPER000_TABLES["time_s"], dtype=float)
    df = simulate(setup, times_s=t, rtol=1e-10, atol=1e-12)
    return {"time_s": t} | {k: df[k].to_numpy() for k in TABLE_NAMES}


def test_known_constant_recovered_from_tables_the_model_wrote():
    base = paper000_setup()
    true = replace(base, hinges=replace(base.hinges, knee_damping_nms_per_rad=0.8))
    tables = _tables_of(true)
    errs = table_errors(true, tables)
    assert set(errs) == set(TABLE_NAMES)
    assert max(e["max_abs"] for e in errs.values()) < 1e-7  # its own tables
    # from the paper's zero damping, the one constant comes back
    r = identify_hinges(base, ("knee_damping_nms_per_rad",), tables=tables)
    assert r.success
    assert r.parameters["knee_damping_nms_per_rad"] == pytest.approx(0.8, abs=1e-6)
    assert (
        r.setup.hinges.knee_damping_nms_per_rad
        == r.parameters["knee_damping_nms_per_rad"]
    )
    assert max(r.rms.values()) < 1e-6 and r.n_simulations > 1
    assert r.stderr["knee_damping_nms_per_rad"] < 1e-4


def test_consistency_sees_a_unit_slip_in_the_velocity_tables():
    t = np.linspace(0.0, 0.4, 9)
    ang = np.sin(3.0 * t)
    tables = {
        "time_s": t,
        "hip_angle_rad": ang,
        "hip_velocity_rad_s": 3.0 * np.cos(3.0 * t),  # the true derivative
        "knee_angle_rad": ang,
        "knee_velocity_rad_s": 3.0 * np.cos(3.0 * t) / 60.0,  # rad/min printed as rad/s
    }
    c = table_consistency(tables)
    assert c["hip"]["scale_printed_over_derivative"] == pytest.approx(1.0, abs=0.01)
    assert c["knee"]["scale_printed_over_derivative"] == pytest.approx(1 / 60, rel=0.01)
    assert c["hip"]["rms_vs_spline_rad_s"] < c["hip"]["rms_vs_finite_difference_rad_s"]
    assert c["hip"]["finite_difference_rad_s"][1] == pytest.approx(
        (ang[2] - ang[0]) / (t[2] - t[0])
    )


def test_only_hinge_constants_can_be_identified():
    with pytest.raises(LimbStudyError, match=r"\['l1_m'\] not among"):
        identify_hinges(paper000_setup(), ("l1_m",))
