"""The contact solver: known answers, invariants, stability, failures reported."""

import itertools
import math

import numpy as np
import pytest

from condyle._paths import repo_root
from condyle.model import (
    HORN_NAMES,
    ContactPoint,
    JointLoad,
    Ligament,
    MLRestraint,
    model_from_geometry,
)
from condyle.solver import _kernels as K
from condyle.solver import solve, solve_batch
from condyle.solver.reference import reference_residual
from condyle.solver.solve import pack_model
from condyle.testing import symmetric_model

ROOT = repo_root()


@pytest.fixture(scope="module")
def knee_a_geometry():
    from condyle.anatomy import extract_knee

    return extract_knee(
        str(ROOT / "meshes/mskt_kneeA_R_femur_bone.ply"),
        str(ROOT / "meshes/mskt_kneeA_R_tibia_bone.ply"),
    )


@pytest.fixture(scope="module")
def knee_a(knee_a_geometry):
    return model_from_geometry(knee_a_geometry)


def _state(kin, f):
    return np.r_[
        np.radians(kin.adduction_deg[f]),
        np.radians(kin.internal_rotation_deg[f]),
        kin.translation_mm[f],
        kin.contact_forces_n[f],
        kin.meniscus_displacement_mm[f].ravel(),
    ]


@pytest.mark.parametrize("rigid", [True, False])
def test_mirror_symmetric_knee_has_no_secondary_motion(rigid):
    m = symmetric_model(rigid=rigid, ml_stiffness=400.0)
    kin = solve(m, np.arange(0, 121, 5.0))
    assert kin.converged.all()
    assert np.abs(kin.adduction_deg).max() < 1e-9
    assert np.abs(kin.internal_rotation_deg).max() < 1e-9
    assert np.abs(kin.translation_mm[:, 2]).max() < 1e-9
    # symmetric forces: medial equals lateral
    f = kin.contact_forces_n
    assert np.allclose(f[:, 0], f[:, 2]) and np.allclose(f[:, 1], f[:, 3])


def _chord_on_ellipse(cond, alpha, p_post, p_ant, load_n):
    """Closed form: a rigid chord of fixed orientation with both ends on the ellipse.

    In the ellipse's frame x^T Q x = 1; a chord of length L along the unit u at offset c
    along the normal n has c^2 = u^T Q u (1 - L^2 u^T Q u / 4) / det Q; its midpoint is at
    s_m = -c (u^T Q n) / (u^T Q u) along u. The lower (distal) chord has c < 0 for n
    pointing proximally at zero flexion.
    """
    th = math.radians(cond.theta_deg)
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    q = rot @ np.diag([1 / cond.a_mm**2, 1 / cond.b_mm**2]) @ rot.T
    rz = np.array(
        [[math.cos(-alpha), -math.sin(-alpha)], [math.sin(-alpha), math.cos(-alpha)]]
    )
    u = rz @ np.array([1.0, 0.0])
    n = np.array([-u[1], u[0]])
    length = p_ant[0] - p_post[0]
    uqu = u @ q @ u
    c = -math.sqrt(uqu * (1 - length**2 * uqu / 4) / np.linalg.det(q))
    s_m = -c * (u @ q @ n) / uqu
    centre = np.array([cond.xc_mm, cond.yc_mm])
    e_post = centre + c * n + (s_m - length / 2) * u
    e_ant = centre + c * n + (s_m + length / 2) * u
    t = e_post - rz @ p_post
    # forces: normals (gradient of x^T Q x, normalised) balance half the load
    n_post = q @ (e_post - centre)
    n_post /= np.linalg.norm(n_post)
    n_ant = q @ (e_ant - centre)
    n_ant /= np.linalg.norm(n_ant)
    f = rz @ np.array([0.0, load_n / 2])
    lam_p, lam_a = np.linalg.solve(np.c_[n_post, n_ant], -f)
    return t, e_post, e_ant, lam_a, lam_p


