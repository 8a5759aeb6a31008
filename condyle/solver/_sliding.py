"""Compiled quasi-static solver of the ligament knee (``contact = "ligament"``).

Right-knee convention (left knees are mirrored before packing). With flexion ``alpha``
imposed, the unknowns are the five pose coordinates ``q = (beta, gamma, tx, ty, tz)``
of the paper-mode solver (:mod:`condyle.solver._kernels`): adduction, internal
rotation, and the tibial origin in the femoral frame, with the tibia's rotation
``R = Rz(-alpha) Rx(beta) Ry(gamma)``.

Every element is elastic, so an equilibrium is a stationary point of one potential
``V(q)`` and a stable one is a minimum (the Hessian is positive definite):

* **articular contact**, per compartment: the femoral condyle (an ellipsoid, femoral
  frame) against the plateau (a quadratic height field ``y = h(x, z)``, tibial frame),
  an elastic foundation. The depth ``d`` is the deepest overlap of the ellipsoid below
  the plateau measured along the plateau's normal: the ellipsoid point ``p`` and its
  foot point ``f`` on the plateau with ``p - f`` along the normal ``n(f) ~ (-h_x, 1,
  -h_z)`` and the ellipsoid's outward normal at ``p`` opposite to it, i.e. ``p`` is the
  support point ``c + Q m / sqrt(m^T Q m)`` (``Q = R D^2 R^T``) in the direction ``m =
  (h_x, -1, h_z)`` at ``f``; Newton's method on the foot point's ``(x, z)``. On a
  plane tilted by ``a`` this depth is ``cos a`` times the vertical overlap, and the
  force ``cos^3 a`` times that of the earlier vertical-depth model (which also scaled
  the force by the unnormalised normal): 3.4% less depth and 10% less force at 15 deg.
  The energy is
  ``Kc d^3 / 3`` (force ``Kc d^2`` along the unit normal; ``Kc = pi K sqrt(R1 R2)``
  from the cartilage, see :class:`condyle.model.Cartilage`); lift-off is ``d <= 0``.
  The depth is the largest normal distance of the ellipsoid's points below the
  surface, so by the envelope theorem the generalised force is that of the force
  ``Kc d^2 n(f)`` acting at ``p`` (the femoral material point there), which is exact.
  The contact's Hessian is the symmetric part of forward differences of that exact
  gradient in all five coordinates (it carries the rolling terms a
  fixed-material-point model would miss).
* **ligament bundles** (Blankevoort 1991 in the form of the Lenhart 2015 model):
  ``f = k eps^2 / (2 eps_t)`` for ``0 < eps < eps_t``, ``k (eps - eps_t / 2)`` above,
  ``eps = L / L0 - 1``; straight lines from the femoral insertion to the tibial
  insertion or to a via point, plus the constant length of the via point-to-insertion
  segment (the ITB's path point on the femur), or the shortest path over a wrap
  obstacle fixed in one bone (:mod:`condyle.solver._wrap`: a cylinder in closed form,
  an ellipsoid by geodesic shooting). Gradient analytic (a wrapped path's length has
  the end tangent as gradient); Hessian analytic for straight bundles, and for wrapped
  ones from the length's second derivative in the obstacle's frame (the implicit
  function theorem on the ellipsoid's tangency conditions, central differences of the
  cylinder's closed form).
* **menisci**: a linear spring in the tibial transverse plane on the flexion-facet
  centre (:meth:`condyle.model.Condyle.flexion_facet_centre_mm`), the point the
  condyle turns about as it flexes.
* **load**: the paper mode's conservative load (force fixed in the femoral frame within
  a frame, generalised moments on adduction and rotation) and the mediolateral spring.

Newton's method on ``grad V = 0`` with a Levenberg shift wherever the Hessian is not
positive definite and a backtracking line search on ``V``; continuation along the
flexion grid with a secant predictor, step halving, and jump detection (a fold: the
minimum the path followed has vanished). Stability: the smallest eigenvalue of the
Hessian with rotations scaled to arc lengths at ``L_SCALE`` (N/mm).
"""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.solver import _kernels, _linalg, _meniscus, _patella, _wrap
from condyle.solver.outputs import (
    ST_AFTER_FOLD,
    ST_BAD_START,
    ST_FOLD,
    ST_NO_CONVERGENCE,
    ST_OK,
    ST_UNSTABLE,
)

# The paper solver's rotations, called rather than inlined here: inlined into every
# caller of this module they double its compile time; its point derivatives stay
# inlined (55 calls per evaluation, where a call costs).
rotations = jit(getattr(_kernels.rotations, "py_func", _kernels.rotations))
_point_derivs = jit(
    getattr(_kernels._point_derivs, "py_func", _kernels._point_derivs),
    inline="always",
)

# ---- packed model layout (right-knee convention) -----------------------------------
S_COND = 0  # 2 x [xc, yc, z, a, b, c, theta_rad] (medial, lateral)
COND_SIZE = 7
S_PLAT = 14  # 2 x [x0, z0, y0, sx, sz, kxx, kxz, kzz, Kc]
PLAT_SIZE = 9
S_MEN = 32  # 2 x [x, z, k]
MEN_SIZE = 3
S_LOAD = 38  # [Fx, Fy, Fz (tibial reference frame), Ax, Ay, Az, M_add, M_rot]
S_ML = 46  # [k, neutral]
S_REF = 48  # [tx0, ty0, tz0]
S_FFC = 51  # 2 x [x, y, z]: flexion-facet centres (femoral frame; the menisci's point)
S_FIT = 57  # 2 x [half length, half width]: the plateaus' fitted regions (outputs only)
S_PAT = 61  # offset of the patella's block (:mod:`condyle.solver._patella`), 0: none
S_WEDGE = 62  # offset of the menisci's block (:mod:`condyle.solver._meniscus`), 0: none
S_NLIG = 63
S_LIG = 64  # n x [fx, fy, fz, tx, ty, tz, k, eps_t, L0, L_extra, wrap (18)]
# the wrap: kind (0 none, 1 cylinder, 2 ellipsoid), body (0 femur, 1 tibia), centre (3),
# axes W (9, row-major: x_body = c + W x_local), radii (3; a cylinder's in the first) and
# the geodesic's Runge-Kutta steps (an ellipsoid's; chosen at packing)
L_WRAP = 10
WRAP_NONE, WRAP_CYLINDER, WRAP_ELLIPSOID = 0, 1, 2
LIG_SIZE = 28

