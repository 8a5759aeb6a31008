"""Patellofemoral contact of the patella (:mod:`condyle.solver._patella`): femoral
surface samples against the patella's polynomial height field, a linear elastic
foundation with gradient and Hessian in the patella's coordinates."""

from __future__ import annotations

import math

from condyle._numba import jit
from condyle.solver._patella_layout import (
    B_SIZE,
    H_CULL,
    H_KF,
    H_NB,
    H_NP,
    H_NQ,
    H_POLY,
    H_WIN,
    H_XMIN,
    HEAD,
    MAX_DEPTH_MM,
    O_DEPTH,
    O_NPTS,
    O_PF,
    POLY_DEG,
    PT_SIZE,
    Q_SIZE,
    _add_rot_curvature,
)


# ------------------------------------------------------------------ contact
@jit(inline="always")
def _screen(params, o, s, pu, pv, dv):
    """True when the point ``s`` (patella frame) lies inside the fitted region and
    under the surface; leaves the powers in ``pu``, ``pv`` and ``P`` in ``dv[0]``."""
    ow = o + H_WIN
    ry = (s[1] - params[ow]) / params[ow + 2]
    rz = (s[2] - params[ow + 1]) / params[ow + 3]
    if ry * ry + rz * rz >= 1.0:
        return False  # outside the fitted region: W = 0
    _powers(params, o, s[1], s[2], pu, pv)
    dv[0] = _surface_value(params, o, pu, pv)
    return s[0] > dv[0]


@jit(inline="always")
def _powers(params, o, y, z, pu, pv):
    """``u^k``, ``v^k`` (k = 0..4) of the surface's scaled coordinates at (y, z)."""
    op = o + H_POLY
    sc = params[op + 2]
    u = (y - params[op]) / sc
    v = (z - params[op + 1]) / sc
    pu[0] = 1.0
    pv[0] = 1.0
    for k in range(1, POLY_DEG + 1):
        pu[k] = pu[k - 1] * u
        pv[k] = pv[k - 1] * v


@jit(inline="always")
def _surface_value(params, o, pu, pv):
    """The patellar surface ``P`` from the powers of :func:`_powers`."""
    k = o + H_POLY + 3
    val = 0.0
    for i in range(POLY_DEG + 1):
        for j in range(POLY_DEG + 1 - i):
            val += params[k] * pu[i] * pv[j]
            k += 1
    return val


@jit
def _surface(params, o, pu, pv, dv):
    """The surface's derivatives into ``dv``: P, Py, Pz, Pyy, Pyz, Pzz, Pyyy, Pyyz,
    Pyzz, Pzzz (from the powers of :func:`_powers`)."""
    for i in range(10):
        dv[i] = 0.0
    k = o + H_POLY + 3
    for i in range(POLY_DEG + 1):
        fi = float(i)
        for j in range(POLY_DEG + 1 - i):
            c = params[k]
            k += 1
            if c == 0.0:
                continue
            fj = float(j)
            dv[0] += c * pu[i] * pv[j]
            if i >= 1:
                dv[1] += c * fi * pu[i - 1] * pv[j]
            if j >= 1:
                dv[2] += c * fj * pu[i] * pv[j - 1]
            if i >= 2:
                dv[3] += c * fi * (fi - 1) * pu[i - 2] * pv[j]
            if i >= 1 and j >= 1:
                dv[4] += c * fi * fj * pu[i - 1] * pv[j - 1]
            if j >= 2:
                dv[5] += c * fj * (fj - 1) * pu[i] * pv[j - 2]
            if i >= 3:
                dv[6] += c * fi * (fi - 1) * (fi - 2) * pu[i - 3] * pv[j]
            if i >= 2 and j >= 1:
                dv[7] += c * fi * (fi - 1) * fj * pu[i - 2] * pv[j - 1]
            if i >= 1 and j >= 2:
                dv[8] += c * fi * fj * (fj - 1) * pu[i - 1] * pv[j - 2]
            if j >= 3:
                dv[9] += c * fj * (fj - 1) * (fj - 2) * pu[i] * pv[j - 3]
    sc = params[o + H_POLY + 2]
    s1, s2 = 1.0 / sc, 1.0 / (sc * sc)
    s3 = s1 * s2
    dv[1] *= s1
    dv[2] *= s1
    dv[3] *= s2
    dv[4] *= s2
    dv[5] *= s2
    for i in range(6, 10):
        dv[i] *= s3


