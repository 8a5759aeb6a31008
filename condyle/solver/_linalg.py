"""Small dense linear algebra of the ligament knee's kernels (the tibia's Newton step,
the patella's inner solve and its Schur complement)."""

from __future__ import annotations

import math

from condyle._numba import jit


@jit
def cholesky(a, n, lo):
    """Lower Cholesky factor of the leading ``n`` x ``n`` block of ``a`` into ``lo``;
    False if it is not positive definite."""
    for i in range(n):
        for j in range(i + 1):
            s = a[i, j]
            for k in range(j):
                s -= lo[i, k] * lo[j, k]
            if i == j:
                if not s > 0.0:
                    return False
                lo[i, i] = math.sqrt(s)
            else:
                lo[i, j] = s / lo[j, j]
    return True


@jit
def cholesky_solve(lo, n, b, out):
    """``out = A^-1 b`` from :func:`cholesky`'s factor (``out`` may be ``b``)."""
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= lo[i, k] * out[k]
        out[i] = s / lo[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= lo[k, i] * out[k]
        out[i] = s / lo[i, i]