def test_closed_form_chord_in_an_ellipse():
    m = symmetric_model(rigid=True, ml_stiffness=400.0)
    flex = np.array([0.0, 15.0, 40.0, 75.0, 110.0])
    kin = solve(m, flex)
    assert kin.converged.all()
    hp = m.horns["lateral_posterior"]
    ha = m.horns["lateral_anterior"]
    for f, fl in enumerate(flex):
        t, e_post, e_ant, lam_a, lam_p = _chord_on_ellipse(
            m.lateral,
            math.radians(fl),
            np.array([hp.x_mm, hp.y_mm]),
            np.array([ha.x_mm, ha.y_mm]),
            700.0,
        )
        assert kin.translation_mm[f, :2] == pytest.approx(t, abs=1e-9)
        assert kin.contact_points_mm[f, 3, :2] == pytest.approx(e_post, abs=1e-9)
        assert kin.contact_points_mm[f, 2, :2] == pytest.approx(e_ant, abs=1e-9)
        assert kin.contact_forces_n[f, 2] == pytest.approx(lam_a, rel=1e-9)
        assert kin.contact_forces_n[f, 3] == pytest.approx(lam_p, rel=1e-9)


def test_stiff_menisci_converge_to_rigid(knee_a):
    flex = np.array([0.0, 30.0, 60.0])
    rigid = solve(model_from_geometry_like(knee_a, np.inf), flex)
    diffs = []
    for k in (1e3, 1e4, 1e5, 1e6):
        el = solve(model_from_geometry_like(knee_a, k), flex)
        assert el.converged.all()
        diffs.append(np.abs(el.translation_mm - rigid.translation_mm).max())
        assert np.abs(el.meniscus_displacement_mm).max() < 2.0 * 700.0 / k
    # displacement and pose differences shrink like 1/k
    assert all(d2 < 0.2 * d1 for d1, d2 in itertools.pairwise(diffs))
    assert diffs[-1] < 1e-3


def model_from_geometry_like(model, k):
    horns = {
        h: ContactPoint(
            x_mm=p.x_mm,
            y_mm=p.y_mm,
            z_mm=p.z_mm,
            stiffness_x_n_per_mm=k,
            stiffness_y_n_per_mm=k,
            stiffness_z_n_per_mm=k,
        )
        for h, p in model.horns.items()
    }
    return model.replace(horns=horns)


def _with_ligaments(model):
    """``model`` with four bundles across the joint: two elastic ones taut at the
    Jacobian test's state (one in the Blankevoort toe, one in the linear region) and
    two isometric ones."""
    return model.replace(
        ligaments=(
            Ligament(
                name="E_toe",
                femur_mm=(-4.0, 8.0, 38.0),
                tibia_mm=(-12.0, -32.0, 36.0),
                slack_length_mm=30.0,
                linear_strain=2.0,
            ),
            Ligament(
                name="E_lin",
                femur_mm=(6.0, 4.0, -36.0),
                tibia_mm=(2.0, -30.0, -34.0),
                slack_length_mm=25.0,
                stiffness_n=3000.0,
            ),
            Ligament(
                name="I1",
                femur_mm=(-5.0, 10.0, 5.0),
                tibia_mm=(8.0, -2.0, -3.0),
                isometric=True,
            ),
            Ligament(
                name="I2",
                femur_mm=(4.0, 12.0, -6.0),
                tibia_mm=(-9.0, -4.0, 5.0),
                isometric=True,
            ),
        )
    )