# shared with the paper mode's kernels (defined there once)
L_SCALE = _kernels.L_SCALE  # mm: rotations scaled to arc lengths at this radius
MAX_NEWTON = _kernels.MAX_NEWTON
MAX_NEWTON_START = 200
N_HIST = _kernels.N_HIST  # accepted states of the predictor (cubic Lagrange)
TOL_GRAD = 2e-5  # N (scaled gradient), plus the relative part below
H_ROT = 1e-7  # rad: forward-difference step of the contact Hessian's rotation columns
H_TRANS = 1e-6  # mm: the same for its translation columns
# the inner states carried with the pose (``uw``): the contacts' foot points (x, z)
# in rows 0-1, the patella's pose (rotation vector, translation) in rows 2-4, the
# mobile menisci's horn segments' displacements (x, z) in rows 5-8
UW_PATELLA = 2
UW_MENISCUS = UW_PATELLA + _patella.STATE_SIZE // 2
UW_ROWS = UW_MENISCUS + _meniscus.N_SEG
# the per-frame outputs of the patella and the menisci (``extf``)
EXT_PATELLA = 0
EXT_WEDGE = _patella.OUT_SIZE  # each meniscus's contact force (medial, lateral)
EXT_HORN = EXT_WEDGE + 2  # each horn segment's displacement (x, z; kernel frame)
EXT_SIZE = EXT_HORN + 2 * _meniscus.N_SEG


# ------------------------------------------------------------------ elements
@jit
def _blankevoort(eps, k, et):
    """(force, d force / d strain, energy / L0) of the Blankevoort law in the Lenhart
    2015 form: transition strain ``et``, twice the linear strain of the paper mode's
    ``_kernels._blankevoort`` (the one definition of the law)."""
    return _kernels._blankevoort(eps, k, 0.5 * et)


@jit
def _ligaments(params, r, rb, rg, rbb, rbg, rgg, t, g, h, want, forces, sc, wr):
    """Energy of the bundles; adds gradient (want >= 1) and Hessian (want >= 2)."""
    n = int(params[S_NLIG])
    x = sc[2][0]
    p = sc[2][1]
    dx = sc[3]
    ddx = sc[4]
    nd = sc[5][0]
    e = 0.0
    for i in range(n):
        o = S_LIG + LIG_SIZE * i
        if params[o + L_WRAP] != WRAP_NONE:
            ew, f = _wrapped(params, o, i, r, rb, rg, rbb, rbg, rgg, t, g, h, want, wr)
            forces[i] = f
            e += ew
            continue
        p0, p1, p2 = params[o + 3], params[o + 4], params[o + 5]
        # the length first: a slack bundle needs no derivatives
        d0 = r[0, 0] * p0 + r[0, 1] * p1 + r[0, 2] * p2 + t[0] - params[o]
        d1 = r[1, 0] * p0 + r[1, 1] * p1 + r[1, 2] * p2 + t[1] - params[o + 1]
        d2 = r[2, 0] * p0 + r[2, 1] * p1 + r[2, 2] * p2 + t[2] - params[o + 2]
        ls = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        l0 = params[o + 8]
        eps = (ls + params[o + 9]) / l0 - 1.0
        f, df, en = _blankevoort(eps, params[o + 6], params[o + 7])
        forces[i] = f
        e += en * l0
        if want == 0 or f == 0.0:
            continue
        p[0], p[1], p[2] = p0, p1, p2
        _point_derivs(p, r, rb, rg, rbb, rbg, rgg, t, x, dx, ddx)
        n0, n1, n2 = d0 / ls, d1 / ls, d2 / ls
        nd[0] = n0 * dx[0, 0] + n1 * dx[1, 0] + n2 * dx[2, 0]
        nd[1] = n0 * dx[0, 1] + n1 * dx[1, 1] + n2 * dx[2, 1]
        nd[2], nd[3], nd[4] = n0, n1, n2  # dx/dt = I
        for j in range(5):
            g[j] += f * nd[j]
        if want < 2:
            continue
        kax = df / l0
        kg = f / ls
        kd = kax - kg
        # rotation-rotation: dx_a . dx_b; rotation-translation: dx[t, a]; t-t: delta
        for a in range(2):
            for b in range(a, 2):
                dd = dx[0, a] * dx[0, b] + dx[1, a] * dx[1, b] + dx[2, a] * dx[2, b]
                v = kd * nd[a] * nd[b] + kg * dd
                h[a, b] += v
                if b != a:
                    h[b, a] += v
            for b in range(2, 5):
                v = kd * nd[a] * nd[b] + kg * dx[b - 2, a]
                h[a, b] += v
                h[b, a] += v
        for a in range(2, 5):
            h[a, a] += kd * nd[a] * nd[a] + kg
            for b in range(a + 1, 5):
                v = kd * nd[a] * nd[b]
                h[a, b] += v
                h[b, a] += v
        # second derivatives of the point (rotations only): bb, bg, gg
        s0 = f * (n0 * ddx[0, 0] + n1 * ddx[1, 0] + n2 * ddx[2, 0])
        s1 = f * (n0 * ddx[0, 1] + n1 * ddx[1, 1] + n2 * ddx[2, 1])
        s2 = f * (n0 * ddx[0, 2] + n1 * ddx[1, 2] + n2 * ddx[2, 2])
        h[0, 0] += s0
        h[0, 1] += s1
        h[1, 0] += s1
        h[1, 1] += s2
    return e


