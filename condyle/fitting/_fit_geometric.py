"""Levenberg-Marquardt on the exact orthogonal distances in (xc, yc, a, b, theta),
priors and bounds on the semi-axes: stage 4 of :mod:`condyle.fitting._kernels`."""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.fitting._fit_base import _FAST_SUMS, RES_ORTHOGONAL, _cholesky_solve, _rho
from condyle.geometry._ellipse_kernels import foot_points_batch, rotate_into


# ---------------------------------------------------- exact distances, geometric LM
@jit(fastmath=_FAST_SUMS)
def _axis_prior(p, prior, g, jtj, cost):
    """Add the semi-axis priors to g, jtj and ``cost``; returns the cost. ``prior`` is
    (a0, sd_a, b0, sd_b, weight), a term inactive where its sd <= 0."""
    for j in range(2):
        sd = prior[2 * j + 1]
        if sd > 0.0:
            wpr = prior[4] / (sd * sd)
            dev = p[2 + j] - prior[2 * j]
            cost += wpr * dev * dev
            g[2 + j] += wpr * dev
            jtj[2 + j, 2 + j] += wpr
    return cost


@jit(fastmath=_FAST_SUMS)
def _param_pass(p, x, y, w, robust, kind, prior, res, jtj, g):
    """Residuals, cost, J^T W J (upper) and J^T W r at p (prior terms included).

    ``robust`` is (loss, s2). Orthogonal residuals are computed in
    the ellipse's canonical frame (major axis first) with the per-ellipse constants
    hoisted out of the loop; the normal-matrix sums are scalars (hot loop, written out:
    moved into helpers, fastmath reorders their sums and the fits change in the last
    bits).
    """
    loss, s2 = robust
    xc, yc, a, b, th = p[0], p[1], p[2], p[3], p[4]
    cth = math.cos(th)
    sth = math.sin(th)
    swap = a < b
    if swap:
        aa, bb, cc, ss = b, a, -sth, cth
    else:
        aa, bb, cc, ss = a, b, cth, sth
    ia = 1.0 / aa
    ib = 1.0 / bb
    ia2 = ia * ia
    ib2 = ib * ib
    n = x.shape[0]
    fus = np.empty(n)
    fvs = np.empty(n)
    if kind == RES_ORTHOGONAL:
        uu = np.empty(n)
        vv = np.empty(n)
        rotate_into(x, y, xc, yc, cc, ss, uu, vv)
        foot_points_batch(aa, bb, uu, vv, fus, fvs, res)
    inv_a = 1.0 / a
    inv_b = 1.0 / b
    cost = 0.0
    g0 = g1 = g2 = g3 = g4 = 0.0
    h00 = h01 = h02 = h03 = h04 = 0.0
    h11 = h12 = h13 = h14 = 0.0
    h22 = h23 = h24 = 0.0
    h33 = h34 = 0.0
    h44 = 0.0
    for i in range(x.shape[0]):
        dx = x[i] - xc
        dy = y[i] - yc
        if kind == RES_ORTHOGONAL:
            fu = fus[i]
            fv = fvs[i]
            r = res[i]
            nu = fu * ia2
            nv = fv * ib2
            nn = math.sqrt(nu * nu + nv * nv)
            if nn == 0.0:
                nu, nv = 1.0, 0.0
            else:
                inn = 1.0 / nn
                nu *= inn
                nv *= inn
            j0 = -(cc * nu - ss * nv)
            j1 = -(ss * nu + cc * nv)
            jaa = -nu * fu * ia
            jbb = -nv * fv * ib
            if swap:
                j2, j3 = jbb, jaa
            else:
                j2, j3 = jaa, jbb
            j4 = nu * fv - nv * fu
        else:
            u = cth * dx + sth * dy
            v = -sth * dx + cth * dy
            ua = u * inv_a
            vb = v * inv_b
            r = ua * ua + vb * vb - 1.0
            j0 = -2.0 * (ua * cth * inv_a - vb * sth * inv_b)
            j1 = -2.0 * (ua * sth * inv_a + vb * cth * inv_b)
            j2 = -2.0 * ua * ua * inv_a
            j3 = -2.0 * vb * vb * inv_b
            j4 = 2.0 * u * v * (inv_a * inv_a - inv_b * inv_b)
        res[i] = r
        wi = w[i]
        if wi == 0.0:
            continue
        rho, wt = _rho(loss, r * r / s2)
        cost += wi * s2 * rho
        wt *= wi
        wk = wt * j0
        g0 += wk * r
        h00 += wk * j0
        h01 += wk * j1
        h02 += wk * j2
        h03 += wk * j3
        h04 += wk * j4
        wk = wt * j1
        g1 += wk * r
        h11 += wk * j1
        h12 += wk * j2
        h13 += wk * j3
        h14 += wk * j4
        wk = wt * j2
        g2 += wk * r
        h22 += wk * j2
        h23 += wk * j3
        h24 += wk * j4
        wk = wt * j3
        g3 += wk * r
        h33 += wk * j3
        h34 += wk * j4
        wk = wt * j4
        g4 += wk * r
        h44 += wk * j4
    g[0] = g0
    jtj[0, 0] = h00
    jtj[0, 1] = h01
    jtj[0, 2] = h02
    jtj[0, 3] = h03
    jtj[0, 4] = h04
    g[1] = g1
    jtj[1, 1] = h11
    jtj[1, 2] = h12
    jtj[1, 3] = h13
    jtj[1, 4] = h14
    g[2] = g2
    jtj[2, 2] = h22
    jtj[2, 3] = h23
    jtj[2, 4] = h24
    g[3] = g3
    jtj[3, 3] = h33
    jtj[3, 4] = h34
    g[4] = g4
    jtj[4, 4] = h44
    return _axis_prior(p, prior, g, jtj, cost)


