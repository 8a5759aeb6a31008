"""Flexion-facet centres in the outputs and laxity envelopes: known answers on a
knee of two spheres held by meniscus springs, and invariants on the Lenhart knee."""

from __future__ import annotations

import math

import numpy as np
import pytest

from condyle._paths import repo_root
from condyle.cli import main
from condyle.model import (
    Condyle,
    JointLoad,
    KneeModel,
    Meniscus,
    Plateau,
    load_model,
)
from condyle.solver import laxity_envelope, solve

K_MEN = 50.0  # N/mm per meniscus
HALF_WIDTH = 20.0  # mm: each sphere's distance from the knee's midline


def _spheres(load_n=700.0) -> KneeModel:
    r = 25.0
    z = {"medial": -HALF_WIDTH, "lateral": HALF_WIDTH}
    return KneeModel(
        side="right",
        contact="ligament",
        medial=Condyle(a_mm=r, b_mm=r, xc_mm=0, yc_mm=0, theta_deg=0, z_mm=z["medial"]),
        lateral=Condyle(a_mm=r, b_mm=r, xc_mm=0, yc_mm=0, theta_deg=0, z_mm=z["lateral"]),
        plateaus={k: Plateau(x0_mm=0.0, z0_mm=v, y0_mm=-r) for k, v in z.items()},
        menisci={
            k: Meniscus(x_mm=0.0, z_mm=v, stiffness_n_per_mm=K_MEN) for k, v in z.items()
        },
        load=JointLoad.compressive(load_n),
    )


def test_flexion_facet_centre_of_a_circle_is_its_centre_and_of_an_ellipse_fits_its_arc():
    c = Condyle(a_mm=22.0, b_mm=22.0, xc_mm=3.0, yc_mm=-1.0, theta_deg=10.0, z_mm=5.0)
    assert c.flexion_facet_centre_mm() == pytest.approx((3.0, -1.0, 5.0), abs=1e-9)
    e = Condyle(a_mm=30.0, b_mm=22.0, xc_mm=6.0, yc_mm=1.0, theta_deg=5.0, z_mm=5.0)
    fx, fy, _ = e.flexion_facet_centre_mm()
    # the arc facing the tibia from 10 to 120 deg, sampled independently by angle
    th = math.radians(e.theta_deg)
    s = np.linspace(0, 2 * np.pi, 20001)
    x = e.xc_mm + e.a_mm * np.cos(s) * math.cos(th) - e.b_mm * np.sin(s) * math.sin(th)
    y = e.yc_mm + e.a_mm * np.cos(s) * math.sin(th) + e.b_mm * np.sin(s) * math.cos(th)
    nx, ny = np.gradient(y), -np.gradient(x)  # outward for a counter-clockwise curve
    phi = np.degrees(np.arctan2(-nx, -ny))
    arc = (phi >= 10) & (phi <= 120)
    spread_ffc = np.std(np.hypot(x[arc] - fx, y[arc] - fy))
    spread_centre = np.std(np.hypot(x[arc] - e.xc_mm, y[arc] - e.yc_mm))
    assert spread_ffc < 0.25 * spread_centre
    assert fx < e.xc_mm  # posterior of the centre: the posterior arc is the tighter one


def test_ffc_columns_follow_the_tibia():
    m = _spheres()
    df = solve(m, [0.0, 45.0, 90.0]).to_dataframe()
    # the spheres' centres sit over the meniscus anchors: FFC AP 0, ML at +-20
    np.testing.assert_allclose(df["ffc_medial_x_mm"], 0.0, atol=1e-8)
    np.testing.assert_allclose(df["ffc_medial_z_mm"], -HALF_WIDTH, atol=1e-8)
    np.testing.assert_allclose(df["ffc_lateral_z_mm"], HALF_WIDTH, atol=1e-8)
    # a drawer force moves the tibia under the femur: the FFC goes back by F / (2 k)
    pushed = m.replace(load=JointLoad(force_n=(60.0, 700.0, 0.0)))
    d2 = solve(pushed, [0.0, 45.0, 90.0]).to_dataframe()
    np.testing.assert_allclose(d2["ffc_medial_x_mm"], -60.0 / (2 * K_MEN), atol=1e-7)


