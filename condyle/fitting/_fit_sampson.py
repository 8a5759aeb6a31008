"""Levenberg-Marquardt on the Sampson distance, the step taken in the six conic
coefficients: stage 3 of :mod:`condyle.fitting._kernels`."""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.fitting._fit_base import _FAST_SUMS, _cholesky_solve, _irls_weights
from condyle.fitting._fit_conic import conic_to_params
from condyle.geometry._ellipse_kernels import foot_points_batch, rotate_into


# ------------------------------------------------------------ Sampson distance LM
@jit(fastmath=_FAST_SUMS)
def _sampson_pass(c, x, y, w, loss, s2, res, jtj, g, want_jac):
    """Residuals into res; cost; and (want_jac) J^T W J (upper) and J^T W r.

    Three loops without branches (they vectorise): residuals, IRLS weights
    (:func:`_irls_weights`), and the normal-matrix sums, written out as scalars (kept
    in registers instead of a heap array).
    """
    c0, c1, c2, c3, c4, c5 = c[0], c[1], c[2], c[3], c[4], c[5]
    n = x.shape[0]
    igs = np.empty(n)
    for i in range(n):
        xi = x[i]
        yi = y[i]
        f = c0 * xi * xi + c1 * xi * yi + c2 * yi * yi + c3 * xi + c4 * yi + c5
        fx = 2.0 * c0 * xi + c1 * yi + c3
        fy = c1 * xi + 2.0 * c2 * yi + c4
        ig = 1.0 / max(math.sqrt(fx * fx + fy * fy), 1e-12)
        igs[i] = ig
        res[i] = f * ig
    wts = np.empty(n)
    cost = _irls_weights(loss, s2, res, w, wts)
    if not want_jac:
        return cost
    g0 = 0.0
    g1 = 0.0
    g2 = 0.0
    g3 = 0.0
    g4 = 0.0
    g5 = 0.0
    h00 = 0.0
    h01 = 0.0
    h02 = 0.0
    h03 = 0.0
    h04 = 0.0
    h05 = 0.0
    h11 = 0.0
    h12 = 0.0
    h13 = 0.0
    h14 = 0.0
    h15 = 0.0
    h22 = 0.0
    h23 = 0.0
    h24 = 0.0
    h25 = 0.0
    h33 = 0.0
    h34 = 0.0
    h35 = 0.0
    h44 = 0.0
    h45 = 0.0
    h55 = 0.0
    for i in range(n):
        xi = x[i]
        yi = y[i]
        fx = 2.0 * c0 * xi + c1 * yi + c3
        fy = c1 * xi + 2.0 * c2 * yi + c4
        ig = igs[i]
        r = res[i]
        wt = wts[i]
        q = r * ig * ig
        j0 = xi * xi * ig - q * (fx * 2.0 * xi)
        j1 = xi * yi * ig - q * (fx * yi + fy * xi)
        j2 = yi * yi * ig - q * (fy * 2.0 * yi)
        j3 = xi * ig - q * fx
        j4 = yi * ig - q * fy
        j5 = ig
        wk = wt * j0
        g0 += wk * r
        h00 += wk * j0
        h01 += wk * j1
        h02 += wk * j2
        h03 += wk * j3
        h04 += wk * j4
        h05 += wk * j5
        wk = wt * j1
        g1 += wk * r
        h11 += wk * j1
        h12 += wk * j2
        h13 += wk * j3
        h14 += wk * j4
        h15 += wk * j5
        wk = wt * j2
        g2 += wk * r
        h22 += wk * j2
        h23 += wk * j3
        h24 += wk * j4
        h25 += wk * j5
        wk = wt * j3
        g3 += wk * r
        h33 += wk * j3
        h34 += wk * j4
        h35 += wk * j5
        wk = wt * j4
        g4 += wk * r
        h44 += wk * j4
        h45 += wk * j5
        wk = wt * j5
        g5 += wk * r
        h55 += wk * j5
    g[0] = g0
    jtj[0, 0] = h00
    jtj[0, 1] = h01
    jtj[0, 2] = h02
    jtj[0, 3] = h03
    jtj[0, 4] = h04
    jtj[0, 5] = h05
    g[1] = g1
    jtj[1, 1] = h11
    jtj[1, 2] = h12
    jtj[1, 3] = h13
    jtj[1, 4] = h14
    jtj[1, 5] = h15
    g[2] = g2
    jtj[2, 2] = h22
    jtj[2, 3] = h23
    jtj[2, 4] = h24
    jtj[2, 5] = h25
    g[3] = g3
    jtj[3, 3] = h33
    jtj[3, 4] = h34
    jtj[3, 5] = h35
    g[4] = g4
    jtj[4, 4] = h44
    jtj[4, 5] = h45
    g[5] = g5
    jtj[5, 5] = h55
    return cost