@pytest.mark.parametrize(
    ("ligaments", "lost"), [(False, None), (True, None), (True, 1), (False, 2)]
)
def test_analytic_jacobian_against_finite_differences(knee_a, ligaments, lost):
    """The full Jacobian (q, lam, mu, delta) rebuilt from the kernel's blocks equals
    central differences of the kernel's residuals: the contacts and menisci, the load
    off the origin, and with ``ligaments`` the elastic bundles' Hessian (toe and
    linear region) and the isometric bundles' Lagrangian terms and constraint rows.
    The reduced Newton system (menisci eliminated) gives the full system's step,
    also with contact ``lost`` released (its row: lam = 0)."""
    model = knee_a.with_params(**{"lateral.theta_deg": 14.0}).replace(
        load=JointLoad(
            force_n=(40.0, 700.0, -25.0),
            point_mm=(6.0, -12.0, 9.0),
            adduction_moment_nmm=300.0,
        )
    )
    bare = model
    model = _with_ligaments(model) if ligaments else model
    n_iso = 2 if ligaments else 0
    p = pack_model(model)
    out = K.make_out(n_iso)
    K.prepare_out(p, out)
    rng = np.random.default_rng(1)
    q = np.array([0.03, -0.05, -3.0, -22.0, 0.8])
    lam = np.array([240.0, 190.0, 310.0, 120.0])
    delta = rng.normal(scale=0.2, size=(4, 3))
    mu = np.array([30.0, -20.0]) if ligaments else np.zeros(1)
    act = np.ones(4, dtype=bool)
    if lost is not None:
        act[lost] = False
    alpha = 0.6
    n = 9 + n_iso + 12  # q, lam, mu, delta
    i_d = 9 + n_iso

    def residual(x):
        K.evaluate(
            p,
            alpha,
            x[:5],
            x[5:9],
            x[9:i_d].copy() if n_iso else mu,
            x[i_d:].reshape(4, 3).copy(),
            act,
            False,
            out,
        )
        return np.r_[out.res_q, out.res_g, out.res_h[:n_iso], out.res_d.ravel()].copy()

    x0 = np.r_[q, lam, mu[:n_iso], delta.ravel()]
    r0 = residual(x0)
    if ligaments:
        pb = pack_model(bare)
        K.evaluate(pb, alpha, q, lam, np.zeros(1), delta.copy(), act, False, out)
        # both elastic bundles pull (taut), and the isometric ones are off length
        assert np.abs(r0[:5] - out.res_q).max() > 10.0
        assert np.abs(r0[9:11]).min() > 0.1
    K.evaluate(p, alpha, q, lam, mu, delta, act, True, out)
    nn = 9 + n_iso
    step_reduced = np.linalg.solve(out.nmat[:nn, :nn], out.rhs[:nn])
    jac = np.zeros((n, n))
    jac[:5, :5] = out.hqq
    for i in range(n_iso):
        jac[:5, 9 + i] = -out.dh[i]  # the Lagrangian term -mu h
        jac[9 + i, :5] = out.dh[i]
    for k in range(4):
        comp = np.asarray(p[K.P_HORN + 6 * k + 3 : K.P_HORN + 6 * k + 6])
        d = slice(i_d + 3 * k, i_d + 3 + 3 * k)
        jac[:5, 5 + k] = -out.As[k]
        jac[:5, d] = -lam[k] * out.Wms[k].T
        jac[5 + k, :5] = out.As[k]
        jac[5 + k, d] = out.ws[k]
        jac[d, :5] = -lam[k] * comp[:, None] * out.Wms[k]
        jac[d, d] = np.eye(3) - lam[k] * comp[:, None] * out.hds[k]
        jac[d, 5 + k] = -comp * out.ws[k]
        if not act[k]:  # released: the rows lam_k = 0 and delta_k = 0
            jac[5 + k, :] = 0.0
            jac[5 + k, 5 + k] = 1.0
            jac[d, :] = 0.0
            jac[d, d] = np.eye(3)
    fd = np.zeros_like(jac)
    for j in range(n):
        h = 1e-6 * (1.0 if j < 2 or j >= 9 else (10.0 if j < 5 else 100.0))
        xp, xm = x0.copy(), x0.copy()
        xp[j] += h
        xm[j] -= h
        fd[:, j] = (residual(xp) - residual(xm)) / (2 * h)
    scale = np.abs(jac).max(axis=1, keepdims=True) + 1e-12
    assert np.abs((jac - fd) / scale).max() < 1e-6
    step_full = np.linalg.solve(fd, -r0)[:nn]
    np.testing.assert_allclose(
        step_reduced, step_full, rtol=1e-5, atol=1e-6 * np.abs(step_full).max()
    )


