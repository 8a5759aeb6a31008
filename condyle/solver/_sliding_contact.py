"""The ligament knee's plateau contacts: the point contact of each condyle's ellipsoid
on its compartment's quadratic plateau (:func:`_contact`) and the patch contact over the
condyle's surface samples on a quadratic or spline plateau (:func:`_contact_patch`), each
with its energy and exact gradient (the equations: :mod:`condyle.solver._sliding`)."""

from __future__ import annotations

import math

from condyle._numba import jit
from condyle.geometry.bspline import bicubic
from condyle.solver._sliding_layout import (
    COND_SIZE,
    PATCH_CAND_MAX,
    PATCH_CAND_MM,
    PATCH_HEAD,
    PATCH_PT,
    PLAT_SIZE,
    S_COND,
    S_PATCH,
    S_PLAT,
    SPLINE_HEAD,
)
from condyle.solver._solver_base import rotated_diagonal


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
        return _contact_patch(params, k, r, rb, rg, t, g, pt, sc)
    o = S_COND + COND_SIZE * k
    xc, yc, zc = params[o], params[o + 1], params[o + 2]
    a, b, c, th = params[o + 3], params[o + 4], params[o + 5], params[o + 6]
    qf = sc[6][0]
    rotated_diagonal(th, a * a, b * b, c * c, qf)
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
    for attempt in range(2):
        if attempt == 1:
            # the warm start (the last foot point, or the plateau's centre at the
            # start) can leave the search wandering on a plateau nearly as curved as
            # the condyle, or when the condyle sits off the plateau's centre: once
            # more from under the condyle's centre (the root is the same)
            fx, fz = cx, cz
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
        if ok:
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
def _plateau_height(params, k, spline, x, z, hv, bw):
    """The compartment's plateau height and its first and second derivatives at ``(x,
    z)`` into ``hv`` (h, h_x, h_z, h_xx, h_xz, h_zz): its spline surface where one is
    packed (``spline``: the offsets of :func:`_spline_view`), else its quadratic."""
    if spline[0] > 0:
        gx0, gz0, step, coef = spline[1], spline[2], spline[3], spline[5]
        bicubic(coef, gx0, gz0, step, x, z, hv, bw)
        return
    op = S_PLAT + PLAT_SIZE * k
    x0, z0, y0 = params[op], params[op + 1], params[op + 2]
    sx, sz = params[op + 3], params[op + 4]
    kxx, kxz, kzz = params[op + 5], params[op + 6], params[op + 7]
    dx, dz = x - x0, z - z0
    hv[0] = y0 + sx * dx + sz * dz + 0.5 * kxx * dx * dx + kxz * dx * dz
    hv[0] += 0.5 * kzz * dz * dz
    hv[1] = sx + kxx * dx + kxz * dz
    hv[2] = sz + kxz * dx + kzz * dz
    hv[3], hv[4], hv[5] = kxx, kxz, kzz


@jit
def _spline_view(params, k, dummy):
    """Compartment ``k``'s packed spline surface: (present, x0, z0, step, (cells x, z),
    coefficients (nx, nz), per-cell coefficient maxima); ``dummy`` (4, 4) stands in
    for both arrays where none is packed."""
    o = int(params[S_PATCH])
    osp = int(params[o + 3 + k])
    if osp <= 0:
        return 0, 0.0, 0.0, 0.0, (0, 0), dummy, dummy
    gx0, gz0, step = params[osp], params[osp + 1], params[osp + 2]
    ncx, ncz = int(params[osp + 3]), int(params[osp + 4])
    oc = osp + SPLINE_HEAD
    coef = params[oc : oc + ncx * ncz].reshape((ncx, ncz))
    ot = oc + ncx * ncz
    top = params[ot : ot + (ncx - 3) * (ncz - 3)].reshape((ncx - 3, ncz - 3))
    return 1, gx0, gz0, step, (ncx, ncz), coef, top


