"""Compiled quasi-static contact solver (one model's flexion path per call; batch loop).

Right-knee convention throughout (left knees are mirrored before packing). Unknowns per
frame, with flexion ``alpha`` imposed:

* ``q = (beta, gamma, tx, ty, tz)``: adduction, internal rotation (rad) and the tibial
  origin in the femoral frame (mm); the tibia's rotation is
  ``R = Rz(-alpha) Rx(beta) Ry(gamma)`` (:mod:`condyle.geometry.frames`);
* ``lam[k]``: normal force of contact k (N, >= 0 when active);
* ``delta[k]``: displacement of the meniscal point k in the tibial frame (mm);
* ``mu[j]``: tension of isometric fibre j (N).

Equations (the KKT conditions of the potential below under the contact constraints):

* equilibrium ``dV/dq - sum_k lam_k dg_k/dq - sum_j mu_j dh_j/dq = 0`` (5);
* meniscus ``delta_k - lam_k C_k R^T grad g_k(x_k) = 0`` (3 per contact; ``C`` the
  diagonal compliance, 0 for a rigid point);
* contact ``g_k(x_k) = 0`` for an active contact, ``lam_k = 0`` for a released one, with
  ``x_k = R (P_k + delta_k) + t`` and ``g = G / |grad G|`` the first-order signed
  distance to the condyle's ellipsoid ``G = ((x - c)^T M (x - c) - 1) / 2``;
* isometric fibres ``h_j = |x_F - x_T| - L_j = 0``.

``V`` = load potential ``-F . (R A + t) - M_add beta - M_rot gamma`` (``F`` fixed in the
femoral frame within a frame) + mediolateral spring ``k (tz - n)^2 / 2`` + ligament
strain energies (Blankevoort). The meniscal springs' energy ``delta^T C^-1 delta / 2``
enters through the meniscus equations.

Newton's method with analytic derivatives, the meniscal displacements eliminated per
contact (3x3 blocks), a (5 + 4 + n_iso) dense solve with row/column scaling, and a
backtracking line search. Stability: the reduced Hessian of the Lagrangian on the
tangent space of the active constraints, obtained by eliminating the meniscal points
and elastic contacts (Schur complements; an elastic contact acts as a normal spring)
and restricting to the null space of the rigid contacts and isometric fibres; its
smallest eigenvalue by Jacobi rotations warm-started from the previous frame's
eigenvectors, finished by a second-order perturbation estimate once its error bound is
negligible.

Continuation along the flexion grid: a cubic Lagrange predictor through the last four
accepted states (fewer after an active-set change or a path reversal) leaves about 1.3
Newton iterations per frame. On the hot path the kernels pass borrowed array views (no
reference counting, see ``_borrow``): the atomic reference counts of ordinary arrays
cost more than the arithmetic.
"""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.solver._continuation import distinct_nodes, jumped, lagrange_weight
from condyle.solver._solver_base import (
    COND_SIZE,
    HORN_CONDYLE,
    HORN_SIZE,
    L_SCALE,
    LIG_SIZE,
    MAX_NEWTON,
    N_HIST,
    P_COND,
    P_HORN,
    P_LIG,
    P_LOAD,
    P_ML,
    P_NLIG,
    P_REF,
    _borrow,
    _borrow_bool,
    _borrow_each,
    _borrow_int,
    _chol_pd,
    _inv3,
    _lu_solve,
    _min_eig_sym_warm,
    _point_derivs,
    _rz_apply,
    condyle_matrix,
    ellipsoid_distance,
    rotations,
    sum_diag2,
)
from condyle.solver._solver_eval import (
    _blankevoort,
    _scales,
    count_iso,
    evaluate,
    make_out,
    prepare_out,
    residual_norm,
)
from condyle.solver._solver_loads import (
    MIN_LOAD_FRACTION,
    _load_phase,
    load_substeps,
    save_state,
    set_frame_load,
)
from condyle.solver._solver_newton import (
    make_newton_ws,
    make_stability_ws,
    newton,
    solve_frame,
    stability,
)

# the frame status codes (names and messages in condyle.solver.outputs)
from condyle.solver.outputs import (
    ST_AFTER_FOLD,
    ST_BAD_START,
    ST_FOLD,
    ST_NO_CONVERGENCE,
    ST_OK,
    ST_UNSTABLE,
)

