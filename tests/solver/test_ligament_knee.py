"""The ligament knee (contact = "ligament"): known answers, invariants, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from condyle._paths import repo_root
from condyle.model import JointLoad, KneeModel, load_model, save_model
from condyle.model.model import (
    Cartilage,
    Ligament,
    Plateau,
)
from condyle.solver import _sliding as S
from condyle.solver import solve, solve_batch
from condyle.solver._pack_contact import contact_stiffness
from condyle.solver.sliding import pack_sliding
from condyle.testing import (
    ligament_potential_differences,
    mirrored_ligament_model,
    sphere_ligament_knee,
)

LENHART = repo_root() / "studies" / "models" / "lenhart2015.toml"


@pytest.fixture(scope="module")
def lenhart() -> KneeModel:
    return load_model(LENHART)


def _sphere_knee(load_n=700.0, k_men=50.0, side="right") -> KneeModel:
    return sphere_ligament_knee(load_n, k_men, side)


# ---------------------------------------------------------------- known answers
def test_sphere_on_flat_plateau_depth_is_the_elastic_foundation_answer():
    m = _sphere_knee(700.0)
    kc = contact_stiffness(m)
    k_found = Cartilage().foundation_modulus_n_per_mm3
    # sphere on a plane: R1 = R2 = R, Kc = pi K R
    assert kc["medial"] == pytest.approx(math.pi * k_found * 25.0, rel=1e-12)
    kin = solve(m, [0.0, 30.0, 60.0, 90.0])
    assert kin.converged.all() and kin.stable.all()
    depth = math.sqrt(350.0 / kc["medial"])
    np.testing.assert_allclose(kin.contact_forces_n, 350.0, rtol=1e-8)
    np.testing.assert_allclose(kin.contact_depth_mm, depth, rtol=1e-8)
    # the tibia rises by the depth; nothing rotates, nothing slides
    np.testing.assert_allclose(kin.compression_mm, depth, atol=1e-8)
    np.testing.assert_allclose(kin.internal_rotation_deg, 0.0, atol=1e-8)
    np.testing.assert_allclose(kin.adduction_deg, 0.0, atol=1e-8)
    np.testing.assert_allclose(kin.contact_points_mm[:, :, 0], 0.0, atol=1e-7)


def test_cartilage_foundation_modulus_formula():
    c = Cartilage(modulus_mpa=5.0, poisson=0.45, thickness_mm=3.0)
    assert c.foundation_modulus_n_per_mm3 == pytest.approx(
        0.55 * 5.0 / (1.45 * 0.1 * 3.0), rel=1e-12
    )


def test_blankevoort_law_energy_derivative_is_the_force_and_continuous():
    k, et = 800.0, 0.06
    for eps in (0.01, 0.05, 0.0599, 0.0601, 0.1):
        f, df, _ = S._blankevoort(eps, k, et)
        h = 1e-7
        ep = S._blankevoort(eps + h, k, et)[2]
        em = S._blankevoort(eps - h, k, et)[2]
        assert (ep - em) / (2 * h) == pytest.approx(f, rel=1e-6)
        fp, fm = S._blankevoort(eps + h, k, et)[0], S._blankevoort(eps - h, k, et)[0]
        assert (fp - fm) / (2 * h) == pytest.approx(df, rel=1e-5)
    assert S._blankevoort(-0.01, k, et) == (0.0, 0.0, 0.0)
    # the Lenhart form: k eps^2 / (2 eps_t) in the toe, k (eps - eps_t / 2) above
    assert S._blankevoort(0.03, k, et)[0] == pytest.approx(k * 0.03**2 / 0.12)
    assert S._blankevoort(0.1, k, et)[0] == pytest.approx(k * (0.1 - 0.03))
    # the energy is the integral of the force from zero strain (k = 800, et = 0.06):
    # here 0.0006 k to the transition and 0.002 k on the linear part up to 0.1
    assert S._blankevoort(0.1, k, et)[2] == pytest.approx(0.0026 * k, rel=1e-12)
    assert S._blankevoort(et, k, et)[2] == pytest.approx(0.0006 * k, rel=1e-12)


def _ws(n_lig):
    return S.make_ws(n_lig)


@pytest.mark.parametrize("flex_deg", [0.0, 45.0, 100.0])
def test_gradient_and_hessian_match_differences_of_the_potential(lenhart, flex_deg):
    """The analytic gradient against central differences of V, and the Hessian
    against differences of the gradient, at a pose off equilibrium with both contacts
    loaded and ligaments taut."""
    m = lenhart.replace(load=JointLoad.compressive(700.0))
    p = pack_sliding(m)
    nl = len(m.ligaments)
    a = math.radians(flex_deg)
    q = np.array([0.02, 0.05, 0.5, 0.8, -0.3])
    uw = np.zeros((S.UW_ROWS, 2))
    g = np.zeros(5)
    h = np.zeros((5, 5))
    S.evaluate(p, a, q, uw, g, h, 2, _ws(nl))
    assert np.isfinite(g).all()
    gf, hf = ligament_potential_differences(p, a, q, nl, uw)
    np.testing.assert_allclose(g, gf, rtol=1e-5, atol=1e-3 * np.abs(g).max())
    np.testing.assert_allclose(
        0.5 * (hf + hf.T), h, rtol=1e-4, atol=1e-4 * np.abs(h).max()
    )


# ---------------------------------------------------------------- the Lenhart knee
def test_lenhart_passive_sweep_every_frame_converges_stable(lenhart):
    kin = solve(lenhart, np.arange(0.0, 121.0, 1.0))
    assert kin.converged.all() and kin.stable.all()
    assert np.all(kin.stiffness_min_n_per_mm > 0)
    # equilibrium, checked independently of the analytic gradient: differences of V
    p = pack_sliding(lenhart)
    nl = len(lenhart.ligaments)
    for i in (0, 40, 90, 120):
        q = kin._raw["q"][i]
        a = math.radians(kin.flexion_deg[i])
        uw = np.zeros((S.UW_ROWS, 2))
        for j in range(5):
            hstep = 1e-6 if j < 2 else 1e-5
            qp, qm = q.copy(), q.copy()
            qp[j] += hstep
            qm[j] -= hstep
            ep = S.evaluate(
                p, a, qp, uw.copy(), np.zeros(5), np.zeros((5, 5)), 0, _ws(nl)
            )
            em = S.evaluate(
                p, a, qm, uw.copy(), np.zeros(5), np.zeros((5, 5)), 0, _ws(nl)
            )
            scale = S.L_SCALE if j < 2 else 1.0
            assert abs((ep - em) / (2 * hstep)) / scale < 1e-3  # N


def test_lenhart_loaded_no_fold(lenhart):
    for f in (700.0, 1400.0, 2100.0):
        kin = solve(
            lenhart.replace(load=JointLoad.compressive(f)), np.arange(0, 121, 2.0)
        )
        assert kin.converged.all(), f
        # the two contacts carry the load (ligaments add to it)
        assert np.all(kin.contact_forces_n.sum(axis=1) > 0.9 * f)


def test_left_mirror_gives_the_same_angles_and_mirrored_translations(lenhart):
    left = mirrored_ligament_model(lenhart)
    flex = np.arange(0, 121, 10.0)
    kr, kl = solve(lenhart, flex), solve(left, flex)
    np.testing.assert_allclose(
        kl.internal_rotation_deg, kr.internal_rotation_deg, atol=1e-9
    )
    np.testing.assert_allclose(kl.adduction_deg, kr.adduction_deg, atol=1e-9)
    np.testing.assert_allclose(
        kl.translation_mm, kr.translation_mm * [1, 1, -1], atol=1e-9
    )


def test_batch_equals_single_and_modes_do_not_mix(lenhart):
    flex = np.arange(0, 61, 5.0)
    m2 = lenhart.with_params(**{"ligament_groups.ACLam.slack_scale": 0.97})
    b = solve_batch([lenhart, m2], flex)
    np.testing.assert_array_equal(
        b[1].internal_rotation_deg, solve(m2, flex).internal_rotation_deg
    )
    paper = load_model(repo_root() / "studies" / "models" / "knee_a.toml")
    with pytest.raises(ValueError, match="mix contact modes"):
        solve_batch([lenhart, paper], flex)


def test_lenhart_toml_is_the_build(lenhart, tmp_path):
    from condyle.anatomy.lenhart_model import build_lenhart_model

    built = build_lenhart_model()
    a, b = built.to_flat_dict(), lenhart.to_flat_dict()
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], float):
            assert a[k] == pytest.approx(b[k], rel=1e-12, abs=1e-12), k
        else:
            assert a[k] == b[k], k
    save_model(lenhart, tmp_path / "m.toml")
    assert load_model(tmp_path / "m.toml").to_flat_dict() == b


def test_dotted_ligament_parameters_change_the_model(lenhart):
    m = lenhart.with_params(
        **{
            "ligaments.ACLam1.slack_length_mm": 30.0,
            "ligaments.ACLam1.stiffness_n": 900.0,
        }
    )
    lg = next(x for x in m.ligaments if x.name == "ACLam1")
    assert (lg.slack_length_mm, lg.stiffness_n) == (30.0, 900.0)
    with pytest.raises(ValueError, match=r"ligament_groups\.ACLam\.slack_scale"):
        lenhart.with_params(**{"ligament_groups.ACLam.slack_scal": 1.0})


# ---------------------------------------------------------------- bad input
def test_bad_ligament_inputs_name_the_bundle():
    with pytest.raises(ValueError, match=r"ligament X1: .*slack_length_mm must be > 0"):
        Ligament(name="X1", femur_mm=(0, 0, 0), tibia_mm=(0, -30, 0), slack_length_mm=0.0)
    m = _sphere_knee()
    with pytest.raises(
        ValueError, match="ligament X1: the femoral and tibial insertions coincide"
    ):
        m.replace(
            ligaments=(Ligament(name="X1", femur_mm=(1, 2, 3), tibia_mm=(1, 2, 3)),)
        )


def test_mixed_mode_models_are_refused():
    m = _sphere_knee()
    with pytest.raises(ValueError, match=r"\[plateaus\] belongs to contact = 'ligament'"):
        m.replace(contact="paper")
    with pytest.raises(ValueError, match=r"needs \[plateaus\.medial\]"):
        m.replace(plateaus={"medial": m.plateaus["medial"]})
    with pytest.raises(ValueError, match="contact must be one of"):
        m.replace(contact="sliding")
    with pytest.raises(ValueError, match="isometric fibres"):
        m.replace(
            ligaments=(
                Ligament(
                    name="I1", femur_mm=(0, 0, 0), tibia_mm=(0, -30, 0), isometric=True
                ),
            )
        )


def test_independent_newton_euler_reference_agrees(lenhart):
    """Forces and moments on the tibia (scipy, Nelder-Mead contact search, no shared
    code) vanish at the compiled solver's poses, with a drawer force and moments."""
    from condyle.solver.sliding_reference import reference_residual, reference_solve_frame

    m = lenhart.replace(
        load=JointLoad(
            force_n=(50.0, 1400.0, 0.0),
            adduction_moment_nmm=2000.0,
            internal_rotation_moment_nmm=1000.0,
        )
    )
    kin = solve(m, [0.0, 60.0, 120.0])
    for i, f in enumerate(kin.flexion_deg):
        r = reference_residual(m, f, kin._raw["q"][i])
        assert np.abs(r[:3]).max() < 2e-3  # N, of about 1400 N in the contacts
        assert np.abs(r[3:]).max() < 5e-2  # N mm
    q0 = kin._raw["q"][1] + [0.01, 0.02, 0.3, 0.2, 0.1]
    q, _ = reference_solve_frame(m, 60.0, q0)
    np.testing.assert_allclose(q, kin._raw["q"][1], atol=1e-6)