@jit
def _patch_sums(params, k, r, t, sc, sp, acc):
    """The patch's sums over compartment ``k``'s samples (the loop of
    :func:`_contact_patch`, whose docstring gives the model). ``acc`` (4, 3) receives
    ``M`` (rows 0-2: ``sum_i (s_i - t) G_i^T``) and ``G`` (row 3: ``sum_i G_i``,
    ``G_i = dE_i/dy``); returns (energy, force, deepest depth, largest gap and its
    ``(x, z)``, the force-weighted ``(x, z)`` sums, the nearest skipped sample's bound
    gap and its tibial position)."""
    cand, visit, hv, bw = sc[11], sc[12][0], sc[13], sc[14]
    o = int(params[S_PATCH])
    kf = params[o]
    n0 = int(params[o + 1])
    n = n0 if k == 0 else int(params[o + 2])
    start = o + PATCH_HEAD + (0 if k == 0 else PATCH_PT * n0)
    spline = sp[0] > 0
    gx0, gz0, step, coef, top = sp[1], sp[2], sp[3], sp[5], sp[6]
    ncx, ncz = sp[4]
    op = S_PLAT + PLAT_SIZE * k
    x0, z0, y0 = params[op], params[op + 1], params[op + 2]
    sx, sz = params[op + 3], params[op + 4]
    kxx, kxz, kzz = params[op + 5], params[op + 6], params[op + 7]
    best = -math.inf  # the nearest sample by the cells' bounds, while none touches
    bx = by = bz = 0.0
    e = fsum = wx = wz = 0.0
    dmax = gap = -math.inf
    cx = cz = 0.0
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
        else:  # the quadratic, inline (no call per sample in the hot loop)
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
    acc[0, 0], acc[0, 1], acc[0, 2] = m00, m01, m02
    acc[1, 0], acc[1, 1], acc[1, 2] = m10, m11, m12
    acc[2, 0], acc[2, 1], acc[2, 2] = m20, m21, m22
    acc[3, 0], acc[3, 1], acc[3, 2] = sg0, sg1, sg2
    return e, fsum, dmax, gap, cx, cz, wx, wz, best, bx, by, bz


@jit
def _contact_patch(params, k, r, rb, rg, t, g, pt, sc):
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
    ``sc[11]`` (2, ``PATCH_CAND_MAX + 1``): each compartment's count and indices of the
    samples within ``PATCH_CAND_MM`` of the surface, recorded here, and visited alone
    while ``sc[12][0]`` is 1 (the Hessian's differences: the same sums)."""
    hv, bw, acc = sc[13], sc[14], sc[15]
    sp = _spline_view(params, k, sc[16])
    e, fsum, dmax, gap, cx, cz, wx, wz, best, bx, by, bz = _patch_sums(
        params, k, r, t, sc, sp, acc
    )
    if fsum > 0.0:
        cx, cz = wx / fsum, wz / fsum
    elif sp[0] > 0 and best > gap:
        # none touches and the nearest by the bounds was skipped: its exact gap
        _plateau_height(params, k, sp, bx, bz, hv, bw)
        if hv[0] - by > gap:
            gap = hv[0] - by
            cx, cz = bx, bz
    _plateau_height(params, k, sp, cx, cz, hv, bw)
    pt[k, 0], pt[k, 1], pt[k, 2] = cx, hv[0], cz
    if fsum <= 0.0:
        return 0.0, gap, 0.0
    # y = R^T (s - t): dE/dt = -R sum G; dE/d(rotation) = sum_im dR[i, m] M[i, m]
    for jj in range(3):
        g[2 + jj] -= r[jj, 0] * acc[3, 0] + r[jj, 1] * acc[3, 1] + r[jj, 2] * acc[3, 2]
    g[0] += _contract(rb, acc)
    g[1] += _contract(rg, acc)
    return e, dmax, fsum