@jit
def param_lm(p, data, lm, prior, bounds, res, jtj):
    """LM in (xc, yc, a, b, theta) on orthogonal or algebraic residuals.

    ``prior = (a0, sd_a, b0, sd_b, weight)`` adds ``weight ((a - a0)/sd_a)^2`` (and the
    same for b); ``bounds = (lo, hi)`` box-constrains both semi-axes by projection.
    On return ``res`` and ``jtj`` (full, symmetric) belong to the returned p.
    Returns (p, n_iter, cost, converged).
    """
    x, y, w = data  # the points and weights
    loss, s2, kind, max_iter = lm
    g = np.zeros(5)
    jtj_n = np.zeros((5, 5))
    g_n = np.zeros(5)
    a = np.empty((5, 5))
    pn = np.empty(5)
    res_n = np.empty(res.shape[0])
    m_w = 0
    for i in range(w.shape[0]):
        if w[i] > 0.0:
            m_w += 1
    tol_pred = 1e-4 / max(m_w - 5, 1)
    mu = 1e-4
    cost = _param_pass(p, x, y, w, (loss, s2), kind, prior, res, jtj, g)
    it = 0
    converged = False
    while it < max_iter:
        it += 1
        trace = 0.0
        for k in range(5):
            trace += jtj[k, k]
        for k in range(5):
            for l in range(k, 5):
                a[k, l] = jtj[k, l]
                a[l, k] = jtj[k, l]
            a[k, k] += mu * (jtj[k, k] + 1e-12 * trace) + 1e-15 * trace
        step, ok = _cholesky_solve(a, -g, 5)
        if not ok:
            mu *= 10.0
            continue
        for k in range(5):
            pn[k] = p[k] + step[k]
        for k in range(2, 4):
            if pn[k] < bounds[0]:
                pn[k] = bounds[0]
            if pn[k] > bounds[1]:
                pn[k] = bounds[1]
            step[k] = pn[k] - p[k]
        pred = 0.0
        for k in range(5):
            acc = 0.0
            for l in range(5):
                jkl = jtj[k, l] if l >= k else jtj[l, k]
                acc += jkl * step[l]
            pred -= step[k] * (g[k] + 0.5 * acc)
        # predicted decrease below 1e-4 residual variances: the remaining step is
        # ~1e-2 standard errors (statistically converged; exact data iterate on to
        # machine precision because their cost is ~0)
        if pred <= tol_pred * cost + 1e-300:
            converged = True
            break
        if not (pn[2] > 0.0 and pn[3] > 0.0):
            mu *= 4.0
            continue
        ncost = _param_pass(pn, x, y, w, (loss, s2), kind, prior, res_n, jtj_n, g_n)
        if ncost <= cost:
            rel = (cost - ncost) / max(cost, 1e-300)
            p[:] = pn
            res[:] = res_n
            jtj[:, :] = jtj_n
            g[:] = g_n
            cost = ncost
            mu = max(mu / 3.0, 1e-12)
            if rel < 1e-13:
                converged = True
                break
        else:
            mu *= 4.0
            if mu > 1e12:
                converged = True  # no decrease possible: a minimum to working precision
                break
    for k in range(5):
        for l in range(k):
            jtj[k, l] = jtj[l, k]
    return p, it, cost, converged