def test_solution_satisfies_independent_equilibrium(knee_a):
    flex = np.arange(0, 121, 10.0)
    kin = solve(knee_a, flex)
    assert kin.converged.all()
    for f, fl in enumerate(flex):
        r = reference_residual(knee_a, math.radians(fl), _state(kin, f))
        assert np.abs(r[:3]).max() < 1e-6  # N
        assert np.abs(r[3:5]).max() < 1e-4  # N mm
        assert np.abs(r[5:]).max() < 1e-9  # mm
        assert (kin.contact_forces_n[f] > 0).all()


def test_continuous_path_on_the_real_knee(knee_a):
    flex = np.arange(0, 121, 1.0)
    kin = solve(knee_a, flex)
    assert kin.converged.all() and kin.stable.all()
    steps = np.abs(np.diff(np.c_[kin.adduction_deg, kin.internal_rotation_deg], axis=0))
    assert steps.max() < 1.0  # deg per degree of flexion: no branch jumps
    assert np.abs(np.diff(kin.translation_mm, axis=0)).max() < 1.0  # mm per degree


def test_left_knee_mirrors_right(knee_a):
    from condyle.testing import mirrored_paper_model

    left = mirrored_paper_model(knee_a)
    flex = np.arange(0, 121, 15.0)
    r, lk = solve(knee_a, flex), solve(left, flex)
    assert lk.converged.all()
    assert lk.adduction_deg == pytest.approx(r.adduction_deg, abs=1e-9)
    assert lk.internal_rotation_deg == pytest.approx(r.internal_rotation_deg, abs=1e-9)
    assert lk.translation_mm[:, :2] == pytest.approx(r.translation_mm[:, :2], abs=1e-9)
    assert lk.translation_mm[:, 2] == pytest.approx(-r.translation_mm[:, 2], abs=1e-9)
    assert lk.lateral_shift_mm == pytest.approx(r.lateral_shift_mm, abs=1e-9)


def test_mediolateral_restraint_makes_the_four_contacts_stable(knee_a):
    flex = np.arange(0, 121, 10.0)
    free = solve(knee_a.replace(ml_restraint=MLRestraint(stiffness_n_per_mm=0.0)), flex)
    assert free.converged.all()
    assert not free.stable.any()  # a saddle at every flexion
    assert (free.stiffness_min_n_per_mm < -20).all()
    held = solve(knee_a, flex)
    assert held.stable.all() and (held.stiffness_min_n_per_mm > 20).all()


def _condyle_quadrics(p):
    """Each condyle's quadric matrix and centre from packed paper-mode params."""
    mats = []
    for k in range(2):
        mat, c = np.empty((3, 3)), np.empty(3)
        K.condyle_matrix(p, k, mat, c)
        mats.append((mat, c))
    return mats


def test_stability_matches_brute_force_curvature():
    """For rigid contacts the reduced Hessian is the curvature of the potential along the
    one-dimensional constraint manifold: compare with a second difference along it."""
    from condyle.geometry.frames import jcs_rotation

    m = symmetric_model(rigid=True, ml_stiffness=50.0)
    p = pack_model(m)
    mats = _condyle_quadrics(p)

    def gaps(alpha, q):
        r = jcs_rotation(alpha, q[0], q[1])
        out = []
        for k, h in enumerate(HORN_NAMES):
            x = r @ m.horns[h].position + q[2:]
            mat, c = mats[K.HORN_CONDYLE[k]]
            d = x - c
            out.append(0.5 * (d @ mat @ d - 1) / np.linalg.norm(mat @ d))
        return np.array(out)

    def potential(alpha, q):
        r = jcs_rotation(alpha, q[0], q[1])
        f = jcs_rotation(alpha, 0, 0) @ np.array(m.load.force_n)
        return (
            -f @ q[2:]
            + 0.5 * m.ml_restraint.stiffness_n_per_mm * q[4] ** 2
            - f @ (r @ np.array(m.load.point_mm))
        )

    def project(alpha, q):
        for _ in range(40):
            g = gaps(alpha, q)
            jac = np.array([(gaps(alpha, q + h) - g) / 1e-7 for h in np.eye(5) * 1e-7]).T
            dq = -np.linalg.pinv(jac) @ g
            q = q + dq
            if np.abs(dq).max() < 1e-13:
                break
        return q

    for fl in (10.0, 60.0):
        kin = solve(m, [fl])
        a = math.radians(fl)
        q0 = np.r_[
            math.radians(kin.adduction_deg[0]),
            math.radians(kin.internal_rotation_deg[0]),
            kin.translation_mm[0],
        ]
        g0 = gaps(a, q0)
        jac = np.array([(gaps(a, q0 + h) - g0) / 1e-7 for h in np.eye(5) * 1e-7]).T
        sc = np.diag([1 / 20.0, 1 / 20.0, 1, 1, 1])
        z = np.linalg.svd(jac @ sc)[2][-1]
        eps = 0.05
        v = [potential(a, project(a, q0 + s * eps * (sc @ z))) for s in (-1, 0, 1)]
        curv = (v[0] - 2 * v[1] + v[2]) / eps**2
        assert kin.stiffness_min_n_per_mm[0] == pytest.approx(curv, rel=1e-3, abs=1e-3)


