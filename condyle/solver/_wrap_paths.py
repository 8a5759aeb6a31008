"""Wrapped ligament paths: the closed-form cylinder wrap and the ellipsoid wrap's
geodesic (its shooting solve and work arrays); the second derivatives:
:mod:`condyle.solver._wrap`, which describes both."""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit

# the ellipsoid solver's state (one row per bundle): the tangent point t1, the chart's
# tangent basis at it, the unknowns' last solution and the flags
E_T1 = 0  # t1 (3)
E_B1 = 3  # first chart tangent (3)
E_B2 = 6  # second chart tangent (3)
E_PHI = 9  # direction angle of d1 in the chart at t1
E_LEN = 10  # geodesic length
E_ACTIVE = 11  # 1 when the last solve wrapped
E_RES = 12  # the residuals at the solution (4; the Hessian's differences start there)
E_P = 16  # the moving end of the last solve (3)
E_DZ = 19  # dz/dp there (4 x 3, row-major), from the Hessian: the next solve's predictor
E_DZOK = 31  # 1 while E_DZ belongs to the current chart
E_LB = 32  # the last exact length of the bundle's wrapped path (0: none yet)
E_MB = 33  # its moving end then (3): the slack bound's anchor (``slack_bound``)
E_T2 = 36  # the solution's far tangent point t2 (3) and the geodesic's direction there
E_D2 = 39  # (3): the Hessian continues the geodesic from them
STATE_SIZE = 42

GEO_STEPS = 8  # Runge-Kutta steps of the geodesic: 2e-7 mm on the Lenhart MCLs wrap (7 mm
# of arc), 2.5e-6 and 1.8e-5 mm on the 13 and 19 mm arcs of tests/solver/test_wrap.py
NEWTON_ITER = 30
NEWTON_TOL = 1e-11  # residuals are sines of angles (the length is stationary)
FD_STEP = 1e-7  # the chord method's forward-difference Jacobian
CD_STEP = 1e-5  # the Hessians' central differences (mm, rad)


# ------------------------------------------------------------------ the slack bound
@jit
def slack_bound(m, st, kind, ax):
    """An upper bound on the wrapped length with the moving end at ``m``, from the last
    exact one (``st[E_LB]`` with the end at ``st[E_MB:]``): the shortest path outside a
    convex obstacle is 1-Lipschitz in an end along any segment that stays outside, so
    ``L(m) <= L(m_b) + |m - m_b|`` while the segment ``m_b -> m`` clears the obstacle
    (when ``m`` is inside, the path is straight: ``|m - s| <= |m_b - s| + |m - m_b|``
    holds as well, but that case is left to the solve). A slack bundle whose bound
    is slack needs no solve. Returns inf when there is no anchor or the segment meets
    the obstacle (``kind`` 1: the cylinder of radius ``ax[0]`` about local ``z``; 2: the
    ellipsoid with semi-axes ``ax``)."""
    if st[E_LB] <= 0.0:
        return math.inf
    a = b = c = d2 = 0.0
    for i in range(3):
        d = m[i] - st[E_MB + i]
        d2 += d * d
        if kind == 2.0 or i < 2:
            sc = 1.0 / ax[i] if kind == 2.0 else 1.0 / ax[0]
            a += (d * sc) ** 2
            b += 2.0 * d * sc * st[E_MB + i] * sc
            c += (st[E_MB + i] * sc) ** 2
    # the segment's least value of the obstacle's quadratic |A x|^2 - 1 on [0, 1]
    tt = 0.0 if a == 0.0 else min(1.0, max(0.0, -b / (2.0 * a)))
    if a * tt * tt + b * tt + c - 1.0 <= 0.0:
        return math.inf
    return st[E_LB] + math.sqrt(d2)


@jit
def slack_anchor(m, length, st):
    """Record an exact wrapped length and its moving end (``slack_bound``'s anchor)."""
    st[E_LB] = length
    for i in range(3):
        st[E_MB + i] = m[i]


