"""The patella (:mod:`condyle.solver._patella`): a known answer on a cylindrical
trochlea, gradients and Hessians against finite differences, the condensed solve
against a joint minimisation of all eleven coordinates, and the model's file, mirror
and error handling."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import minimize

from condyle._numba import kernels
from condyle._paths import repo_root
from condyle.model import JointLoad, load_model, save_model
from condyle.model.patella import Patella, PatellarBundle, QuadricepsLine
from condyle.solver import _patella as P
from condyle.solver import _sliding as S
from condyle.solver import solve
from condyle.solver.patella import pack_patella, patellar_angles_deg
from condyle.solver.sliding import pack_sliding
from condyle.testing import mirrored_ligament_model

K = kernels(P)
KS = kernels(S)


def _identity_tibia():
    rt = np.zeros((7, 3, 3))
    KS.rotations(0.0, 0.0, 0.0, *rt)
    return (rt[1], rt[2], rt[3], rt[4], rt[5], rt[6], np.zeros(3))


def _tibia_at(alpha, q):
    rt = np.zeros((7, 3, 3))
    KS.rotations(alpha, q[0], q[1], *rt)
    return (rt[1], rt[2], rt[3], rt[4], rt[5], rt[6], np.asarray(q[2:5], float))


@pytest.fixture(scope="module")
def lenhart_patella_model():
    from condyle.anatomy.lenhart_model import build_lenhart_model

    return build_lenhart_model(patella=True)


# ------------------------------------------------------------- known answer
R_CYL = 20.0  # mm, the trochlea: a cylinder about the femoral z axis
LEN_CYL = 20.0  # mm of it sampled
THETA = math.radians(20.0)  # each line's angle to the patella's plane
FQ = 100.0
KF = 1.0  # N/mm^3
FAR = 60.0  # mm: the lines' far ends (finite: their turn with the patella holds it)
HALF = 15.0  # mm: the lines' patellar ends, above and below the contact


def _cylinder_points(dphi_mm=0.1, dz_mm=0.5):
    n_phi = round(0.8 * R_CYL / dphi_mm)
    phi = (np.arange(n_phi) + 0.5) * (0.8 / n_phi) - 0.4
    z = (np.arange(int(LEN_CYL / dz_mm)) + 0.5) * dz_mm - LEN_CYL / 2
    pp, zz = np.meshgrid(phi, z, indexing="ij")
    area = R_CYL * (0.8 / n_phi) * dz_mm
    return np.column_stack(
        [
            R_CYL * np.cos(pp).ravel(),
            R_CYL * np.sin(pp).ravel(),
            zz.ravel(),
            np.full(pp.size, area),
        ]
    )


def _analytic_depth(force_n):
    """Line contact of a cylinder on a linear foundation: N = L K (4/3) sqrt(2R)
    d^(3/2)."""
    return (force_n / (LEN_CYL * KF * 4.0 / 3.0 * math.sqrt(2.0 * R_CYL))) ** (2.0 / 3.0)


def _cylinder_patella():
    """A flat patella (x = -10 in its frame) on the cylinder's crest, pulled by the
    quadriceps (up) and the tendon (down) at THETA to its plane, symmetrically: the
    tendon's slack length is set so that it carries FQ at the symmetric pose."""
    d = _analytic_depth(2.0 * FQ * math.sin(THETA))
    origin = np.array([R_CYL + 10.0 - d, 0.0, 0.0])  # the patella's origin, at rest
    up = np.array([-math.sin(THETA), math.cos(THETA), 0.0])
    down = np.array([-math.sin(THETA), -math.cos(THETA), 0.0])
    s_q, s_t = np.array([0.0, HALF, 0.0]), np.array([0.0, -HALF, 0.0])
    k, eps_lin = 2000.0, 0.01  # linear (strain above 2 eps_lin) at FQ
    # Blankevoort in its linear range: f = k (eps - eps_lin)
    l0 = FAR / (1.0 + FQ / k + eps_lin)
    coef = np.zeros(15)
    coef[0] = -10.0
    return Patella(
        bundles=(
            PatellarBundle(
                name="PT1",
                patella_mm=tuple(s_t),
                other_mm=tuple(origin + s_t + FAR * down),
                other_body="tibia",
                stiffness_n=k,
                linear_strain=eps_lin,
                slack_length_mm=l0,
            ),
        ),
        quadriceps=(
            QuadricepsLine(
                name="quad",
                patella_mm=tuple(s_q),
                femur_mm=tuple(origin + s_q + FAR * up),
            ),
        ),
        surface_coefficients=tuple(coef),
        surface_origin_mm=(0.0, 0.0),
        surface_scale_mm=20.0,
        window_centre_mm=(0.0, 0.0),
        window_semi_axes_mm=(30.0, 30.0),
        window_inner=0.9,
        femoral_points_mm=tuple(map(tuple, _cylinder_points())),
        foundation_modulus_n_per_mm3=KF,
        quadriceps_force_n=FQ,
        initial_translation_mm=tuple(origin + np.array([0.3, 0.5, 0.2])),
        initial_rotation_deg=(1.0, -1.0, 2.0),
    ), d


