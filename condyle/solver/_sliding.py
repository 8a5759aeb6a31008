"""Compiled quasi-static solver of the ligament knee (``contact = "ligament"``).

Right-knee convention (left knees are mirrored before packing). With flexion ``alpha``
imposed, the unknowns are the five pose coordinates ``q = (beta, gamma, tx, ty, tz)``
of the paper-mode solver (:mod:`condyle.solver._kernels`): adduction, internal
rotation, and the tibial origin in the femoral frame, with the tibia's rotation
``R = Rz(-alpha) Rx(beta) Ry(gamma)``.

Every element is elastic, so an equilibrium is a stationary point of one potential
``V(q)`` and a stable one is a minimum (the Hessian is positive definite):

* **articular contact**, per compartment: the femoral condyle (an ellipsoid, femoral
  frame) against the plateau (a quadratic height field ``y = h(x, z)``, tibial frame),
  an elastic foundation. The depth ``d`` is the deepest overlap of the ellipsoid below
  the plateau measured along the plateau's normal: the ellipsoid point ``p`` and its
  foot point ``f`` on the plateau with ``p - f`` along the normal ``n(f) ~ (-h_x, 1,
  -h_z)`` and the ellipsoid's outward normal at ``p`` opposite to it, i.e. ``p`` is the
  support point ``c + Q m / sqrt(m^T Q m)`` (``Q = R D^2 R^T``) in the direction ``m =
  (h_x, -1, h_z)`` at ``f``; Newton's method on the foot point's ``(x, z)``. On a
  plane tilted by ``a`` this depth is ``cos a`` times the vertical overlap, and the
  force ``cos^3 a`` times that of the earlier vertical-depth model (which also scaled
  the force by the unnormalised normal): 3.4% less depth and 10% less force at 15 deg.
  The energy is
  ``Kc d^3 / 3`` (force ``Kc d^2`` along the unit normal; ``Kc = pi K sqrt(R1 R2)``
  from the cartilage, see :class:`condyle.model.Cartilage`); lift-off is ``d <= 0``.
  The depth is the largest normal distance of the ellipsoid's points below the
  surface, so by the envelope theorem the generalised force is that of the force
  ``Kc d^2 n(f)`` acting at ``p`` (the femoral material point there), which is exact.
  The contact's Hessian is the symmetric part of forward differences of that exact
  gradient in all five coordinates (it carries the rolling terms a
  fixed-material-point model would miss).
  **The patch contact** (``Cartilage.patch_spacing_mm > 0``) replaces the deepest point
  by the foundation itself: samples ``s_i`` of the condyle's surface (areas ``A_i``,
  the part facing the tibia from -30 to 150 deg of flexion) at tibial positions ``y_i
  = R^T (s_i - t)``, each with depth ``d_i = (h - y) / sqrt(1 + h_x^2 + h_z^2)`` along
  the plateau's normal, energy ``sum K A_i d_i^2 / 2`` over the samples below the
  surface, and its exact gradient (the normal's tilt differentiated: ``h``'s second
  derivatives). No stiffness is frozen, and a plateau as curved as the condyle (a
  conforming or concave compartment, where the deepest point is not unique) solves.
  The plateau is then the quadratic or, where the model carries it, the compartment's
  whole surface as a bicubic B-spline (:mod:`condyle.geometry.bspline`; cells whose
  highest coefficient lies below a sample skip it, and the surface ends at its grid).
  The Hessian is the same forward differences of the gradient.
* **ligament bundles** (Blankevoort 1991 in the form of the Lenhart 2015 model):
  ``f = k eps^2 / (2 eps_t)`` for ``0 < eps < eps_t``, ``k (eps - eps_t / 2)`` above,
  ``eps = L / L0 - 1``; straight lines from the femoral insertion to the tibial
  insertion or to a via point, plus the constant length of the via point-to-insertion
  segment (the ITB's path point on the femur), or the shortest path over a wrap
  obstacle fixed in one bone (:mod:`condyle.solver._wrap`: a cylinder in closed form,
  an ellipsoid by geodesic shooting). Gradient analytic (a wrapped path's length has
  the end tangent as gradient); Hessian analytic for straight bundles, and for wrapped
  ones from the length's second derivative in the obstacle's frame (the implicit
  function theorem on the ellipsoid's tangency conditions, central differences of the
  cylinder's closed form).
* **menisci**: a linear spring in the tibial transverse plane on the flexion-facet
  centre (:meth:`condyle.model.Condyle.flexion_facet_centre_mm`), the point the
  condyle turns about as it flexes.
* **load**: the paper mode's conservative load (force fixed in the femoral frame within
  a frame, generalised moments on adduction and rotation) and the mediolateral spring.

Newton's method on ``grad V = 0`` with a Levenberg shift wherever the Hessian is not
positive definite and a backtracking line search on ``V``; continuation along the
flexion grid with a secant predictor, step halving, and jump detection (a fold: the
minimum the path followed has vanished). Stability: the smallest eigenvalue of the
Hessian with rotations scaled to arc lengths at ``L_SCALE`` (N/mm).
"""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.solver import _kernels, _meniscus, _patella
from condyle.solver._continuation import jumped, predict
from condyle.solver._sliding_elements import _blankevoort
from condyle.solver._sliding_layout import (
    COND_SIZE,
    EXT_HORN,
    EXT_PATELLA,
    EXT_SIZE,
    EXT_WEDGE,
    L_SCALE,
    L_WRAP,
    LIG_SIZE,
    MAX_NEWTON,
    MAX_NEWTON_START,
    MEN_SIZE,
    N_HIST,
    PATCH_HEAD,
    PLAT_SIZE,
    S_COND,
    S_FFC,
    S_FIT,
    S_LIG,
    S_LOAD,
    S_MEN,
    S_ML,
    S_NLIG,
    S_PAT,
    S_PATCH,
    S_PLAT,
    S_REF,
    S_WEDGE,
    TOL_GRAD,
    UW_MENISCUS,
    UW_PATELLA,
    UW_ROWS,
    WRAP_CYLINDER,
    WRAP_ELLIPSOID,
    WRAP_NONE,
    _point_derivs,
    rotations,
)
from condyle.solver._sliding_newton import (
    _load_phase,
    _path_ends,
    _scaled_norm,
    _stiffness_min,
    _tolerance,
    make_newton_ws,
    newton,
)
from condyle.solver._sliding_potential import evaluate, make_ws
from condyle.solver.outputs import (
    ST_BAD_START,
    ST_OK,
    ST_UNSTABLE,
)

