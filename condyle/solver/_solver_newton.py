"""Newton's method on the paper-mode equilibrium, the solution's stability (the reduced
stiffness's smallest eigenvalue) and one frame's solve."""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.solver._solver_base import (
    HORN_SIZE,
    L_SCALE,
    MAX_NEWTON,
    N_BACKTRACK,
    P_HORN,
    TOL_RES,
    _chol_pd,
    _inv3,
    _lu_solve,
    _min_eig_sym_warm,
)
from condyle.solver._solver_eval import evaluate, residual_norm
from condyle.solver.outputs import (
    ST_ACTIVE_SET,
    ST_LOST_CONTACT,
    ST_NO_CONVERGENCE,
    ST_OK,
)


# ------------------------------------------------------------------------ newton
@jit
def make_newton_ws(n_iso):
    nn = 9 + n_iso
    return (
        np.empty((nn, nn)),
        np.empty(nn),
        np.empty(5),
        np.empty(4),
        np.empty(max(n_iso, 1)),
        np.empty((4, 3)),
        np.empty(nn),
        np.empty((4, 3)),
    )


@jit
def newton(params, alpha, st, out, n_iso, fref, max_iter, nws):
    """Newton with line search at fixed active set. Returns (converged, iterations,
    residual norm).

    Every trial point is evaluated with its derivatives: an accepted step (nearly
    always the full one) then needs no second evaluation, and the converged point
    carries the derivatives of its own linearisation, which the stability test uses.
    The backtracking stops at 1/32 of the Newton step (``N_BACKTRACK`` halvings): a
    direction that does not reduce the residual even then comes from a nearly singular
    Jacobian, and the continuation's step cutting (``_path``) is the better remedy.
    """
    q, lam, mu, delta, active = st
    nn = 9 + n_iso
    a, b, q0, l0, m0, d0, col, dd = nws
    for i in range(nn):
        col[i] = L_SCALE if i < 2 else (1.0 if i < 5 else fref)
    evaluate(params, alpha, q, lam, mu, delta, active, True, out)
    rn = residual_norm(out, n_iso, active, lam, fref)
    it = 0
    for it in range(1, max_iter + 1):
        if rn < TOL_RES:
            return True, it - 1, rn
        nmat, rhs = out.nmat, out.rhs
        # scaling: columns by the variable scales, rows by the equation scales
        for i in range(nn):
            if i < 2:
                rs = 1.0 / (fref * L_SCALE)
            elif i < 5:
                rs = 1.0 / fref
            else:
                rs = 1.0
            b[i] = rhs[i] * rs
            for j in range(nn):
                a[i, j] = nmat[i, j] * rs * col[j]
        if not _lu_solve(a, b, nn):
            return False, it, rn
        for j in range(nn):
            b[j] *= col[j]
        # the meniscal step from the elimination (before the trial evaluations
        # overwrite the blocks)
        es, Es, fs = out.es, out.Es, out.fs
        for k in range(4):
            for i in range(3):
                acc = es[k, i] + fs[k, i] * b[5 + k]
                for j in range(5):
                    acc += Es[k, i, j] * b[j]
                dd[k, i] = acc
        for i in range(5):
            q0[i] = q[i]
        for k in range(4):
            l0[k] = lam[k]
            for i in range(3):
                d0[k, i] = delta[k, i]
        for ii in range(n_iso):
            m0[ii] = mu[ii]
        step = 1.0
        ok = False
        for _ls in range(N_BACKTRACK):
            for i in range(5):
                q[i] = q0[i] + step * b[i]
            for k in range(4):
                lam[k] = l0[k] + step * b[5 + k]
                for i in range(3):
                    delta[k, i] = d0[k, i] + step * dd[k, i]
            for ii in range(n_iso):
                mu[ii] = m0[ii] + step * b[9 + ii]
            evaluate(params, alpha, q, lam, mu, delta, active, True, out)
            rn_new = residual_norm(out, n_iso, active, lam, fref)
            if (
                math.isfinite(rn_new) and rn_new < (1.0 - 1e-4 * step) * rn
            ) or rn_new < TOL_RES:
                ok = True
                break
            step *= 0.5
        if not ok:
            for i in range(5):
                q[i] = q0[i]
            for k in range(4):
                lam[k] = l0[k]
                for i in range(3):
                    delta[k, i] = d0[k, i]
            for ii in range(n_iso):
                mu[ii] = m0[ii]
            # the state is restored; the workspace keeps the last trial (callers do
            # not read it after a failure)
            return False, it, rn
        rn = rn_new
        if rn < TOL_RES:
            return True, it, rn
    return rn < TOL_RES, it, rn


