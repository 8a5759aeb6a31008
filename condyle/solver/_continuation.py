"""The continuation along the flexion grid, as both contact modes use it: the
distance between states, the jump test, and the Lagrange predictor through the last
accepted states (the paths themselves: ``_kernels._path`` for the paper mode,
``_sliding.solve_path`` for the ligament mode).

A state is the five pose coordinates ``q = (beta, gamma, tx, ty, tz)``; distances scale
the two rotations to arc lengths at ``L_SCALE`` (mm), so one threshold in mm serves
rotations and translations. A converged step whose state lies farther from the
predictor than ``jump_mm + jump_mm_per_rad * |step|`` has jumped to another branch of
equilibria (a fold of the one the path followed): the step is refused and halved."""

from __future__ import annotations

from condyle._numba import jit
from condyle.solver._solver_base import L_SCALE


@jit
def state_distance(q1, q2):
    """The largest difference between two states: rotations as arc lengths (mm)."""
    return max(
        abs(q1[0] - q2[0]) * L_SCALE,
        abs(q1[1] - q2[1]) * L_SCALE,
        abs(q1[2] - q2[2]),
        abs(q1[3] - q2[3]),
        abs(q1[4] - q2[4]),
    )


@jit
def jumped(q, q_pred, step, jump_mm, jump_mm_per_rad):
    """True when the converged ``q`` left the predicted ``q_pred`` by more than the
    step ``step`` (rad) allows."""
    return state_distance(q, q_pred) > jump_mm + jump_mm_per_rad * abs(step)


@jit(inline="always")
def lagrange_weight(hist_a, n, j, a_new):
    """The weight of node ``j`` of the ``n`` nodes ``hist_a`` in the Lagrange
    extrapolation to ``a_new``."""
    w = 1.0
    for m in range(n):
        if m != j:
            w *= (a_new - hist_a[m]) / (hist_a[j] - hist_a[m])
    return w


@jit
def predict(hist_a, hist_q, n_hist, a_new, out):
    """Lagrange extrapolation of the states ``hist_q`` (rows) at ``hist_a`` to
    ``a_new``, into ``out``."""
    for j in range(out.shape[0]):
        out[j] = 0.0
    for i in range(n_hist):
        w = lagrange_weight(hist_a, n_hist, i, a_new)
        for j in range(out.shape[0]):
            out[j] += w * hist_q[i, j]


@jit(inline="always")
def distinct_nodes(hist_a, nh):
    """How many of the newest ``nh`` nodes (newest first) the predictor can use: a
    reversal of the path revisits an angle, and two equal (or nearly equal) nodes make
    the Lagrange weights blow up, so only the nodes newer than the first repeat."""
    for j in range(1, nh):
        for m in range(j):
            if abs(hist_a[j] - hist_a[m]) < 1e-9:
                return j
    return nh