# ------------------------------------------------------------------ cylinder
@jit
def cylinder_wrap(p, s, r, up, us):
    """Length of the shortest path from ``p`` to ``s`` outside the cylinder of radius
    ``r`` about the local ``z`` axis; ``up``/``us`` receive ``dL/dp``/``dL/ds``.
    Returns (length, wrapped)."""
    dx, dy, dz = s[0] - p[0], s[1] - p[1], s[2] - p[2]
    length = math.sqrt(dx * dx + dy * dy + dz * dz)
    for i in range(3):
        up[i] = (p[i] - s[i]) / length
        us[i] = -up[i]
    rp = math.hypot(p[0], p[1])
    rs = math.hypot(s[0], s[1])
    if rp <= r or rs <= r:
        return length, False  # an end inside the cylinder: no wrap (OpenSim's too)
    d2 = dx * dx + dy * dy
    if d2 == 0.0:
        return length, False
    # closest approach of the cross-section line to the axis, within the segment
    tt = -(p[0] * dx + p[1] * dy) / d2
    if tt <= 0.0 or tt >= 1.0:
        return length, False
    cx, cy = p[0] + tt * dx, p[1] + tt * dy
    if cx * cx + cy * cy >= r * r:
        return length, False
    # the side: the sign of the turn from p to s about the axis
    side = 1.0 if p[0] * s[1] - p[1] * s[0] > 0.0 else -1.0
    lp_ = math.sqrt(rp * rp - r * r)
    ls_ = math.sqrt(rs * rs - r * r)
    ap = math.atan2(p[1], p[0])
    as_ = math.atan2(s[1], s[0])
    # tangent points: from p turning towards s, and from s turning back
    t1 = ap + side * math.acos(r / rp)
    t2 = as_ - side * math.acos(r / rs)
    dth = side * (t2 - t1)
    dth = dth - 2.0 * math.pi * math.floor(dth / (2.0 * math.pi))
    if dth > math.pi:  # the tangent points passed each other: no wrap
        return length, False
    lpl = lp_ + r * dth + ls_
    lz = s[2] - p[2]
    length = math.sqrt(lpl * lpl + lz * lz)
    # the tangent points in 3-D: z changes in proportion to the unrolled length
    z1 = p[2] + lz * lp_ / lpl
    z2 = p[2] + lz * (lp_ + r * dth) / lpl
    t1x, t1y = r * math.cos(t1), r * math.sin(t1)
    t2x, t2y = r * math.cos(t2), r * math.sin(t2)
    n1 = math.sqrt((p[0] - t1x) ** 2 + (p[1] - t1y) ** 2 + (p[2] - z1) ** 2)
    n2 = math.sqrt((s[0] - t2x) ** 2 + (s[1] - t2y) ** 2 + (s[2] - z2) ** 2)
    up[0], up[1], up[2] = (p[0] - t1x) / n1, (p[1] - t1y) / n1, (p[2] - z1) / n1
    us[0], us[1], us[2] = (s[0] - t2x) / n2, (s[1] - t2y) / n2, (s[2] - z2) / n2
    return length, True


# ------------------------------------------------------------------ ellipsoid
@jit
def _project(x, ax, out):
    """Radial projection of ``x`` onto the ellipsoid (semi-axes ``ax``)."""
    q = math.sqrt((x[0] / ax[0]) ** 2 + (x[1] / ax[1]) ** 2 + (x[2] / ax[2]) ** 2)
    for i in range(3):
        out[i] = x[i] / q


@jit
def _normal(x, ax, n):
    """Unit outward normal at the surface point ``x``."""
    n0, n1, n2 = x[0] / ax[0] ** 2, x[1] / ax[1] ** 2, x[2] / ax[2] ** 2
    m = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    n[0], n[1], n[2] = n0 / m, n1 / m, n2 / m