def test_condyle_centres_in_tibia_follow_the_pose(lenhart):
    from condyle.solver.solve import condyle_centres_in_tibia

    kin = solve(lenhart, [0.0])
    c = condyle_centres_in_tibia(lenhart, kin)
    t = kin.translation_mm[0]
    # near zero pose: the tibial frame is the femoral frame shifted by t (tiny angles)
    assert c[0, 0, 0] == pytest.approx(lenhart.medial.xc_mm - t[0], abs=0.5)
    assert c.shape == (1, 2, 3)


@pytest.mark.parametrize("curv", [-0.01, 0.01])
def test_stability_flag_is_the_rolling_stiffness_of_a_sphere(curv):
    """Spheres (R = 25 mm) on plateaus curved in the sagittal plane, no menisci, no
    ligaments: the symmetric pose is an equilibrium; on convex plateaus (radius
    rho = 100 mm) sliding lets the load fall, with stiffness -F / (R + rho) (N/mm) in
    AP translation (and the same, scaled to 20 mm, in rotation about the tibial axis);
    on concave ones it is stable, +F / (rho - R)."""
    m = _sphere_knee(700.0, k_men=0.0)
    m = m.with_params(
        **{f"plateaus.{k}.curvature_sagittal_per_mm": curv for k in ("medial", "lateral")}
    )
    kin = solve(m, [0.0])
    assert kin.converged[0]
    rho = 1.0 / abs(curv)
    if curv < 0:
        assert kin.status[0] == 1 and not kin.stable[0]  # unstable (saddle)
        assert kin.stiffness_min_n_per_mm[0] == pytest.approx(
            -700.0 / (25 + rho), rel=0.05
        )
    else:
        assert kin.status[0] == 0 and kin.stable[0]
        assert kin.stiffness_min_n_per_mm[0] == pytest.approx(
            700.0 / (rho - 25), rel=0.05
        )