def _meniscus_energy_min(p, mats, r, t, k):
    """min over the horn's displacement d of d^T C^-1 d / 2 with the displaced horn on
    its condyle (``g(R (h + d) + t) = 0``): Newton on the Lagrange conditions
    ``C^-1 d = nu R^T grad g``, ``g = 0``."""
    oh = K.P_HORN + K.HORN_SIZE * k
    h, comp = p[oh : oh + 3], p[oh + 3 : oh + 6]
    mat, c = mats[K.HORN_CONDYLE[k]]

    def gap(d):
        x = r @ (h + d) + t - c
        return 0.5 * (x @ mat @ x - 1.0), r.T @ (mat @ x), r.T @ mat @ mat @ r

    z = np.zeros(4)
    for _ in range(50):
        g, w, hw = gap(z[:3])
        fz = np.r_[z[:3] / comp - z[3] * w, g]
        jz = np.zeros((4, 4))
        jz[:3, :3] = np.diag(1.0 / comp) - z[3] * hw
        jz[:3, 3] = -w
        jz[3, :3] = w
        dz = np.linalg.solve(jz, -fz)
        z += dz
        if np.abs(dz).max() < 1e-14:
            break
    return 0.5 * np.sum(z[:3] ** 2 / comp)


def _solved_energy(m, fl_deg, elastic):
    """The paper model ``m`` solved at ``fl_deg``: (packed params, condyle quadrics,
    flexion rad, kinematics, pose q0 there, ``E(q)``: the load and ML spring's
    potential plus each ``elastic`` horn's least meniscus energy)."""
    from condyle.geometry.frames import jcs_rotation

    p = pack_model(m)
    mats = _condyle_quadrics(p)
    a = math.radians(fl_deg)
    kin = solve(m, [0.0, fl_deg])
    assert kin.converged.all()
    q0 = np.r_[
        np.radians([kin.adduction_deg[1], kin.internal_rotation_deg[1]]),
        kin.translation_mm[1],
    ]
    force = jcs_rotation(a, 0.0, 0.0) @ p[K.P_LOAD : K.P_LOAD + 3]
    point = p[K.P_LOAD + 3 : K.P_LOAD + 6]
    k_ml, neutral = p[K.P_ML], p[K.P_ML + 1]

    def energy(q):
        r = jcs_rotation(a, q[0], q[1])
        e = -force @ (r @ point + q[2:]) + 0.5 * k_ml * (q[4] - neutral) ** 2
        return e + sum(_meniscus_energy_min(p, mats, r, q[2:], k) for k in elastic)

    return p, mats, a, kin, q0, energy