# the kernels' API: the layout, the batch solve, and what the packers and the tests
# reach
__all__ = [
    "COND_SIZE",
    "EXT_HORN",
    "EXT_PATELLA",
    "EXT_SIZE",
    "EXT_WEDGE",
    "LIG_SIZE",
    "L_SCALE",
    "L_WRAP",
    "MAX_NEWTON",
    "MEN_SIZE",
    "N_HIST",
    "PATCH_HEAD",
    "PLAT_SIZE",
    "S_COND",
    "S_FFC",
    "S_FIT",
    "S_LIG",
    "S_LOAD",
    "S_MEN",
    "S_ML",
    "S_NLIG",
    "S_PAT",
    "S_PATCH",
    "S_PLAT",
    "S_REF",
    "S_WEDGE",
    "TOL_GRAD",
    "UW_MENISCUS",
    "UW_PATELLA",
    "UW_ROWS",
    "WRAP_CYLINDER",
    "WRAP_ELLIPSOID",
    "WRAP_NONE",
    "_blankevoort",
    "_point_derivs",
    "evaluate",
    "make_ws",
    "rotations",
    "solve_batch",
    "solve_path",
]


# the ligament-mode kernels' output rows, in their order
OUTPUTS = (
    "q",
    "status",
    "iter",
    "res",
    "stable",
    "kmin",
    "x",
    "depth",
    "lam",
    "meniscus",
    "ligament",
    "extra",
)


