"""The paper-mode knee's residual and Jacobian at one pose (:func:`evaluate`: ligaments,
meniscal contacts, load) and its output record (the equations:
:mod:`condyle.solver._kernels`)."""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from condyle._numba import jit
from condyle.solver._solver_base import (
    HORN_CONDYLE,
    HORN_SIZE,
    L_SCALE,
    LIG_SIZE,
    P_HORN,
    P_LIG,
    P_LOAD,
    P_ML,
    P_NLIG,
    _inv3,
    _point_derivs,
    condyle_matrix,
    ellipsoid_distance,
    rotations,
)


# ---------------------------------------------------------------- the evaluation
@jit
def _blankevoort(eps, k, el):
    """(force, d force / d strain, energy / L0) of the Blankevoort law."""
    if eps <= 0.0:
        return 0.0, 0.0, 0.0
    if eps <= 2.0 * el:
        return 0.25 * k * eps * eps / el, 0.5 * k * eps / el, k * eps**3 / (12.0 * el)
    return (
        k * (eps - el),
        k,
        2.0 * k * el * el / 3.0 + 0.5 * k * ((eps - el) ** 2 - el * el),
    )


# the evaluation's outputs (the residuals and the reduced system) and its scratch
Evaluation = namedtuple(
    "Evaluation",
    (
        # residuals: equilibrium (5), contact gaps (4), isometric lengths, menisci (4, 3)
        "res_q",
        "res_g",
        "res_h",
        "res_d",
        # per contact: the point, its gap, w = R^T grad g, the meniscus elimination
        # d delta = e + E dq + f dlam, A = dg/dq, W = dw/dq
        "xs",
        "gs",
        "ws",
        "es",
        "Es",
        "fs",
        "As",
        "Wms",
        # the Hessian of V in q, the menisci's R^T hess R, the isometric rows
        "hqq",
        "hds",
        "dh",
        # the reduced Newton system
        "nmat",
        "rhs",
        # rotations and their derivatives, the condyle matrices and centres
        "rz",
        "r",
        "rb",
        "rg",
        "rbb",
        "rbg",
        "rgg",
        "cmat",
        "ccen",
        # scratch
        "v3a",
        "v3b",
        "v3c",
        "m35a",
        "m35b",
        "m33a",
        "m33b",
        "m33c",
        "m33d",
        "m33e",
        "m33f",
        "v5",
        "cmat2",
    ),
)


