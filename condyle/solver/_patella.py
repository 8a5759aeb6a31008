"""Compiled patella of the ligament knee: a rigid body with six degrees of freedom,
condensed out of the tibia's solve.

The patella's pose ``(R_p, t_p)`` (femoral frame; right-knee convention) carries:

* **tendon and retinacular bundles**: the patellar tendon (patella -> tibia) and the
  patellofemoral ligaments (femur -> patella), Blankevoort bundles as the tibiofemoral
  ones (:func:`condyle.solver._kernels._blankevoort`), straight lines;
* **the quadriceps**: lines of constant tension ``F_q * share`` from a femoral point to
  a patellar point, each straight or wrapped over a femoral cylinder
  (:func:`condyle.solver._wrap.cylinder_wrap`); their energy is ``F L`` (a constant
  force along the path: conservative);
* **patellofemoral contact**: a linear elastic foundation between the femoral
  articular surface, sampled as points ``f_i`` with areas ``A_i``, and the patella's
  articular surface, a polynomial height field ``x = P(y, z)`` in the patella's frame
  (posterior face: the femur lies at ``x < P``). A point at ``s = R_p^T (f - t_p)``
  penetrates by ``phi = (x_s - P) / N``, ``N = sqrt(1 + P_y^2 + P_z^2)``: the distance
  along the surface normal to first order. Its energy is ``K A W phi^2 / 2`` for
  ``phi > 0`` (``K`` the foundation modulus, ``W`` a C1 window that fades the points
  out over the rim of the fitted region). Gradient and Hessian analytic.

With the tibia's pose ``q`` fixed the patella's potential ``V_p(p; q)`` is minimised
(Newton, warm started from the last solution). The tibia then sees the reduced
potential ``W(q) = min_p V_p(p; q)``, with (envelope theorem and the implicit-function
theorem) ``dW/dq = dV_p/dq`` and ``d2W/dq2 = V_qq - V_qp V_pp^-1 V_pq`` at the
patella's equilibrium. That is the same equilibrium as a joint solve of all eleven
coordinates (``tests/solver/test_patella.py`` checks it against one); it keeps the
tibia's five-coordinate solver as it is. Only the patellar tendon couples the two.

Coordinates of the patella: a rotation increment ``w`` (femoral frame, ``R = exp([w])
R_p``) and the translation; the state kept between solves is ``R_p``'s rotation
vector and ``t_p``.
"""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.solver import _kernels, _wrap
from condyle.solver._linalg import cholesky, cholesky_solve
from condyle.solver._patella_contact import contact
from condyle.solver._patella_layout import (  # noqa: F401 (the layout, re-exported)
    B_FEMUR,
    B_SIZE,
    B_TIBIA,
    H_CULL,
    H_FQ,
    H_KF,
    H_KNOTS,
    H_NB,
    H_NK,
    H_NP,
    H_NQ,
    H_POLY,
    H_POSE0,
    H_WIN,
    H_XMIN,
    HEAD,
    MAX_DEPTH_MM,
    MAX_ITER,
    MAX_KNOTS,
    MAX_STEP_MM,
    N_COEF,
    O_DEPTH,
    O_ITER,
    O_NPTS,
    O_PF,
    O_POSE,
    O_PT,
    O_QUAD,
    OUT_SIZE,
    POLY_DEG,
    PT_SIZE,
    Q_SIZE,
    SCALE_MM,
    STATE_SIZE,
    TOL,
    _add_rot_curvature,
    _apply_step,
    _patella_point,
    matrix_rotvec,
    rotvec_matrix,
)


# ------------------------------------------------------------------ elements
@jit
def quadriceps_force(params, o, alpha):
    """``F_q`` at flexion ``alpha``: the table's linear interpolation (held at its
    ends), or the constant."""
    nk = int(params[o + H_NK])
    if nk == 0:
        return params[o + H_FQ]
    k0 = o + H_KNOTS
    if alpha <= params[k0]:
        return params[k0 + 1]
    for i in range(1, nk):
        a1 = params[k0 + 2 * i]
        if alpha <= a1:
            a0 = params[k0 + 2 * i - 2]
            f0, f1 = params[k0 + 2 * i - 1], params[k0 + 2 * i + 1]
            return f0 + (f1 - f0) * (alpha - a0) / (a1 - a0)
    return params[k0 + 2 * nk - 1]


