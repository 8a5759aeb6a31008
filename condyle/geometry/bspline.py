"""Uniform bicubic B-spline height fields ``y = h(x, z)``: the one evaluation the model
(:meth:`condyle.model.Plateau.surface`), the fits (:mod:`condyle.anatomy.plateau`) and
the ligament knee's patch contact (:mod:`condyle.solver._sliding_contact`) share.

The grid has cells of side ``step`` from ``(x0, z0)``: cell ``(m, p)`` covers ``x0 + m
step <= x < x0 + (m + 1) step`` (and likewise in z) and uses coefficients ``c[m:m + 4,
p:p + 4]``, so ``nx`` by ``nz`` cells carry ``(nx + 3, nz + 3)`` coefficients. With
``t`` the position in the cell, the basis is ``(1 - t)^3 / 6``, ``(3 t^3 - 6 t^2 + 4) /
6``, ``(-3 t^3 + 3 t^2 + 3 t + 1) / 6`` and ``t^3 / 6``: C2 across cells. Outside the
grid the border cells' cubics continue here; the patch contact and
:meth:`condyle.model.Plateau.surface` end the surface at the grid instead (the fits
leave a cell of margin round their data).
"""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit

__all__ = ["basis", "bicubic", "bicubic_grid", "surface_values"]


@jit(inline="always")
def basis(t, b, d1, d2):
    """The four cubic B-spline weights at ``t`` and their first and second derivatives
    (per unit ``t``) into ``b``, ``d1``, ``d2``."""
    s = 1.0 - t
    b[0] = s * s * s / 6.0
    b[1] = (3.0 * t * t * t - 6.0 * t * t + 4.0) / 6.0
    b[2] = (-3.0 * t * t * t + 3.0 * t * t + 3.0 * t + 1.0) / 6.0
    b[3] = t * t * t / 6.0
    d1[0] = -0.5 * s * s
    d1[1] = 0.5 * (3.0 * t * t - 4.0 * t)
    d1[2] = 0.5 * (-3.0 * t * t + 2.0 * t + 1.0)
    d1[3] = 0.5 * t * t
    d2[0] = s
    d2[1] = 3.0 * t - 2.0
    d2[2] = 1.0 - 3.0 * t
    d2[3] = t


@jit(inline="always")
def _cell(u, n):
    """Cell index (clamped to the grid) and the position in it of grid coordinate u."""
    m = math.floor(u)
    if m < 0:
        m = 0
    elif m > n - 1:
        m = n - 1
    return m, u - m


@jit
def bicubic(coef, x0, z0, step, x, z, out, w):
    """``h, h_x, h_z, h_xx, h_xz, h_zz`` at ``(x, z)`` into ``out[0:6]``; ``coef`` is
    the (nx + 3, nz + 3) coefficient array, ``w`` a (6, 4) scratch."""
    nx = coef.shape[0] - 3
    nz = coef.shape[1] - 3
    m, tx = _cell((x - x0) / step, nx)
    p, tz = _cell((z - z0) / step, nz)
    bx, dx1, dx2, bz, dz1, dz2 = w[0], w[1], w[2], w[3], w[4], w[5]
    basis(tx, bx, dx1, dx2)
    basis(tz, bz, dz1, dz2)
    h = hx = hz = hxx = hxz = hzz = 0.0
    for i in range(4):
        for j in range(4):
            c = coef[m + i, p + j]
            h += bx[i] * bz[j] * c
            hx += dx1[i] * bz[j] * c
            hz += bx[i] * dz1[j] * c
            hxx += dx2[i] * bz[j] * c
            hxz += dx1[i] * dz1[j] * c
            hzz += bx[i] * dz2[j] * c
    out[0] = h
    out[1] = hx / step
    out[2] = hz / step
    out[3] = hxx / (step * step)
    out[4] = hxz / (step * step)
    out[5] = hzz / (step * step)


def basis_arrays(t):
    """:func:`basis` on an array of positions: three (4, n) arrays (numpy, no kernel)."""
    t = np.asarray(t, float)
    b, d1, d2 = (np.empty((4, *t.shape)) for _ in range(3))
    getattr(basis, "py_func", basis)(t, b, d1, d2)
    return b, d1, d2


def bicubic_grid(x0, z0, step, nx, nz, x, z):
    """The cells and basis rows of points ``(x, z)``: (m, p) cell indices (clamped)
    and the (4, n) weights in x and z with their derivatives, for fits and numpy
    evaluation."""
    ux = (np.asarray(x, float) - x0) / step
    uz = (np.asarray(z, float) - z0) / step
    m = np.clip(np.floor(ux).astype(np.int64), 0, nx - 1)
    p = np.clip(np.floor(uz).astype(np.int64), 0, nz - 1)
    return m, p, basis_arrays(ux - m), basis_arrays(uz - p)


def surface_values(coef, x0, z0, step, x, z, outside_nan: bool = False) -> np.ndarray:
    """:func:`bicubic` at every point of ``x``, ``z`` in numpy: (n, 6) rows of ``h,
    h_x, h_z, h_xx, h_xz, h_zz``; ``outside_nan``: NaN rows off the grid (where the
    patch contact's surface ends) instead of the border cells' cubics."""
    coef = np.asarray(coef, float)
    nx, nz = coef.shape[0] - 3, coef.shape[1] - 3
    m, p, (bx, dx1, dx2), (bz, dz1, dz2) = bicubic_grid(x0, z0, step, nx, nz, x, z)
    out = np.zeros((len(m), 6))
    for i in range(4):
        for j in range(4):
            c = coef[m + i, p + j]
            out[:, 0] += bx[i] * bz[j] * c
            out[:, 1] += dx1[i] * bz[j] * c
            out[:, 2] += bx[i] * dz1[j] * c
            out[:, 3] += dx2[i] * bz[j] * c
            out[:, 4] += dx1[i] * dz1[j] * c
            out[:, 5] += bx[i] * dz2[j] * c
    out[:, 1:3] /= step
    out[:, 3:] /= step * step
    if outside_nan:
        ux = (np.asarray(x, float) - x0) / step
        uz = (np.asarray(z, float) - z0) / step
        out[~((ux >= 0) & (ux < nx) & (uz >= 0) & (uz < nz))] = np.nan
    return out