@jit
def _window(params, o, y, z, w3):
    """The C1 window ``W`` over the fitted region and its derivatives in (y, z):
    ``w3`` = W, W_y, W_z, W_yy, W_yz, W_zz."""
    ow = o + H_WIN
    dy, dz = y - params[ow], z - params[ow + 1]
    ay2, az2 = params[ow + 2] ** 2, params[ow + 3] ** 2
    r0 = params[ow + 4] ** 2
    rho = dy * dy / ay2 + dz * dz / az2
    for i in range(6):
        w3[i] = 0.0
    if rho >= 1.0:
        return
    if rho <= r0:
        w3[0] = 1.0
        return
    span = 1.0 - r0
    x = (rho - r0) / span
    w3[0] = 1.0 - x * x * (3.0 - 2.0 * x)
    d1 = -6.0 * x * (1.0 - x) / span
    d2 = -(6.0 - 12.0 * x) / (span * span)
    ry, rz = 2.0 * dy / ay2, 2.0 * dz / az2
    w3[1], w3[2] = d1 * ry, d1 * rz
    w3[3] = d2 * ry * ry + d1 * 2.0 / ay2
    w3[4] = d2 * ry * rz
    w3[5] = d2 * rz * rz + d1 * 2.0 / az2


@jit
def _point_energy(params, o, s, kappa, want, ge, he, wk):
    """Energy ``kappa W phi^2 / 2`` of a femoral point at ``s`` (patella frame) that
    :func:`_screen` found under the surface, its gradient ``ge`` (3) and Hessian
    ``he`` (3 x 3) in ``s``; returns (energy, phi)."""
    dv, w3, gd, gn, gp_, hd, hn, hp, pu, pv = wk
    d = s[0] - dv[0]  # the caller's screen left P in dv[0] and the powers in pu, pv
    _window(params, o, s[1], s[2], w3)
    if d > MAX_DEPTH_MM:
        return math.nan, d  # through the cartilage: not a contact state
    _surface(params, o, pu, pv, dv)
    py, pz, pyy, pyz, pzz = dv[1], dv[2], dv[3], dv[4], dv[5]
    nn = math.sqrt(1.0 + py * py + pz * pz)
    phi = d / nn
    w = w3[0]
    e = 0.5 * kappa * w * phi * phi
    if want == 0:
        return e, phi
    gd[0], gd[1], gd[2] = 1.0, -py, -pz
    gn[0], gn[1], gn[2] = 0.0, (py * pyy + pz * pyz) / nn, (py * pyz + pz * pzz) / nn
    for i in range(3):
        gp_[i] = gd[i] / nn - d * gn[i] / (nn * nn)
    gw0, gw1, gw2 = 0.0, w3[1], w3[2]
    ge[0] = kappa * (w * phi * gp_[0] + 0.5 * phi * phi * gw0)
    ge[1] = kappa * (w * phi * gp_[1] + 0.5 * phi * phi * gw1)
    ge[2] = kappa * (w * phi * gp_[2] + 0.5 * phi * phi * gw2)
    if want < 2:
        return e, phi
    for i in range(3):
        for j in range(3):
            hd[i, j] = 0.0
            hn[i, j] = 0.0
    hd[1, 1], hd[1, 2], hd[2, 2] = -pyy, -pyz, -pzz
    hd[2, 1] = hd[1, 2]
    ny, nz = gn[1], gn[2]
    hn[1, 1] = (pyy * pyy + py * dv[6] + pyz * pyz + pz * dv[7] - ny * ny) / nn
    hn[1, 2] = (pyy * pyz + py * dv[7] + pyz * pzz + pz * dv[8] - ny * nz) / nn
    hn[2, 2] = (pyz * pyz + py * dv[8] + pzz * pzz + pz * dv[9] - nz * nz) / nn
    hn[2, 1] = hn[1, 2]
    n2, n3 = nn * nn, nn * nn * nn
    for i in range(3):
        for j in range(3):
            hp[i, j] = (
                hd[i, j] / nn
                - (gd[i] * gn[j] + gn[i] * gd[j]) / n2
                - d * hn[i, j] / n2
                + 2.0 * d * gn[i] * gn[j] / n3
            )
    gw = (gw0, gw1, gw2)
    hw = ((0.0, 0.0, 0.0), (0.0, w3[3], w3[4]), (0.0, w3[4], w3[5]))
    for i in range(3):
        for j in range(3):
            he[i, j] = kappa * (
                w * (gp_[i] * gp_[j] + phi * hp[i, j])
                + phi * (gp_[i] * gw[j] + gw[i] * gp_[j])
                + 0.5 * phi * phi * hw[i][j]
            )
    return e, phi


