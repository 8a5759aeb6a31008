"""Small dense linear algebra of the ligament knee's kernels (the tibia's Newton step,
the patella's inner solve and its Schur complement, the ellipsoid wrap's Jacobian)."""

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


@jit
def inverse(a, n, out, lu):
    """``out = a^-1`` for the leading ``n`` x ``n`` block of ``a``, by Gauss-Jordan
    elimination with partial pivoting on ``[a | I]`` (``lu`` (n, 2n) scratch). False
    when singular."""
    m = 2 * n
    for i in range(n):
        for j in range(n):
            lu[i, j] = a[i, j]
            lu[i, n + j] = 1.0 if i == j else 0.0
    for c in range(n):
        piv = c
        for i in range(c + 1, n):
            if abs(lu[i, c]) > abs(lu[piv, c]):
                piv = i
        if lu[piv, c] == 0.0:
            return False
        if piv != c:
            for j in range(m):
                lu[c, j], lu[piv, j] = lu[piv, j], lu[c, j]
        f = 1.0 / lu[c, c]
        for j in range(c, m):
            lu[c, j] *= f
        for i in range(n):
            if i != c:
                g = lu[i, c]
                for j in range(c, m):
                    lu[i, j] -= g * lu[c, j]
    for i in range(n):
        for j in range(n):
            out[i, j] = lu[i, n + j]
    return True