def test_envelope_known_answers_on_the_sphere_knee():
    env = laxity_envelope(_spheres(), [0.0, 30.0, 60.0, 90.0])
    assert env["converged"].all()
    # drawer: only the two meniscus springs resist, F = 2 k x
    np.testing.assert_allclose(env["drawer_anterior_mm"], 100.0 / (2 * K_MEN), atol=1e-7)
    np.testing.assert_allclose(env["drawer_range_mm"], 200.0 / (2 * K_MEN), atol=1e-7)
    # rotation: the springs at +-20 mm from the axis, M = 2 k w^2 sin(gamma)
    gamma = math.degrees(math.asin(3000.0 / (2 * K_MEN * HALF_WIDTH**2)))
    np.testing.assert_allclose(env["ir_internal_deg"], gamma, atol=1e-6)
    np.testing.assert_allclose(env["ir_external_deg"], -gamma, atol=1e-6)
    # varus: symmetric, and the neutral path does not move
    np.testing.assert_allclose(
        env["adduction_varus_deg"], -env["adduction_valgus_deg"], atol=1e-8
    )
    assert (env["adduction_varus_deg"] > 0).all()
    np.testing.assert_allclose(env["ir_neutral_deg"], 0.0, atol=1e-9)


def test_envelope_is_the_loaded_solves():
    m = load_model(repo_root() / "studies" / "models" / "lenhart2015.toml")
    flex = [0.0, 30.0, 60.0, 90.0]
    env = laxity_envelope(m, flex)
    assert env["converged"].all()
    ld = m.load
    plus = m.replace(
        load=JointLoad(force_n=ld.force_n, internal_rotation_moment_nmm=3000.0)
    )
    np.testing.assert_array_equal(
        env["ir_internal_deg"], solve(plus, flex).internal_rotation_deg
    )
    np.testing.assert_array_equal(
        env["ir_neutral_deg"], solve(m, flex).internal_rotation_deg
    )
    for stem, unit in (("ir", "deg"), ("adduction", "deg"), ("drawer", "mm")):
        assert (env[f"{stem}_range_{unit}"] > 0).all()


def test_envelope_refuses_bad_loads():
    with pytest.raises(ValueError, match="ie_moment_nm must be a positive number"):
        laxity_envelope(_spheres(), [0.0], ie_moment_nm=-3.0)
    with pytest.raises(ValueError, match="ap_force_n"):
        laxity_envelope(_spheres(), [0.0], ap_force_n=float("nan"))


def test_contact_outside_the_fitted_plateau_is_flagged(tmp_path, capsys):
    m = _spheres()
    df = solve(m, [0.0, 30.0]).to_dataframe()
    assert df["contact_medial_on_fit"].all() and df["contact_lateral_on_fit"].all()
    # a drawer of 60 N pulls the tibia forward, so the contacts sit 0.6 mm back on it:
    # outside a fitted region 0.5 mm long, inside one 1 mm long
    pushed = m.replace(load=JointLoad(force_n=(60.0, 700.0, 0.0)))
    for half, inside in ((0.5, False), (1.0, True)):
        plats = {
            k: Plateau(x0_mm=p.x0_mm, z0_mm=p.z0_mm, y0_mm=p.y0_mm, half_length_mm=half)
            for k, p in m.plateaus.items()
        }
        d2 = solve(pushed.replace(plateaus=plats), [0.0, 30.0]).to_dataframe()
        assert (d2["contact_medial_on_fit"] == inside).all()
        assert d2["contact_medial_x_mm"].to_numpy() == pytest.approx(-60.0 / 100.0)
    from condyle.model import save_model

    f = save_model(
        pushed.replace(
            plateaus=plats
            | {
                "medial": Plateau(
                    x0_mm=0.0, z0_mm=-HALF_WIDTH, y0_mm=-25.0, half_length_mm=0.5
                )
            }
        ),
        tmp_path / "m.toml",
    )
    assert (
        main(["solve", str(f), "--flexion", "0,30", "--out", str(tmp_path / "k.csv")])
        == 0
    )
    out = capsys.readouterr().out
    assert "the medial contact leaves the region its plateau was fitted on at 2" in out
    assert "lateral contact leaves" not in out
