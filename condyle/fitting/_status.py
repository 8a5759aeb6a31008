"""Status codes of fits and their messages (one table for the whole fitting stage)."""

from __future__ import annotations

from condyle.fitting import _kernels as k

STATUS_MESSAGES: dict[int, str] = {
    k.OK: "converged",
    k.MAX_ITER: "iteration limit reached before convergence (the result is the last "
    "iterate; raise max_iter)",
    k.BOUNDED: "no finite least-squares ellipse: the fit runs off to infinite size "
    "(the arc is nearly parabolic, typical of short noisy arcs); the returned ellipse "
    "is capped at 100 times the data's size - its curve is usable near the data, its "
    "semi-axes are not",
    k.TOO_FEW_DISTINCT: "fewer than 5 distinct points: an ellipse has 5 parameters",
    k.COLLINEAR: "points are collinear: no ellipse passes through a straight line",
    k.NOT_ELLIPSE: "the points lie on a hyperbola or parabola, not an ellipse (the best "
    "ellipse fits more than twice as badly as the best conic)",
    k.DIVERGED: "the fit diverged (a semi-axis grew beyond 1000 times the data's size): "
    "the points look like a straight line or a parabola",
    k.NUMERICAL: "numerical failure (singular scatter matrix or non-finite result)",
}

SUCCESS_CODES = frozenset({k.OK})

__all__ = ["STATUS_MESSAGES", "SUCCESS_CODES"]
