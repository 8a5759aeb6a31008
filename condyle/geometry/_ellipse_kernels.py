"""Compiled scalar kernels for ellipses: exact foot point and signed distance.

The foot point of a query point on an ellipse is found in the ellipse's canonical frame
(centre at the origin, major axis along u) after reflecting the query into the first
quadrant. Following the construction of D. Eberly ("Distance from a point to an
ellipse, an ellipsoid, or a hyperellipsoid", Geometric Tools, 2013) the foot point is
written through one scalar ``sigma``::

    x0 = r0 * y0 / (sigma + r0 - 1),  x1 = y1 / sigma,  r0 = (a / b)**2

and ``sigma`` is the unique root on (0, inf) of the convex, decreasing function
``F = (r0 z0 / (sigma + r0 - 1))**2 + (z1 / sigma)**2 - 1`` with ``z = y / (a, b)``
(Eberly's ``s`` is ``sigma - 1``; the shift keeps precision near his pole ``s = -1``).
Eberly bisects; here Newton's method is used, which converges monotonically from the
left of the root because ``F`` is convex and decreasing, with the iterate clamped to the
bracket ``[z1, hypot(r0 z0, z1)]``. Points on an axis, circles and the origin are
treated in closed form, so the kernel is exact near the axes, for ``a == b`` and for
``a >> b``.
"""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit

_MAX_NEWTON = 80


@jit
def _root_sigma(r0: float, rm1: float, z0: float, z1: float, g: float) -> float:
    """Root ``sigma = s + 1 > 0`` of ``(r0 z0/(sigma + rm1))^2 + (z1/sigma)^2 = 1``.

    Working with ``sigma`` instead of ``s`` keeps full relative precision when the
    root lies close to the pole ``s = -1`` (points near the major axis, inside).
    ``rm1 = r0 - 1`` is passed in, computed without cancellation.

    Halley's iteration (cubic convergence, the same three divisions per step as
    Newton's) from ``sigma = 1``, which is the root for a point on the curve; points
    near the curve converge in two steps. A step is kept inside the bracket
    ``[z1, hypot(r0 z0, z1)]`` (tightened as the sign of F is seen), falling back to
    bisection, so every start converges. It stops once a step is below 1e-5 sigma,
    after which the relative error is of order 1e-15.
    """
    n0 = r0 * z0
    lo = z1
    hi = 1.0 if g < 0.0 else math.sqrt(n0 * n0 + z1 * z1)
    s = 1.0
    for _ in range(_MAX_NEWTON):
        i0 = 1.0 / (s + rm1)
        i1 = 1.0 / s
        t0 = n0 * i0
        t1 = z1 * i1
        t0 *= t0
        t1 *= t1
        f = t0 + t1 - 1.0
        if f == 0.0:
            return s
        if f > 0.0:
            if s > lo:
                lo = s
        elif s < hi:
            hi = s
        a0 = t0 * i0
        a1 = t1 * i1
        df = -2.0 * (a0 + a1)
        d2f = 6.0 * (a0 * i0 + a1 * i1)
        step = 2.0 * f * df / (2.0 * df * df - f * d2f)
        tol = 1e-5
        if not math.isfinite(step):
            # overflow of F'' right at the pole (sigma ~ 1e-300): Newton's step,
            # which converges quadratically and so needs a tighter stop
            step = f / df
            tol = 1e-8
        s_new = s - step
        if abs(step) <= tol * s and lo <= s_new <= hi:
            return s_new
        if s_new < lo:
            s_new = lo if f < 0.0 else 0.5 * (lo + hi)
        elif s_new > hi:
            s_new = 0.5 * (lo + hi)
        if s_new == s:
            return s
        s = s_new
    return s