@jit
def evaluate(params, alpha, q, lam, mu, delta, active, jac, out):
    """Residuals and (``jac``) the reduced Newton system at one state. One body on
    purpose: split into five stages (load, ligaments, each contact, its meniscal
    point, the assembly) the paper mode ran at three quarters of its speed as plain
    calls, and at 0.91 and 0.90 of it inlined at the IR level, whether the stages
    took the :data:`Evaluation` tuple or only their arrays (answers bit for bit the
    same; 8 alternating rounds of benchmarks/solver.py's 3000 variants on one core).

    ``out`` is the :data:`Evaluation` workspace, filled in place:
    ``(res_q(5), res_g(4), res_h(niso), res_d(4,3), x(4,3), g(4), w(4,3), e(4,3),
    E(4,3,5), f(4,3), A(4,5), Wm(4,3,5), Hqq(5,5), Hd(4,3,3), Dh(niso,5), Nmat, rhs)``.
    With ``jac`` the reduced matrix ``Nmat`` (unknowns dq(5), dlam(4), dmu) and ``rhs``
    are assembled (meniscal displacements eliminated: ``d delta_k = e_k + E_k dq +
    f_k dlam_k``).
    """
    (
        res_q,
        res_g,
        res_h,
        res_d,
        xs,
        gs,
        ws,
        es,
        Es,
        fs,
        As,
        Wms,
        hqq,
        hds,
        dh,
        nmat,
        rhs,
        rz,
        r,
        rb,
        rg,
        rbb,
        rbg,
        rgg,
        cmat,
        ccen,
        v3a,
        v3b,
        v3c,
        m35a,
        m35b,
        m33a,
        m33b,
        m33c,
        m33d,
        m33e,
        m33f,
        v5,
        cmat2,
    ) = out
    n_lig = int(params[P_NLIG])
    rotations(alpha, q[0], q[1], rz, r, rb, rg, rbb, rbg, rgg)
    t = q[2:5]
    # ---- load, springs, ligaments: gradient and Hessian of V ---------------------
    for i in range(5):
        res_q[i] = 0.0
        if jac:  # without jac the derivative arrays keep the last linearisation
            for j in range(5):
                hqq[i, j] = 0.0
    ol = P_LOAD
    fl = v3a
    for i in range(3):
        fl[i] = (
            rz[i, 0] * params[ol] + rz[i, 1] * params[ol + 1] + rz[i, 2] * params[ol + 2]
        )
    ap = params[ol + 3 : ol + 6]
    xa = v3b
    dxa = m35a
    ddxa = m33a
    _point_derivs(ap, (r, rb, rg, rbb, rbg, rgg), t, xa, dxa, ddxa)
    for j in range(5):
        res_q[j] -= fl[0] * dxa[0, j] + fl[1] * dxa[1, j] + fl[2] * dxa[2, j]
    if jac:
        hqq[0, 0] -= fl[0] * ddxa[0, 0] + fl[1] * ddxa[1, 0] + fl[2] * ddxa[2, 0]
        v = fl[0] * ddxa[0, 1] + fl[1] * ddxa[1, 1] + fl[2] * ddxa[2, 1]
        hqq[0, 1] -= v
        hqq[1, 0] -= v
        hqq[1, 1] -= fl[0] * ddxa[0, 2] + fl[1] * ddxa[1, 2] + fl[2] * ddxa[2, 2]
    res_q[0] -= params[ol + 6]
    res_q[1] -= params[ol + 7]
    kml = params[P_ML]
    res_q[4] += kml * (t[2] - params[P_ML + 1])
    if jac:
        hqq[4, 4] += kml
    xt = v3b
    dxt = m35a
    ddxt = m33a
    dl = v5
    i_iso = 0
    for li in range(n_lig):
        o = P_LIG + LIG_SIZE * li
        _point_derivs(params[o + 3 : o + 6], (r, rb, rg, rbb, rbg, rgg), t, xt, dxt, ddxt)
        d0 = params[o] - xt[0]
        d1 = params[o + 1] - xt[1]
        d2 = params[o + 2] - xt[2]
        length = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        u0, u1, u2 = d0 / length, d1 / length, d2 / length
        for j in range(5):
            dl[j] = -(u0 * dxt[0, j] + u1 * dxt[1, j] + u2 * dxt[2, j])
        iso = params[o + 9] > 0.5
        if iso:
            coef = -mu[i_iso]  # Lagrangian term -mu h
            res_h[i_iso] = length - params[o + 10]
            if jac:
                for j in range(5):
                    dh[i_iso, j] = dl[j]
            fd = 0.0
        else:
            l0 = params[o + 8]
            eps = (length - l0) / l0
            coef, fd, _ = _blankevoort(eps, params[o + 6], params[o + 7])
            fd /= l0
        for j in range(5):
            res_q[j] += coef * dl[j]
        if jac:
            for i in range(5):
                for j in range(5):
                    dxi = (
                        dxt[0, i] * dxt[0, j]
                        + dxt[1, i] * dxt[1, j]
                        + dxt[2, i] * dxt[2, j]
                    )
                    ui = u0 * dxt[0, i] + u1 * dxt[1, i] + u2 * dxt[2, i]
                    uj = u0 * dxt[0, j] + u1 * dxt[1, j] + u2 * dxt[2, j]
                    d2l = (dxi - ui * uj) / length
                    if i < 2 and j < 2:
                        kk = i + j  # 0: bb, 1: bg, 2: gg
                        d2l -= u0 * ddxt[0, kk] + u1 * ddxt[1, kk] + u2 * ddxt[2, kk]
                    hqq[i, j] += fd * dl[i] * dl[j] + coef * d2l
        if iso:
            i_iso += 1
    n_iso = i_iso
    # ---- contacts ---------------------------------------------------------------
    p = v3b
    dxk = m35a
    ddxk = m33a
    grad = v3c
    hess = m33b
    mtmp = m33c
    minv = m33d
    hdx = m35b
    sh = m33e
    rh = m33f
    for k in range(4):
        oh = P_HORN + HORN_SIZE * k
        ck = HORN_CONDYLE[k]
        for i in range(3):
            p[i] = params[oh + i] + delta[k, i]
        _point_derivs(p, (r, rb, rg, rbb, rbg, rgg), t, xs[k], dxk, ddxk)
        g = ellipsoid_distance(xs[k], cmat[ck], cmat2[ck], ccen[ck], grad, hess, jac)
        gs[k] = g
        act = active[k]
        lk = lam[k]
        comp = params[oh + 3 : oh + 6]
        # w = R^T grad g (tibial frame) and A = dg/dq; the meniscus and equilibrium
        # residuals
        for i in range(3):
            wi = r[0, i] * grad[0] + r[1, i] * grad[1] + r[2, i] * grad[2]
            res_d[k, i] = delta[k, i] - (lk * comp[i] * wi if act else 0.0)
            if jac:
                ws[k, i] = wi
        for j in range(5):
            aj = grad[0] * dxk[0, j] + grad[1] * dxk[1, j] + grad[2] * dxk[2, j]
            res_q[j] -= lk * aj
            if jac:
                As[k, j] = aj
        res_g[k] = g if act else lk
        if not jac:
            continue
        # dx = [dx_rot | I] (two rotations, three translations), so
        # hess dx = [hess dx_rot | hess]; only the rotational columns are computed
        for i in range(3):
            for j in range(2):
                hdx[i, j] = (
                    hess[i, 0] * dxk[0, j]
                    + hess[i, 1] * dxk[1, j]
                    + hess[i, 2] * dxk[2, j]
                )
            for j in range(3):
                hdx[i, 2 + j] = hess[i, j]
        # Hqq -= lam (dx^T hess dx + grad . ddx), by blocks (hess is symmetric)
        for i in range(2):
            for j in range(2):
                v = dxk[0, i] * hdx[0, j] + dxk[1, i] * hdx[1, j] + dxk[2, i] * hdx[2, j]
                kk = i + j
                v += grad[0] * ddxk[0, kk] + grad[1] * ddxk[1, kk] + grad[2] * ddxk[2, kk]
                hqq[i, j] -= lk * v
            for j in range(3):
                v = lk * hdx[j, i]
                hqq[i, 2 + j] -= v
                hqq[2 + j, i] -= v
        for i in range(3):
            for j in range(3):
                hqq[2 + i, 2 + j] -= lk * hess[i, j]
        # R^T hess (3x3): the translational columns of W and half of S
        for i in range(3):
            for j in range(3):
                rh[i, j] = (
                    r[0, i] * hess[0, j] + r[1, i] * hess[1, j] + r[2, i] * hess[2, j]
                )
        # W = d w / d q (3x5): R_j^T grad + R^T hess dx_j
        for i in range(3):
            for j in range(2):
                v = r[0, i] * hdx[0, j] + r[1, i] * hdx[1, j] + r[2, i] * hdx[2, j]
                if j == 0:
                    v += rb[0, i] * grad[0] + rb[1, i] * grad[1] + rb[2, i] * grad[2]
                else:
                    v += rg[0, i] * grad[0] + rg[1, i] * grad[1] + rg[2, i] * grad[2]
                Wms[k, i, j] = v
            for j in range(3):
                Wms[k, i, 2 + j] = rh[i, j]
        # S = R^T hess R (3x3)
        for i in range(3):
            for j in range(3):
                sh[i, j] = rh[i, 0] * r[0, j] + rh[i, 1] * r[1, j] + rh[i, 2] * r[2, j]
                hds[k, i, j] = sh[i, j]
        # meniscus block M = I - lam C S (only for active elastic contacts)
        for i in range(3):
            for j in range(3):
                mtmp[i, j] = (1.0 if i == j else 0.0) - (
                    lk * comp[i] * sh[i, j] if act else 0.0
                )
        if not _inv3(mtmp, minv):
            for i in range(3):
                for j in range(3):
                    minv[i, j] = 1.0 if i == j else 0.0
        for i in range(3):
            es[k, i] = 0.0
            fs[k, i] = 0.0
            for j in range(5):
                Es[k, i, j] = 0.0
        if act:
            for i in range(3):
                acc_e = 0.0
                acc_f = 0.0
                for m in range(3):
                    acc_e -= minv[i, m] * res_d[k, m]
                    acc_f += minv[i, m] * comp[m] * ws[k, m]
                es[k, i] = acc_e
                fs[k, i] = acc_f
                for j in range(5):
                    acc = 0.0
                    for m in range(3):
                        acc += minv[i, m] * comp[m] * Wms[k, m, j]
                    Es[k, i, j] = lk * acc
        else:
            for i in range(3):
                es[k, i] = -res_d[k, i]
    if not jac:
        return n_iso
    # ---- assemble the reduced system -------------------------------------------
    nn = 9 + n_iso
    for i in range(nn):
        rhs[i] = 0.0
        for j in range(nn):
            nmat[i, j] = 0.0
    for i in range(5):
        rhs[i] = -res_q[i]
        for j in range(5):
            nmat[i, j] = hqq[i, j]
    for k in range(4):
        lk = lam[k]
        # q rows: - lam W^T (e + E dq + f dlam) - A^T dlam
        for i in range(5):
            wt_e = 0.0
            wt_f = 0.0
            for m in range(3):
                wt_e += Wms[k, m, i] * es[k, m]
                wt_f += Wms[k, m, i] * fs[k, m]
            rhs[i] += lk * wt_e
            nmat[i, 5 + k] = -As[k, i] - lk * wt_f
            for j in range(5):
                acc = 0.0
                for m in range(3):
                    acc += Wms[k, m, i] * Es[k, m, j]
                nmat[i, j] -= lk * acc
        # contact / release rows
        if active[k]:
            we = 0.0
            wf = 0.0
            for m in range(3):
                we += ws[k, m] * es[k, m]
                wf += ws[k, m] * fs[k, m]
            rhs[5 + k] = -res_g[k] - we
            nmat[5 + k, 5 + k] = wf
            for j in range(5):
                acc = 0.0
                for m in range(3):
                    acc += ws[k, m] * Es[k, m, j]
                nmat[5 + k, j] = As[k, j] + acc
        else:
            rhs[5 + k] = -lam[k]
            nmat[5 + k, 5 + k] = 1.0
    for ii in range(n_iso):
        rhs[9 + ii] = -res_h[ii]
        for j in range(5):
            nmat[9 + ii, j] = dh[ii, j]
            nmat[j, 9 + ii] = -dh[ii, j]
    return n_iso