@jit
def _bundle(params, ob, rp, tp, tib, want, acc, wk):
    """Energy and force of bundle ``ob``; adds to the patella's gradient and Hessian
    (``acc``: gp, hpp, gq, hqq, hpq) and, for the tendon, the tibia's terms."""
    gp, hpp, gq, hqq, hpq = acc
    t = tib[6]
    v3, jp, jq, ddq, kk = wk
    s, u, xa, xb, n, tau = v3[0], v3[1], v3[2], v3[3], v3[4], v3[5]
    for i in range(3):
        s[i] = params[ob + 1 + i]
    for i in range(3):
        u[i] = rp[i, 0] * s[0] + rp[i, 1] * s[1] + rp[i, 2] * s[2]
    _patella_point(u, tp, xa, jp)
    on_tibia = params[ob] == B_TIBIA
    if on_tibia:
        for i in range(3):
            tau[i] = params[ob + 4 + i]
        _kernels._point_derivs(tau, tib[:6], t, xb, jq, ddq)
    else:
        for i in range(3):
            xb[i] = params[ob + 4 + i]
    ls = 0.0
    for i in range(3):
        n[i] = xa[i] - xb[i]
        ls += n[i] * n[i]
    ls = math.sqrt(ls)
    for i in range(3):
        n[i] /= ls
    l0 = params[ob + 9]
    f, df, en = _kernels._blankevoort(ls / l0 - 1.0, params[ob + 7], 0.5 * params[ob + 8])
    if want == 0 or f == 0.0:
        return en * l0, f
    kax, kg = df / l0, f / ls
    for i in range(3):
        for j in range(3):
            kk[i, j] = (kax - kg) * n[i] * n[j] + (kg if i == j else 0.0)
    _accumulate_pair(f, n, u, jp, kk, gp, hpp)
    if on_tibia:
        _tibia_terms(f, n, jp, jq, ddq, kk, gq, hqq, hpq)
    return en * l0, f


@jit
def _accumulate_pair(f, n, u, jp, kk, gp, hpp):
    """The patella end of a line of tension ``f`` along ``n`` (stiffness ``kk``)."""
    for a in range(6):
        gp[a] += f * (n[0] * jp[0, a] + n[1] * jp[1, a] + n[2] * jp[2, a])
        for b in range(6):
            s = 0.0
            for i in range(3):
                s += jp[i, a] * (
                    kk[i, 0] * jp[0, b] + kk[i, 1] * jp[1, b] + kk[i, 2] * jp[2, b]
                )
            hpp[a, b] += s
    _add_rot_curvature(hpp, f, n, u)


@jit
def _tibia_terms(f, n, jp, jq, ddq, kk, gq, hqq, hpq):
    """The tibial end of the tendon (``x_b = R tau + t``): ``-f n . dx_b``, its
    Hessian and the patella-tibia cross terms ``-jp^T K jq``."""
    for a in range(5):
        gq[a] -= f * (n[0] * jq[0, a] + n[1] * jq[1, a] + n[2] * jq[2, a])
        for b in range(5):
            s = 0.0
            for i in range(3):
                s += jq[i, a] * (
                    kk[i, 0] * jq[0, b] + kk[i, 1] * jq[1, b] + kk[i, 2] * jq[2, b]
                )
            hqq[a, b] += s
    s0 = n[0] * ddq[0, 0] + n[1] * ddq[1, 0] + n[2] * ddq[2, 0]
    s1 = n[0] * ddq[0, 1] + n[1] * ddq[1, 1] + n[2] * ddq[2, 1]
    s2 = n[0] * ddq[0, 2] + n[1] * ddq[1, 2] + n[2] * ddq[2, 2]
    hqq[0, 0] -= f * s0
    hqq[0, 1] -= f * s1
    hqq[1, 0] -= f * s1
    hqq[1, 1] -= f * s2
    for a in range(6):
        for b in range(5):
            s = 0.0
            for i in range(3):
                s += jp[i, a] * (
                    kk[i, 0] * jq[0, b] + kk[i, 1] * jq[1, b] + kk[i, 2] * jq[2, b]
                )
            hpq[a, b] -= s