@jit
def _moving_end(params, o, r, rb, rg, rbb, rbg, rgg, t, m, dm, ddm, cross):
    """The end of bundle ``o`` that moves relative to its wrap obstacle, in the
    obstacle body's frame, with its derivatives: ``dm`` (3, 5), ``ddm`` (3, 3: the
    rotation pairs bb, bg, gg) and ``cross`` (2, 3, 3: d2m_i / d rot_a d t_j). On a
    femoral obstacle that is the tibial insertion ``R p_t + t``; on a tibial one the
    femoral insertion ``R^T (p_f - t)``. Returns the fixed end's offset in ``params``."""
    if params[o + L_WRAP + 1] == 0.0:
        x0, x1, x2 = params[o + 3], params[o + 4], params[o + 5]
        for i in range(3):
            m[i] = r[i, 0] * x0 + r[i, 1] * x1 + r[i, 2] * x2 + t[i]
            dm[i, 0] = rb[i, 0] * x0 + rb[i, 1] * x1 + rb[i, 2] * x2
            dm[i, 1] = rg[i, 0] * x0 + rg[i, 1] * x1 + rg[i, 2] * x2
            ddm[i, 0] = rbb[i, 0] * x0 + rbb[i, 1] * x1 + rbb[i, 2] * x2
            ddm[i, 1] = rbg[i, 0] * x0 + rbg[i, 1] * x1 + rbg[i, 2] * x2
            ddm[i, 2] = rgg[i, 0] * x0 + rgg[i, 1] * x1 + rgg[i, 2] * x2
            for j in range(3):
                dm[i, 2 + j] = 1.0 if i == j else 0.0
                cross[0, i, j] = 0.0
                cross[1, i, j] = 0.0
        return o
    v0, v1, v2 = params[o] - t[0], params[o + 1] - t[1], params[o + 2] - t[2]
    for i in range(3):
        m[i] = r[0, i] * v0 + r[1, i] * v1 + r[2, i] * v2
        dm[i, 0] = rb[0, i] * v0 + rb[1, i] * v1 + rb[2, i] * v2
        dm[i, 1] = rg[0, i] * v0 + rg[1, i] * v1 + rg[2, i] * v2
        ddm[i, 0] = rbb[0, i] * v0 + rbb[1, i] * v1 + rbb[2, i] * v2
        ddm[i, 1] = rbg[0, i] * v0 + rbg[1, i] * v1 + rbg[2, i] * v2
        ddm[i, 2] = rgg[0, i] * v0 + rgg[1, i] * v1 + rgg[2, i] * v2
        for j in range(3):
            dm[i, 2 + j] = -r[j, i]
            cross[0, i, j] = -rb[j, i]
            cross[1, i, j] = -rg[j, i]
    return o + 3


@jit
def _wrapped(params, o, i, r, rb, rg, rbb, rbg, rgg, t, g, h, want, wr):
    """Energy and force of bundle ``i`` (offset ``o``) wrapped over its obstacle
    (:mod:`condyle.solver._wrap`); adds gradient and Hessian. The length ``L`` is a
    function of the moving end ``m`` (:func:`_moving_end`) in the obstacle's body, with
    ``dL/dm = u`` the path's unit end tangent and ``d2L/dm2 = G``; so the generalised
    force is ``f u . dm`` and the Hessian ``(f'/L0) (u.dm_a)(u.dm_b) + f dm_a^T G dm_b
    + f u . d2m_ab``."""
    wst, wji, ews, vv, mats, dm, ddm, cross = wr
    m, ml, fl, ul, us, u, ax, sc3 = vv[0], vv[1], vv[2], vv[3], vv[4], vv[5], vv[6], vv[7]
    wm, gl, gb = mats[0], mats[1], mats[2]
    of = _moving_end(params, o, r, rb, rg, rbb, rbg, rgg, t, m, dm, ddm, cross)
    ow = o + L_WRAP
    for a in range(3):
        for b in range(3):
            wm[a, b] = params[ow + 5 + 3 * a + b]
    for a in range(3):
        s1 = 0.0
        s2 = 0.0
        for b in range(3):
            s1 += wm[b, a] * (m[b] - params[ow + 2 + b])
            s2 += wm[b, a] * (params[of + b] - params[ow + 2 + b])
        ml[a] = s1
        fl[a] = s2
    kind = params[ow]
    ax[0], ax[1], ax[2] = params[ow + 14], params[ow + 15], params[ow + 16]
    if kind == WRAP_CYLINDER:
        length, wrapped = _wrap.cylinder_wrap(ml, fl, ax[0], ul, us)
        conv = True
    else:
        length, wrapped, conv = _wrap.ellipsoid_wrap(
            ml, fl, ax, wst[i], wji[i], int(params[ow + 17]), ul, us, ews
        )
    if not conv or not math.isfinite(length):
        return math.nan, math.nan
    l0 = params[o + 8]
    eps = (length + params[o + 9]) / l0 - 1.0
    f, df, en = _blankevoort(eps, params[o + 6], params[o + 7])
    if want == 0 or f == 0.0:
        return en * l0, f
    for a in range(3):
        u[a] = wm[a, 0] * ul[0] + wm[a, 1] * ul[1] + wm[a, 2] * ul[2]
    for j in range(5):
        g[j] += f * (u[0] * dm[0, j] + u[1] * dm[1, j] + u[2] * dm[2, j])
    if want < 2:
        return en * l0, f
    if not wrapped:
        _wrap.straight_hessian(ul, length, gl)
    elif kind == WRAP_CYLINDER:
        _wrap.cylinder_hessian(ml, fl, ax[0], gl, sc3, us, vv[8])
    elif not _wrap.ellipsoid_hessian(
        ml, fl, ax, wst[i], wji[i], int(params[ow + 17]), gl, ews
    ):
        return math.nan, math.nan
    # G in the body frame: W G_l W^T, then the projections dm_a^T G dm_b
    for a in range(3):
        for b in range(3):
            v = 0.0
            for c in range(3):
                v += gl[a, c] * wm[b, c]
            gb[a, b] = v
    for a in range(3):
        for b in range(3):
            v = 0.0
            for c in range(3):
                v += wm[a, c] * gb[c, b]
            mats[3][a, b] = v
    gm = mats[3]
    kax = df / l0
    for a in range(5):
        ua = u[0] * dm[0, a] + u[1] * dm[1, a] + u[2] * dm[2, a]
        for b in range(a, 5):
            ub = u[0] * dm[0, b] + u[1] * dm[1, b] + u[2] * dm[2, b]
            q = 0.0
            for c in range(3):
                q += dm[c, a] * (
                    gm[c, 0] * dm[0, b] + gm[c, 1] * dm[1, b] + gm[c, 2] * dm[2, b]
                )
            v = kax * ua * ub + f * q
            h[a, b] += v
            if b != a:
                h[b, a] += v
    s0 = f * (u[0] * ddm[0, 0] + u[1] * ddm[1, 0] + u[2] * ddm[2, 0])
    s1 = f * (u[0] * ddm[0, 1] + u[1] * ddm[1, 1] + u[2] * ddm[2, 1])
    s2 = f * (u[0] * ddm[0, 2] + u[1] * ddm[1, 2] + u[2] * ddm[2, 2])
    h[0, 0] += s0
    h[0, 1] += s1
    h[1, 0] += s1
    h[1, 1] += s2
    for a in range(2):
        for j in range(3):
            v = f * (
                u[0] * cross[a, 0, j] + u[1] * cross[a, 1, j] + u[2] * cross[a, 2, j]
            )
            h[a, 2 + j] += v
            h[2 + j, a] += v
    return en * l0, f