@jit
def _accel(x0, x1, x2, v0, v1, v2, i0, i1, i2):
    """Geodesic acceleration ``-(v.A v / |A x|^2) A x`` (``A = diag(i0, i1, i2)``, the
    inverse squared semi-axes)."""
    a0, a1, a2 = x0 * i0, x1 * i1, x2 * i2
    mu = -(v0 * v0 * i0 + v1 * v1 * i1 + v2 * v2 * i2) / (a0 * a0 + a1 * a1 + a2 * a2)
    return mu * a0, mu * a1, mu * a2


@jit
def _tangent_unit(v, n):
    """``v`` made tangent (normal component removed) and unit, in place."""
    d = v[0] * n[0] + v[1] * n[1] + v[2] * n[2]
    for i in range(3):
        v[i] -= d * n[i]
    m = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    for i in range(3):
        v[i] /= m


@jit
def geodesic(x0, v0, length, ax, steps, x, v):
    """Follow the geodesic from ``x0`` (on the surface) in the unit tangent direction
    ``v0`` for ``length``; the end point and direction go to ``x`` and ``v``. Classical
    RK4 on ``(x, v)``, each step's point projected radially back onto the surface and
    its direction made tangent and unit there (the steps run in scalars)."""
    h = length / steps
    hh, h6 = 0.5 * h, h / 6.0
    i0, i1, i2 = 1.0 / (ax[0] * ax[0]), 1.0 / (ax[1] * ax[1]), 1.0 / (ax[2] * ax[2])
    p0, p1, p2 = x0[0], x0[1], x0[2]
    u0, u1, u2 = v0[0], v0[1], v0[2]
    for _ in range(steps):
        a0, a1, a2 = _accel(p0, p1, p2, u0, u1, u2, i0, i1, i2)
        b0, b1, b2 = u0 + hh * a0, u1 + hh * a1, u2 + hh * a2
        c0, c1, c2 = _accel(
            p0 + hh * u0, p1 + hh * u1, p2 + hh * u2, b0, b1, b2, i0, i1, i2
        )
        d0, d1, d2 = u0 + hh * c0, u1 + hh * c1, u2 + hh * c2
        e0, e1, e2 = _accel(
            p0 + hh * b0, p1 + hh * b1, p2 + hh * b2, d0, d1, d2, i0, i1, i2
        )
        f0, f1, f2 = u0 + h * e0, u1 + h * e1, u2 + h * e2
        g0, g1, g2 = _accel(p0 + h * d0, p1 + h * d1, p2 + h * d2, f0, f1, f2, i0, i1, i2)
        q0 = p0 + h6 * (u0 + 2.0 * b0 + 2.0 * d0 + f0)
        q1 = p1 + h6 * (u1 + 2.0 * b1 + 2.0 * d1 + f1)
        q2 = p2 + h6 * (u2 + 2.0 * b2 + 2.0 * d2 + f2)
        u0 += h6 * (a0 + 2.0 * c0 + 2.0 * e0 + g0)
        u1 += h6 * (a1 + 2.0 * c1 + 2.0 * e1 + g1)
        u2 += h6 * (a2 + 2.0 * c2 + 2.0 * e2 + g2)
        # back onto the surface, the direction tangent and unit
        r = 1.0 / math.sqrt(q0 * q0 * i0 + q1 * q1 * i1 + q2 * q2 * i2)
        p0, p1, p2 = q0 * r, q1 * r, q2 * r
        n0, n1, n2 = p0 * i0, p1 * i1, p2 * i2
        dn = (u0 * n0 + u1 * n1 + u2 * n2) / (n0 * n0 + n1 * n1 + n2 * n2)
        u0, u1, u2 = u0 - dn * n0, u1 - dn * n1, u2 - dn * n2
        r = 1.0 / math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        u0, u1, u2 = u0 * r, u1 * r, u2 * r
    x[0], x[1], x[2] = p0, p1, p2
    v[0], v[1], v[2] = u0, u1, u2