def test_cylinder_trochlea_known_answer():
    pat, d_expected = _cylinder_patella()
    block = pack_patella(pat, 1.0)
    ws = K.make_ws()
    st = block[P.H_POSE0 : P.H_POSE0 + 6].copy()
    ok, _ = K.solve(block, 0, 0.0, st, _identity_tibia(), ws)
    assert ok
    out = ws[4]
    # the tendon carries the quadriceps force (the force triangle is symmetric) and
    # the contact takes both lines' normal components
    assert out[P.O_PT] == pytest.approx(FQ, rel=1e-5)
    assert out[P.O_PF] == pytest.approx(2.0 * FQ * math.sin(THETA), rel=1e-4)
    # the depth of a line contact on the foundation, to the sampling's precision
    assert out[P.O_DEPTH] == pytest.approx(d_expected, rel=5e-3)
    # at rest on the crest, unrotated (to the sampling's asymmetry)
    assert np.abs(st[0:3]).max() < 1e-5
    assert st[4] == pytest.approx(0.0, abs=1e-3)


# ------------------------------------------------------------ derivatives
def _perturbed_state(model, flex_deg=30.0, q0=(0.01, 0.02, 1.0, -0.5, 0.3)):
    p = pack_sliding(model)
    o = int(p[S.S_PAT])
    ws = K.make_ws()
    st = p[o + P.H_POSE0 : o + P.H_POSE0 + 6].copy()
    tib = _tibia_at(math.radians(flex_deg), list(q0))
    ok, _ = K.solve(p, o, math.radians(flex_deg), st, tib, ws)
    assert ok
    if flex_deg == 30.0:
        st[3] -= 0.3  # into the trochlea, and off its equilibrium
        st[4] -= 0.5
    st[0] += 0.01
    return p, o, st, tib, ws


