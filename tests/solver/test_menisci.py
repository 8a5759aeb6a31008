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

    return build_lenhart_model(menisci=True)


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
    step = np.array([1e-6, 1e-6, 1e-5, 1e-5, 1e-5])
    g_fd, h_fd = np.zeros(5), np.zeros((5, 5))
    for j in range(5):
        for sgn in (1.0, -1.0):
            q = q0.copy()
            q[j] += sgn * step[j]
            gg, hh = np.zeros(5), np.zeros((5, 5))
            ej = K.energy(
                params,
                o,
                _tibia(alpha, q),
                2,
                gg,
                hh,
                np.zeros(2),
                ws,
                np.zeros((4, 2)),
                0,
            )
            g_fd[j] += sgn * ej / (2 * step[j])
            h_fd[:, j] += sgn * gg / (2 * step[j])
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