@jit
def _quadriceps(params, oq, fq, rp, tp, want, gp, hpp, wk):
    """Energy ``F L`` of quadriceps line ``oq`` (tension ``fq * share``); adds to the
    patella's gradient and Hessian."""
    v3, jp, _, _, kk = wk
    s, u, xa, ml, fl, ul, us, sc3 = v3[0], v3[1], v3[2], v3[3], v3[4], v3[5], v3[6], v3[7]
    f = fq * params[oq]
    for i in range(3):
        s[i] = params[oq + 1 + i]
    for i in range(3):
        u[i] = rp[i, 0] * s[0] + rp[i, 1] * s[1] + rp[i, 2] * s[2]
    _patella_point(u, tp, xa, jp)
    wm = kk  # the cylinder's axes, then the path's Hessian (3 x 3 scratch)
    oc = oq + 8
    if params[oq + 7] != 0.0:
        for a in range(3):
            m_a = 0.0
            f_a = 0.0
            for b in range(3):
                w_ba = params[oc + 3 + 3 * b + a]
                m_a += w_ba * (xa[b] - params[oc + b])
                f_a += w_ba * (params[oq + 4 + b] - params[oc + b])
            ml[a] = m_a
            fl[a] = f_a
        length, _ = _wrap.cylinder_wrap(ml, fl, params[oc + 12], ul, us)
    else:
        for a in range(3):
            ml[a] = xa[a]
            fl[a] = params[oq + 4 + a]
        length = math.sqrt(
            (ml[0] - fl[0]) ** 2 + (ml[1] - fl[1]) ** 2 + (ml[2] - fl[2]) ** 2
        )
        for a in range(3):
            ul[a] = (ml[a] - fl[a]) / length
    if want == 0 or f == 0.0:
        return f * length
    # the end tangent and the path's Hessian in the femoral frame
    if params[oq + 7] != 0.0:
        gl = np.empty((3, 3))
        _wrap.cylinder_hessian(ml, fl, params[oc + 12], gl, sc3, v3[8], v3[9])
        _wrap.cylinder_wrap(ml, fl, params[oc + 12], ul, us)
        uf = v3[10]
        for a in range(3):
            uf[a] = 0.0
            for b in range(3):
                uf[a] += params[oc + 3 + 3 * a + b] * ul[b]
        for a in range(3):
            for b in range(3):
                v = 0.0
                for c in range(3):
                    for d in range(3):
                        v += (
                            params[oc + 3 + 3 * a + c]
                            * gl[c, d]
                            * params[oc + 3 + 3 * b + d]
                        )
                wm[a, b] = f * v
        for a in range(3):
            ul[a] = uf[a]
    else:
        for a in range(3):
            for b in range(3):
                wm[a, b] = f * ((1.0 if a == b else 0.0) - ul[a] * ul[b]) / length
    _accumulate_pair(f, ul, u, jp, wm, gp, hpp)
    return f * length


# ------------------------------------------------------------------ the potential
@jit
def make_ws():
    """Work arrays of the patella: accumulators (gp, hpp, gq, hqq, hpq), the state
    pair (trial), scratch vectors and matrices, and the outputs."""
    acc = (
        np.zeros(6),
        np.zeros((6, 6)),
        np.zeros(5),
        np.zeros((5, 5)),
        np.zeros((6, 5)),
    )
    bwk = (
        np.zeros((11, 3)),
        np.zeros((3, 6)),
        np.zeros((3, 5)),
        np.zeros((3, 3)),
        np.zeros((3, 3)),
    )
    pwk = (
        np.zeros(10),
        np.zeros(6),
        np.zeros(3),
        np.zeros(3),
        np.zeros(3),
        np.zeros((3, 3)),
        np.zeros((3, 3)),
        np.zeros((3, 3)),
        np.zeros(POLY_DEG + 1),
        np.zeros(POLY_DEG + 1),
    )
    cwk = (np.zeros((6, 3)), np.zeros((3, 3, 6)), pwk)
    nwk = (
        np.zeros((6, 6)),
        np.zeros((6, 6)),
        np.zeros((6, 6)),
        np.zeros((8, 6)),
        np.zeros((4, 3, 3)),
    )
    return acc, bwk, cwk, nwk, np.zeros(OUT_SIZE)


@jit
def energy(params, o, alpha, state, tib, want, ws):
    """``V_p`` at the patella pose ``state`` (rotation vector, translation) with the
    tibia at ``tib`` (its rotations and translation); gradient and Hessian (want >= 1,
    2) into the accumulators of ``ws``, tibial terms included."""
    acc, bwk, cwk, nwk, out = ws
    gp, hpp, gq, hqq, hpq = acc
    for a in range(6):
        gp[a] = 0.0
        for b in range(6):
            hpp[a, b] = 0.0
        for b in range(5):
            hpq[a, b] = 0.0
    for a in range(5):
        gq[a] = 0.0
        for b in range(5):
            hqq[a, b] = 0.0
    rp = nwk[4][0]
    rotvec_matrix(state[0:3], rp)
    tp = state[3:6]
    e = 0.0
    pt = 0.0
    nb = int(params[o + H_NB])
    for i in range(nb):
        ob = o + HEAD + B_SIZE * i
        eb, f = _bundle(params, ob, rp, tp, tib, want, acc, bwk)
        e += eb
        if params[ob] == B_TIBIA:
            pt += f
    fq = quadriceps_force(params, o, alpha)
    for i in range(int(params[o + H_NQ])):
        oq = o + HEAD + B_SIZE * nb + Q_SIZE * i
        e += _quadriceps(params, oq, fq, rp, tp, want, gp, hpp, bwk)
    e += contact(params, o, rp, tp, want, gp, hpp, out, cwk)
    out[O_PT] = pt
    out[O_QUAD] = fq
    for i in range(6):
        out[O_POSE + i] = state[i]
    return e