@pytest.mark.parametrize("flex_deg", [30.0, 90.0])
def test_gradient_and_hessian_match_differences(lenhart_patella_model, flex_deg):
    """At 30 deg, near the knee's pose; at 90 deg, at the knee's own equilibrium,
    where the quadriceps lines wrap over the femur's cylinder."""
    q0 = np.array([0.01, 0.02, 1.0, -0.5, 0.3])
    if flex_deg != 30.0:
        q0, _ = _converged_frame(lenhart_patella_model, flex_deg)
    p, o, st, tib, ws = _perturbed_state(lenhart_patella_model, flex_deg, q0)
    alpha = math.radians(flex_deg)
    K.energy(p, o, alpha, st, tib, 2, ws)
    assert ws[4][P.O_NPTS] > 5  # the contact is in the check
    gp, hpp = ws[0][0].copy(), ws[0][1].copy()
    gq, hqq, hpq = ws[0][2].copy(), ws[0][3].copy(), ws[0][4].copy()
    h = 1e-6
    m3 = np.zeros((3, 3, 3))
    g_fd, h_fd, hpq_fd = np.zeros(6), np.zeros((6, 6)), np.zeros((6, 5))
    for a in range(6):
        for sgn in (1.0, -1.0):
            s2 = st.copy()
            step = np.zeros(6)
            step[a] = sgn * h
            K._apply_step(s2, step, m3)
            g_fd[a] += sgn * K.energy(p, o, alpha, s2, tib, 2, ws) / (2 * h)
            h_fd[:, a] += sgn * ws[0][0] / (2 * h)
    np.testing.assert_allclose(g_fd, gp, atol=1e-5 * np.abs(gp).max())
    # the local chart's Hessian is the symmetric part (the antisymmetric rest is the
    # chart's connection, which vanishes at an equilibrium)
    sym = 0.5 * (h_fd + h_fd.T)
    np.testing.assert_allclose(sym, hpp, atol=2e-5 * np.abs(hpp).max())
    # the tibia's terms (the tendon's): gradient, Hessian and cross terms
    g_q, h_q = np.zeros(5), np.zeros((5, 5))
    for j in range(5):
        for sgn in (1.0, -1.0):
            q = q0.copy()
            q[j] += sgn * h
            e = K.energy(p, o, alpha, st, _tibia_at(alpha, q), 2, ws)
            g_q[j] += sgn * e / (2 * h)
            h_q[:, j] += sgn * ws[0][2] / (2 * h)
            hpq_fd[:, j] += sgn * ws[0][0] / (2 * h)
    np.testing.assert_allclose(g_q, gq, atol=1e-5 * np.abs(gq).max())
    np.testing.assert_allclose(h_q, hqq, atol=2e-5 * np.abs(hqq).max())
    np.testing.assert_allclose(hpq_fd, hpq, atol=2e-5 * np.abs(hpq).max())


def _reduced(params, alpha, q, uw):
    ws = KS.make_ws(int(params[S.S_NLIG]))
    g, h = np.zeros(5), np.zeros((5, 5))
    e = KS.evaluate(params, alpha, np.asarray(q, float), uw, g, h, 2, ws)
    return e, g, h


def _converged_frame(model, flex_deg):
    kin = solve(model, [0.0, flex_deg])
    df = kin.to_dataframe().iloc[-1]
    assert df.status == "ok"
    q = np.concatenate(
        [np.radians([df.adduction_deg, df.internal_rotation_deg]), kin.translation_mm[-1]]
    )
    return q, kin