def test_stability_with_elastic_menisci_is_the_curvature_of_the_energy(knee_a):
    """With elastic horns every pose can meet the contacts, so the reduced Hessian is
    the Hessian of ``E(q) = V(q) + sum min_d d^T C^-1 d / 2`` (the menisci at rest on
    the condyles): its least eigenvalue, rotations scaled to arcs at L_SCALE, is the
    reported stiffness. Checked on the real knee against second differences of E."""
    m = knee_a.replace(
        load=JointLoad(force_n=(30.0, 700.0, -20.0), point_mm=(5.0, -8.0, 6.0))
    )
    _, _, _, kin, q0, energy = _solved_energy(m, 40.0, range(4))
    sc = np.array([K.L_SCALE, K.L_SCALE, 1.0, 1.0, 1.0])  # s = (L beta, L gamma, t)
    hs = 0.01  # mm of arc or of translation
    hess = np.zeros((5, 5))
    e0 = energy(q0)
    for i in range(5):
        for j in range(i, 5):
            di, dj = np.eye(5)[i] * hs / sc[i], np.eye(5)[j] * hs / sc[j]
            v = (
                energy(q0 + di + dj)
                - energy(q0 + di - dj)
                - energy(q0 - di + dj)
                + energy(q0 - di - dj)
            ) / (4 * hs * hs)
            hess[i, j] = hess[j, i] = v
    # the gradient of E vanishes at the solved pose (the same equilibrium)
    grad = [
        (energy(q0 + np.eye(5)[i] * hs / sc[i]) - energy(q0 - np.eye(5)[i] * hs / sc[i]))
        / (2 * hs)
        for i in range(5)
    ]
    assert np.abs(grad).max() < 1e-3 * (1.0 + abs(e0))
    kmin = np.linalg.eigvalsh(hess)[0]
    # (second differences within 1e-5 here; a term of the condensation off changes
    # it by 4e-4)
    assert kin.stiffness_min_n_per_mm[1] == pytest.approx(kmin, rel=1e-4)


def test_stability_with_one_rigid_horn_is_the_curvature_on_its_constraint(knee_a):
    """One rigid horn (a constraint row) and three elastic ones: the reported
    stiffness is the least curvature of E (as above) on the 4-D manifold where the
    rigid horn touches its condyle, in the scaled coordinates ``(L beta, L gamma,
    t)``, from second differences in an orthonormal chart of the manifold."""
    from condyle.geometry.frames import jcs_rotation

    rigid = ContactPoint(
        **{
            **{
                f: getattr(knee_a.horns["medial_anterior"], f)
                for f in ("x_mm", "y_mm", "z_mm")
            },
            "stiffness_x_n_per_mm": math.inf,
            "stiffness_y_n_per_mm": math.inf,
            "stiffness_z_n_per_mm": math.inf,
        }
    )
    m = knee_a.replace(horns={**knee_a.horns, "medial_anterior": rigid})
    p, mats, a, kin, q0, energy = _solved_energy(m, 40.0, (1, 2, 3))
    assert (p[K.P_HORN + 3 : K.P_HORN + 6] == 0.0).all()  # packed as rigid
    sinv = np.array([1.0 / K.L_SCALE, 1.0 / K.L_SCALE, 1.0, 1.0, 1.0])

    def gap0(q):
        x = jcs_rotation(a, q[0], q[1]) @ p[K.P_HORN : K.P_HORN + 3] + q[2:]
        mat, c = mats[0]
        return 0.5 * ((x - c) @ mat @ (x - c) - 1.0)

    assert abs(gap0(q0)) < 1e-9
    hg = 1e-6
    nu = np.array(
        [
            (gap0(q0 + hg * sinv * e) - gap0(q0 - hg * sinv * e)) / (2 * hg)
            for e in np.eye(5)
        ]
    )
    nu /= np.linalg.norm(nu)
    z = np.linalg.svd(nu[None, :])[2][1:]  # orthonormal basis of the tangent space

    def on_manifold(y):
        s = z.T @ y
        n = 0.0
        for _ in range(30):
            g = gap0(q0 + sinv * (s + n * nu))
            dg = (gap0(q0 + sinv * (s + (n + 1e-7) * nu)) - g) / 1e-7
            n -= g / dg
            if abs(g) < 1e-15:
                break
        return energy(q0 + sinv * (s + n * nu))

    hs = 0.01
    hess = np.zeros((4, 4))
    for i in range(4):
        for j in range(i, 4):
            di, dj = np.eye(4)[i] * hs, np.eye(4)[j] * hs
            hess[i, j] = hess[j, i] = (
                on_manifold(di + dj)
                - on_manifold(di - dj)
                - on_manifold(-di + dj)
                + on_manifold(-di - dj)
            ) / (4 * hs * hs)
    kmin = np.linalg.eigvalsh(hess)[0]
    assert kin.stiffness_min_n_per_mm[1] == pytest.approx(kmin, rel=1e-4)