# the kernels' API: the layout, the codes, the batch solve, and what the ligament
# knee's kernels and the tests reach
__all__ = [
    "COND_SIZE",
    "HORN_CONDYLE",
    "HORN_SIZE",
    "LIG_SIZE",
    "L_SCALE",
    "MAX_NEWTON",
    "MIN_LOAD_FRACTION",
    "N_HIST",
    "P_COND",
    "P_HORN",
    "P_LIG",
    "P_LOAD",
    "P_ML",
    "P_NLIG",
    "P_REF",
    "ST_AFTER_FOLD",
    "ST_BAD_START",
    "ST_FOLD",
    "ST_OK",
    "_blankevoort",
    "_borrow",
    "_borrow_int",
    "_chol_pd",
    "_inv3",
    "_lu_solve",
    "_min_eig_sym_warm",
    "_point_derivs",
    "_rz_apply",
    "condyle_matrix",
    "count_iso",
    "ellipsoid_distance",
    "evaluate",
    "load_substeps",
    "make_out",
    "make_stability_ws",
    "newton",
    "prepare_out",
    "residual_norm",
    "rotations",
    "set_frame_load",
    "solve_batch",
    "solve_frame",
    "solve_path",
    "stability",
    "sum_diag2",
]


@jit(inline="always")
def _start(params, a0, max_step, cur, out, n_iso, fref, nws):
    """Set the state ``cur`` (q, lam, mu, delta, active) to the reference pose at zero
    flexion and march it to the first frame's flexion ``a0`` in steps of at most
    ``max_step``. Returns (started, the flexion reached, Newton iterations)."""
    q, lam, active = cur[0], cur[1], cur[4]
    q[2] = params[P_REF]
    q[3] = params[P_REF + 1]
    q[4] = params[P_REF + 2]
    for k in range(4):
        lam[k] = 0.25 * fref
        active[k] = True
    a_cur = 0.0
    n_start = max(1, int(math.ceil(abs(a0) / max_step)))  # noqa: RUF046 (numba)
    it_start = 0
    for s_ in range(n_start + 1):
        a_try = a0 * s_ / n_start
        st, it, _ = solve_frame(params, a_try, cur, out, n_iso, fref, nws)
        it_start += it
        if st != ST_OK:
            return False, a_cur, it_start
        a_cur = a_try
    return True, a_cur, it_start


@jit(inline="always")
def _remember(hist, n_hist, a, q, lam, delta):
    """Put the accepted state at flexion ``a`` first in the predictor's history
    ``hist`` (alpha, q, lam, delta of the last ``N_HIST``), the others shifted back;
    returns the new count (``n_hist`` 0 restarts the history)."""
    hist_a, hist_q, hist_l, hist_d = hist
    for j in range(N_HIST - 1, 0, -1):
        hist_a[j] = hist_a[j - 1]
        hist_q[j] = hist_q[j - 1]
        hist_l[j] = hist_l[j - 1]
        hist_d[j] = hist_d[j - 1]
    hist_a[0] = a
    hist_q[0] = q
    hist_l[0] = lam
    hist_d[0] = delta
    return min(n_hist + 1, N_HIST)


@jit(inline="always")
def _predict(hist, n_hist, a_new, q, lam, delta, active):
    """The predictor at flexion ``a_new``: Lagrange extrapolation through the last
    accepted states (cubic from four, quadratic from three, linear from two) into q,
    lam and delta (the active contacts'); the state is left as it is with fewer."""
    hist_a, hist_q, hist_l, hist_d = hist
    nh = distinct_nodes(hist_a, min(n_hist, N_HIST))
    if nh < 2:
        return
    for i in range(5):
        q[i] = 0.0
    for k in range(4):
        lam[k] = 0.0
        for i in range(3):
            delta[k, i] = 0.0
    for j in range(nh):
        wgt = lagrange_weight(hist_a, nh, j, a_new)
        for i in range(5):
            q[i] += wgt * hist_q[j, i]
        for k in range(4):
            lam[k] += wgt * hist_l[j, k] if active[k] else 0.0
            for i in range(3):
                delta[k, i] += wgt * hist_d[j, k, i] if active[k] else 0.0