@jit
def _chart(st, alpha, beta, ax, t1, b1, b2):
    """The chart point ``t1(alpha, beta)`` (the reference point moved in its tangent
    basis and projected) and an orthonormal tangent basis there."""
    for i in range(3):
        b2[i] = st[E_T1 + i] + alpha * st[E_B1 + i] + beta * st[E_B2 + i]
    _project(b2, ax, t1)
    _normal(t1, ax, b2)  # b2 holds the normal for now
    for i in range(3):
        b1[i] = st[E_B1 + i]
    _tangent_unit(b1, b2)
    n0, n1, n2 = b2[0], b2[1], b2[2]
    b2[0] = n1 * b1[2] - n2 * b1[1]
    b2[1] = n2 * b1[0] - n0 * b1[2]
    b2[2] = n0 * b1[1] - n1 * b1[0]


@jit
def _tangency(w, n, d):
    """A segment's unit vector ``w`` against the surface at its tangent point: its
    component along the normal ``n``, and across the geodesic's direction ``d`` in
    the tangent plane (along ``n x d``); both vanish when the path is tangent."""
    return (
        w[0] * n[0] + w[1] * n[1] + w[2] * n[2],
        w[0] * (n[1] * d[2] - n[2] * d[1])
        + w[1] * (n[2] * d[0] - n[0] * d[2])
        + w[2] * (n[0] * d[1] - n[1] * d[0]),
    )


@jit
def end_residuals(s, t2, d2, ax, n2, w2, res):
    """The far end's two tangency residuals (``res[2:4]``: the segment ``t2 -> s``
    along the normal ``n2`` there, which it fills, and across the geodesic's
    direction ``d2``); ``w2`` receives the segment's unit vector. Returns its length."""
    _normal(t2, ax, n2)
    l2 = math.sqrt((s[0] - t2[0]) ** 2 + (s[1] - t2[1]) ** 2 + (s[2] - t2[2]) ** 2)
    for i in range(3):
        w2[i] = (s[i] - t2[i]) / l2
    res[2], res[3] = _tangency(w2, n2, d2)
    return l2


@jit
def _residuals(p, s, st, z, ax, steps, res, w, geo):
    """The four tangency residuals at unknowns ``z = (alpha, beta, phi, l)``; fills
    ``geo`` with (t1, d1, t2, d2, n1, n2) rows. Returns the total length."""
    t1, d1, t2, d2, n1, n2 = geo[0], geo[1], geo[2], geo[3], geo[4], geo[5]
    b1, b2 = geo[6], geo[7]
    _chart(st, z[0], z[1], ax, t1, b1, b2)
    c, sn = math.cos(z[2]), math.sin(z[2])
    for i in range(3):
        d1[i] = c * b1[i] + sn * b2[i]
    _normal(t1, ax, n1)
    geodesic(t1, d1, z[3], ax, steps, t2, d2)
    # the segment p -> t1: along the normal, and across the direction (n x d) in the
    # tangent plane
    l1 = math.sqrt((t1[0] - p[0]) ** 2 + (t1[1] - p[1]) ** 2 + (t1[2] - p[2]) ** 2)
    w1 = w[0]
    for i in range(3):
        w1[i] = (t1[i] - p[i]) / l1
    res[0], res[1] = _tangency(w1, n1, d1)
    l2 = end_residuals(s, t2, d2, ax, n2, w[1], res)
    return l1 + z[3] + l2