def test_soft_menisci_fold_and_are_reported(knee_a):
    """At 200 N/mm the menisci let the knee A branch fold near 50 degrees: the stiffness
    of the reduced Hessian falls towards zero, then no equilibrium continues it."""
    flex = np.arange(0, 121, 2.0)
    soft = solve(model_from_geometry_like(knee_a, 200.0), flex)
    assert soft.converged[0] and not soft.converged.all()
    first = int(np.flatnonzero(~soft.converged)[0])
    assert 30.0 <= flex[first] <= 70.0
    assert soft.status[first] == K.ST_FOLD
    assert "no equilibrium" in soft.messages[first]
    assert (soft.status[first + 1 :] == K.ST_AFTER_FOLD).all()
    assert np.isnan(soft.internal_rotation_deg[first:]).all()  # no silent numbers
    k = soft.stiffness_min_n_per_mm[:first]
    assert k[-1] < 0.5 * k[0]  # losing stiffness on the way to the fold
    # the default (1000 N/mm) does not fold on this knee
    assert solve(knee_a, flex).converged.all()


def test_impossible_geometry_reported_per_frame():
    m = symmetric_model(rigid=True)
    horns = dict(m.horns)
    for h in ("medial_anterior", "lateral_anterior"):
        p = horns[h]
        horns[h] = ContactPoint(
            x_mm=70.0,
            y_mm=p.y_mm,
            z_mm=p.z_mm,
            stiffness_x_n_per_mm=np.inf,
            stiffness_y_n_per_mm=np.inf,
            stiffness_z_n_per_mm=np.inf,
        )
    kin = solve(m.replace(horns=horns), [0.0, 10.0])  # chord longer than the ellipse
    assert not kin.converged.any()
    assert set(kin.status) == {K.ST_BAD_START}
    assert "reference pose" in kin.messages[0]
    df = kin.to_dataframe()
    assert df["status"].tolist() == ["bad_start", "bad_start"]
    assert df["internal_rotation_deg"].isna().all()


def test_batch_equals_one_at_a_time(knee_a):
    rng = np.random.default_rng(2)
    models = [
        knee_a.with_params(
            **{
                "lateral.a_mm": knee_a.lateral.a_mm + rng.uniform(-1, 1),
                "medial.yc_mm": knee_a.medial.yc_mm + rng.uniform(-1, 1),
            }
        )
        for _ in range(6)
    ] + [symmetric_model()]
    flex = np.arange(0, 91, 5.0)
    batch = solve_batch(models, flex)
    for i, m in enumerate(models):
        one = solve(m, flex)
        assert np.array_equal(
            batch[i].internal_rotation_deg, one.internal_rotation_deg, equal_nan=True
        )
        assert np.array_equal(batch[i].status, one.status)


def test_dataframe_columns_and_bad_arguments(knee_a):
    kin = solve(knee_a, [0.0, 10.0])
    df = kin.to_dataframe()
    for col in (
        "flexion_deg",
        "adduction_deg",
        "internal_rotation_deg",
        "tx_mm",
        "ty_mm",
        "tz_mm",
        "converged",
        "stable",
        "force_medial_anterior_n",
        "delta_lateral_posterior_x_mm",
        "status",
    ):
        assert col in df.columns
    with pytest.raises(ValueError, match="NaN"):
        solve(knee_a, [0.0, np.nan])
    with pytest.raises(ValueError, match="non-empty"):
        solve(knee_a, [])
    with pytest.raises(TypeError):
        solve("knee", [0.0])