@jit
def _menisci(params, r, rb, rg, rbb, rbg, rgg, t, g, h, want, forces, sc):
    """Energy of the two meniscus springs (flexion-facet centre vs meniscus centre, in
    the tibial transverse plane); adds gradient and Hessian."""
    e = 0.0
    dy = sc[3]
    v = sc[2][2]
    for k in range(2):
        km = params[S_MEN + MEN_SIZE * k + 2]
        if km == 0.0:
            forces[k] = 0.0
            continue
        o = S_FFC + 3 * k
        v[0] = params[o] - t[0]
        v[1] = params[o + 1] - t[1]
        v[2] = params[o + 2] - t[2]
        # y = R^T v; the x and z components only
        ex = (
            r[0, 0] * v[0]
            + r[1, 0] * v[1]
            + r[2, 0] * v[2]
            - params[S_MEN + MEN_SIZE * k]
        )
        ez = (
            r[0, 2] * v[0]
            + r[1, 2] * v[1]
            + r[2, 2] * v[2]
            - params[S_MEN + MEN_SIZE * k + 1]
        )
        e += 0.5 * km * (ex * ex + ez * ez)
        forces[k] = km * math.sqrt(ex * ex + ez * ez)
        if want == 0:
            continue
        for ii in range(2):
            i = 2 * ii  # component 0 (x) or 2 (z)
            dy[i, 0] = rb[0, i] * v[0] + rb[1, i] * v[1] + rb[2, i] * v[2]
            dy[i, 1] = rg[0, i] * v[0] + rg[1, i] * v[1] + rg[2, i] * v[2]
            for j in range(3):
                dy[i, 2 + j] = -r[j, i]
        for j in range(5):
            g[j] += km * (ex * dy[0, j] + ez * dy[2, j])
        if want < 2:
            continue
        for a in range(5):
            for b in range(5):
                h[a, b] += km * (dy[0, a] * dy[0, b] + dy[2, a] * dy[2, b])
        # e . d2y: rotation-rotation and rotation-translation terms
        eb = (ex, 0.0, ez)
        sbb = 0.0
        sbg = 0.0
        sgg = 0.0
        for i in (0, 2):
            w = eb[i]
            sbb += w * (rbb[0, i] * v[0] + rbb[1, i] * v[1] + rbb[2, i] * v[2])
            sbg += w * (rbg[0, i] * v[0] + rbg[1, i] * v[1] + rbg[2, i] * v[2])
            sgg += w * (rgg[0, i] * v[0] + rgg[1, i] * v[1] + rgg[2, i] * v[2])
            for j in range(3):
                h[0, 2 + j] -= km * w * rb[j, i]
                h[2 + j, 0] -= km * w * rb[j, i]
                h[1, 2 + j] -= km * w * rg[j, i]
                h[2 + j, 1] -= km * w * rg[j, i]
        h[0, 0] += km * sbb
        h[0, 1] += km * sbg
        h[1, 0] += km * sbg
        h[1, 1] += km * sgg
    return e