def test_depth_is_measured_along_the_normal_of_a_tilted_plateau():
    """A sphere (R = 25 mm) over a plane tilted by 15 deg about the tibial z axis: the
    depth is R minus the centre's distance from the plane, along the plane's normal,
    and the force is Kc d^2 (the vertical overlap would be 1 / cos 15 = 3.5% deeper)."""
    r_s, tilt = 25.0, math.radians(15.0)
    m = _sphere_knee(700.0, k_men=0.0)
    slope = math.tan(tilt)
    plats = {
        k: Plateau(x0_mm=0.0, z0_mm=p.z0_mm, y0_mm=-r_s, slope_sagittal=slope)
        for k, p in m.plateaus.items()
    }
    m = m.replace(plateaus=plats)
    p = pack_sliding(m)
    ws = _ws(0)
    # tibia moved up by 1 mm at zero flexion: the centre (0, 0, z) in tibial frame is
    # at (0, -1, z); the plane y = -25 + slope x passes at distance (25 - 1) cos a
    q = np.array([0.0, 0.0, 0.0, 1.0, 0.0])
    uw = np.zeros((S.UW_ROWS, 2))
    S.evaluate(p, 0.0, q, uw, np.zeros(5), np.zeros((5, 5)), 1, ws)
    depth = r_s - (r_s - 1.0) * math.cos(tilt)
    np.testing.assert_allclose(ws[1], depth, rtol=1e-10)
    kc = contact_stiffness(m)["medial"]
    np.testing.assert_allclose(ws[2], kc * depth**2, rtol=1e-10)
    # the foot point: the centre's projection onto the plane
    foot_x = (r_s - 1.0) * math.cos(tilt) * math.sin(tilt)
    np.testing.assert_allclose(ws[0][:, 0], foot_x, atol=1e-9)
