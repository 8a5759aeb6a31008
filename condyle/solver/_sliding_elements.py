"""The ligament knee's elements: bundles (straight, via points, wrapped) and the menisci's
springs, each with its energy, gradient and Hessian (the plateau contacts:
:mod:`condyle.solver._sliding_contact`; the equations: :mod:`condyle.solver._sliding`)."""

from __future__ import annotations

import math

from condyle._numba import jit
from condyle.solver import _kernels, _wrap
from condyle.solver._sliding_layout import (
    L_WRAP,
    LIG_SIZE,
    MEN_SIZE,
    S_FFC,
    S_LIG,
    S_MEN,
    S_NLIG,
    WRAP_CYLINDER,
    WRAP_NONE,
    _point_derivs,
)


# ------------------------------------------------------------------ elements
@jit
def _blankevoort(eps, k, et):
    """(force, d force / d strain, energy / L0) of the Blankevoort law in the Lenhart
    2015 form: transition strain ``et``, twice the linear strain of the paper mode's
    ``_kernels._blankevoort`` (the one definition of the law)."""
    return _kernels._blankevoort(eps, k, 0.5 * et)


@jit
def _ligaments(params, rot, t, g, h, want, forces, sc, wr):
    """Energy of the bundles; adds gradient (want >= 1) and Hessian (want >= 2)."""
    r = rot[0]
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
            ew, f = _wrapped(params, o, i, rot, t, g, h, want, wr)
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
        _point_derivs(p, rot, t, x, dx, ddx)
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
def _moving_end(params, o, rot, t, m, dm, ddm, cross, full):
    """The end of bundle ``o`` that moves relative to its wrap obstacle, in the
    obstacle body's frame, and (``full``) its derivatives: ``dm`` (3, 5), ``ddm`` (3,
    3: the rotation pairs bb, bg, gg) and ``cross`` (2, 3, 3: d2m_i / d rot_a d t_j).
    On a femoral obstacle that is the tibial insertion ``R p_t + t``; on a tibial one
    the femoral insertion ``R^T (p_f - t)``. Returns the fixed end's offset in
    ``params``."""
    r, rb, rg, rbb, rbg, rgg = rot
    if params[o + L_WRAP + 1] == 0.0:
        x0, x1, x2 = params[o + 3], params[o + 4], params[o + 5]
        for i in range(3):
            m[i] = r[i, 0] * x0 + r[i, 1] * x1 + r[i, 2] * x2 + t[i]
            if not full:
                continue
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
        if not full:
            continue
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
def _wrapped(params, o, i, rot, t, g, h, want, wr):
    """Energy and force of bundle ``i`` (offset ``o``) wrapped over its obstacle
    (:mod:`condyle.solver._wrap`); adds gradient and Hessian. The length ``L`` is a
    function of the moving end ``m`` (:func:`_moving_end`) in the obstacle's body, with
    ``dL/dm = u`` the path's unit end tangent and ``d2L/dm2 = G``; so the generalised
    force is ``f u . dm`` and the Hessian ``(f'/L0) (u.dm_a)(u.dm_b) + f dm_a^T G dm_b
    + f u . d2m_ab``."""
    wst, wji, ews, vv, mats, dm, ddm, cross = wr
    m, ml, fl, ul, us, u, ax, sc3 = vv[0], vv[1], vv[2], vv[3], vv[4], vv[5], vv[6], vv[7]
    wm, gl, gb = mats[0], mats[1], mats[2]
    of = _moving_end(params, o, rot, t, m, dm, ddm, cross, False)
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
    l0 = params[o + 8]
    if (_wrap.slack_bound(ml, wst[i], kind, ax) + params[o + 9]) / l0 <= 1.0:
        return 0.0, 0.0  # slack for certain: no path needed
    if kind == WRAP_CYLINDER:
        length, wrapped = _wrap.cylinder_wrap(ml, fl, ax[0], ul, us)
        conv = True
    else:
        length, wrapped, conv = _wrap.ellipsoid_wrap(
            ml, fl, ax, wst[i], wji[i], int(params[ow + 17]), ul, us, ews
        )
        if not conv:  # a stale warm start: once more from the straight segment
            length, wrapped, conv = _wrap.ellipsoid_wrap(
                ml, fl, ax, wst[i], wji[i], int(params[ow + 17]), ul, us, ews
            )
    if not conv or not math.isfinite(length):
        return math.nan, math.nan
    _wrap.slack_anchor(ml, length, wst[i])
    eps = (length + params[o + 9]) / l0 - 1.0
    f, df, en = _blankevoort(eps, params[o + 6], params[o + 7])
    if want == 0 or f == 0.0:
        return en * l0, f
    _moving_end(params, o, rot, t, m, dm, ddm, cross, True)  # taut: the derivatives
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
def _menisci(params, rot, t, g, h, want, forces, sc):
    """Energy of the two meniscus springs (flexion-facet centre vs meniscus centre, in
    the tibial transverse plane); adds gradient and Hessian."""
    r, rb, rg, rbb, rbg, rgg = rot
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