@jit(inline="always")
def _advance(params, target, a_cur, steps, wks, n_iso, fref, state, flags, n_hist):
    """Continue the converged state from flexion ``a_cur`` to ``target``: steps of at
    most ``max_step`` from the predictor, each halved on a failure or a jump down to
    ``min_step``, where the failure is a fold if Newton's method failed or jumped
    (``ST_FOLD``) and the solve's own status otherwise. Returns (status, the flexion
    reached, Newton iterations, the history count, the last residual)."""
    max_step, min_step, jump_mm, jump_mm_per_rad = steps
    out, nws = wks[0], wks[1]
    q, lam, mu, delta = state[0], state[1], state[2], state[3]
    hist, qp = state[8:12], state[12]
    active, sa = flags
    iters = 0
    rn = 0.0
    while a_cur != target:
        h = target - a_cur
        if abs(h) > max_step:
            h = max_step if h > 0 else -max_step
        while True:
            save_state(state, flags, n_iso, False)
            a_new = a_cur + h
            if abs(target - a_new) <= 1e-12:
                a_new = target  # land exactly: a_cur + (target - a_cur) may not
            _predict(hist, n_hist, a_new, q, lam, delta, active)
            qp[:] = q
            st, it, rn = solve_frame(
                params, a_new, (q, lam, mu, delta, active), out, n_iso, fref, nws
            )
            iters += it
            if st == ST_OK and not jumped(q, qp, h, jump_mm, jump_mm_per_rad):
                same_set = True
                for k in range(4):
                    if active[k] != sa[k]:
                        same_set = False
                n_hist = _remember(hist, n_hist if same_set else 0, a_new, q, lam, delta)
                a_cur = a_new
                break
            save_state(state, flags, n_iso, True)
            if abs(h) * 0.5 < min_step:
                # the smallest step failed: no equilibrium continues the branch (a
                # limit point, or only a jump to a distant branch), or the contacts
                # lifted off, or the active set cycles
                if st == ST_OK or st == ST_NO_CONVERGENCE:
                    return ST_FOLD, a_cur, iters, n_hist, rn
                return st, a_cur, iters, n_hist, rn
            h *= 0.5
    return ST_OK, a_cur, iters, n_hist, rn


@jit(inline="always")
def _record(params, f, o, state, flags, wks, n_iso, fref):
    """Frame ``f``'s outputs ``o`` from the converged state: the pose, contact forces
    and points, gaps, meniscal displacements, isometric tensions, its stability and
    residual."""
    q, lam, mu, delta = state[0], state[1], state[2], state[3]
    active = flags[0]
    out, sws = wks[0], wks[2]
    stable, kmin = stability(params, lam, active, out, n_iso, sws)
    o[7][f] = ST_OK if stable else ST_UNSTABLE
    o[10][f] = stable
    o[11][f] = kmin
    o[9][f] = residual_norm(out, n_iso, active, lam, fref)
    o_q, o_lam, o_mu, o_delta, o_x, o_g, o_active = o[:7]
    for i in range(5):
        o_q[f, i] = q[i]
    for k in range(4):
        o_lam[f, k] = lam[k]
        o_active[f, k] = active[k]
        o_g[f, k] = out.gs[k]
        for i in range(3):
            o_delta[f, k, i] = delta[k, i]
            o_x[f, k, i] = out.xs[k, i]
    for ii in range(n_iso):
        o_mu[f, ii] = mu[ii]


@jit
def _path(params, alphas, loads, steps, o, n_iso, wks, state, flags):
    """Solve one model along the flexion grid ``alphas`` (radians) by continuation.

    Steps between grid points are subdivided (at most ``max_step``, halved on failure or
    when the solution jumps by more than ``jump_mm + jump_mm_per_rad * |step|`` from the
    predictor, down to ``min_step``: :func:`_advance`). A failure at the smallest step
    is a fold when the path was converging until then (no equilibrium on the continued
    branch: every later frame is reported as such), otherwise a failed frame.

    ``loads`` (n_frames x 8, or no rows for the model's own load) gives each frame its
    load: ``params`` is then a work copy whose load is rewritten, and the change
    between frames is continued at the previous frame's flexion before the flexion
    moves (``load_substeps``). ``steps`` is (max_step, min_step, jump_mm,
    jump_mm_per_rad); ``o`` the output rows (q, lam, mu, delta, x, g, active, status,
    iter, res, stable, kmin); ``wks`` the workspaces (evaluation, Newton, stability);
    ``state`` (zeroed by the caller) the current, saved (last converged) and history
    arrays of the predictor (q, lam, mu, delta, their saved copies, the history's
    alpha, q, lam, delta, and the predicted q); ``flags`` the active set and its saved
    copy.
    """
    o_status, o_iter, o_res = o[7], o[8], o[9]
    out, nws = wks[0], wks[1]
    prepare_out(params, out)
    varying = loads.shape[0] > 0
    if varying:
        set_frame_load(params, P_LOAD, loads, 0, 0, 0.0)
    fref = _scales(params, 1.0)
    n_frames = alphas.shape[0]
    q, lam, mu, delta = state[0], state[1], state[2], state[3]
    hist = state[8:12]
    cur = (q, lam, mu, delta, flags[0])
    a0 = alphas[0] if n_frames > 0 else 0.0
    started, a_cur, it_start = _start(params, a0, steps[0], cur, out, n_iso, fref, nws)
    if not started:
        for f in range(n_frames):
            o_status[f] = ST_BAD_START
            o_iter[f] = it_start
            o_res[f] = np.inf
        return
    n_hist = _remember(hist, 0, a_cur, q, lam, delta)
    for f in range(n_frames):
        iters = it_start if f == 0 else 0
        status = ST_OK
        rn = 0.0
        n_sub = load_substeps(loads, f - 1, f) if varying and f > 0 else 0
        if n_sub > 0:
            status, it, rn, fref = _load_phase(
                params, loads, f, n_sub, a_cur, wks, n_iso, state, flags, steps[2]
            )
            iters += it
            # the history belongs to the old load: restart it from this state
            n_hist = _remember(hist, 0, a_cur, q, lam, delta)
        if status == ST_OK:
            status, a_cur, it, n_hist, rn = _advance(
                params, alphas[f], a_cur, steps, wks, n_iso, fref, state, flags, n_hist
            )
            iters += it
        o_iter[f] = iters
        if status != ST_OK:
            o_status[f] = status
            o_res[f] = rn
            # the path cannot be continued past this frame: later frames are not solved
            for g in range(f + 1, n_frames):
                o_status[g] = ST_AFTER_FOLD
            return
        _record(params, f, o, state, flags, wks, n_iso, fref)