@jit
def _contact(params, k, r, rb, rg, t, uw, g, pt, sc):
    """Elastic-foundation contact of compartment ``k``: returns (energy, depth, force)
    and adds the exact generalised force to ``g``. The depth is the deepest overlap of
    the condyle's ellipsoid below the plateau measured along the plateau's normal: the
    ellipsoid point ``p`` and its foot point ``f`` on the plateau with ``p - f`` along
    the plateau normal there and the ellipsoid's normal at ``p`` opposite to it (``p``
    is the support point in the direction ``(h_x, -1, h_z)`` at ``f``). ``uw`` (2, 2)
    holds each compartment's foot point ``(x, z)`` (warm start in, solution out); ``pt``
    (2, 3) receives the foot point (tibial frame). Depth is NaN if the inner Newton
    solve fails."""
    o = S_COND + COND_SIZE * k
    xc, yc, zc = params[o], params[o + 1], params[o + 2]
    a, b, c, th = params[o + 3], params[o + 4], params[o + 5], params[o + 6]
    ct, st = math.cos(th), math.sin(th)
    a2, b2, c2 = a * a, b * b, c * c
    qf = sc[6][0]
    qf[0, 0] = ct * ct * a2 + st * st * b2
    qf[0, 1] = ct * st * (a2 - b2)
    qf[1, 0] = qf[0, 1]
    qf[1, 1] = st * st * a2 + ct * ct * b2
    qf[0, 2] = 0.0
    qf[1, 2] = 0.0
    qf[2, 0] = 0.0
    qf[2, 1] = 0.0
    qf[2, 2] = c2
    # Q_t = R^T Qf R and c_t = R^T (c_f - t)
    aq = sc[6][1]
    for i in range(3):
        for j in range(3):
            aq[i, j] = qf[i, 0] * r[0, j] + qf[i, 1] * r[1, j] + qf[i, 2] * r[2, j]
    qt = sc[6][2]
    for i in range(3):
        for j in range(3):
            qt[i, j] = r[0, i] * aq[0, j] + r[1, i] * aq[1, j] + r[2, i] * aq[2, j]
    v0, v1, v2 = xc - t[0], yc - t[1], zc - t[2]
    cx = r[0, 0] * v0 + r[1, 0] * v1 + r[2, 0] * v2
    cy = r[0, 1] * v0 + r[1, 1] * v1 + r[2, 1] * v2
    cz = r[0, 2] * v0 + r[1, 2] * v1 + r[2, 2] * v2
    op = S_PLAT + PLAT_SIZE * k
    x0, z0, y0 = params[op], params[op + 1], params[op + 2]
    sx, sz = params[op + 3], params[op + 4]
    kxx, kxz, kzz, kc = params[op + 5], params[op + 6], params[op + 7], params[op + 8]
    fx, fz = uw[k, 0], uw[k, 1]
    ok = False
    u = w = hf = px = py = pz = s2 = 0.0
    for _ in range(60):
        dxf, dzf = fx - x0, fz - z0
        u = sx + kxx * dxf + kxz * dzf
        w = sz + kxz * dxf + kzz * dzf
        hf = y0 + sx * dxf + sz * dzf + 0.5 * kxx * dxf * dxf + kxz * dxf * dzf
        hf += 0.5 * kzz * dzf * dzf
        q0 = qt[0, 0] * u - qt[0, 1] + qt[0, 2] * w
        q1 = qt[1, 0] * u - qt[1, 1] + qt[1, 2] * w
        q2 = qt[2, 0] * u - qt[2, 1] + qt[2, 2] * w
        s2 = u * q0 - q1 + w * q2
        if not s2 > 0.0:
            break
        sq = math.sqrt(s2)
        px, py, pz = cx + q0 / sq, cy + q1 / sq, cz + q2 / sq
        lam = py - hf
        r0 = (px - fx) + u * lam
        r1 = (pz - fz) + w * lam
        if abs(r0) + abs(r1) < 1e-12:
            ok = True
            break
        is3 = 1.0 / (s2 * sq)
        # dp/du and dp/dw (support point in the direction m = (u, -1, w))
        pxu = qt[0, 0] / sq - q0 * q0 * is3
        pyu = qt[1, 0] / sq - q1 * q0 * is3
        pzu = qt[2, 0] / sq - q2 * q0 * is3
        pxw = qt[0, 2] / sq - q0 * q2 * is3
        pyw = qt[1, 2] / sq - q1 * q2 * is3
        pzw = qt[2, 2] / sq - q2 * q2 * is3
        # chain through u = h_x(f), w = h_z(f)
        pxa, pya, pza = (
            pxu * kxx + pxw * kxz,
            pyu * kxx + pyw * kxz,
            pzu * kxx + pzw * kxz,
        )
        pxb, pyb, pzb = (
            pxu * kxz + pxw * kzz,
            pyu * kxz + pyw * kzz,
            pzu * kxz + pzw * kzz,
        )
        j00 = pxa - 1.0 + kxx * lam + u * (pya - u)
        j01 = pxb + kxz * lam + u * (pyb - w)
        j10 = pza + kxz * lam + w * (pya - u)
        j11 = pzb - 1.0 + kzz * lam + w * (pyb - w)
        det = j00 * j11 - j01 * j10
        if det == 0.0:
            break
        dfx = -(j11 * r0 - j01 * r1) / det
        dfz = -(-j10 * r0 + j00 * r1) / det
        nrm = abs(dfx) + abs(dfz)
        if nrm > 5.0:  # at most 5 mm per step
            dfx *= 5.0 / nrm
            dfz *= 5.0 / nrm
        fx += dfx
        fz += dfz
        if abs(dfx) + abs(dfz) < 1e-12:
            ok = True
            break
    if not ok:
        return 0.0, math.nan, math.nan
    uw[k, 0], uw[k, 1] = fx, fz
    pt[k, 0], pt[k, 1], pt[k, 2] = fx, hf, fz
    nn = math.sqrt(1.0 + u * u + w * w)
    depth = -(py - hf) * nn  # along the unit normal (-u, 1, -w) / nn
    if depth <= 0.0:
        return 0.0, depth, 0.0
    fmag = kc * depth * depth  # along the unit normal
    f = fmag / nn  # times the unnormalised normal n_u below
    # n_u = (-u, 1, -w) (tibial frame); v = R p (femoral frame)
    nu0, nu1, nu2 = -u, 1.0, -w
    vp0 = r[0, 0] * px + r[0, 1] * py + r[0, 2] * pz
    vp1 = r[1, 0] * px + r[1, 1] * py + r[1, 2] * pz
    vp2 = r[2, 0] * px + r[2, 1] * py + r[2, 2] * pz
    gb = 0.0
    gg = 0.0
    for i in range(3):
        rbn = rb[i, 0] * nu0 + rb[i, 1] * nu1 + rb[i, 2] * nu2
        rgn = rg[i, 0] * nu0 + rg[i, 1] * nu1 + rg[i, 2] * nu2
        vi = vp0 if i == 0 else (vp1 if i == 1 else vp2)
        gb += rbn * vi
        gg += rgn * vi
        g[2 + i] += f * (r[i, 0] * nu0 + r[i, 1] * nu1 + r[i, 2] * nu2)
    g[0] -= f * gb
    g[1] -= f * gg
    return kc * depth**3 / 3.0, depth, fmag


# ------------------------------------------------------------------ the potential
@jit
def _load(params, rz, r, rb, rg, rbb, rbg, rgg, q, g, h, want, sc):
    fl = sc[2][2]
    for i in range(3):
        fl[i] = (
            rz[i, 0] * params[S_LOAD]
            + rz[i, 1] * params[S_LOAD + 1]
            + rz[i, 2] * params[S_LOAD + 2]
        )
    pa = sc[2][1]
    pa[0], pa[1], pa[2] = params[S_LOAD + 3], params[S_LOAD + 4], params[S_LOAD + 5]
    t = q[2:5]
    x = sc[2][0]
    dx = sc[3]
    ddx = sc[4]
    _point_derivs(pa, r, rb, rg, rbb, rbg, rgg, t, x, dx, ddx)
    madd, mrot = params[S_LOAD + 6], params[S_LOAD + 7]
    e = -(fl[0] * x[0] + fl[1] * x[1] + fl[2] * x[2]) - madd * q[0] - mrot * q[1]
    kml, neut = params[S_ML], params[S_ML + 1]
    e += 0.5 * kml * (t[2] - neut) ** 2
    if want >= 1:
        for j in range(5):
            g[j] -= fl[0] * dx[0, j] + fl[1] * dx[1, j] + fl[2] * dx[2, j]
        g[0] -= madd
        g[1] -= mrot
        g[4] += kml * (t[2] - neut)
    if want >= 2:
        h[0, 0] -= fl[0] * ddx[0, 0] + fl[1] * ddx[1, 0] + fl[2] * ddx[2, 0]
        v = fl[0] * ddx[0, 1] + fl[1] * ddx[1, 1] + fl[2] * ddx[2, 1]
        h[0, 1] -= v
        h[1, 0] -= v
        h[1, 1] -= fl[0] * ddx[0, 2] + fl[1] * ddx[1, 2] + fl[2] * ddx[2, 2]
        h[4, 4] += kml
    return e