# --------------------------------------------------------------------- stability
@jit
def _dot5(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4]


@jit
def make_stability_ws():
    return (
        np.empty((5, 5)),
        np.empty((9, 5)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((5, 3)),
        np.empty((5, 3)),
        np.empty(5),
        np.empty((5, 5)),
        np.empty(5),
        np.empty((5, 5)),
        np.empty((6, 6)),
        np.eye(5),
        np.zeros(1),
    )


@jit
def _orthogonalise(v, basis, nb):
    """v -= its projections on the first nb (orthonormal) rows of basis."""
    for b_ in range(nb):
        pr = _dot5(v, basis[b_])
        for j in range(5):
            v[j] -= pr * basis[b_, j]


@jit
def stability(params, lam, active, out, n_iso, sws):
    """(stable, min eigenvalue N/mm) of the reduced Hessian (module docstring).

    Rotations are scaled to arc lengths at L_SCALE so that the eigenvalue is a
    stiffness in N/mm.
    """
    hqq, hds, As, ws, Wms, dh = out.hqq, out.hds, out.As, out.ws, out.Wms, out.dh
    e, rows, kinv, hdd, hqd, hk, bvec, basis, vw, red, jac_m, eig_v, eig_state = sws
    for i in range(5):
        for j in range(5):
            e[i, j] = hqq[i, j]
    for i in range(5):
        for j in range(i + 1, 5):
            v = 0.5 * (e[i, j] + e[j, i])
            e[i, j] = v
            e[j, i] = v
    nr = 0
    for k in range(4):
        if not active[k]:
            continue
        oh = P_HORN + HORN_SIZE * k
        comp = params[oh + 3 : oh + 6]
        elastic = comp[0] > 0.0 and comp[1] > 0.0 and comp[2] > 0.0
        if not elastic:
            for j in range(5):
                rows[nr, j] = As[k, j]
            nr += 1
            continue
        lk = lam[k]
        for i in range(3):
            for j in range(3):
                hdd[i, j] = (1.0 / comp[i] if i == j else 0.0) - lk * hds[k, i, j]
        # symmetrise (S is symmetric up to rounding)
        for i in range(3):
            for j in range(i + 1, 3):
                v = 0.5 * (hdd[i, j] + hdd[j, i])
                hdd[i, j] = v
                hdd[j, i] = v
        if not _chol_pd(hdd, 3, jac_m):
            return False, -np.inf
        if not _inv3(hdd, kinv):
            return False, -np.inf
        for i in range(5):
            for m in range(3):
                hqd[i, m] = -lk * Wms[k, m, i]
        # S_qq -= H_qd K^-1 H_dq ; b = A^T - H_qd K^-1 w ; d = w^T K^-1 w
        kw0 = kinv[0, 0] * ws[k, 0] + kinv[0, 1] * ws[k, 1] + kinv[0, 2] * ws[k, 2]
        kw1 = kinv[1, 0] * ws[k, 0] + kinv[1, 1] * ws[k, 1] + kinv[1, 2] * ws[k, 2]
        kw2 = kinv[2, 0] * ws[k, 0] + kinv[2, 1] * ws[k, 1] + kinv[2, 2] * ws[k, 2]
        kw = (kw0, kw1, kw2)
        d = ws[k, 0] * kw0 + ws[k, 1] * kw1 + ws[k, 2] * kw2
        for i in range(5):
            bvec[i] = As[k, i] - (
                hqd[i, 0] * kw[0] + hqd[i, 1] * kw[1] + hqd[i, 2] * kw[2]
            )
        for i in range(5):
            for m in range(3):
                hk[i, m] = (
                    hqd[i, 0] * kinv[0, m]
                    + hqd[i, 1] * kinv[1, m]
                    + hqd[i, 2] * kinv[2, m]
                )
        for i in range(5):
            for j in range(5):
                acc = 0.0
                for m in range(3):
                    acc += hk[i, m] * hqd[j, m]
                e[i, j] += -acc + bvec[i] * bvec[j] / d
    for ii in range(n_iso):
        for j in range(5):
            rows[nr, j] = dh[ii, j]
        nr += 1
    # scale to s = (L beta, L gamma, t): e_s = D e D, rows_s = rows D
    for i in range(5):
        si = 1.0 / L_SCALE if i < 2 else 1.0
        for j in range(5):
            sj = 1.0 / L_SCALE if j < 2 else 1.0
            e[i, j] *= si * sj
        for r_ in range(nr):
            rows[r_, i] *= si
    # null space of the constraint rows (Gram-Schmidt); none: the whole space
    nrank = 0
    if nr > 0:
        for i in range(5):
            for j in range(5):
                basis[i, j] = 0.0
        nb = 0
        for r_ in range(nr):
            for j in range(5):
                vw[j] = rows[r_, j]
            _orthogonalise(vw, basis, nb)
            nv = math.sqrt(_dot5(vw, vw))
            if nv > 1e-10:
                for j in range(5):
                    basis[nb, j] = vw[j] / nv
                nb += 1
        nrank = nb
        for c_ in range(5):
            for j in range(5):
                vw[j] = 1.0 if j == c_ else 0.0
            _orthogonalise(vw, basis, nb)
            nv = math.sqrt(_dot5(vw, vw))
            if nv > 1e-8 and nb < 5:
                for j in range(5):
                    basis[nb, j] = vw[j] / nv
                nb += 1
    nz = 5 - nrank
    if nz <= 0:
        return True, np.inf  # fully constrained: kinematically determined
    if nrank == 0:
        for i in range(5):
            for j in range(5):
                red[i, j] = e[i, j]
    else:
        for i in range(nz):
            for j in range(nz):
                acc = 0.0
                for a_ in range(5):
                    za = basis[nrank + i, a_]
                    if za == 0.0:
                        continue
                    for b_ in range(5):
                        acc += za * e[a_, b_] * basis[nrank + j, b_]
                red[i, j] = acc
    # the eigenvectors move little from frame to frame: start from the last ones
    warm = eig_state[0] == nz
    eig_state[0] = nz
    lmin = _min_eig_sym_warm(red, nz, jac_m, eig_v, basis, warm)
    return lmin > 0.0, lmin


# -------------------------------------------------------------------- one frame
@jit
def solve_frame(params, alpha, st, out, n_iso, fref, nws):
    """Newton plus active-set changes at one flexion. Returns (status, iterations, res).

    A contact whose force would pull is released (the most negative first); a released
    contact that penetrates is re-activated; the frame counts as converged only once
    the active set has settled.
    """
    lam, active = st[1], st[4]
    total = 0
    rn = np.inf
    for _ in range(10):
        conv, it, rn = newton(params, alpha, st, out, n_iso, fref, MAX_NEWTON, nws)
        total += it
        if not conv:
            n_act = 0
            for k in range(4):
                if active[k]:
                    n_act += 1
            return (ST_LOST_CONTACT if n_act < 3 else ST_NO_CONVERGENCE), total, rn
        gs = out.gs
        worst = -1
        wv = -1e-6 * fref
        for k in range(4):
            if active[k] and lam[k] < wv:
                wv = lam[k]
                worst = k
        if worst >= 0:
            active[worst] = False
            lam[worst] = 0.0
            continue
        pen = -1
        pv = -1e-6
        for k in range(4):
            if not active[k] and gs[k] < pv:
                pv = gs[k]
                pen = k
        if pen >= 0:
            active[pen] = True
            continue
        return ST_OK, total, rn
    return ST_ACTIVE_SET, total, rn
