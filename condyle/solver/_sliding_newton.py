"""Newton's method on the ligament knee's potential, its tolerance and stiffness, and
the path's load phase (the path itself: :mod:`condyle.solver._sliding`; its predictor and
jump test: :mod:`condyle.solver._continuation`)."""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.solver import _kernels, _linalg
from condyle.solver._continuation import state_distance
from condyle.solver._sliding_layout import L_SCALE, MAX_NEWTON, S_LOAD, TOL_GRAD, UW_ROWS
from condyle.solver._sliding_potential import evaluate
from condyle.solver.outputs import ST_AFTER_FOLD, ST_FOLD, ST_NO_CONVERGENCE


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
def _load_phase(params, loads, f, n_sub, alpha, path, jump_mm, ws, nw):
    """Continue the equilibrium at flexion ``alpha`` while the load goes from frame
    ``f - 1``'s row of ``loads`` to frame ``f``'s, in ``n_sub`` substeps (halved on a
    failure or a jump, down to ``_kernels.MIN_LOAD_FRACTION``). Updates ``q`` and
    ``uw``; returns (0 when it got there, 1 when Newton failed at the smallest
    substep, 2 when it converged there but jumped; Newton iterations, residual, the
    new tolerance). ``path`` is the path's state (``_sliding._step_to``)."""
    q, uw, qt, uwt = path[0], path[1], path[5], path[7]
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
        jumped = ok and state_distance(qt, q) > jump_mm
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