@jit
def foot_point_pre(a, b, ia, ib, r0, rm1, is_circle, u, v):
    """Foot point (xu, xv) and signed distance d of (u, v), a >= b > 0, with the
    per-ellipse constants precomputed: ``ia = 1/a``, ``ib = 1/b``, ``r0 = (a/b)^2``,
    ``rm1 = r0 - 1`` (computed as (a-b)(a+b)/b^2) and ``is_circle``."""
    su = 1.0 if u >= 0.0 else -1.0
    sv = 1.0 if v >= 0.0 else -1.0
    y0 = abs(u)
    y1 = abs(v)
    z0 = y0 * ia
    z1 = y1 * ib
    g = z0 * z0 + z1 * z1 - 1.0
    if is_circle:
        r = math.sqrt(y0 * y0 + y1 * y1)
        if r == 0.0:
            x0 = a
            x1 = 0.0
        else:
            x0 = a * y0 / r
            x1 = a * y1 / r
    elif y1 > 0.0:
        if y0 > 0.0:
            if g == 0.0:
                x0 = y0
                x1 = y1
            else:
                sig = _root_sigma(r0, rm1, z0, z1, g)
                x0 = r0 * y0 / (sig + rm1)
                x1 = y1 / sig
        else:
            x0 = 0.0
            x1 = b
    else:
        numer0 = a * y0
        denom0 = rm1 * b * b
        if numer0 < denom0:
            xde0 = numer0 / denom0
            x0 = a * xde0
            x1 = b * math.sqrt(max(0.0, 1.0 - xde0 * xde0))
        else:
            x0 = a
            x1 = 0.0
    dx = x0 - y0
    dy = x1 - y1
    d = math.sqrt(dx * dx + dy * dy)
    if g < 0.0:
        d = -d
    return su * x0, sv * x1, d


@jit
def foot_point_fast(a: float, b: float, u: float, v: float):
    """Foot point (xu, xv) and signed distance d of (u, v); needs a >= b > 0."""
    ia = 1.0 / a
    ib = 1.0 / b
    return foot_point_pre(
        a,
        b,
        ia,
        ib,
        a * a * ib * ib,
        (a - b) * (a + b) * ib * ib,
        a - b <= 1e-13 * a,
        u,
        v,
    )


@jit
def foot_point_canonical(a: float, b: float, u: float, v: float):
    """Foot point (xu, xv), signed distance and parameter of (u, v); needs a >= b > 0.

    Returns ``(xu, xv, d, t)`` where ``(xu, xv)`` is the nearest point of the ellipse
    ``(xu/a)^2 + (xv/b)^2 = 1``, ``d`` is the signed distance (negative inside) and ``t``
    the eccentric anomaly of the foot point (``xu = a cos t``, ``xv = b sin t``).
    """
    xu, xv, d = foot_point_fast(a, b, u, v)
    return xu, xv, d, math.atan2(xv / b, xu / a)


