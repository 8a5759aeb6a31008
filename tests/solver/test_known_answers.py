"""Known answers of the solver's physics that do not come from the solver itself.

The independent reference (:mod:`condyle.solver.reference`) consumes the same packed
model as the kernel, so it cannot notice a wrong constitutive input (a compliance of
1.2 / k instead of 1 / k, say). These tests take the numbers straight from the model's
fields and from the geometry of its ellipsoids.
"""

import math

import numpy as np
import pytest

from condyle._paths import repo_root
from condyle.geometry.frames import jcs_rotation
from condyle.model import HORN_NAMES, load_model
from condyle.solver import gs_translations, solve
from condyle.testing import symmetric_model

ROOT = repo_root()


def _normal(condyle, x):
    """Outward unit normal of a condyle's ellipsoid at ``x`` (femoral frame)."""
    th = math.radians(condyle.theta_deg)
    u = np.array([math.cos(th), math.sin(th), 0.0])
    v = np.array([-math.sin(th), math.cos(th), 0.0])
    w = np.array([0.0, 0.0, 1.0])
    r = x - np.array([condyle.xc_mm, condyle.yc_mm, condyle.z_mm])
    g = (r @ u) / condyle.a_mm**2 * u + (r @ v) / condyle.b_mm**2 * v
    g = g + (r @ w) / condyle.c_mm**2 * w
    return g / np.linalg.norm(g)


def _on_surface(condyle, x):
    th = math.radians(condyle.theta_deg)
    r = x - np.array([condyle.xc_mm, condyle.yc_mm, condyle.z_mm])
    cu = r[0] * math.cos(th) + r[1] * math.sin(th)
    cv = -r[0] * math.sin(th) + r[1] * math.cos(th)
    return (
        (cu / condyle.a_mm) ** 2 + (cv / condyle.b_mm) ** 2 + (r[2] / condyle.c_mm) ** 2
    )


@pytest.mark.parametrize("side", ["right", "left"])
def test_meniscus_displacement_is_force_over_stiffness(side):
    """Each meniscal point is a spring: its displacement is ``lambda n_i / k_i`` per
    tibial direction, with ``n`` the condyle's outward normal at the contact (in the
    tibial frame) and ``k_i`` the model's stiffness fields, here anisotropic."""
    m = load_model(ROOT / "studies/models/knee_a.toml")
    m = m.with_params(
        **{
            "horns.medial_anterior.stiffness_x_n_per_mm": 500.0,
            "horns.medial_posterior.stiffness_y_n_per_mm": 800.0,
            "horns.lateral_posterior.stiffness_z_n_per_mm": 2500.0,
        }
    )
    if side == "left":
        m = symmetric_model(side="left")  # a left knee: mirrored in the solver
    flex = np.array([0.0, 20.0, 45.0])
    kin = solve(m, flex)
    assert kin.converged.all() and kin.active.all()
    for f in range(len(flex)):
        r = jcs_rotation(
            math.radians(flex[f]),
            math.radians(kin.adduction_deg[f]),
            math.radians(kin.internal_rotation_deg[f]),
            m.side,
        )
        for k, h in enumerate(HORN_NAMES):
            cp = m.horns[h]
            stiff = np.array(
                [
                    cp.stiffness_x_n_per_mm,
                    cp.stiffness_y_n_per_mm,
                    cp.stiffness_z_n_per_mm,
                ]
            )
            cond = m.medial if h.startswith("medial") else m.lateral
            x = kin.contact_points_mm[f, k]
            lam = kin.contact_forces_n[f, k]
            delta = kin.meniscus_displacement_mm[f, k]
            assert lam > 0
            # the displaced point, carried by the tibia, is the contact point ...
            p = np.array([cp.x_mm, cp.y_mm, cp.z_mm])
            assert r @ (p + delta) + kin.translation_mm[f] == pytest.approx(x, abs=1e-9)
            # ... on the condyle's surface ...
            assert _on_surface(cond, x) == pytest.approx(1.0, abs=1e-9)
            # ... and the spring force k (.) delta is the contact force along the normal
            n_tib = r.T @ _normal(cond, x)
            assert stiff * delta == pytest.approx(lam * n_tib, rel=1e-8, abs=1e-8)
            assert np.linalg.norm(stiff * delta) == pytest.approx(lam, rel=1e-9)


def test_contact_forces_balance_the_load():
    """Quasi-static equilibrium of forces: the contact forces (along the condyles'
    normals, femoral frame) plus the load and the mediolateral spring sum to zero."""
    m = load_model(ROOT / "studies/models/knee_a.toml")
    flex = np.array([0.0, 30.0, 60.0])
    kin = solve(m, flex)
    assert kin.converged.all()
    for f in range(len(flex)):
        total = np.zeros(3)
        for k, h in enumerate(HORN_NAMES):
            cond = m.medial if h.startswith("medial") else m.lateral
            # the femur pushes the tibia along the outward normal of the condyle
            total += kin.contact_forces_n[f, k] * _normal(
                cond, kin.contact_points_mm[f, k]
            )
        # the load: 700 N along the tibial axis of the flexed reference pose
        a = math.radians(flex[f])
        load = 700.0 * np.array([math.sin(a), math.cos(a), 0.0])
        spring = np.array(
            [0.0, 0.0, -m.ml_restraint.stiffness_n_per_mm * kin.translation_mm[f, 2]]
        )
        assert total + load + spring == pytest.approx(np.zeros(3), abs=1e-6)


def test_gs_translations_are_the_floating_axis_decomposition():
    """``t = q1 e1 + q2 e2 + q3 e3`` with Grood & Suntay's non-orthogonal axes: built
    from known components, the decomposition returns them (projections would not)."""
    rng = np.random.default_rng(4)
    a = rng.uniform(0, math.radians(120), 50)
    b = rng.uniform(-math.radians(20), math.radians(20), 50)
    q = rng.uniform(-30, 30, (50, 3))
    e1 = np.array([0.0, 0.0, 1.0])
    e3 = np.stack([np.sin(a) * np.cos(b), np.cos(a) * np.cos(b), np.sin(b)], axis=1)
    e2 = np.cross(e3, e1)
    e2 /= np.linalg.norm(e2, axis=1)[:, None]
    t = q[:, :1] * e1 + q[:, 1:2] * e2 + q[:, 2:3] * e3
    shift, drawer, comp = gs_translations(t, a, b)
    assert np.c_[shift, drawer, comp] == pytest.approx(q, abs=1e-9)
    # the plain projections t . e1, t . e3 differ by sin(b) times the other component
    proj = t[:, 2]
    assert np.max(np.abs(proj - q[:, 0])) > 1.0


def test_kinematics_table_and_study_table_agree():
    """The same model solved by ``solve`` and by the study runner gives the same
    columns (one definition of the outputs) and the same numbers."""
    from condyle.study.runner import solve_cases

    m = load_model(ROOT / "studies/models/knee_a.toml")
    flex = np.array([0.0, 10.0, 25.0])
    kin = solve(m, flex).to_dataframe()
    df = solve_cases(
        m,
        ["lateral.a_mm"],
        np.array([[m.lateral.a_mm]]),
        [0],
        [""],
        np.array([-1]),
        np.array([1]),
        flex,
        None,
    )
    shared = [c for c in kin.columns if c in df.columns]
    assert len(shared) >= 30
    for c in shared:
        if kin[c].dtype.kind == "f":
            assert df[c].to_numpy() == pytest.approx(kin[c].to_numpy(), abs=1e-12), c
        else:
            assert list(df[c]) == list(kin[c]), c