def test_schur_hessian_matches_differences_of_the_reduced_gradient(
    lenhart_patella_model,
):
    params = pack_sliding(lenhart_patella_model)
    alpha = math.radians(60.0)
    q, _ = _converged_frame(lenhart_patella_model, 60.0)
    uw = np.zeros((S.UW_ROWS, 2))
    uw[0] = params[S.S_PLAT : S.S_PLAT + 2]
    uw[1] = params[S.S_PLAT + S.PLAT_SIZE : S.S_PLAT + S.PLAT_SIZE + 2]
    KS_start = params[int(params[S.S_PAT]) + P.H_POSE0 :][:6]
    for i in range(6):
        uw[S.UW_PATELLA + i // 2, i % 2] = KS_start[i]
    e0, _, h0 = _reduced(params, alpha, q, uw)
    assert math.isfinite(e0)
    h_fd = np.zeros((5, 5))
    for j in range(5):
        step = 1e-7 if j < 2 else 1e-5
        for sgn in (1.0, -1.0):
            qq = q.copy()
            qq[j] += sgn * step
            _, g, _ = _reduced(params, alpha, qq, uw.copy())
            h_fd[:, j] += sgn * g / (2 * step)
    scale = np.array([1.0, 1.0, 1e-2, 1e-2, 1e-2])  # rotations vs mm
    np.testing.assert_allclose(
        h_fd * scale[:, None] * scale[None, :],
        h0 * scale[:, None] * scale[None, :],
        atol=1e-3 * np.abs(h0 * scale[:, None] * scale[None, :]).max(),
    )


def _left_jacobian(v):
    th = float(np.linalg.norm(v))
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    if th < 1e-9:
        return np.eye(3) + 0.5 * k
    return (
        np.eye(3) + (1 - math.cos(th)) / th**2 * k + (th - math.sin(th)) / th**3 * k @ k
    )


def test_condensed_solve_is_the_joint_minimum(lenhart_patella_model):
    """The kernel's pose (the patella condensed out) minimises the potential of all
    eleven coordinates: scipy's BFGS over tibia and patella together, from a pose
    moved away from it, comes back to it."""
    flex = 40.0
    alpha = math.radians(flex)
    q_k, kin = _converged_frame(lenhart_patella_model, flex)
    params = pack_sliding(lenhart_patella_model)
    o = int(params[S.S_PAT])
    tib_only = params.copy()
    tib_only[S.S_PAT] = 0.0
    pat_state = kin._raw["patella"][-1][P.O_POSE : P.O_POSE + 6].copy()
    r0 = np.zeros((3, 3))
    K.rotvec_matrix(pat_state[0:3], r0)
    ws_t = KS.make_ws(int(params[S.S_NLIG]))
    ws_p = K.make_ws()
    uw = np.zeros((S.UW_ROWS, 2))
    uw[0] = params[S.S_PLAT : S.S_PLAT + 2]
    uw[1] = params[S.S_PLAT + S.PLAT_SIZE : S.S_PLAT + S.PLAT_SIZE + 2]

    def state(x):
        m = np.zeros((3, 3))
        K.rotvec_matrix(x[5:8], m)
        st = np.zeros(6)
        K.matrix_rotvec(m @ r0, st[0:3])
        st[3:6] = pat_state[3:6] + x[8:11]
        return st

    def fun(x):
        q = x[:5]
        g, h = np.zeros(5), np.zeros((5, 5))
        e = KS.evaluate(tib_only, alpha, q, uw, g, h, 1, ws_t)
        e += K.energy(params, o, alpha, state(x), _tibia_at(alpha, q), 1, ws_p)
        gp = ws_p[0][0]
        grad = np.concatenate(
            [g + ws_p[0][2], _left_jacobian(x[5:8]).T @ gp[0:3], gp[3:6]]
        )
        return e, grad

    x0 = np.concatenate(
        [
            q_k + np.array([0.01, -0.01, 0.3, -0.2, 0.2]),
            [0.01, 0.0, -0.01, 0.3, 0.2, -0.2],
        ]
    )
    res = minimize(
        fun, x0, jac=True, method="BFGS", options={"gtol": 1e-7, "maxiter": 5000}
    )
    np.testing.assert_allclose(res.x[:2], q_k[:2], atol=2e-5)  # rad
    np.testing.assert_allclose(res.x[2:5], q_k[2:5], atol=2e-4)  # mm
    np.testing.assert_allclose(res.x[5:8], 0.0, atol=2e-5)
    np.testing.assert_allclose(res.x[8:11], 0.0, atol=2e-4)


# ------------------------------------------------------------ the model
def test_patella_outputs_follow_the_published_pattern(lenhart_patella_model):
    """Passive flexion of the Lenhart knee with its patella: every frame converges,
    the patella flexes less than the knee, and the tendon-to-quadriceps force ratio
    falls from about 1 in extension (van Eijden et al. 1986 give 1.0-1.1 there)."""
    df = solve(lenhart_patella_model, np.arange(0.0, 121.0, 5.0)).to_dataframe()
    assert (df.status == "ok").all()
    pf = df.patella_flexion_deg.to_numpy()
    assert np.all(np.diff(pf[2:]) > 0)  # flexes with the knee past 10 deg
    assert np.all(pf[df.flexion_deg >= 30] < df.flexion_deg[df.flexion_deg >= 30])
    ratio = (df.patellar_tendon_force_n / df.quadriceps_force_n).to_numpy()
    assert 0.95 < ratio[0] < 1.25
    assert ratio[df.flexion_deg == 60][0] < 0.8 * ratio[0]
    assert (df.patellofemoral_force_n > 0).all()


@pytest.mark.parametrize(
    ("table", "known"),
    [
        (((0.0, 20.0), (60.0, 200.0)), {-10.0: 20.0, 30.0: 110.0, 60.0: 200.0}),
        # three knots: the second interval, and held past the last knot
        (
            ((10.0, 50.0), (40.0, 350.0), (100.0, 50.0)),
            {0.0: 50.0, 25.0: 200.0, 70.0: 200.0, 100.0: 50.0, 130.0: 50.0},
        ),
    ],
)
def test_quadriceps_force_table_and_study_handle(lenhart_patella_model, table, known):
    pat = dataclasses.replace(lenhart_patella_model.patella, quadriceps_table=table)
    block = pack_patella(pat, 1.0)
    for a, f in known.items():
        assert pat.quadriceps_force_at(a) == pytest.approx(f)
        assert K.quadriceps_force(block, 0, math.radians(a)) == pytest.approx(f)
    m = lenhart_patella_model.with_params(**{"patella.quadriceps_force_n": 150.0})
    assert m.patella.quadriceps_force_n == 150.0
    assert m.to_flat_dict()["patella.quadriceps_force_n"] == 150.0
    df = solve(m, [0.0]).to_dataframe()
    assert df.quadriceps_force_n[0] == pytest.approx(150.0)
    with pytest.raises(ValueError, match=r"patella\.quadriceps_forces_n"):
        lenhart_patella_model.with_params(**{"patella.quadriceps_forces_n": 1.0})


def test_model_file_round_trip(tmp_path, lenhart_patella_model):
    m = lenhart_patella_model.replace(load=JointLoad.compressive(700.0))
    path = save_model(m, tmp_path / "knee.toml")
    back = load_model(path)
    assert back.patella == m.patella
    a = solve(m, [0.0, 30.0]).to_dataframe()
    b = solve(back, [0.0, 30.0]).to_dataframe()
    np.testing.assert_allclose(
        a.patella_flexion_deg, b.patella_flexion_deg, rtol=0, atol=1e-9
    )


def test_left_knee_is_the_mirror_image(lenhart_patella_model):
    right = lenhart_patella_model
    left = mirrored_ligament_model(right)
    np.testing.assert_array_equal(pack_sliding(left), pack_sliding(right))
    a = solve(right, [0.0, 45.0, 90.0]).to_dataframe()
    b = solve(left, [0.0, 45.0, 90.0]).to_dataframe()
    for c in (
        "internal_rotation_deg",
        "adduction_deg",
        "patella_flexion_deg",
        "patella_tilt_deg",
        "patella_rotation_deg",
        "patella_shift_mm",
        "patellar_tendon_force_n",
    ):
        np.testing.assert_allclose(a[c], b[c], atol=1e-9, err_msg=c)


def test_patellar_angles_of_known_rotations():
    def rz(a):
        return np.array(
            [[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]]
        )

    def rx(a):
        return np.array(
            [[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]]
        )

    def ry(a):
        return np.array(
            [[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]]
        )

    f, b, g = 0.7, -0.1, 0.2
    r = rz(-f) @ rx(b) @ ry(g)
    v = np.zeros(3)
    K.matrix_rotvec(r, v)
    np.testing.assert_allclose(patellar_angles_deg(v)[0], np.degrees([f, b, g]))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"bundles": ()}, "needs a patellar tendon"),
        ({"femoral_points_mm": ((0.0, 0.0, float("nan"), 1.0),)}, "NaN"),
        ({"femoral_points_mm": ((0.0, 0.0, 0.0),)}, r"rows of \(x, y, z, area\)"),
        ({"quadriceps_table": ((30.0, 10.0), (10.0, 20.0))}, "flexion must increase"),
        ({"quadriceps_force_n": -5.0}, r"must be >= 0 N"),
        ({"window_semi_axes_mm": (0.0, 10.0)}, "semi-axes > 0"),
    ],
)
def test_bad_patella_input_is_named(lenhart_patella_model, change, message):
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(lenhart_patella_model.patella, **change)