@jit
def _start(params, tol, ws, nw):
    """The equilibrium at zero flexion from the reference pose, the contacts' foot
    points from the plateau centres. Returns (converged, q, uw)."""
    q = np.zeros(5)
    q[2], q[3], q[4] = params[S_REF], params[S_REF + 1], params[S_REF + 2]
    uw = np.zeros((UW_ROWS, 2))
    uw[0, 0] = params[S_PLAT]
    uw[0, 1] = params[S_PLAT + 1]
    uw[1, 0] = params[S_PLAT + PLAT_SIZE]
    uw[1, 1] = params[S_PLAT + PLAT_SIZE + 1]
    if params[S_PAT] > 0:
        _patella.start_state(params, int(params[S_PAT]), uw, UW_PATELLA)
    ok, _, _ = newton(params, 0.0, q, uw, MAX_NEWTON_START, tol, ws, nw)
    return ok, q, uw


@jit
def _step_to(params, target, a_cur, steps, tol, path, ws, nw):
    """Continue from ``a_cur`` to ``target``: predicted steps corrected by Newton,
    doubled after a success up to ``max_step``, halved on a failure or a jump down to
    ``min_step``. ``path`` is (q, uw, history angles, history states, node count in
    a one-element array, and scratch). Returns (0 when it got there, 1 when Newton
    failed at the smallest step, 2 when it converged there but jumped; the angle
    reached, iterations, residual)."""
    max_step, min_step, jump_mm, jump_per_rad = steps
    q, uw, hist_a, hist_q, nh, qt, pred, uwt = path
    n_hist = nh[0]
    h = max_step
    failed = 0
    total_it = 0
    rn = 0.0
    while a_cur != target:
        d = target - a_cur
        stp = d if abs(d) <= h else math.copysign(h, d)
        a_new = a_cur + stp
        # the predictor uses the history only while the path keeps its direction
        if n_hist > 1 and (hist_a[n_hist - 1] - hist_a[n_hist - 2]) * stp <= 0.0:
            hist_a[0] = hist_a[n_hist - 1]
            hist_q[0, :] = hist_q[n_hist - 1, :]
            n_hist = 1
        predict(hist_a, hist_q, n_hist, a_new, pred)
        qt[:] = pred
        uwt[:, :] = uw
        ok, it, rn = newton(params, a_new, qt, uwt, MAX_NEWTON, tol, ws, nw)
        total_it += it
        if ok and jumped(qt, pred, stp, jump_mm, jump_per_rad):
            ok = False
            failed = 2
        elif not ok:
            failed = 1
        if ok:
            if n_hist == N_HIST:
                for k in range(N_HIST - 1):
                    hist_a[k] = hist_a[k + 1]
                    hist_q[k, :] = hist_q[k + 1, :]
                n_hist = N_HIST - 1
            hist_a[n_hist] = a_new
            hist_q[n_hist, :] = qt
            n_hist += 1
            q[:] = qt
            uw[:, :] = uwt
            a_cur = a_new
            h = min(max_step, 2.0 * h)
        else:
            h *= 0.5
            if h < min_step:
                nh[0] = n_hist
                return failed, a_cur, total_it, rn
    nh[0] = n_hist
    return 0, a_cur, total_it, rn


@jit
def _record(params, fi, q, uw, o, ws, nw, hs):
    """Frame ``fi``'s outputs; the last Newton call (this frame's, or an earlier one
    when the path did not move) left the outputs of the converged state in ``ws`` and
    its Hessian in ``nw``."""
    q_out, status, _, res, stable, kmin, pts, depth, cforce, menf, ligf, extf = o
    pt, dep, frc, mf, lf = ws[0], ws[1], ws[2], ws[3], ws[4]
    q_out[fi, :] = q
    res[fi] = _scaled_norm(nw[0][0])
    for k in range(2):
        cforce[fi, k] = frc[k]
        depth[fi, k] = dep[k]
        menf[fi, k] = mf[k]
        for j in range(3):
            pts[fi, k, j] = pt[k, j]
    for j in range(int(params[S_NLIG])):
        ligf[fi, j] = lf[j]
    if params[S_PAT] > 0:
        extf[fi, EXT_PATELLA : EXT_PATELLA + _patella.OUT_SIZE] = ws[7][0][4]
    if params[S_WEDGE] > 0:
        extf[fi, EXT_WEDGE : EXT_WEDGE + 2] = ws[8][1]
        for k in range(_meniscus.N_SEG):
            extf[fi, EXT_HORN + 2 * k] = uw[UW_MENISCUS + k, 0]
            extf[fi, EXT_HORN + 2 * k + 1] = uw[UW_MENISCUS + k, 1]
    km = _stiffness_min(nw[1][0], hs)
    kmin[fi] = km
    stable[fi] = km > 0.0
    status[fi] = ST_OK if km > 0.0 else ST_UNSTABLE