@jit
def _contacts(params, alpha, q, uw, g, pt, dep, frc, sc):
    """Energy of both contacts at ``q``; adds their gradient to ``g``."""
    rt = sc[1]
    rz, r, rb, rg, rbb, rbg, rgg = rt[0], rt[1], rt[2], rt[3], rt[4], rt[5], rt[6]
    rotations(alpha, q[0], q[1], rz, r, rb, rg, rbb, rbg, rgg)
    t = q[2:5]
    e = 0.0
    for k in range(2):
        ek, d, f = _contact(params, k, r, rb, rg, t, uw, g, pt, sc)
        dep[k] = d
        frc[k] = f
        e += ek
    return e


@jit
def evaluate(params, alpha, q, uw, g, h, want, ws):
    """Potential ``V(q)``; gradient into ``g`` (want >= 1) and Hessian into ``h``
    (want >= 2). ``ws`` is the tuple of per-frame output arrays (contact points,
    depths, contact forces, meniscus forces, ligament forces). Returns V (NaN when a
    contact point cannot be found)."""
    pt, dep, frc, menf, ligf, sc, wr, pw, mw = ws
    rt = sc[0]
    rz, r, rb, rg, rbb, rbg, rgg = rt[0], rt[1], rt[2], rt[3], rt[4], rt[5], rt[6]
    rotations(alpha, q[0], q[1], rz, r, rb, rg, rbb, rbg, rgg)
    t = q[2:5]
    for j in range(5):
        g[j] = 0.0
        for i in range(5):
            h[i, j] = 0.0
    e = _load(params, rz, r, rb, rg, rbb, rbg, rgg, q, g, h, want, sc)
    e += _ligaments(params, r, rb, rg, rbb, rbg, rgg, t, g, h, want, ligf, sc, wr)
    e += _menisci(params, r, rb, rg, rbb, rbg, rgg, t, g, h, want, menf, sc)
    op = int(params[S_PAT])
    if op > 0:
        st = pw[1]
        _patella.load_state(uw, UW_PATELLA, st)
        tib = (r, rb, rg, rbb, rbg, rgg, t)
        e += _patella.reduce(params, op, alpha, st, tib, g, h, want, pw[0])
        _patella.store_state(st, uw, UW_PATELLA)
        if not math.isfinite(e):
            return math.nan
    ow = int(params[S_WEDGE])
    if ow > 0:
        tib = (r, rb, rg, rbb, rbg, rgg, t)
        e += _meniscus.energy(params, ow, tib, want, g, h, mw[1], mw[0], uw, UW_MENISCUS)
        if not math.isfinite(e):
            return math.nan
    v5 = sc[5]
    gc = v5[1]
    for j in range(5):
        gc[j] = 0.0
    ec = 0.0
    for k in range(2):
        ek, d, f = _contact(params, k, r, rb, rg, t, uw, gc, pt, sc)
        dep[k] = d
        frc[k] = f
        ec += ek
        if not math.isfinite(d):
            return math.nan
    e += ec
    if want >= 1:
        for j in range(5):
            g[j] += gc[j]
    if want >= 2 and (frc[0] > 0.0 or frc[1] > 0.0):
        qq, gp = v5[2], v5[3]
        uw0 = sc[7]
        uw0[:, :] = uw
        pt2 = sc[8]
        d2, f2 = sc[9][0], sc[9][1]
        # the contact Hessian: forward differences of the exact contact gradient in
        # every coordinate (rotations H_ROT rad, translations H_TRANS mm), symmetrised
        dd = sc[10]
        for j in range(5):
            for i in range(5):
                qq[i] = q[i]
                gp[i] = 0.0
            hj = H_ROT if j < 2 else H_TRANS
            qq[j] = q[j] + hj
            uw[:, :] = uw0
            _contacts(params, alpha, qq, uw, gp, pt2, d2, f2, sc)
            for i in range(5):
                dd[i, j] = (gp[i] - gc[i]) / hj
        for i in range(5):
            for j in range(5):
                h[i, j] += 0.5 * (dd[i, j] + dd[j, i])
        uw[:, :] = uw0
    return e


@jit
def make_ws(n_lig):
    """Per-path work arrays: the frame outputs (contact points, depths, contact forces,
    meniscus forces, ligament forces) and the scratch tuple of the evaluation."""
    sc = (
        np.zeros((7, 3, 3)),  # rotations of evaluate
        np.zeros((7, 3, 3)),  # rotations of the contact differences
        np.zeros((4, 3)),
        np.zeros((3, 5)),
        np.zeros((3, 3)),
        np.zeros((8, 5)),
        np.zeros((3, 3, 3)),
        np.zeros((UW_ROWS, 2)),
        np.zeros((2, 3)),
        np.zeros((2, 2)),
        np.zeros((5, 5)),
    )
    nl = max(n_lig, 1)
    wr = (
        np.zeros((nl, _wrap.STATE_SIZE)),  # the ellipsoid wraps' warm starts
        np.zeros((nl, 4, 4)),  # and their chord Jacobians
        _wrap.make_ellipsoid_ws(),
        np.zeros((9, 3)),
        np.zeros((4, 3, 3)),
        np.zeros((3, 5)),
        np.zeros((3, 3)),
        np.zeros((2, 3, 3)),
    )
    return (
        np.zeros((2, 3)),
        np.zeros(2),
        np.zeros(2),
        np.zeros(2),
        np.zeros(nl),
        sc,
        wr,
        (_patella.make_ws(), np.zeros(_patella.STATE_SIZE)),
        (_meniscus.make_ws(), np.zeros(2)),
    )


# ------------------------------------------------------------------ Newton
@jit
def _scaled_norm(g):
    s = 0.0
    for j in range(5):
        v = g[j] / L_SCALE if j < 2 else g[j]
        s = max(s, abs(v))
    return s


@jit
def _chol_solve(a, b, out, lo, y):
    """Solve a x = b for a symmetric positive definite 5x5 ``a``; False if not PD
    (``y`` is unused: the shared substitution works in ``out``)."""
    if not _linalg.cholesky(a, 5, lo):
        return False
    _linalg.cholesky_solve(lo, 5, b, out)
    return True


@jit
def make_newton_ws():
    """Newton's work arrays: vectors (g, gs, step, qn, gn, y, scale) and matrices
    (h, hs, hn, lo), and a copy of the contact directions."""
    v = np.zeros((7, 5))
    v[6, :] = (L_SCALE, L_SCALE, 1.0, 1.0, 1.0)
    return v, np.zeros((4, 5, 5)), np.zeros((UW_ROWS, 2))