@jit
def foot_points_batch(a, b, u, v, fu, fv, d):
    """Foot points of many points (canonical frame, a >= b > 0) into fu, fv, d.

    Two Halley steps from sigma = 1 for every point, branch-free so that the loop
    vectorises; a point is accepted when its second step is below 1e-5 sigma (then the
    root is exact to ~1e-15, as in :func:`_root_sigma`). Points on an axis, far from the
    curve, and circles go through the general per-point routine.
    """
    n = u.shape[0]
    ia = 1.0 / a
    ib = 1.0 / b
    r0 = a * a * ib * ib
    rm1 = (a - b) * (a + b) * ib * ib
    is_circle = a - b <= 1e-13 * a
    ok = np.empty(n, dtype=np.bool_)
    for i in range(n):
        y0 = abs(u[i])
        y1 = abs(v[i])
        z0 = y0 * ia
        z1 = y1 * ib
        n0 = r0 * z0
        sg = 1.0
        step = 0.0
        for _ in range(2):
            i0 = 1.0 / (sg + rm1)
            i1 = 1.0 / sg
            t0 = n0 * i0
            t1 = z1 * i1
            t0 *= t0
            t1 *= t1
            f = t0 + t1 - 1.0
            a0 = t0 * i0
            a1 = t1 * i1
            df = -2.0 * (a0 + a1)
            d2f = 6.0 * (a0 * i0 + a1 * i1)
            step = 2.0 * f * df / (2.0 * df * df - f * d2f)
            sg = max(sg - step, z1)
        x0 = r0 * y0 / (sg + rm1)
        x1 = y1 / sg
        dx = x0 - y0
        dy = x1 - y1
        dd = math.sqrt(dx * dx + dy * dy)
        d[i] = -dd if z0 * z0 + z1 * z1 < 1.0 else dd
        fu[i] = x0 if u[i] >= 0.0 else -x0
        fv[i] = x1 if v[i] >= 0.0 else -x1
        ok[i] = (abs(step) <= 1e-5 * sg) & (y0 > 0.0) & (y1 > 0.0)
    for i in range(n):
        if is_circle or not ok[i]:
            xu, xv, dd = foot_point_pre(a, b, ia, ib, r0, rm1, is_circle, u[i], v[i])
            fu[i] = xu
            fv[i] = xv
            d[i] = dd


@jit(inline="always")
def rotate_into(px, py, xc, yc, c, s, u, v):
    """u, v = the points (px, py) in the frame centred at (xc, yc) whose first axis is
    (c, s)."""
    for i in range(px.shape[0]):
        dx = px[i] - xc
        dy = py[i] - yc
        u[i] = c * dx + s * dy
        v[i] = -s * dx + c * dy


@jit
def _canonical_coords(px, py, xc, yc, a, b, theta):
    """Coordinates in the canonical frame (major axis first) and the frame's data."""
    c = math.cos(theta)
    s = math.sin(theta)
    swap = a < b
    if swap:
        aa, bb, c2, s2 = b, a, -s, c
    else:
        aa, bb, c2, s2 = a, b, c, s
    n = px.shape[0]
    u = np.empty(n)
    v = np.empty(n)
    rotate_into(px, py, xc, yc, c2, s2, u, v)
    return u, v, aa, bb, c2, s2, swap


@jit
def foot_points_kernel(px, py, ell, out_x, out_y, out_d, out_t):
    """Foot points of many points on the ellipse ``ell = (xc, yc, a, b, theta)`` (any
    a, b > 0), in global coordinates."""
    xc, yc, a, b, theta = ell
    u, v, aa, bb, c2, s2, swap = _canonical_coords(px, py, xc, yc, a, b, theta)
    n = px.shape[0]
    fu = np.empty(n)
    fv = np.empty(n)
    foot_points_batch(aa, bb, u, v, fu, fv, out_d)
    for i in range(n):
        out_x[i] = xc + c2 * fu[i] - s2 * fv[i]
        out_y[i] = yc + s2 * fu[i] + c2 * fv[i]
        if swap:
            # parameter with respect to the caller's (a along theta) parameterisation
            out_t[i] = math.atan2(fu[i] / aa, -fv[i] / bb)
        else:
            out_t[i] = math.atan2(fv[i] / bb, fu[i] / aa)


@jit
def signed_distances_kernel(px, py, xc, yc, a, b, theta, out_d):
    """Signed orthogonal distances (negative inside) of many points to one ellipse."""
    u, v, aa, bb, _, _, _ = _canonical_coords(px, py, xc, yc, a, b, theta)
    n = px.shape[0]
    foot_points_batch(aa, bb, u, v, np.empty(n), np.empty(n), out_d)


def _ensure_compiled() -> None:
    """Touch the kernels once (used by benchmarks to separate compile from run time)."""
    z = np.zeros(1)
    foot_points_kernel(
        z + 1.0, z, 0.0, 0.0, 2.0, 1.0, 0.0, z.copy(), z.copy(), z.copy(), z.copy()
    )
