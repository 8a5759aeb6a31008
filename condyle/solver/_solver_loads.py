"""Loads that vary from frame to frame: the load's sub-steps and the load phase at a
frame's flexion."""

from __future__ import annotations

import math

from condyle._numba import jit
from condyle.solver._continuation import state_distance
from condyle.solver._solver_base import P_LOAD
from condyle.solver._solver_eval import _scales
from condyle.solver._solver_newton import solve_frame
from condyle.solver.outputs import ST_FOLD, ST_NO_CONVERGENCE, ST_OK

# -------------------------------------------------------- loads that vary by frame
# A load table gives each frame its own packed load (the 8 values at P_LOAD). Between
# frames the load changes first, at the previous frame's flexion, by continuation in a
# fraction s of the change (load_substeps equal steps, halved on failure), then the
# flexion changes at the new load. Both contact modes use these two helpers.
LOAD_STEP_N = 50.0  # largest force change per load substep (N)
LOAD_STEP_MM = 2.0  # largest change of the load's point per substep (mm)
LOAD_STEP_NMM = 1000.0  # largest moment change per substep (N mm)
MIN_LOAD_FRACTION = 1.0 / 4096.0  # the smallest load substep, as a fraction


@jit
def load_substeps(loads, f0, f1):
    """Equal substeps for the load change from frame ``f0`` to ``f1`` of ``loads``
    (rows of 8 packed values); 0 when the rows are equal."""
    n = 0.0
    for i in range(8):
        d = abs(loads[f1, i] - loads[f0, i])
        if i < 3:
            d /= LOAD_STEP_N
        elif i < 6:
            d /= LOAD_STEP_MM
        else:
            d /= LOAD_STEP_NMM
        n = max(n, d)
    if n == 0.0:
        return 0
    return max(1, int(math.ceil(n)))  # noqa: RUF046 (numba)


@jit
def set_frame_load(params, off, loads, f0, f1, s):
    """Write the load a fraction ``s`` of the way from row ``f0`` to row ``f1`` of
    ``loads`` into ``params[off : off + 8]``."""
    for i in range(8):
        params[off + i] = loads[f0, i] + s * (loads[f1, i] - loads[f0, i])


@jit(inline="always")
def save_state(state, flags, n_iso, restore):
    """Copy the current state (q, lam, mu, delta, active) to its saved copy, or back
    (``restore``): ``state`` is (q, lam, mu, delta, and their saved copies), ``flags``
    (active, its saved copy), as in ``_kernels._path``."""
    q, lam, mu, delta, sq, sl, sm, sd = state[:8]
    active, sa = flags
    if restore:
        q[:] = sq
        lam[:] = sl
        mu[:n_iso] = sm[:n_iso]
        delta[:, :] = sd
        active[:] = sa
    else:
        sq[:] = q
        sl[:] = lam
        sm[:n_iso] = mu[:n_iso]
        sd[:, :] = delta
        sa[:] = active


@jit
def _load_phase(params, loads, f, n_sub, alpha, wks, n_iso, state, flags, jump_mm):
    """Continue the equilibrium at flexion ``alpha`` while the load goes from frame
    ``f - 1``'s row of ``loads`` to frame ``f``'s, in ``n_sub`` substeps (halved on a
    failure or a jump, down to MIN_LOAD_FRACTION). Returns (status, Newton iterations,
    residual, the new force scale)."""
    # the current state (updated in place) and its saved copy: ``_path``'s work arrays
    q, lam, mu, delta = state[0], state[1], state[2], state[3]
    sq = state[4]
    active = flags[0]
    out, nws = wks[0], wks[1]
    st5 = (q, lam, mu, delta, active)
    s_cur = 0.0
    hs = 1.0 / n_sub
    iters = 0
    rn = 0.0
    fref = _scales(params, 1.0)
    while s_cur < 1.0:
        s_new = 1.0 if s_cur + hs >= 1.0 - 1e-12 else s_cur + hs
        save_state(state, flags, n_iso, False)
        set_frame_load(params, P_LOAD, loads, f - 1, f, s_new)
        fref = _scales(params, 1.0)
        st, it, rn = solve_frame(params, alpha, st5, out, n_iso, fref, nws)
        iters += it
        if st == ST_OK and state_distance(q, sq) <= jump_mm:
            s_cur = s_new
            hs = min(2.0 * hs, 1.0 / n_sub)
            continue
        save_state(state, flags, n_iso, True)
        if hs * 0.5 < MIN_LOAD_FRACTION:
            if st == ST_OK or st == ST_NO_CONVERGENCE:
                return ST_FOLD, iters, rn, fref
            return st, iters, rn, fref
        hs *= 0.5
    return ST_OK, iters, rn, fref