def test_model_file_errors_name_the_key(tmp_path, lenhart_patella_model):
    from condyle.config import ConfigError
    from condyle.model.io import model_from_dict, model_to_dict

    d = model_to_dict(lenhart_patella_model)
    d["patella"]["quadriceps_forse_n"] = 3.0
    with pytest.raises(ConfigError, match=r"\[patella\].*quadriceps_forse_n"):
        model_from_dict(d)
    paper = load_model(repo_root() / "studies" / "models" / "knee_a.toml")
    with pytest.raises(ValueError, match=r"\[patella\] belongs to contact = 'ligament'"):
        paper.replace(patella=lenhart_patella_model.patella)


def test_patellar_surface_derivatives_to_third_order_match_differences():
    """The surface polynomial's ten derivatives (P to P_zzz, in the scaled, shifted
    coordinates of the packed block) against central differences of the orders
    below, on random coefficients."""
    from condyle.solver import _patella_contact as C
    from condyle.solver import _patella_layout as L

    rng = np.random.default_rng(11)
    params = np.zeros(L.H_WIN + 5)
    params[L.H_POLY : L.H_POLY + 3] = (1.5, -2.0, 7.0)  # y0, z0, scale
    params[L.H_POLY + 3 : L.H_POLY + 3 + L.N_COEF] = rng.normal(size=L.N_COEF)
    pu, pv = np.zeros(L.POLY_DEG + 1), np.zeros(L.POLY_DEG + 1)

    def dv_at(y, z):
        dv = np.zeros(10)
        C._powers(params, 0, y, z, pu, pv)
        C._surface(params, 0, pu, pv, dv)
        return dv

    y, z, h = 4.0, 1.0, 1e-4
    d0 = dv_at(y, z)
    dy = (dv_at(y + h, z) - dv_at(y - h, z)) / (2 * h)
    dz = (dv_at(y, z + h) - dv_at(y, z - h)) / (2 * h)
    # (P, Py, Pz, Pyy, Pyz, Pzz, Pyyy, Pyyz, Pyzz, Pzzz): each from one below it
    by_y = {1: 0, 3: 1, 4: 2, 6: 3, 7: 4, 8: 5}
    by_z = {2: 0, 4: 1, 5: 2, 7: 3, 8: 4, 9: 5}
    for k, lower in by_y.items():
        assert d0[k] == pytest.approx(dy[lower], rel=1e-6, abs=1e-9), k
    for k, lower in by_z.items():
        assert d0[k] == pytest.approx(dz[lower], rel=1e-6, abs=1e-9), k
    assert abs(d0[6:]).min() > 1e-4  # every third derivative is exercised


@pytest.mark.parametrize("flex_deg", [30.0, 90.0])
def test_the_cull_sphere_drops_no_contact_point(lenhart_patella_model, flex_deg):
    """Femoral points beyond the cull sphere about the patella are skipped: the same
    energy and contact count as with no cull, at the knee's own poses."""
    q0, _ = _converged_frame(lenhart_patella_model, flex_deg)
    p, o, st, tib, ws = _perturbed_state(lenhart_patella_model, flex_deg, q0)
    alpha = math.radians(flex_deg)
    e = K.energy(p, o, alpha, st, tib, 2, ws)
    n, force = ws[4][P.O_NPTS], ws[4][P.O_PF]
    assert n > 5
    wide = p.copy()
    wide[o + P.H_CULL + 3] = 1e6  # mm: every point
    assert K.energy(wide, o, alpha, st, tib, 2, ws) == pytest.approx(e, rel=1e-12)
    assert ws[4][P.O_NPTS] == n and ws[4][P.O_PF] == pytest.approx(force, rel=1e-12)