@jit
def _scaled(gp):
    s = 0.0
    for a in range(6):
        v = gp[a] / SCALE_MM if a < 3 else gp[a]
        s = max(s, abs(v))
    return s


@jit
def solve(params, o, alpha, state, tib, ws):
    """Minimise ``V_p`` over the patella's pose from ``state`` (in place): Newton with
    a Levenberg shift and a backtracking line search. Returns (converged, energy);
    on convergence the accumulators hold the derivatives at the solution."""
    acc, _, _, nwk, out = ws
    gp, hpp = acc[0], acc[1]
    hs, lo, _, vv, m = nwk
    step, trial, rhs = vv[0], vv[1], vv[2]
    tol = TOL * (1.0 + quadriceps_force(params, o, alpha) / 100.0)
    e = energy(params, o, alpha, state, tib, 2, ws)
    for it in range(MAX_ITER + 1):
        gn = _scaled(gp)
        out[O_ITER] = it
        if gn < tol:
            return True, e
        if it == MAX_ITER or not math.isfinite(e):
            break
        dmax = 0.0
        for a in range(6):
            sa = SCALE_MM if a < 3 else 1.0
            rhs[a] = -gp[a] / sa
            for b in range(6):
                sb = SCALE_MM if b < 3 else 1.0
                hs[a, b] = hpp[a, b] / (sa * sb)
            dmax = max(dmax, abs(hs[a, a]))
        mu = 0.0
        while True:
            for a in range(6):
                sa = SCALE_MM if a < 3 else 1.0
                hs[a, a] = hpp[a, a] / (sa * sa) + mu
            if cholesky(hs, 6, lo):
                break
            mu = max(10.0 * mu, 1e-6 * dmax + 1e-9)
            if mu > 1e12 * (dmax + 1.0):
                return False, e
        cholesky_solve(lo, 6, rhs, step)
        sn = 0.0
        for a in range(6):
            sn = max(sn, abs(step[a]))
        if sn > MAX_STEP_MM:
            for a in range(6):
                step[a] *= MAX_STEP_MM / sn
        slope = 0.0
        for a in range(6):
            slope -= rhs[a] * step[a]
            if a < 3:
                step[a] /= SCALE_MM
        lam = 1.0
        accepted = False
        for _ in range(30):
            for a in range(6):
                trial[a] = state[a]
                rhs[a] = lam * step[a]
            _apply_step(trial, rhs, m[1:4])
            et = energy(params, o, alpha, trial, tib, 0, ws)
            if math.isfinite(et) and et <= e + 1e-4 * lam * slope + 1e-12 * (
                abs(e) + 1.0
            ):
                accepted = True
                break
            lam *= 0.5
        if not accepted:
            return False, e
        for a in range(6):
            state[a] = trial[a]
        e = energy(params, o, alpha, state, tib, 2, ws)
    return False, e


@jit
def reduce(params, o, alpha, state, tib, g, h, want, ws):
    """The patella's reduced potential at the tibia's pose ``tib``: solves the
    patella (``state`` in place), adds ``dW/dq`` to ``g`` and (want >= 2) the Schur
    complement ``V_qq - V_qp V_pp^-1 V_pq`` to ``h``. Returns W (NaN when the patella
    finds no stable equilibrium)."""
    ok, e = solve(params, o, alpha, state, tib, ws)
    if not ok:
        return math.nan
    acc, _, _, nwk, _ = ws
    _, hpp, gq, hqq, hpq = acc
    if want >= 1:
        for j in range(5):
            g[j] += gq[j]
    if want < 2:
        return e
    lo, col = nwk[1], nwk[3][3]
    if not cholesky(hpp, 6, lo):
        return math.nan
    for b in range(5):
        for a in range(6):
            col[a] = hpq[a, b]
        cholesky_solve(lo, 6, col, col)
        for c in range(5):
            s = 0.0
            for a in range(6):
                s += hpq[a, c] * col[a]
            h[c, b] += hqq[c, b] - s
    return e


@jit
def load_state(uw, row, st):
    """The patella's state from the rows of ``uw`` from ``row`` on (two per row)."""
    for i in range(STATE_SIZE):
        st[i] = uw[row + i // 2, i % 2]


@jit
def store_state(st, uw, row):
    for i in range(STATE_SIZE):
        uw[row + i // 2, i % 2] = st[i]


@jit
def start_state(params, o, uw, row):
    """The block's starting pose into ``uw``."""
    for i in range(STATE_SIZE):
        uw[row + i // 2, i % 2] = params[o + H_POSE0 + i]
