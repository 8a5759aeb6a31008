"""An independent formulation of the ligament knee's frame equations, in plain numpy.

The compiled solver (:mod:`condyle.solver._sliding`) minimises a potential in the joint
coordinates, with each contact point found as the ellipsoid's support point. This
module writes the same physics as forces and moments on the tibia, from the model
dataclasses and :mod:`condyle.geometry.frames`, sharing no code with the kernel:

* each contact: the deepest point of the condyle below the plateau along the
  plateau's normal, found by maximising, over the ellipsoid's lower sheet (a quadratic
  in ``y`` at given ``(x, z)``; Nelder-Mead), the normal distance below the height
  field (each point's foot point by ``scipy.optimize.root``); the tibia receives
  ``-Kc d^2 n`` (``n`` the unit normal at the foot point, tibial frame) at that point;
* each bundle: ``f(L)`` along the straight line from its tibial end (or tibial via
  point) to its femoral end (or femoral via point), applied at the tibial end;
* each meniscus: ``k P (c - a)`` (``P`` the tibial transverse plane, ``c`` the condyle
  centre, ``a`` the meniscus centre) at the condyle centre;
* the load and the mediolateral spring as in :mod:`condyle.solver.reference`;

and equilibrium as the net force (femoral frame) and the net moment about the tibial
origin projected on the floating axis and the tibial axis, plus the generalised
moments: five equations. Slow (a few residuals per second per frame): used for
cross-checks and as the naive per-frame baseline of ``benchmarks/ligament_knee.py``
(``scipy.optimize.root``, finite-difference Jacobian). Right knees.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize, root

from condyle.geometry.frames import jcs_rotation
from condyle.model.model import COMPARTMENTS, KneeModel

__all__ = ["reference_residual", "reference_solve_frame"]


def _law(eps: float, k: float, et: float) -> float:
    if eps <= 0:
        return 0.0
    return 0.5 * k * eps * eps / et if eps < et else k * (eps - 0.5 * et)


def _deepest(cond, plat, r, t):
    """Deepest point (tibial frame) of the condyle below the plateau and the slopes."""
    th = math.radians(cond.theta_deg)
    u = np.array([math.cos(th), math.sin(th), 0.0])
    v = np.array([-math.sin(th), math.cos(th), 0.0])
    w = np.array([0.0, 0.0, 1.0])
    axes_f = np.column_stack([u, v, w])  # femoral frame
    a_f = axes_f @ np.diag([cond.a_mm**-2, cond.b_mm**-2, cond.c_mm**-2]) @ axes_f.T
    a_t = r.T @ a_f @ r
    c_t = r.T @ (np.array([cond.xc_mm, cond.yc_mm, cond.z_mm]) - t)

    def lower(xz):
        dx, dz = xz[0] - c_t[0], xz[1] - c_t[2]
        qa = a_t[1, 1]
        qb = a_t[0, 1] * dx + a_t[1, 2] * dz
        qc = a_t[0, 0] * dx * dx + 2 * a_t[0, 2] * dx * dz + a_t[2, 2] * dz * dz - 1.0
        disc = qb * qb - qa * qc
        if disc < 0:
            return None
        return c_t[1] + (-qb - math.sqrt(disc)) / qa

    def foot(pnt, guess):
        """The foot point (x, z) of ``pnt`` on the plateau and the signed normal
        distance of ``pnt`` above it."""

        def eqs(f):
            hx, hz = _slopes(plat, f[0], f[1])
            lam = pnt[1] - float(plat.height(f[0], f[1]))
            return [pnt[0] - f[0] + hx * lam, pnt[2] - f[1] + hz * lam]

        sol = root(eqs, guess, method="hybr", options={"xtol": 1e-13})
        hx, hz = _slopes(plat, *sol.x)
        lam = pnt[1] - float(plat.height(*sol.x))
        return sol.x, lam * math.sqrt(1.0 + hx * hx + hz * hz)

    def gap(xz):
        y = lower(xz)
        if y is None:
            return 1e3 + float(np.hypot(xz[0] - c_t[0], xz[1] - c_t[2]))
        return foot(np.array([xz[0], y, xz[1]]), xz)[1]

    res = minimize(
        gap,
        np.array([c_t[0], c_t[2]]),
        method="Nelder-Mead",
        options={"xatol": 1e-11, "fatol": 1e-14, "maxiter": 20000},
    )
    # polished by Newton's method on the gap's stationarity (central differences)
    xz = res.x.copy()
    h = 1e-4
    for _ in range(8):
        g1 = np.array([(gap(xz + e) - gap(xz - e)) / (2 * h) for e in np.eye(2) * h])
        hh = np.array(
            [
                [
                    (
                        gap(xz + ei + ej)
                        - gap(xz + ei - ej)
                        - gap(xz - ei + ej)
                        + gap(xz - ei - ej)
                    )
                    / (4 * h * h)
                    for ej in np.eye(2) * h
                ]
                for ei in np.eye(2) * h
            ]
        )
        step = np.linalg.solve(hh, -g1)
        xz = xz + step
        if np.abs(step).max() < 1e-12:
            break
    x, z = xz
    p = np.array([x, lower(xz), z])
    f, dist = foot(p, xz)
    hx, hz = _slopes(plat, *f)
    return p, -float(dist), hx, hz


def _slopes(plat, x, z):
    dx, dz = x - plat.x0_mm, z - plat.z0_mm
    hx = plat.slope_sagittal + plat.curvature_sagittal_per_mm * dx
    hx += plat.curvature_twist_per_mm * dz
    hz = plat.slope_frontal + plat.curvature_twist_per_mm * dx
    hz += plat.curvature_frontal_per_mm * dz
    return hx, hz


def _bundle(xf, xt, wrap, r, t):
    """Length of a bundle from ``xf`` to ``xt`` (femoral frame), the unit direction of
    its pull on the tibia and the point it acts at. A wrapped bundle (the wrap
    geometry of :mod:`condyle.solver._wrap`, run interpreted) pulls along its end
    tangent: on a femoral obstacle the tibial insertion towards the obstacle; on a
    tibial one the tibia and its obstacle together, as the femur's pull reversed at
    the femoral insertion."""
    d = xf - xt
    ln = float(np.linalg.norm(d))
    if wrap[0] == 0.0:
        return ln, d / ln, xt
    from condyle.solver.sliding import solve_wrap

    if wrap[1] == 0.0:
        m, fixed = xt, xf
    else:
        m, fixed = r.T @ (xf - t), r.T @ (xt - t)
    ln, u, _, _, _ = solve_wrap(wrap, m, fixed)  # u = dL/dm in the obstacle's body
    if wrap[1] == 0.0:
        return ln, -u, xt
    return ln, r @ u, xf


def reference_residual(model: KneeModel, flexion_deg: float, q) -> np.ndarray:
    """The five equilibrium residuals (N, N mm) at ``q = (adduction rad, internal
    rotation rad, tx, ty, tz mm)``."""
    from condyle.solver._pack_contact import contact_stiffness
    from condyle.solver.sliding import ligament_layout

    if model.side != "right" or model.contact != "ligament":
        raise ValueError("the reference handles right ligament-mode knees")
    if model.cartilage.patch_spacing_mm > 0.0:
        raise ValueError(
            "the reference handles the point contact (cartilage.patch_spacing_mm = 0); "
            "the patch contact is checked by its known answers and differences "
            "(tests/solver/test_patch_contact.py)"
        )
    a = math.radians(flexion_deg)
    b, g = float(q[0]), float(q[1])
    t = np.asarray(q[2:5], float)
    r = jcs_rotation(a, b, g, "right")
    force = np.zeros(3)
    moment = np.zeros(3)

    def apply(f_fem, p_fem):
        nonlocal force, moment
        force = force + f_fem
        moment = moment + np.cross(p_fem - t, f_fem)

    kc = contact_stiffness(model)
    for k in COMPARTMENTS:
        p, d, hx, hz = _deepest(getattr(model, k), model.plateaus[k], r, t)
        if d > 0:
            n = np.array([-hx, 1.0, -hz]) / math.sqrt(1.0 + hx * hx + hz * hz)
            f_t = -kc[k] * d * d * n
            apply(r @ f_t, r @ p + t)
        men = model.menisci.get(k)
        if men is not None and men.stiffness_n_per_mm > 0:
            c = getattr(model, k)
            y = r.T @ (np.array(c.flexion_facet_centre_mm()) - t)
            e = np.array([y[0] - men.x_mm, 0.0, y[2] - men.z_mm])
            apply(r @ (men.stiffness_n_per_mm * e), r @ y + t)
    lay = ligament_layout(model)
    for i in range(len(lay["names"])):
        xt = r @ lay["tibia"][i] + t
        ln, pull, at = _bundle(lay["femur"][i], xt, lay["wrap"][i], r, t)
        eps = (ln + lay["extra_mm"][i]) / lay["slack_mm"][i] - 1.0
        f = _law(eps, lay["stiffness_n"][i], lay["transition_strain"][i])
        if f > 0:
            apply(f * pull, at)
    rz = jcs_rotation(a, 0.0, 0.0, "right")
    apply(rz @ np.array(model.load.force_n), r @ np.array(model.load.point_mm) + t)
    kml = model.ml_restraint.stiffness_n_per_mm
    force = force + np.array([0.0, 0.0, -kml * (t[2] - model.ml_restraint.neutral_mm)])
    e1 = np.array([0.0, 0.0, 1.0])
    e3 = r[:, 1]
    e2 = np.cross(e3, e1)
    e2 /= np.linalg.norm(e2)
    return np.array(
        [
            *force,
            moment @ e2 + model.load.adduction_moment_nmm,
            moment @ e3 + model.load.internal_rotation_moment_nmm,
        ]
    )


def reference_solve_frame(model: KneeModel, flexion_deg: float, q0):
    """``scipy.optimize.root`` (hybr) on :func:`reference_residual` from ``q0``;
    returns (q, converged)."""
    sc = np.array([20.0, 20.0, 1.0, 1.0, 1.0])

    def fun(x):
        return reference_residual(model, flexion_deg, x / sc) / np.array(
            [1.0, 1.0, 1.0, 20.0, 20.0]
        )

    sol = root(fun, np.asarray(q0, float) * sc, method="hybr", options={"xtol": 1e-12})
    return sol.x / sc, bool(sol.success)