@jit(fastmath=_FAST_SUMS)
def _conic_exact_pass(c, x, y, w, loss, s2, res, jtj, g):
    """Exact signed distances to the conic ``c`` (an ellipse) and their Jacobian.

    For the implicit curve ``F(x; c) = 0`` a change ``dc`` moves the curve along its
    outward normal by ``-z(x_f) . dc / |grad F(x_f)|`` at the foot point ``x_f``
    (``z = (x^2, xy, y^2, x, y, 1)``), so ``d(dist)/dc = z(x_f) / |grad F(x_f)|``: the
    foot point itself is stationary. Returns the cost (inf when c is not an ellipse).
    """
    xc, yc, a, b, th, ok = conic_to_params(c)
    if not ok:
        return np.inf
    sgn = 1.0 if c[0] + c[2] > 0.0 else -1.0  # F < 0 inside, F > 0 outside
    c0, c1, c2, c3, c4 = sgn * c[0], sgn * c[1], sgn * c[2], sgn * c[3], sgn * c[4]
    cth = math.cos(th)
    sth = math.sin(th)
    n = x.shape[0]
    uu = np.empty(n)
    vv = np.empty(n)
    rotate_into(x, y, xc, yc, cth, sth, uu, vv)
    fus = np.empty(n)
    fvs = np.empty(n)
    foot_points_batch(a, b, uu, vv, fus, fvs, res)
    g0 = g1 = g2 = g3 = g4 = g5 = 0.0
    h00 = h01 = h02 = h03 = h04 = h05 = 0.0
    h11 = h12 = h13 = h14 = h15 = 0.0
    h22 = h23 = h24 = h25 = 0.0
    h33 = h34 = h35 = 0.0
    h44 = h45 = h55 = 0.0
    wts = np.empty(n)
    cost = _irls_weights(loss, s2, res, w, wts)
    for i in range(n):
        r = res[i]
        wt = wts[i]
        fu = fus[i]
        fv = fvs[i]
        xf = xc + cth * fu - sth * fv
        yf = yc + sth * fu + cth * fv
        gx = 2.0 * c0 * xf + c1 * yf + c3
        gy = c1 * xf + 2.0 * c2 * yf + c4
        ig = sgn / math.sqrt(gx * gx + gy * gy)
        j0 = xf * xf * ig
        j1 = xf * yf * ig
        j2 = yf * yf * ig
        j3 = xf * ig
        j4 = yf * ig
        j5 = ig
        wk = wt * j0
        g0 += wk * r
        h00 += wk * j0
        h01 += wk * j1
        h02 += wk * j2
        h03 += wk * j3
        h04 += wk * j4
        h05 += wk * j5
        wk = wt * j1
        g1 += wk * r
        h11 += wk * j1
        h12 += wk * j2
        h13 += wk * j3
        h14 += wk * j4
        h15 += wk * j5
        wk = wt * j2
        g2 += wk * r
        h22 += wk * j2
        h23 += wk * j3
        h24 += wk * j4
        h25 += wk * j5
        wk = wt * j3
        g3 += wk * r
        h33 += wk * j3
        h34 += wk * j4
        h35 += wk * j5
        wk = wt * j4
        g4 += wk * r
        h44 += wk * j4
        h45 += wk * j5
        wk = wt * j5
        g5 += wk * r
        h55 += wk * j5
    g[0] = g0
    jtj[0, 0] = h00
    jtj[0, 1] = h01
    jtj[0, 2] = h02
    jtj[0, 3] = h03
    jtj[0, 4] = h04
    jtj[0, 5] = h05
    g[1] = g1
    jtj[1, 1] = h11
    jtj[1, 2] = h12
    jtj[1, 3] = h13
    jtj[1, 4] = h14
    jtj[1, 5] = h15
    g[2] = g2
    jtj[2, 2] = h22
    jtj[2, 3] = h23
    jtj[2, 4] = h24
    jtj[2, 5] = h25
    g[3] = g3
    jtj[3, 3] = h33
    jtj[3, 4] = h34
    jtj[3, 5] = h35
    g[4] = g4
    jtj[4, 4] = h44
    jtj[4, 5] = h45
    g[5] = g5
    jtj[5, 5] = h55
    return cost