@jit
def newton(params, alpha, q, uw, max_iter, tol, ws, nw):
    """Minimise V from ``q`` (in place). Returns (converged, iterations, |grad|); on
    convergence ``nw[1][0]`` holds the Hessian at ``q`` and ``ws`` its outputs."""
    vv, mm, uw_keep = nw
    g, gs, step, qn, gn, y, sc = vv[0], vv[1], vv[2], vv[3], vv[4], vv[5], vv[6]
    h, hs, hn, lo = mm[0], mm[1], mm[2], mm[3]
    e = evaluate(params, alpha, q, uw, g, h, 2, ws)
    if not math.isfinite(e):
        return False, 0, math.inf
    for it in range(max_iter + 1):
        gnorm = _scaled_norm(g)
        if gnorm < tol:
            return True, it, gnorm
        if it == max_iter:
            break
        # scaled system: (S^-1 H S^-1) (S dq) = -S^-1 g
        dmax = 0.0
        for i in range(5):
            gs[i] = -g[i] / sc[i]
            for j in range(5):
                hs[i, j] = h[i, j] / (sc[i] * sc[j])
            dmax = max(dmax, abs(hs[i, i]))
        mu = 0.0
        while True:
            for i in range(5):
                hs[i, i] = h[i, i] / (sc[i] * sc[i]) + mu
            if _chol_solve(hs, gs, step, lo, y):
                break
            mu = max(10.0 * mu, 1e-6 * dmax + 1e-9)
            if mu > 1e12 * (dmax + 1.0):
                return False, it, gnorm
        # limit the step to 2 mm (scaled)
        sn = 0.0
        for i in range(5):
            sn = max(sn, abs(step[i]))
        if sn > 2.0:
            for i in range(5):
                step[i] *= 2.0 / sn
        slope = 0.0
        for i in range(5):
            slope -= gs[i] * step[i]
        lam = 1.0
        accepted = False
        uw_keep[:, :] = uw
        en = e
        for _ in range(12):
            for i in range(5):
                qn[i] = q[i] + lam * step[i] / sc[i]
            en = evaluate(params, alpha, qn, uw, gn, hn, 2, ws)
            if math.isfinite(en) and (
                en <= e + 1e-4 * lam * slope
                or (
                    _scaled_norm(gn) < 0.5 * gnorm
                    and abs(en - e) <= 1e-12 * (abs(e) + 1.0)
                )
            ):
                accepted = True
                break
            uw[:, :] = uw_keep
            lam *= 0.5
        if not accepted:
            return False, it, gnorm
        for i in range(5):
            q[i] = qn[i]
            g[i] = gn[i]
            for j in range(5):
                h[i, j] = hn[i, j]
        e = en
    return False, max_iter, _scaled_norm(g)


@jit
def _stiffness_min(h, hs):
    """Smallest eigenvalue of the Hessian with rotations scaled to arc lengths (N/mm)."""
    for i in range(5):
        si = L_SCALE if i < 2 else 1.0
        for j in range(5):
            sj = L_SCALE if j < 2 else 1.0
            hs[i, j] = 0.5 * (h[i, j] + h[j, i]) / (si * sj)
    return np.linalg.eigvalsh(hs)[0]


@jit
def _tolerance(params):
    f = abs(params[S_LOAD]) + abs(params[S_LOAD + 1]) + abs(params[S_LOAD + 2])
    return TOL_GRAD * (1.0 + f / 100.0)


@jit
def _jump(q1, q2):
    s = 0.0
    for j in range(5):
        v = (q1[j] - q2[j]) * (L_SCALE if j < 2 else 1.0)
        s = max(s, abs(v))
    return s


@jit
def _predict(hist_a, hist_q, n_hist, a_new, out):
    """Lagrange extrapolation through the last ``n_hist`` accepted states (<= N_HIST)."""
    for j in range(5):
        out[j] = 0.0
    for i in range(n_hist):
        w = 1.0
        for k in range(n_hist):
            if k != i:
                w *= (a_new - hist_a[k]) / (hist_a[i] - hist_a[k])
        for j in range(5):
            out[j] += w * hist_q[i, j]


@jit
def _load_phase(params, loads, f, n_sub, alpha, q, uw, qt, uwt, jump_mm, ws, nw):
    """Continue the equilibrium at flexion ``alpha`` while the load goes from frame
    ``f - 1``'s row of ``loads`` to frame ``f``'s, in ``n_sub`` substeps (halved on a
    failure or a jump, down to ``_kernels.MIN_LOAD_FRACTION``). Updates ``q`` and
    ``uw``; returns (0 when it got there, 1 when Newton failed at the smallest
    substep, 2 when it converged there but jumped; Newton iterations, residual, the
    new tolerance)."""
    s_cur = 0.0
    hs = 1.0 / n_sub
    iters = 0
    rn = 0.0
    tol = _tolerance(params)
    while s_cur < 1.0:
        s_new = 1.0 if s_cur + hs >= 1.0 - 1e-12 else s_cur + hs
        _kernels.set_frame_load(params, S_LOAD, loads, f - 1, f, s_new)
        tol = _tolerance(params)
        qt[:] = q
        uwt[:, :] = uw
        ok, it, rn = newton(params, alpha, qt, uwt, MAX_NEWTON, tol, ws, nw)
        iters += it
        jumped = ok and _jump(qt, q) > jump_mm
        if ok and not jumped:
            q[:] = qt
            uw[:, :] = uwt
            s_cur = s_new
            hs = min(2.0 * hs, 1.0 / n_sub)
            continue
        if hs * 0.5 < _kernels.MIN_LOAD_FRACTION:
            return (2 if jumped else 1), iters, rn, tol
        hs *= 0.5
    return 0, iters, rn, tol


@jit
def _path_ends(status, iters, res, fi, jumped, total_it, rn):
    """Record that the path cannot continue past frame ``fi``: a fold when the last
    try converged but jumped, else no convergence; later frames are not reached."""
    status[fi] = ST_FOLD if jumped else ST_NO_CONVERGENCE
    iters[fi] = total_it
    res[fi] = rn
    for j in range(fi + 1, status.shape[0]):
        status[j] = ST_AFTER_FOLD