@jit
def _segment_hits(p, s, ax):
    """Entry and exit parameters (0..1) of the segment ``p -> s`` through the
    ellipsoid, or (nan, nan) when it clears it."""
    a = b = c = 0.0
    for i in range(3):
        d = (s[i] - p[i]) / ax[i]
        q = p[i] / ax[i]
        a += d * d
        b += 2.0 * d * q
        c += q * q
    c -= 1.0
    disc = b * b - 4.0 * a * c
    if a == 0.0 or disc <= 0.0:
        return math.nan, math.nan
    r = math.sqrt(disc)
    t_in, t_out = (-b - r) / (2.0 * a), (-b + r) / (2.0 * a)
    if t_in <= 0.0 or t_out >= 1.0:
        return math.nan, math.nan  # an end inside, or the line misses the segment
    return t_in, t_out


@jit
def _set_chart(st, x, d, n):
    """Centre the chart at the surface point ``x`` with the tangent basis (``d``,
    ``n x d``), ``n`` the normal there; the direction angle starts at 0."""
    for i in range(3):
        st[E_T1 + i] = x[i]
        st[E_B1 + i] = d[i]
    st[E_B2] = n[1] * d[2] - n[2] * d[1]
    st[E_B2 + 1] = n[2] * d[0] - n[0] * d[2]
    st[E_B2 + 2] = n[0] * d[1] - n[1] * d[0]
    st[E_PHI] = 0.0


@jit
def _start(p, s, t_in, t_out, ax, st, rows):
    """A first guess from the straight segment: ``t1`` at the entry point projected,
    the direction along the segment, the length the chord between entry and exit."""
    e, x, n, d = rows[0], rows[1], rows[2], rows[3]
    for i in range(3):
        e[i] = p[i] + t_in * (s[i] - p[i])
    _project(e, ax, x)
    _normal(x, ax, n)
    for i in range(3):
        d[i] = s[i] - p[i]
    _tangent_unit(d, n)
    _set_chart(st, x, d, n)
    chord = 0.0
    for i in range(3):
        chord += ((t_out - t_in) * (s[i] - p[i])) ** 2
    st[E_LEN] = math.sqrt(chord)


@jit
def _fd_jacobian(p, s, st, z, res, ax, steps, jac, scr):
    """Forward-difference Jacobian of the residuals at ``z`` (``res`` holds them);
    ``scr`` is scratch (zt, rt, w, geo)."""
    zt, rt, w, geo = scr
    for j in range(4):
        for k in range(4):
            zt[k] = z[k]
        zt[j] += FD_STEP * (1.0 if j < 3 else max(1.0, z[3]))
        _residuals(p, s, st, zt, ax, steps, rt, w, geo)
        for i in range(4):
            jac[i, j] = (rt[i] - res[i]) / (zt[j] - z[j])


@jit
def _damped(dz, z, ax):
    """Scale a Newton step to at most a quarter radian and a fifth of the length."""
    big = max(abs(dz[0]), abs(dz[1])) / (0.25 * min(ax[0], ax[1], ax[2]))
    big = max(big, abs(dz[2]) / 0.25, abs(dz[3]) / (0.2 * max(z[3], 1.0)))
    sc = 1.0 / big if big > 1.0 else 1.0
    for k in range(4):
        z[k] += sc * dz[k]
    if z[3] <= 0.0:
        z[3] = 1e-3


@jit
def make_ellipsoid_ws():
    """Scratch of :func:`ellipsoid_wrap`: vectors (z, res, rt, zt, dz; 4) and rows
    (w, geo; 8 x 3 each), the Jacobian (4, 4) and an elimination table (4, 8)."""
    return np.zeros((5, 4)), np.zeros((16, 3)), np.zeros((4, 4)), np.zeros((4, 8))