@jit
def conic_lm(c, data, lm, res, jtj):
    """LM in conic coefficients on Sampson or (``exact``) orthogonal distances.

    Returns (c, n_iter, cost, converged). The coefficients are kept at unit norm; the
    gauge direction (c itself, along which the residuals do not change) is removed by
    adding ``trace * c c^T`` to the normal matrix. With ``ellipse_only`` a step leaving
    the ellipses is refused (exact distances exist for ellipses only, so ``exact``
    implies it). Iteration stops when the predicted decrease is below ``tol`` residual
    variances (a remaining step of ~sqrt(tol) standard errors). A step that makes a
    semi-axis exceed ``max_axis`` is refused (a trust region against the descent to
    infinite ellipses). On return ``res`` and ``jtj`` (upper triangle) belong to the
    returned c.
    """
    x, y, w = data
    loss, s2, max_iter, ellipse_only, tol, exact, max_axis = lm
    g = np.zeros(6)
    jtj_n = np.zeros((6, 6))
    g_n = np.zeros(6)
    a = np.empty((6, 6))
    cn = np.empty(6)
    res_n = np.empty(res.shape[0])
    m_w = 0
    for i in range(w.shape[0]):
        if w[i] > 0.0:
            m_w += 1
    tol_pred = tol / max(m_w - 5, 1)
    mu = 1e-4
    if exact:
        cost = _conic_exact_pass(c, x, y, w, loss, s2, res, jtj, g)
    else:
        cost = _sampson_pass(c, x, y, w, loss, s2, res, jtj, g, True)
    it = 0
    converged = False
    while it < max_iter:
        it += 1
        trace = 0.0
        for k in range(6):
            trace += jtj[k, k]
        for k in range(6):
            for l in range(k, 6):
                v = jtj[k, l] + trace * c[k] * c[l]
                a[k, l] = v
                a[l, k] = v
            a[k, k] += mu * (jtj[k, k] + 1e-12 * trace)
        step, ok = _cholesky_solve(a, -g, 6)
        if not ok:
            mu *= 10.0
            continue
        pred = 0.0
        for k in range(6):
            acc = 0.0
            for l in range(6):
                jkl = jtj[k, l] if l >= k else jtj[l, k]
                acc += jkl * step[l]
            pred -= step[k] * (g[k] + 0.5 * acc)
        if pred <= tol_pred * cost + 1e-300:
            converged = True
            break
        nrm = 0.0
        for k in range(6):
            cn[k] = c[k] + step[k]
            nrm += cn[k] * cn[k]
        nrm = math.sqrt(nrm)
        for k in range(6):
            cn[k] /= nrm
        if ellipse_only or exact or max_axis < np.inf:
            pk = conic_to_params(cn)
            if not pk[5] or pk[2] > max_axis:
                mu *= 4.0
                if mu > 1e12:
                    break
                continue
        if exact:
            ncost = _conic_exact_pass(cn, x, y, w, loss, s2, res_n, jtj_n, g_n)
        else:
            ncost = _sampson_pass(cn, x, y, w, loss, s2, res_n, jtj_n, g_n, True)
        if ncost <= cost:
            rel = (cost - ncost) / max(cost, 1e-300)
            c[:] = cn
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
    return c, it, cost, converged
