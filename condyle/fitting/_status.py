"""Status codes of fits and their messages (one table for the whole fitting stage)."""

from __future__ import annotations

from condyle.fitting import _kernels as k

STATUS_MESSAGES: dict[int, str] = {
    k.OK: "converged",
    k.MAX_ITER: "iteration limit reached before convergence (the result is the last "
    "iterate; raise max_iter)",
    k.BOUNDED: "no finite least-squares ellipse: the fit runs off to infinite size "
    "(the arc is nearly straight or parabolic, typical of short noisy arcs); the "
    "returned ellipse is the best one within the size bound (semi-axes at most "
    "size_bound times the points' extent), so its size is set by the bound, not by the "
    "data: its curve follows the points, its semi-axes and centre are not determined "
    "(see their standard errors)",
    k.CIRCLE: "no ellipse fit converged within the size bound (the arc is too short or "
    "too noisy to tell an ellipse from a straight line): the returned ellipse is the "
    "best-fitting circle, a bounded answer whose curve follows the points; its "
    "orientation is undetermined and its size is not an ellipse's",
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