@jit
def ellipsoid_wrap(p, s, ax, st, jinv, steps, up, us, ws):
    """Length of the shortest path from ``p`` to ``s`` outside the ellipsoid with
    semi-axes ``ax`` (local frame); ``up``/``us`` receive ``dL/dp``/``dL/ds``. ``st``
    (``STATE_SIZE``) is the warm start in and the solution out; ``jinv`` (4, 4) the
    inverse Jacobian of the last solve, reused while it contracts (a chord method) and
    recomputed by forward differences when it does not; ``ws`` is
    :func:`make_ellipsoid_ws`. Returns (length, wrapped, converged)."""
    length = math.sqrt((s[0] - p[0]) ** 2 + (s[1] - p[1]) ** 2 + (s[2] - p[2]) ** 2)
    for i in range(3):
        up[i] = (p[i] - s[i]) / length
        us[i] = -up[i]
    t_in, t_out = _segment_hits(p, s, ax)
    if not math.isfinite(t_in):
        st[E_ACTIVE] = 0.0
        return length, False, True
    fresh = st[E_ACTIVE] == 0.0
    if fresh:
        _start(p, s, t_in, t_out, ax, st, ws[1])
    vec, rows, jac = ws[0], ws[1], ws[2]
    z, res, rt, zt, dz = vec[0], vec[1], vec[2], vec[3], vec[4]
    w, geo = rows[:8], rows[8:]
    z[0], z[1], z[2], z[3] = 0.0, 0.0, st[E_PHI], st[E_LEN]
    if not fresh and st[E_DZOK] == 1.0:
        # first-order predictor from the last Hessian: z += dz/dp (p - p_last)
        for i in range(4):
            v = 0.0
            for k in range(3):
                v += st[E_DZ + 3 * i + k] * (p[k] - st[E_P + k])
            z[i] += v
        if z[3] <= 0.0:
            z[3] = st[E_LEN]
    st[E_DZOK] = 0.0
    total = _residuals(p, s, st, z, ax, steps, res, w, geo)
    rn = math.sqrt(res[0] ** 2 + res[1] ** 2 + res[2] ** 2 + res[3] ** 2)
    need_jac = fresh
    ok = rn < NEWTON_TOL
    for _ in range(NEWTON_ITER):
        if ok:
            break
        if need_jac:
            _fd_jacobian(p, s, st, z, res, ax, steps, jac, (zt, rt, w, geo))
            jinv[:, :] = np.linalg.inv(jac)
            need_jac = False
        for i in range(4):
            dz[i] = -(
                jinv[i, 0] * res[0]
                + jinv[i, 1] * res[1]
                + jinv[i, 2] * res[2]
                + jinv[i, 3] * res[3]
            )
        _damped(dz, z, ax)
        total = _residuals(p, s, st, z, ax, steps, res, w, geo)
        rn_new = math.sqrt(res[0] ** 2 + res[1] ** 2 + res[2] ** 2 + res[3] ** 2)
        if rn_new < NEWTON_TOL:
            ok = True
        elif rn_new > 0.25 * rn:
            need_jac = True  # the stale Jacobian no longer contracts
        rn = rn_new
    if not ok or not math.isfinite(total):
        st[E_ACTIVE] = 0.0
        return math.nan, True, False
    t1, d1, t2, n1 = geo[0], geo[1], geo[2], geo[4]
    l1 = math.sqrt((p[0] - t1[0]) ** 2 + (p[1] - t1[1]) ** 2 + (p[2] - t1[2]) ** 2)
    l2 = math.sqrt((s[0] - t2[0]) ** 2 + (s[1] - t2[1]) ** 2 + (s[2] - t2[2]) ** 2)
    for i in range(3):
        up[i] = (p[i] - t1[i]) / l1
        us[i] = (s[i] - t2[i]) / l2
    # recentre the chart on the solution for the next call; the chart's basis at t1
    # then is (d1, n1 x d1), so the solution is z = (0, 0, 0, l) and the Jacobian of
    # the old chart stays a good approximation
    _set_chart(st, t1, d1, n1)
    st[E_LEN] = z[3]
    st[E_ACTIVE] = 1.0
    for i in range(4):
        st[E_RES + i] = res[i]
    for i in range(3):
        st[E_T2 + i] = t2[i]
        st[E_D2 + i] = geo[3][i]
    return total, True, True
