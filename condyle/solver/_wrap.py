"""Ligament paths wrapped over obstacles: a cylinder (closed form) and an ellipsoid
(geodesic shooting), each in the obstacle's own frame.

A bundle from ``p`` to ``s`` that meets a convex obstacle takes the shortest path that
does not enter it: a straight segment from ``p`` to the tangent point ``t1``, a geodesic
of the obstacle's surface from ``t1`` to ``t2``, and a straight segment from ``t2`` to
``s`` (the obstacle-set method; OpenSim's ``quadrant = "all"``: either side). The path
wraps exactly when the straight segment ``p -> s`` passes through the obstacle; then
the three pieces meet tangentially, and by the envelope theorem the length's gradient
with respect to an end is the unit tangent there: ``dL/dp = (p - t1) / |p - t1|`` and
``dL/ds = (s - t2) / |s - t2|`` (exact: the tangent points are where the length is
stationary). The length is C1 where the wrap starts or ends.

* **Cylinder** (axis ``z``, radius ``r``, unbounded): in the cross-section the path is
  the two tangent segments and the arc between the tangent points on the side the
  straight line passes, of length ``l_p = sqrt(|p_xy|^2 - r^2) + r dtheta +
  sqrt(|s_xy|^2 - r^2)``; unrolled, the axial coordinate changes linearly along it, so
  ``L = sqrt(l_p^2 + (s_z - p_z)^2)`` (a helix on the surface).
* **Ellipsoid** (semi-axes ``a, b, c`` on the local axes; ``A = diag(1/a^2, 1/b^2,
  1/c^2)``): no closed form. The geodesic ``x'' = -(x'.A x' / |A x|^2) A x`` is
  integrated by classical Runge-Kutta in arc length (each step projected back onto the
  surface and its tangent plane) from ``t1`` in the direction ``d1`` for a length
  ``l``; the four unknowns (``t1`` in a chart of the surface, the angle of ``d1`` in
  the tangent plane, ``l``) solve the four tangency conditions (each straight segment
  in its tangent plane and along the geodesic's end direction) by Newton's method
  with a forward-difference Jacobian, warm-started from the last solution.
  ``tests/solver/test_wrap.py`` checks the length against a dense polyline geodesic.
  The Hessian's Jacobian takes its length column from the geodesic continued one
  step past its end (the near end's residuals do not depend on the length).
* **Slack bundles** skip the path: the shortest path outside a convex obstacle is
  1-Lipschitz in an end moved along a segment that clears the obstacle, so the last
  exact length plus the distance the end has moved bounds the length from above
  (:func:`slack_bound`); a bundle whose bound is below its slack length carries no
  force and needs no solve. On the Lenhart knee's passive path about half the
  wrapped bundles' evaluations are skipped so; the answers are those of the full
  solve to 7e-10 (rad, mm).

All lengths in mm. Nothing here knows about the knee: :mod:`condyle.solver._sliding`
maps the ligament ends into the obstacle's frame and back.
"""

from __future__ import annotations

import math

from condyle._numba import jit
from condyle.solver._linalg import inverse
from condyle.solver._wrap_paths import (
    CD_STEP,
    E_B1,
    E_B2,
    E_D2,
    E_DZ,
    E_DZOK,
    E_LEN,
    E_P,
    E_RES,
    E_T1,
    E_T2,
    FD_STEP,
    GEO_STEPS,
    STATE_SIZE,
    _residuals,
    cylinder_wrap,
    ellipsoid_wrap,
    end_residuals,
    geodesic,
    make_ellipsoid_ws,
    slack_anchor,
    slack_bound,
)

__all__ = [
    "GEO_STEPS",
    "STATE_SIZE",
    "cylinder_hessian",
    "cylinder_wrap",
    "ellipsoid_hessian",
    "ellipsoid_wrap",
    "make_ellipsoid_ws",
    "slack_anchor",
    "slack_bound",
    "straight_hessian",
]


# ------------------------------------------------------------------ second derivatives
@jit
def straight_hessian(u, length, hg):
    """``d u / d p`` of a straight path (``u`` the unit vector from the far end to
    ``p``): ``(I - u u^T) / L``."""
    for i in range(3):
        for j in range(3):
            hg[i, j] = ((1.0 if i == j else 0.0) - u[i] * u[j]) / length


@jit
def cylinder_hessian(p, s, r, hg, pt, up, us):
    """``d (dL/dp) / d p`` of the cylinder wrap by central differences of the closed
    form (step ``CD_STEP``; the closed form is smooth while the wrap holds); ``pt``,
    ``up``, ``us`` (3) are scratch."""
    for k in range(3):
        for i in range(3):
            pt[i] = p[i]
        pt[k] = p[k] + CD_STEP
        cylinder_wrap(pt, s, r, up, us)
        for i in range(3):
            hg[i, k] = up[i]
        pt[k] = p[k] - CD_STEP
        cylinder_wrap(pt, s, r, up, us)
        for i in range(3):
            hg[i, k] = (hg[i, k] - up[i]) / (2.0 * CD_STEP)
    _symmetrise(hg)


