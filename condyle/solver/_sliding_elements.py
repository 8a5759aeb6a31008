"""The ligament knee's elements: bundles (straight, via points, wrapped), the menisci's
springs and the plateau contacts, each with its energy, gradient and Hessian (the
equations: :mod:`condyle.solver._sliding`)."""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.geometry.bspline import bicubic
from condyle.solver import _kernels, _wrap
from condyle.solver._sliding_layout import (
    COND_SIZE,
    L_WRAP,
    LIG_SIZE,
    MEN_SIZE,
    PATCH_CAND_MAX,
    PATCH_CAND_MM,
    PATCH_HEAD,
    PATCH_PT,
    PLAT_SIZE,
    S_COND,
    S_FFC,
    S_LIG,
    S_MEN,
    S_NLIG,
    S_PATCH,
    S_PLAT,
    SPLINE_HEAD,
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
    solve fails. With femoral samples packed (``params[S_PATCH] > 0``) the patch
    contact :func:`_contact_patch` replaces it."""
    if params[S_PATCH] > 0.0:
        return _contact_patch(params, k, r, rb, rg, t, g, pt, sc[11], sc[12][0])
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


@jit(inline="always")
def _contract(a, b):
    """``sum_ij a[i, j] b[i, j]`` of two 3 x 3 arrays."""
    acc = 0.0
    for i in range(3):
        for j in range(3):
            acc += a[i, j] * b[i, j]
    return acc


@jit
def _contact_patch(params, k, r, rb, rg, t, g, pt, cand, visit):
    """Elastic-foundation contact of compartment ``k`` integrated over the patch: every
    femoral sample ``s_i`` (area ``A_i``) below the plateau presses with ``K d_i``,
    ``d_i`` its depth along the plateau's normal, ``(h(x, z) - y) / sqrt(1 + h_x^2 +
    h_z^2)`` at its tibial position ``y = R^T (s_i - t)``; energy ``sum K A_i d_i^2 /
    2``, and its exact gradient added to ``g``. Holds for any conformity (a concave
    plateau, a flat one, a condyle less curved than the plateau) and the stiffness
    follows the overlap. Returns (energy, depth, force): the deepest sample's depth
    (the largest vertical gap, negative, when none touches) and the sum of the
    samples' normal forces; ``pt`` (2, 3) receives the force-weighted centre of the
    patch on the plateau (tibial frame). The plateau is the compartment's spline
    surface where one is packed (:mod:`condyle.geometry.bspline`; it ends at its grid,
    a cell beyond the cartilage: no sample outside touches), else its quadratic.
    ``cand`` (2, ``PATCH_CAND_MAX + 1``): each compartment's count and indices of the
    samples within ``PATCH_CAND_MM`` of the surface, recorded here, and visited alone
    when ``visit`` is 1 (the Hessian's differences: the same sums)."""
    o = int(params[S_PATCH])
    kf = params[o]
    n0 = int(params[o + 1])
    n = n0 if k == 0 else int(params[o + 2])
    start = o + PATCH_HEAD + (0 if k == 0 else PATCH_PT * n0)
    op = S_PLAT + PLAT_SIZE * k
    x0, z0, y0 = params[op], params[op + 1], params[op + 2]
    sx, sz = params[op + 3], params[op + 4]
    kxx, kxz, kzz = params[op + 5], params[op + 6], params[op + 7]
    osp = int(params[o + 3 + k])
    spline = osp > 0
    hv = np.empty(6)
    bw = np.empty((6, 4))
    if spline:
        gx0, gz0, step = params[osp], params[osp + 1], params[osp + 2]
        ncx, ncz = int(params[osp + 3]), int(params[osp + 4])
        oc = osp + SPLINE_HEAD
        coef = params[oc : oc + ncx * ncz].reshape((ncx, ncz))
        ot = oc + ncx * ncz
        top = params[ot : ot + (ncx - 3) * (ncz - 3)].reshape((ncx - 3, ncz - 3))
    else:
        gx0 = gz0 = step = 0.0
        coef = np.zeros((4, 4))
        top = np.zeros((1, 1))
    best = -math.inf  # the nearest sample by the cells' bounds, while none touches
    bx = by = bz = 0.0
    e = 0.0
    fsum = 0.0
    dmax = -math.inf
    gap = -math.inf
    cx = cz = 0.0
    wx = wz = 0.0
    sg0 = sg1 = sg2 = 0.0
    m00 = m01 = m02 = m10 = m11 = m12 = m20 = m21 = m22 = 0.0
    listed = visit == 1 and cand[k, 0] >= 0
    n_visit = cand[k, 0] if listed else n
    nc = 0  # candidates recorded (a first pass), -1 past the buffer's end
    for ii in range(n_visit):
        i = cand[k, 1 + ii] if listed else ii
        j = start + PATCH_PT * i
        v0, v1, v2 = params[j] - t[0], params[j + 1] - t[1], params[j + 2] - t[2]
        yx = r[0, 0] * v0 + r[1, 0] * v1 + r[2, 0] * v2
        yy = r[0, 1] * v0 + r[1, 1] * v1 + r[2, 1] * v2
        yz = r[0, 2] * v0 + r[1, 2] * v1 + r[2, 2] * v2
        if spline:
            ux, uz = (yx - gx0) / step, (yz - gz0) / step
            if not (0.0 <= ux < ncx - 3 and 0.0 <= uz < ncz - 3):
                continue  # the surface ends at its grid (a cell beyond the cartilage)
            mc, pc = math.floor(ux), math.floor(uz)
            if yy >= top[mc, pc] + PATCH_CAND_MM:
                if top[mc, pc] - yy > best:
                    best = top[mc, pc] - yy
                    bx, by, bz = yx, yy, yz
                continue
            bicubic(coef, gx0, gz0, step, yx, yz, hv, bw)
            h, hx, hz = hv[0], hv[1], hv[2]
            kxx, kxz, kzz = hv[3], hv[4], hv[5]
        else:
            dx, dz = yx - x0, yz - z0
            hx = sx + kxx * dx + kxz * dz
            hz = sz + kxz * dx + kzz * dz
            h = y0 + sx * dx + sz * dz + 0.5 * kxx * dx * dx + kxz * dx * dz
            h += 0.5 * kzz * dz * dz
        dv = h - yy
        if visit == 0 and nc >= 0 and dv > -PATCH_CAND_MM:
            if nc < PATCH_CAND_MAX:
                cand[k, 1 + nc] = i
                nc += 1
            else:
                nc = -1
        if dv <= 0.0:
            if dv > gap:
                gap = dv
                cx, cz = yx, yz  # the nearest sample, while none touches
            continue
        inn = 1.0 / math.sqrt(1.0 + hx * hx + hz * hz)
        d = dv * inn
        if d > dmax:
            dmax = d
        ka = kf * params[j + 3]
        e += 0.5 * ka * d * d
        fi = ka * d
        fsum += fi
        wx += fi * yx
        wz += fi * yz
        # dE/dy = K A d dd/dy, with the normal's tilt differentiated too
        c3 = d * inn * inn
        ga = fi * (hx * inn - c3 * (hx * kxx + hz * kxz))
        gb = -fi * inn
        gc = fi * (hz * inn - c3 * (hx * kxz + hz * kzz))
        sg0 += ga
        sg1 += gb
        sg2 += gc
        m00 += v0 * ga
        m01 += v0 * gb
        m02 += v0 * gc
        m10 += v1 * ga
        m11 += v1 * gb
        m12 += v1 * gc
        m20 += v2 * ga
        m21 += v2 * gb
        m22 += v2 * gc
    if visit == 0:
        cand[k, 0] = nc
    if fsum > 0.0:
        cx, cz = wx / fsum, wz / fsum
    elif spline and best > gap:
        # none touches and the nearest by the bounds was skipped: its exact gap
        bicubic(coef, gx0, gz0, step, bx, bz, hv, bw)
        if hv[0] - by > gap:
            gap = hv[0] - by
            cx, cz = bx, bz
    pt[k, 0], pt[k, 2] = cx, cz
    if spline:
        bicubic(coef, gx0, gz0, step, cx, cz, hv, bw)
        pt[k, 1] = hv[0]
    else:
        dx, dz = cx - x0, cz - z0
        pt[k, 1] = y0 + sx * dx + sz * dz + 0.5 * kxx * dx * dx + kxz * dx * dz
        pt[k, 1] += 0.5 * kzz * dz * dz
    if fsum <= 0.0:
        return 0.0, gap, 0.0
    # y = R^T (s - t): dE/dt = -R sum G; dE/d(rotation) = sum_im dR[i, m] M[i, m]
    for jj in range(3):
        g[2 + jj] -= r[jj, 0] * sg0 + r[jj, 1] * sg1 + r[jj, 2] * sg2
    mm = np.empty((3, 3))
    mm[0, 0], mm[0, 1], mm[0, 2] = m00, m01, m02
    mm[1, 0], mm[1, 1], mm[1, 2] = m10, m11, m12
    mm[2, 0], mm[2, 1], mm[2, 2] = m20, m21, m22
    g[0] += _contract(rb, mm)
    g[1] += _contract(rg, mm)
    return e, dmax, fsum
