"""An independent formulation of the frame equations, in plain numpy (Newton-Euler form).

The compiled solver writes equilibrium as the stationarity of a Lagrangian in the joint
coordinates. This module writes the same physics directly as forces and moments on the
tibia, from the model dataclasses and :mod:`condyle.geometry.frames`, sharing no code
with the kernel:

* net force ``F + sum_k lam_k n_k - k_ml (tz - n) e_z + sum ligament forces = 0``;
* net moment about the tibial origin, projected on the floating axis ``e2`` and the
  tibial axis ``e3`` (the axes of the free rotations), plus the applied generalised
  moments, ``= 0`` (the flexion moment about ``e1`` is the reaction to the imposed
  flexion);
* contact ``g_k = 0`` and meniscus ``delta_k - lam_k C_k R^T n_k = 0``,

with ``n_k`` the gradient of the first-order distance ``g = G/|grad G|`` at the contact
point (the unit outward normal there). It is slow and used for cross-checks and as the
naive per-frame baseline of ``benchmarks/solver.py`` (``scipy.optimize.root`` with a
finite-difference Jacobian). Right knees, all contacts active, no isometric fibres.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import root

from condyle.geometry.frames import jcs_rotation
from condyle.model.model import HORN_NAMES, KneeModel

__all__ = ["reference_residual", "reference_solve_frame"]

_CONDYLE_OF = {
    "medial_anterior": "medial",
    "medial_posterior": "medial",
    "lateral_anterior": "lateral",
    "lateral_posterior": "lateral",
}


def _ellipsoid(c):
    th = math.radians(c.theta_deg)
    rot = np.array(
        [
            [math.cos(th), -math.sin(th), 0.0],
            [math.sin(th), math.cos(th), 0.0],
            [0.0, 0.0, 1.0],
        ]
    )
    m = rot @ np.diag([1 / c.a_mm**2, 1 / c.b_mm**2, 1 / c.c_mm**2]) @ rot.T
    return m, np.array([c.xc_mm, c.yc_mm, c.z_mm])


def _g_and_normal(x, m, centre):
    d = x - centre
    grad_big = m @ d
    big = 0.5 * (d @ grad_big - 1.0)
    s = np.linalg.norm(grad_big)
    g = big / s
    # grad (G/s) = grad G / s - G grad s / s^2, grad s = M grad G / s
    n = grad_big / s - big * (m @ grad_big) / s**3
    return g, n


def reference_residual(model: KneeModel, flexion_rad: float, x: np.ndarray) -> np.ndarray:
    """The 21 residuals at ``x = (beta, gamma, t(3), lam(4), delta(4x3))``."""
    if model.side != "right":
        raise ValueError("the reference residual handles right knees")
    if any(lg.isometric for lg in model.ligaments):
        raise ValueError("the reference residual has no isometric fibres")
    beta, gamma = x[0], x[1]
    t = x[2:5]
    lam = x[5:9]
    delta = x[9:21].reshape(4, 3)
    r = jcs_rotation(flexion_rad, beta, gamma, "right")
    rz = jcs_rotation(flexion_rad, 0.0, 0.0, "right")
    e1 = np.array([0.0, 0.0, 1.0])
    e3 = r[:, 1]
    e2 = np.cross(e3, e1)
    e2 /= np.linalg.norm(e2)
    f_load = rz @ np.asarray(model.load.force_n)
    x_load = r @ np.asarray(model.load.point_mm) + t
    force = f_load.copy()
    moment = np.cross(x_load - t, f_load)
    force[2] -= model.ml_restraint.stiffness_n_per_mm * (
        t[2] - model.ml_restraint.neutral_mm
    )
    t0 = np.asarray(model.reference_translation_mm)
    for lg in model.ligaments:
        xf = np.asarray(lg.femur_mm)
        xt = r @ np.asarray(lg.tibia_mm) + t
        l_ref = np.linalg.norm(xf - (np.asarray(lg.tibia_mm) + t0))
        l0 = l_ref / (1.0 + lg.reference_strain)
        length = np.linalg.norm(xf - xt)
        eps = (length - l0) / l0
        el = lg.linear_strain
        if eps <= 0:
            fmag = 0.0
        elif eps <= 2 * el:
            fmag = 0.25 * lg.stiffness_n * eps**2 / el
        else:
            fmag = lg.stiffness_n * (eps - el)
        fl = fmag * (xf - xt) / length
        force += fl
        moment += np.cross(xt - t, fl)
    gaps = np.empty(4)
    men = np.empty((4, 3))
    conds = {n: _ellipsoid(getattr(model, n)) for n in ("medial", "lateral")}
    for k, h in enumerate(HORN_NAMES):
        cp = model.horns[h]
        p = cp.position + delta[k]
        xk = r @ p + t
        m, centre = conds[_CONDYLE_OF[h]]
        g, n = _g_and_normal(xk, m, centre)
        gaps[k] = g
        fk = lam[k] * n
        force += fk
        moment += np.cross(xk - t, fk)
        men[k] = delta[k] - lam[k] * np.asarray(cp.compliance) * (r.T @ n)
    m2 = moment @ e2 + model.load.adduction_moment_nmm
    m3 = moment @ e3 + model.load.internal_rotation_moment_nmm
    return np.concatenate([force, [m2, m3], gaps, men.ravel()])


def reference_solve_frame(
    model: KneeModel, flexion_rad: float, x0: np.ndarray, tol: float = 1e-12
):
    """Solve one frame with ``scipy.optimize.root`` (hybr, finite-difference Jacobian)."""
    fscale = max(1.0, float(np.linalg.norm(model.load.force_n)))
    scale = np.r_[np.full(3, fscale), np.full(2, fscale * 20.0), np.ones(4), np.ones(12)]

    def fun(x):
        return reference_residual(model, flexion_rad, x) / scale

    return root(fun, x0, method="hybr", tol=tol)
