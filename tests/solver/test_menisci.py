"""Load-bearing menisci (:mod:`condyle.solver._meniscus`): a sphere on a flat wedge
against the elastic foundation's closed form, gradients and Hessians against finite
differences, and the Lenhart knee with its wedges (convergence, load share, mirror,
model file, errors)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from condyle._numba import kernels
from condyle._paths import repo_root
from condyle.model import JointLoad, load_model, save_model
from condyle.model.wedges import MeniscusWedge
from condyle.solver import _meniscus as M
from condyle.solver import _sliding as S
from condyle.solver import solve
from condyle.solver.sliding import pack_sliding
from condyle.testing import mirrored_ligament_model

K = kernels(M)
KS = kernels(S)


def _tibia(alpha, q):
    rt = np.zeros((7, 3, 3))
    KS.rotations(alpha, q[0], q[1], *rt)
    return (rt[1], rt[2], rt[3], rt[4], rt[5], rt[6], np.asarray(q[2:5], float))


@pytest.fixture(scope="module")
def lenhart_menisci():
    from condyle.anatomy.lenhart_model import build_lenhart_model

    return build_lenhart_model(menisci=True, mobile_menisci=False)


def _sphere_block(radius, depth, kf, spacing=0.05, extent=4.0):
    """Condyle 0 a sphere of ``radius`` sunk ``depth`` into a flat wedge (y = 0, a
    square of points of side 2 ``extent``, foundation modulus ``kf``); condyle 1 far
    away."""
    params = np.zeros(S.S_LIG)
    params[S.S_COND : S.S_COND + 7] = (
        0.0,
        radius - depth,
        0.0,
        radius,
        radius,
        radius,
        0.0,
    )
    o1 = S.S_COND + S.COND_SIZE
    params[o1 : o1 + 7] = (0.0, 500.0, 0.0, 10.0, 10.0, 10.0, 0.0)
    g = (np.arange(-extent, extent, spacing)) + spacing / 2
    xx, zz = np.meshgrid(g, g, indexing="ij")
    pts = np.column_stack(
        [xx.ravel(), np.zeros(xx.size), zz.ravel(), np.full(xx.size, kf * spacing**2)]
    )
    block = np.zeros(M.HEAD)
    block[M.H_N] = len(pts)  # one segment (fixed): medial anterior
    block[M.H_K], block[M.H_K + 1] = 1.0, 1.0
    o = len(params)
    return np.concatenate([params, block, pts.reshape(-1)]), o


def _central_differences(ev, q0):
    """The gradient and Hessian of ``ev(q) -> (energy, gradient)`` at ``q0`` by
    central differences (rotations 1e-6 rad, translations 1e-5 mm)."""
    step = np.array([1e-6, 1e-6, 1e-5, 1e-5, 1e-5])
    g_fd, h_fd = np.zeros(5), np.zeros((5, 5))
    for j in range(5):
        for sgn in (1.0, -1.0):
            q = q0.copy()
            q[j] += sgn * step[j]
            ej, gj = ev(q)
            g_fd[j] += sgn * ej / (2 * step[j])
            h_fd[:, j] += sgn * gj / (2 * step[j])
    return g_fd, h_fd


def test_sphere_on_a_flat_wedge_known_answer():
    radius, depth, kf = 20.0, 0.3, 2.0
    params, o = _sphere_block(radius, depth, kf)
    g, h, forces = np.zeros(5), np.zeros((5, 5)), np.zeros(2)
    e = K.energy(
        params,
        o,
        _tibia(0.0, np.zeros(5)),
        2,
        g,
        h,
        forces,
        K.make_ws(),
        np.zeros((4, 2)),
        0,
    )
    # a linear foundation whose depth is each point's distance to the sphere (phi
    # is exact on a sphere): the resultant is K pi (R - d) d^2 and the energy
    # K pi (R d^3 / 3 - d^4 / 4) (substituting rho = |x - c| in the integrals; the
    # parabolic gap's K pi R d^2 differs by d / R)
    assert forces[0] == pytest.approx(
        kf * math.pi * (radius - depth) * depth**2, rel=1e-3
    )
    assert e == pytest.approx(
        kf * math.pi * (radius * depth**3 / 3.0 - depth**4 / 4.0), rel=1e-3
    )
    # the tibia pushed up (+ty) presses the wedge in: dE/dty = F
    assert g[3] == pytest.approx(forces[0], rel=1e-9)
    assert forces[1] == 0.0


def test_gradient_and_hessian_match_differences(lenhart_menisci):
    params = pack_sliding(lenhart_menisci)
    o = int(params[S.S_WEDGE])
    alpha = math.radians(40.0)
    kin = solve(lenhart_menisci.replace(load=JointLoad.compressive(700.0)), [0.0, 40.0])
    q0 = np.concatenate(
        [
            np.radians([kin.adduction_deg[1], kin.internal_rotation_deg[1]]),
            kin.translation_mm[1],
        ]
    )
    q0 += [0.01, -0.02, 0.2, 0.1, -0.2]  # off the equilibrium, still in both wedges
    ws = K.make_ws()
    g, h, f = np.zeros(5), np.zeros((5, 5)), np.zeros(2)
    e0 = K.energy(params, o, _tibia(alpha, q0), 2, g, h, f, ws, np.zeros((4, 2)), 0)
    assert e0 > 0 and f.min() > 1.0

    def ev(q):
        gg, hh = np.zeros(5), np.zeros((5, 5))
        ej = K.energy(
            params, o, _tibia(alpha, q), 2, gg, hh, np.zeros(2), ws, np.zeros((4, 2)), 0
        )
        return ej, gg

    g_fd, h_fd = _central_differences(ev, q0)
    np.testing.assert_allclose(g_fd, g, rtol=1e-5, atol=1e-6 * np.abs(g).max())
    np.testing.assert_allclose(h_fd, h, rtol=1e-4, atol=1e-5 * np.abs(h).max())


def test_lenhart_with_menisci_converges_and_shares_the_load(lenhart_menisci):
    flex = np.arange(0.0, 121.0, 5.0)
    for f in (20.0, 700.0):
        df = solve(
            lenhart_menisci.replace(load=JointLoad.compressive(f)), flex
        ).to_dataframe()
        assert (df.status == "ok").all(), f
        for c in ("medial", "lateral"):
            share = df[f"meniscus_share_{c}"]
            assert ((share >= 0) & (share <= 1)).all()
            assert (df[f"wedge_force_{c}_n"] > 0).all()
    # at 700 N in extension both menisci carry part of the load, the plateaus the rest
    at0 = df.iloc[0]
    assert 0.2 < at0.meniscus_share_medial < 0.95
    assert 0.2 < at0.meniscus_share_lateral < 0.95


def test_stiffness_scale_is_a_study_handle(lenhart_menisci):
    m = lenhart_menisci.replace(load=JointLoad.compressive(700.0))
    soft = m.with_params(**{"wedges.medial.stiffness_scale": 0.2})
    assert soft.to_flat_dict()["wedges.medial.stiffness_scale"] == 0.2
    a = solve(m, [0.0]).to_dataframe().iloc[0]
    b = solve(soft, [0.0]).to_dataframe().iloc[0]
    assert b.meniscus_share_medial < a.meniscus_share_medial


def test_model_file_round_trip_and_mirror(tmp_path, lenhart_menisci):
    back = load_model(save_model(lenhart_menisci, tmp_path / "m.toml"))
    assert back.wedges == lenhart_menisci.wedges
    left = mirrored_ligament_model(lenhart_menisci)
    np.testing.assert_array_equal(pack_sliding(left), pack_sliding(lenhart_menisci))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"points": ((0.0, 0.0, 0.0),)}, r"rows of \(x, y, z, stiffness\)"),
        ({"points": ((0.0, 0.0, 0.0, -1.0),)}, "stiffness <= 0"),
        ({"stiffness_scale": -1.0}, "must be >= 0"),
    ],
)
def test_bad_wedges_are_named(lenhart_menisci, change, message):
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(lenhart_menisci.wedges["medial"], **change)
    paper = load_model(repo_root() / "studies" / "models" / "knee_a.toml")
    with pytest.raises(ValueError, match=r"\[wedges\] belongs to contact = 'ligament'"):
        paper.replace(wedges={"medial": lenhart_menisci.wedges["medial"]})
    assert isinstance(lenhart_menisci.wedges["lateral"], MeniscusWedge)


def _sphere_forces(params, o, seg_pts, u, tan, radius, centre):
    """Independent (numpy) resultant of the foundation on a segment displaced by ``u``
    along its tangent plane: ``sum kap phi n`` with ``phi = R - |p - c|`` (a sphere)."""
    p = seg_pts[:, :3] + np.outer(u[0], (1.0, tan[0], 0.0)).reshape(-1, 3)
    p = p + np.outer(u[1], (0.0, tan[1], 1.0)).reshape(-1, 3)
    d = p - centre
    r = np.linalg.norm(d, axis=1)
    phi = radius - r
    inside = phi > 0
    f = (seg_pts[inside, 3] * phi[inside])[:, None] * d[inside] / r[inside, None]
    return f.sum(axis=0)


@pytest.mark.parametrize("slopes", [(0.0, 0.0), (0.2, -0.1)])
def test_mobile_segment_balances_its_root(slopes):
    # the sphere sits over the wedge's edge (x = 1.5 mm), so the foundation pushes the
    # segment out (+x); the root spring holds it: kr u = T^T F at the solved u
    radius, depth, kf, kr = 20.0, 0.3, 2.0, 2.0
    params, o = _sphere_block(radius, depth, kf)
    pts = params[o + M.HEAD :].reshape(-1, 4)
    keep = pts[:, 0] > -1.5
    pts = pts[keep]
    pts[:, 1] = slopes[0] * pts[:, 0] + slopes[1] * pts[:, 2]
    params = np.concatenate([params[: o + M.HEAD], pts.reshape(-1)])
    params[o + M.H_N] = len(pts)
    params[o + M.H_ROOT] = kr
    params[o + M.H_TAN : o + M.H_TAN + 2] = slopes
    params[S.S_COND : S.S_COND + 2] = (0.0, radius - depth)
    uw = np.zeros((4, 2))
    g, h, forces = np.zeros(5), np.zeros((5, 5)), np.zeros(2)
    e = K.energy(params, o, _tibia(0.0, np.zeros(5)), 2, g, h, forces, K.make_ws(), uw, 0)
    assert math.isfinite(e)
    u = uw[0]
    t = np.array([[1.0, 0.0], [slopes[0], slopes[1]], [0.0, 1.0]])
    f = _sphere_forces(
        params, o, pts, u, slopes, radius, np.array([0.0, radius - depth, 0.0])
    )
    # the force on the meniscus pushes it away from the sphere's centre; its
    # tangential part is the root's (the tolerance: the inner Newton's, 1e-8 N)
    np.testing.assert_allclose(kr * u, t.T @ f, rtol=1e-7, atol=1e-8)
    # pushed out of the sphere's way (on the flat wedge: outwards, +x), measurably
    assert np.hypot(*u) > 0.05 and (u[0] > 0.05 or slopes[0] != 0.0)
    assert abs(u[1]) < 1e-6 or slopes[1] != 0.0
    # the fixed segments (roots 0) stay put
    np.testing.assert_array_equal(uw[1:], 0.0)


@pytest.fixture(scope="module")
def lenhart_mobile():
    from condyle.anatomy.lenhart_model import build_lenhart_model

    return build_lenhart_model(
        menisci=True, mobile_menisci=True, meniscus_root_stiffness_n_per_mm=200.0
    )


def test_mobile_reduced_gradient_and_hessian_match_differences(lenhart_mobile):
    params = pack_sliding(lenhart_mobile)
    o = int(params[S.S_WEDGE])
    np.testing.assert_array_equal(params[o + M.H_ROOT : o + M.H_ROOT + 4], 200.0)
    alpha = math.radians(30.0)
    kin = solve(lenhart_mobile.replace(load=JointLoad.compressive(700.0)), [0.0, 30.0])
    assert (kin.to_dataframe().status == "ok").all()
    q0 = np.concatenate(
        [
            np.radians([kin.adduction_deg[1], kin.internal_rotation_deg[1]]),
            kin.translation_mm[1],
        ]
    )
    q0 += [0.01, -0.02, 0.2, 0.1, -0.2]
    ws = K.make_ws()

    def ev(q, want):
        g, h, f = np.zeros(5), np.zeros((5, 5)), np.zeros(2)
        uw = np.zeros((4, 2))
        e = K.energy(params, o, _tibia(alpha, q), want, g, h, f, ws, uw, 0)
        return e, g, h, uw

    e0, g, h, uw = ev(q0, 2)
    assert e0 > 0 and np.abs(uw).max() > 0.05  # the horns moved
    g_fd, h_fd = _central_differences(lambda q: ev(q, 1)[:2], q0)
    # the envelope theorem: dW/dq at the segments' equilibrium is the reduced gradient
    np.testing.assert_allclose(g_fd, g, rtol=1e-5, atol=1e-6 * np.abs(g).max())
    # the Schur complement is the reduced Hessian (the fixed-u Hessian is not)
    np.testing.assert_allclose(h_fd, h, rtol=1e-4, atol=1e-5 * np.abs(h).max())
    _, _, h_fixed_u = _fixed_u_hessian(params, o, alpha, q0, uw, ws)
    assert np.abs(h_fixed_u - h_fd).max() > 100 * np.abs(h - h_fd).max()


def _fixed_u_hessian(params, o, alpha, q, uw, ws):
    """The Hessian with the segments frozen at ``uw`` (their roots set to 0 would
    move them to rest: instead the points are displaced by hand)."""
    p = params.copy()
    for s in range(4):
        op = o + M.HEAD + 4 * int(sum(p[o + M.H_N : o + M.H_N + s]))
        n = int(p[o + M.H_N + s])
        pts = p[op : op + 4 * n].reshape(n, 4)
        hx, hz = p[o + M.H_TAN + 2 * s], p[o + M.H_TAN + 2 * s + 1]
        pts[:, 0] += uw[s, 0]
        pts[:, 1] += hx * uw[s, 0] + hz * uw[s, 1]
        pts[:, 2] += uw[s, 1]
        p[o + M.H_ROOT + s] = 0.0
    g, h, f = np.zeros(5), np.zeros((5, 5)), np.zeros(2)
    e = K.energy(p, o, _tibia(alpha, q), 2, g, h, f, ws, np.zeros((4, 2)), 0)
    return e, g, h


def test_lenhart_mobile_menisci_converge_and_report_their_horns(lenhart_mobile):
    flex = np.arange(0.0, 121.0, 10.0)
    df = solve(
        lenhart_mobile.replace(load=JointLoad.compressive(700.0)), flex
    ).to_dataframe()
    assert (df.status == "ok").all()
    horns = (
        "medial_anterior",
        "medial_posterior",
        "lateral_anterior",
        "lateral_posterior",
    )
    for hn in horns:
        d = df[[f"delta_{hn}_{a}_mm" for a in "xyz"]].to_numpy()
        # the root's force is its stiffness times the in-plane displacement
        np.testing.assert_allclose(
            df[f"root_force_{hn}_n"], 200.0 * np.hypot(d[:, 0], d[:, 2]), rtol=1e-9
        )
    # the condyles roll back onto the posterior horns and push them back
    assert (df.delta_medial_posterior_x_mm.to_numpy()[3:] < -0.2).all()
    assert (df.delta_lateral_posterior_x_mm.to_numpy()[3:] < -0.2).all()
    # a softer root lets the meniscus give way: less of the load than when fixed
    fixed = lenhart_mobile.replace(
        wedges={
            k: dataclasses.replace(w, mobile=False)
            for k, w in lenhart_mobile.wedges.items()
        }
    )
    dff = solve(fixed.replace(load=JointLoad.compressive(700.0)), flex).to_dataframe()
    assert (df.meniscus_share_medial < dff.meniscus_share_medial + 1e-9).all()
    assert (dff.filter(like="delta_").to_numpy() == 0.0).all()


def test_mobile_fields_round_trip_and_are_study_handles(tmp_path, lenhart_mobile):
    back = load_model(save_model(lenhart_mobile, tmp_path / "m.toml"))
    assert back.wedges == lenhart_mobile.wedges
    assert back.wedges["lateral"].mobile is True
    flat = lenhart_mobile.to_flat_dict()
    assert flat["wedges.medial.root_stiffness_n_per_mm"] == 200.0
    stiff = lenhart_mobile.with_params(
        **{"wedges.medial.root_stiffness_n_per_mm": 5000.0}
    )
    assert stiff.wedges["medial"].root_stiffness_n_per_mm == 5000.0
    assert stiff.wedges["lateral"].root_stiffness_n_per_mm == 200.0
    left = mirrored_ligament_model(lenhart_mobile)
    np.testing.assert_array_equal(pack_sliding(left), pack_sliding(lenhart_mobile))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"root_stiffness_n_per_mm": 0.0}, "root_stiffness_n_per_mm must be > 0"),
        ({"root_stiffness_n_per_mm": math.nan}, "root_stiffness_n_per_mm must be > 0"),
        ({"mobile": "yes"}, "mobile must be true or false"),
    ],
)
def test_bad_mobile_fields_are_named(lenhart_mobile, change, message):
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(lenhart_mobile.wedges["medial"], **change)


def test_menisci_on_a_subject_knee_through_the_registration():
    from condyle.anatomy.extract import extract_knee
    from condyle.anatomy.menisci import meniscus_wedges
    from condyle.anatomy.mesh import load_mesh

    d = repo_root() / "meshes"
    knee_a = load_model(repo_root() / "studies" / "models" / "knee_a_ligament.toml")
    tb = load_mesh(d / "mskt_kneeA_R_tibia_bone.ply", units="mm")
    fm = load_mesh(d / "mskt_kneeA_R_femur_bone.ply", units="mm")
    frame = extract_knee(fm, tb, side="right").tibia_frame
    wedges, report = meniscus_wedges(knee_a, tb, tibia_frame=frame)
    assert report["registration"]["rms_mm"] < 1.5
    assert all(w.mobile for w in wedges.values())
    df = solve(
        knee_a.replace(wedges=wedges, load=JointLoad.compressive(700.0)),
        np.arange(0.0, 121.0, 20.0),
    ).to_dataframe()
    assert (df.status == "ok").all()
    for c in ("medial", "lateral"):
        share = df[f"meniscus_share_{c}"]
        assert ((share > 0.2) & (share < 1)).all()
    with pytest.raises(ValueError, match="tibia_frame must be a finite 4x4"):
        meniscus_wedges(knee_a, tb, tibia_frame=np.eye(3))


def test_left_knee_menisci_are_the_mirror_of_the_right_ones():
    from condyle.anatomy.lenhart_model import build_lenhart_model
    from condyle.anatomy.menisci import meniscus_wedges
    from condyle.anatomy.mesh import load_mesh

    right = build_lenhart_model()
    tb = load_mesh(
        repo_root() / "meshes" / "jam_lenhart2015_R_tibia_bone.ply", units="mm"
    )
    wr, _ = meniscus_wedges(right, tb)
    left = mirrored_ligament_model(right)
    wl, _ = meniscus_wedges(left, tb.transformed(np.diag([1.0, 1.0, -1.0]), np.zeros(3)))
    for k in ("medial", "lateral"):
        np.testing.assert_allclose(
            np.array(wl[k].points), np.array(wr[k].mirrored().points), atol=1e-9
        )
        assert (
            wl[k].mobile
            and wl[k].root_stiffness_n_per_mm == wr[k].root_stiffness_n_per_mm
        )
    # the left knee with its own menisci packs to the right knee's parameters
    np.testing.assert_allclose(
        pack_sliding(left.replace(wedges=wl)),
        pack_sliding(right.replace(wedges=wr)),
        atol=1e-9,
    )