@jit
def solve_path(params, alphas, loads, steps, o):
    """One model's flexion path: continuation from the reference pose at zero
    flexion through the frames in order; fills the output rows ``o`` (``OUTPUTS``).
    ``loads`` (n_f x 8, or no rows for the model's own load) gives each frame its
    load, changed between frames at the previous frame's flexion before the flexion
    moves (see ``_kernels.load_substeps``); ``steps`` is (max_step, min_step, jump_mm,
    jump_mm_per_rad)."""
    status, iters, res = o[1], o[2], o[3]
    n_f = alphas.shape[0]
    varying = loads.shape[0] > 0
    if varying:
        params = params.copy()  # a work copy: its load is rewritten frame by frame
        _kernels.set_frame_load(params, S_LOAD, loads, 0, 0, 0.0)
    ws = make_ws(int(params[S_NLIG]))
    nw = make_newton_ws()
    tol = _tolerance(params)
    ok, q, uw = _start(params, tol, ws, nw)
    if not ok:
        for i in range(n_f):
            status[i] = ST_BAD_START
        return
    a_cur = 0.0
    hist_a = np.zeros(N_HIST)
    hist_q = np.zeros((N_HIST, 5))
    hist_q[0, :] = q
    nh = np.ones(1, dtype=np.int64)
    qt = np.empty(5)
    uwt = np.empty((UW_ROWS, 2))
    path = (q, uw, hist_a, hist_q, nh, qt, np.empty(5), uwt)
    hs = np.empty((5, 5))
    for fi in range(n_f):
        total_it = 0
        n_sub = _kernels.load_substeps(loads, fi - 1, fi) if varying and fi > 0 else 0
        if n_sub > 0:
            lp, it, rn, tol = _load_phase(
                params, loads, fi, n_sub, a_cur, path, steps[2], ws, nw
            )
            total_it += it
            if lp != 0:
                _path_ends(status, iters, res, fi, lp == 2, total_it, rn)
                return
            # the history belongs to the old load: restart it from this state
            hist_a[0] = a_cur
            hist_q[0, :] = q
            nh[0] = 1
        failed, a_cur, it, rn = _step_to(
            params, alphas[fi], a_cur, steps, tol, path, ws, nw
        )
        total_it += it
        if failed != 0:
            _path_ends(status, iters, res, fi, failed == 2, total_it, rn)
            return
        iters[fi] = total_it
        _record(params, fi, q, uw, o, ws, nw, hs)


@jit
def solve_batch(params_all, alphas, loads, steps, o):
    """Every model's path (rows of ``params_all``), one after the other;
    ``loads[m]`` is model m's load table (n_frames x 8, or no rows); ``steps`` and the
    outputs ``o`` (one row per model) as in :func:`solve_path`."""
    q_out, status, iters, res, stable, kmin, pts, depth, cforce, menf, ligf, extf = o
    for m in range(params_all.shape[0]):
        om = (
            q_out[m],
            status[m],
            iters[m],
            res[m],
            stable[m],
            kmin[m],
            pts[m],
            depth[m],
            cforce[m],
            menf[m],
            ligf[m],
            extf[m],
        )
        solve_path(params_all[m], alphas, loads[m], steps, om)