@jit
def contact(params, o, rp, tp, want, gp, hpp, out, wk):
    """Energy of the patellofemoral contact; adds its gradient and Hessian in the
    patella's coordinates; ``out`` receives the contact force, depth and count."""
    v3, m3, pwk = wk
    s, v, ge, gf, fsum, cw = v3[0], v3[1], v3[2], v3[3], v3[4], v3[5]
    he, hf, jm = m3[0], m3[1], m3[2]
    nb, nq = int(params[o + H_NB]), int(params[o + H_NQ])
    op = o + HEAD + B_SIZE * nb + Q_SIZE * nq
    n_pts = int(params[o + H_NP])
    kf = params[o + H_KF]
    oc = o + H_CULL
    for i in range(3):
        cw[i] = (
            tp[i]
            + rp[i, 0] * params[oc]
            + rp[i, 1] * params[oc + 1]
            + rp[i, 2] * params[oc + 2]
        )
        fsum[i] = 0.0
    rc2 = params[oc + 3] ** 2
    e = 0.0
    deepest = 0.0
    n_in = 0
    for k in range(n_pts):
        ok = op + PT_SIZE * k
        e0 = params[ok] - cw[0]
        e1 = params[ok + 1] - cw[1]
        e2 = params[ok + 2] - cw[2]
        if e0 * e0 + e1 * e1 + e2 * e2 > rc2:
            continue
        for i in range(3):
            v[i] = params[ok + i] - tp[i]
        s[0] = rp[0, 0] * v[0] + rp[1, 0] * v[1] + rp[2, 0] * v[2]
        if s[0] <= params[o + H_XMIN]:
            continue
        s[1] = rp[0, 1] * v[0] + rp[1, 1] * v[1] + rp[2, 1] * v[2]
        s[2] = rp[0, 2] * v[0] + rp[1, 2] * v[1] + rp[2, 2] * v[2]
        if not _screen(params, o, s, pwk[8], pwk[9], pwk[0]):
            continue
        ek, phi = _point_energy(params, o, s, kf * params[ok + 3], want, ge, he, pwk)
        if ek == 0.0:
            continue
        if not math.isfinite(ek):
            return math.nan
        e += ek
        n_in += 1
        deepest = max(deepest, phi)
        if want == 0:
            continue
        for i in range(3):
            gf[i] = rp[i, 0] * ge[0] + rp[i, 1] * ge[1] + rp[i, 2] * ge[2]
            fsum[i] += gf[i]
        _chain_point(gf, he, hf, jm, v, rp, want, gp, hpp)
    out[O_PF] = math.sqrt(fsum[0] ** 2 + fsum[1] ** 2 + fsum[2] ** 2)
    out[O_DEPTH] = deepest
    out[O_NPTS] = n_in
    return e


@jit
def _chain_point(gf, he, hf, jm, v, rp, want, gp, hpp):
    """A femoral point's gradient ``gf`` (femoral frame) and Hessian ``he`` (patella
    frame) carried to the patella's coordinates through ``w = exp(-[w]) (f - t)``:
    ``dw/dw_a = v x e_a``, ``dw/dt = -I``."""
    # jm: d w / d p (3 x 6)
    jm[0, 0], jm[1, 0], jm[2, 0] = 0.0, v[2], -v[1]
    jm[0, 1], jm[1, 1], jm[2, 1] = -v[2], 0.0, v[0]
    jm[0, 2], jm[1, 2], jm[2, 2] = v[1], -v[0], 0.0
    for i in range(3):
        for j in range(3):
            jm[i, 3 + j] = -1.0 if i == j else 0.0
    for a in range(6):
        gp[a] += gf[0] * jm[0, a] + gf[1] * jm[1, a] + gf[2] * jm[2, a]
    if want < 2:
        return
    # H in the femoral frame: R he R^T
    for i in range(3):
        for j in range(3):
            s = 0.0
            for a in range(3):
                for b in range(3):
                    s += rp[i, a] * he[a, b] * rp[j, b]
            hf[i, j] = s
    for a in range(6):
        for b in range(a, 6):
            s = 0.0
            for i in range(3):
                s += jm[i, a] * (
                    hf[i, 0] * jm[0, b] + hf[i, 1] * jm[1, b] + hf[i, 2] * jm[2, b]
                )
            hpp[a, b] += s
            if b != a:
                hpp[b, a] += s
    _add_rot_curvature(hpp, 1.0, gf, v)
    # d2w / dw_a dt_j = e_a x e_j: gf . (e_a x e_j) = eps_ajk gf_k
    for a in range(3):
        for j in range(3):
            if a == j:
                continue
            k = 3 - a - j
            sign = 1.0 if (j - a) % 3 == 1 else -1.0
            val = sign * gf[k]
            hpp[a, 3 + j] += val
            hpp[3 + j, a] += val