@jit
def solve_path(
    params,
    alphas,
    loads,
    max_step,
    min_step,
    jump_mm,
    jump_per_rad,
    q_out,
    status,
    iters,
    res,
    stable,
    kmin,
    pts,
    depth,
    cforce,
    menf,
    ligf,
    extf,
):
    """One model's flexion path: continuation from the reference pose at zero
    flexion through the frames in order; fills the output rows. ``loads`` (n_f x 8,
    or no rows for the model's own load) gives each frame its load, changed between
    frames at the previous frame's flexion before the flexion moves (see
    ``_kernels.load_substeps``)."""
    n_f = alphas.shape[0]
    varying = loads.shape[0] > 0
    if varying:
        params = params.copy()  # a work copy: its load is rewritten frame by frame
        _kernels.set_frame_load(params, S_LOAD, loads, 0, 0, 0.0)
    nl = int(params[S_NLIG])
    ws = make_ws(nl)
    nw = make_newton_ws()
    pt, dep, frc, mf, lf = ws[0], ws[1], ws[2], ws[3], ws[4]
    tol = _tolerance(params)
    q = np.zeros(5)
    q[2], q[3], q[4] = params[S_REF], params[S_REF + 1], params[S_REF + 2]
    uw = np.zeros((UW_ROWS, 2))  # the contacts' foot points, from the plateau centres
    uw[0, 0] = params[S_PLAT]
    uw[0, 1] = params[S_PLAT + 1]
    uw[1, 0] = params[S_PLAT + PLAT_SIZE]
    uw[1, 1] = params[S_PLAT + PLAT_SIZE + 1]
    if params[S_PAT] > 0:
        _patella.start_state(params, int(params[S_PAT]), uw, UW_PATELLA)
    ok, _, rn = newton(params, 0.0, q, uw, MAX_NEWTON_START, tol, ws, nw)
    if not ok:
        for i in range(n_f):
            status[i] = ST_BAD_START
        return
    a_cur = 0.0
    hist_a = np.zeros(N_HIST)
    hist_q = np.zeros((N_HIST, 5))
    hist_a[0] = 0.0
    hist_q[0, :] = q
    n_hist = 1
    qt = np.empty(5)
    pred = np.empty(5)
    uwt = np.empty((UW_ROWS, 2))
    hs = np.empty((5, 5))
    for fi in range(n_f):
        target = alphas[fi]
        h = max_step
        failed = 0
        total_it = 0
        n_sub = _kernels.load_substeps(loads, fi - 1, fi) if varying and fi > 0 else 0
        if n_sub > 0:
            lp, it, rn, tol = _load_phase(
                params, loads, fi, n_sub, a_cur, q, uw, qt, uwt, jump_mm, ws, nw
            )
            total_it += it
            if lp != 0:
                _path_ends(status, iters, res, fi, lp == 2, total_it, rn)
                return
            # the history belongs to the old load: restart it from this state
            hist_a[0] = a_cur
            hist_q[0, :] = q
            n_hist = 1
        while a_cur != target:
            d = target - a_cur
            stp = d if abs(d) <= h else math.copysign(h, d)
            a_new = a_cur + stp
            # the predictor uses the history only while the path keeps its direction
            if n_hist > 1 and (hist_a[n_hist - 1] - hist_a[n_hist - 2]) * stp <= 0.0:
                hist_a[0] = hist_a[n_hist - 1]
                hist_q[0, :] = hist_q[n_hist - 1, :]
                n_hist = 1
            _predict(hist_a, hist_q, n_hist, a_new, pred)
            qt[:] = pred
            uwt[:, :] = uw
            ok, it, rn = newton(params, a_new, qt, uwt, MAX_NEWTON, tol, ws, nw)
            total_it += it
            if ok and _jump(qt, pred) > jump_mm + jump_per_rad * abs(stp):
                ok = False
                failed = 2
            elif not ok:
                failed = 1
            if ok:
                if n_hist == N_HIST:
                    for k in range(N_HIST - 1):
                        hist_a[k] = hist_a[k + 1]
                        hist_q[k, :] = hist_q[k + 1, :]
                    n_hist = N_HIST - 1
                hist_a[n_hist] = a_new
                hist_q[n_hist, :] = qt
                n_hist += 1
                q[:] = qt
                uw[:, :] = uwt
                a_cur = a_new
                h = min(max_step, 2.0 * h)
            else:
                h *= 0.5
                if h < min_step:
                    _path_ends(status, iters, res, fi, failed == 2, total_it, rn)
                    return
        # the last Newton call (this frame's, or an earlier one when the path did not
        # move) left the outputs of the converged state in ws and its Hessian in nw
        q_out[fi, :] = q
        iters[fi] = total_it
        res[fi] = _scaled_norm(nw[0][0])
        for k in range(2):
            cforce[fi, k] = frc[k]
            depth[fi, k] = dep[k]
            menf[fi, k] = mf[k]
            for j in range(3):
                pts[fi, k, j] = pt[k, j]
        for j in range(nl):
            ligf[fi, j] = lf[j]
        if params[S_PAT] > 0:
            extf[fi, EXT_PATELLA : EXT_PATELLA + _patella.OUT_SIZE] = ws[7][0][4]
        if params[S_WEDGE] > 0:
            extf[fi, EXT_WEDGE : EXT_WEDGE + 2] = ws[8][1]
            for k in range(_meniscus.N_SEG):
                extf[fi, EXT_HORN + 2 * k] = uw[UW_MENISCUS + k, 0]
                extf[fi, EXT_HORN + 2 * k + 1] = uw[UW_MENISCUS + k, 1]
        km = _stiffness_min(nw[1][0], hs)
        kmin[fi] = km
        stable[fi] = km > 0.0
        status[fi] = ST_OK if km > 0.0 else ST_UNSTABLE


@jit
def solve_batch(
    params_all,
    alphas,
    loads,
    max_step,
    min_step,
    jump_mm,
    jump_per_rad,
    q_out,
    status,
    iters,
    res,
    stable,
    kmin,
    pts,
    depth,
    cforce,
    menf,
    ligf,
    extf,
):
    """Every model's path (rows of ``params_all``), one after the other;
    ``loads[m]`` is model m's load table (n_frames x 8, or no rows)."""
    for m in range(params_all.shape[0]):
        solve_path(
            params_all[m],
            alphas,
            loads[m],
            max_step,
            min_step,
            jump_mm,
            jump_per_rad,
            q_out[m],
            status[m],
            iters[m],
            res[m],
            stable[m],
            kmin[m],
            pts[m],
            depth[m],
            cforce[m],
            menf[m],
            ligf[m],
            extf[m],
        )