@jit
def _symmetrise(a):
    for i in range(3):
        for j in range(i + 1, 3):
            v = 0.5 * (a[i, j] + a[j, i])
            a[i, j] = v
            a[j, i] = v


@jit
def ellipsoid_hessian(p, s, ax, st, jinv, steps, hg, ws):
    """``d (dL/dp) / d p`` of the ellipsoid wrap at the solution held in ``st`` (the
    chart recentred there by :func:`ellipsoid_wrap`, so the unknowns are ``z = (0, 0,
    0, l)``). The implicit function theorem on the tangency residuals ``r(z, p) = 0``:
    ``dz/dp = -J^-1 dr/dp``, with ``dr/dp`` only in the first two rows (``-n1 / l1``
    and ``-(n1 x d1) / l1``), moves the tangent point by ``dt1 = B1 dz_0 + B2 dz_1``;
    then ``d u / d p = (I - u u^T) (I - dt1/dp) / l1``. ``J`` by forward differences
    (step ``FD_STEP``: about 1e-7 relative, which the test bounds); its inverse goes to
    ``jinv`` for the next chord solve. False when ``J`` is singular."""
    vec, rows, jac, lu = ws
    z, res, rt, zt, dz = vec[0], vec[1], vec[2], vec[3], vec[4]
    w, geo = rows[:8], rows[8:]
    z[0], z[1], z[2], z[3] = 0.0, 0.0, 0.0, st[E_LEN]
    for i in range(4):
        res[i] = st[E_RES + i]  # the solve's last residuals: the same geometry
    for j in range(3):
        for k in range(4):
            zt[k] = z[k]
        zt[j] += FD_STEP
        _residuals(p, s, st, zt, ax, steps, rt, w, geo)
        for i in range(4):
            jac[i, j] = (rt[i] - res[i]) / FD_STEP
    # the length's column: the geodesic continued by one step from its end (the near
    # end's residuals do not depend on the length)
    hj = FD_STEP * max(1.0, st[E_LEN])
    geodesic(st[E_T2 : E_T2 + 3], st[E_D2 : E_D2 + 3], hj, ax, 1, w[4], w[5])
    end_residuals(s, w[4], w[5], ax, w[6], w[7], rt)
    jac[0, 3] = jac[1, 3] = 0.0
    jac[2, 3] = (rt[2] - res[2]) / hj
    jac[3, 3] = (rt[3] - res[3]) / hj
    # the solution's geometry from the recentred chart: t1, d1 = B1, n1 = B1 x B2
    t1, d1, n1 = geo[0], geo[1], geo[4]
    for i in range(3):
        t1[i] = st[E_T1 + i]
        d1[i] = st[E_B1 + i]
    b1, b2 = st[E_B1 : E_B1 + 3], st[E_B2 : E_B2 + 3]
    n1[0] = b1[1] * b2[2] - b1[2] * b2[1]
    n1[1] = b1[2] * b2[0] - b1[0] * b2[2]
    n1[2] = b1[0] * b2[1] - b1[1] * b2[0]
    l1 = math.sqrt((p[0] - t1[0]) ** 2 + (p[1] - t1[1]) ** 2 + (p[2] - t1[2]) ** 2)
    u = w[2]
    bn = w[3]
    for i in range(3):
        u[i] = (p[i] - t1[i]) / l1
    bn[0] = n1[1] * d1[2] - n1[2] * d1[1]
    bn[1] = n1[2] * d1[0] - n1[0] * d1[2]
    bn[2] = n1[0] * d1[1] - n1[1] * d1[0]
    dt = w[4:7]  # rows k: dt1/dp_k
    # the inverse, also for the next chord solve
    if not inverse(jac, 4, jinv, lu):
        return False
    for k in range(3):
        # dz/dp_k = J^-1 (n1_k, b_k, 0, 0) / l1
        for i in range(4):
            dz[i] = (jinv[i, 0] * n1[k] + jinv[i, 1] * bn[k]) / l1
            st[E_DZ + 3 * i + k] = dz[i]
        for i in range(3):
            dt[k, i] = st[E_B1 + i] * dz[0] + st[E_B2 + i] * dz[1]
    for k in range(3):
        st[E_P + k] = p[k]
    st[E_DZOK] = 1.0
    for i in range(3):
        for k in range(3):
            # ((I - u u^T) (e_k - dt_k))_i / l1
            v = (1.0 if i == k else 0.0) - dt[k, i]
            v -= u[i] * (u[k] - (u[0] * dt[k, 0] + u[1] * dt[k, 1] + u[2] * dt[k, 2]))
            hg[i, k] = v / l1
    _symmetrise(hg)
    return True