@jit
def make_out(n_iso):
    """An :data:`Evaluation` workspace for a model with ``n_iso`` isometric bundles."""
    nn = 9 + n_iso
    return Evaluation(
        np.empty(5),
        np.empty(4),
        np.empty(max(n_iso, 1)),
        np.empty((4, 3)),
        np.empty((4, 3)),
        np.empty(4),
        np.empty((4, 3)),
        np.empty((4, 3)),
        np.empty((4, 3, 5)),
        np.empty((4, 3)),
        np.empty((4, 5)),
        np.empty((4, 3, 5)),
        np.empty((5, 5)),
        np.empty((4, 3, 3)),
        np.empty((max(n_iso, 1), 5)),
        np.empty((nn, nn)),
        np.empty(nn),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((2, 3, 3)),
        np.empty((2, 3)),
        np.empty(3),
        np.empty(3),
        np.empty(3),
        np.empty((3, 5)),
        np.empty((3, 5)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty(5),
        np.empty((2, 3, 3)),
    )


@jit
def prepare_out(params, out):
    """Per-model constants in the workspace: condyle matrices M, M^2 and centres."""
    cmat, ccen, cmat2 = out.cmat, out.ccen, out.cmat2
    for k in range(2):
        condyle_matrix(params, k, cmat[k], ccen[k])
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for m in range(3):
                    acc += cmat[k, i, m] * cmat[k, m, j]
                cmat2[k, i, j] = acc


@jit
def count_iso(params):
    n = 0
    for li in range(int(params[P_NLIG])):
        if params[P_LIG + LIG_SIZE * li + 9] > 0.5:
            n += 1
    return n


# ------------------------------------------------------------------- scaled norm
@jit
def _scales(params, fscale):
    f = math.sqrt(params[P_LOAD] ** 2 + params[P_LOAD + 1] ** 2 + params[P_LOAD + 2] ** 2)
    return max(f, fscale)


@jit
def residual_norm(out, n_iso, active, lam, fref):
    """Scaled infinity norm: forces / F_ref, moments / (F_ref L), distances in mm."""
    res_q, res_g, res_h, res_d = out.res_q, out.res_g, out.res_h, out.res_d
    m = 0.0
    for i in range(5):
        s = fref * L_SCALE if i < 2 else fref
        m = max(m, abs(res_q[i]) / s)
    for k in range(4):
        m = max(m, abs(res_g[k]) if active[k] else abs(lam[k]) / fref)
        for i in range(3):
            m = max(m, abs(res_d[k, i]))
    for ii in range(n_iso):
        m = max(m, abs(res_h[ii]))
    return m