@jit
def solve_path(params, alphas, loads, steps, o):
    """Solve one model along the flexion grid ``alphas`` (radians): see ``_path``;
    ``steps`` is (max_step, min_step, jump_mm, jump_mm_per_rad), ``o`` the output rows
    (q, lam, mu, delta, x, g, active, status, iter, res, stable, kmin).

    Owns the workspace for the call and hands borrowed views of it (and of the
    arguments) to ``_path``.
    """
    o_q, o_lam, o_mu, o_delta, o_x, o_g, o_active, o_status = o[:8]
    o_iter, o_res, o_stable, o_kmin = o[8], o[9], o[10], o[11]
    n_iso = count_iso(params)
    ni = max(n_iso, 1)
    out = make_out(n_iso)
    nws = make_newton_ws(n_iso)
    sws = make_stability_ws()
    st = (
        np.zeros(5),
        np.zeros(4),
        np.zeros(ni),
        np.zeros((4, 3)),
        np.zeros(5),
        np.zeros(4),
        np.zeros(ni),
        np.zeros((4, 3)),
        np.zeros(N_HIST),
        np.zeros((N_HIST, 5)),
        np.zeros((N_HIST, 4)),
        np.zeros((N_HIST, 4, 3)),
        np.zeros(5),
    )
    fl = (np.ones(4, dtype=np.bool_), np.ones(4, dtype=np.bool_))
    pw = params.copy()  # the work copy whose load a load table rewrites
    ob = (
        _borrow(o_q),
        _borrow(o_lam),
        _borrow(o_mu),
        _borrow(o_delta),
        _borrow(o_x),
        _borrow(o_g),
        _borrow_bool(o_active),
        _borrow_int(o_status),
        _borrow_int(o_iter),
        _borrow(o_res),
        _borrow_bool(o_stable),
        _borrow(o_kmin),
    )
    _path(
        _borrow(pw),
        _borrow(alphas),
        _borrow(loads),
        steps,
        ob,
        n_iso,
        (_borrow_each(out), _borrow_each(nws), _borrow_each(sws)),
        _borrow_each(st),
        (_borrow_bool(fl[0]), _borrow_bool(fl[1])),
    )
    # the owners stay referenced until here, after the borrowed views are done
    _keep((out, nws, sws, st, fl, params, pw, alphas, loads))
    _keep((o_q, o_lam, o_mu, o_delta, o_x, o_g, o_active, o_status, o_iter, o_res))
    _keep((o_stable, o_kmin))


@jit
def _keep(owners):
    """A use of its argument (keeps array owners alive up to the call)."""
    return None


@jit
def solve_batch(params_all, alphas, loads, steps, o):
    """Every model of ``params_all`` along the same grid (sequential, one core);
    ``loads[m]`` is model m's load table (n_frames x 8, or no rows); ``steps`` and the
    outputs ``o`` (one row per model) as in :func:`solve_path`."""
    o_q, o_lam, o_mu, o_delta, o_x, o_g, o_active, o_status = o[:8]
    o_iter, o_res, o_stable, o_kmin = o[8], o[9], o[10], o[11]
    for m in range(params_all.shape[0]):
        om = (
            o_q[m],
            o_lam[m],
            o_mu[m],
            o_delta[m],
            o_x[m],
            o_g[m],
            o_active[m],
            o_status[m],
            o_iter[m],
            o_res[m],
            o_stable[m],
            o_kmin[m],
        )
        solve_path(params_all[m], alphas, loads[m], steps, om)
