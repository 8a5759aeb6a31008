"""The ligament knee's potential at one pose: the load, the contacts (plateaus, menisci,
patella) and the elements summed (:func:`evaluate`), and its work arrays."""

from __future__ import annotations

import math

import numpy as np

from condyle._numba import jit
from condyle.solver import _meniscus, _patella, _wrap
from condyle.solver._sliding_contact import _contact
from condyle.solver._sliding_elements import _ligaments, _menisci
from condyle.solver._sliding_layout import (
    H_ROT,
    H_TRANS,
    PATCH_CAND_MAX,
    S_LOAD,
    S_ML,
    S_PAT,
    S_WEDGE,
    UW_MENISCUS,
    UW_PATELLA,
    UW_ROWS,
    _point_derivs,
    rotations,
)


# ------------------------------------------------------------------ the potential
@jit
def _load(params, rz, rot, q, g, h, want, sc):
    fl = sc[2][2]
    for i in range(3):
        fl[i] = (
            rz[i, 0] * params[S_LOAD]
            + rz[i, 1] * params[S_LOAD + 1]
            + rz[i, 2] * params[S_LOAD + 2]
        )
    pa = sc[2][1]
    pa[0], pa[1], pa[2] = params[S_LOAD + 3], params[S_LOAD + 4], params[S_LOAD + 5]
    t = q[2:5]
    x = sc[2][0]
    dx = sc[3]
    ddx = sc[4]
    _point_derivs(pa, rot, t, x, dx, ddx)
    madd, mrot = params[S_LOAD + 6], params[S_LOAD + 7]
    e = -(fl[0] * x[0] + fl[1] * x[1] + fl[2] * x[2]) - madd * q[0] - mrot * q[1]
    kml, neut = params[S_ML], params[S_ML + 1]
    e += 0.5 * kml * (t[2] - neut) ** 2
    if want >= 1:
        for j in range(5):
            g[j] -= fl[0] * dx[0, j] + fl[1] * dx[1, j] + fl[2] * dx[2, j]
        g[0] -= madd
        g[1] -= mrot
        g[4] += kml * (t[2] - neut)
    if want >= 2:
        h[0, 0] -= fl[0] * ddx[0, 0] + fl[1] * ddx[1, 0] + fl[2] * ddx[2, 0]
        v = fl[0] * ddx[0, 1] + fl[1] * ddx[1, 1] + fl[2] * ddx[2, 1]
        h[0, 1] -= v
        h[1, 0] -= v
        h[1, 1] -= fl[0] * ddx[0, 2] + fl[1] * ddx[1, 2] + fl[2] * ddx[2, 2]
        h[4, 4] += kml
    return e


@jit
def _contacts(params, alpha, q, uw, g, pt, dep, frc, sc):
    """Energy of both contacts at ``q``; adds their gradient to ``g``."""
    rt = sc[1]
    rz, r, rb, rg, rbb, rbg, rgg = rt[0], rt[1], rt[2], rt[3], rt[4], rt[5], rt[6]
    rotations(alpha, q[0], q[1], rz, r, rb, rg, rbb, rbg, rgg)
    t = q[2:5]
    e = 0.0
    for k in range(2):
        ek, d, f = _contact(params, k, r, rb, rg, t, uw, g, pt, sc)
        dep[k] = d
        frc[k] = f
        e += ek
    return e


@jit
def evaluate(params, alpha, q, uw, g, h, want, ws):
    """Potential ``V(q)``; gradient into ``g`` (want >= 1) and Hessian into ``h``
    (want >= 2). ``ws`` is the tuple of per-frame output arrays (contact points,
    depths, contact forces, meniscus forces, ligament forces). Returns V (NaN when a
    contact point cannot be found)."""
    pt, dep, frc, menf, ligf, sc, wr, pw, mw = ws
    sc[12][0] = 0
    rt = sc[0]
    rz, r, rb, rg, rbb, rbg, rgg = rt[0], rt[1], rt[2], rt[3], rt[4], rt[5], rt[6]
    rotations(alpha, q[0], q[1], rz, r, rb, rg, rbb, rbg, rgg)
    t = q[2:5]
    for j in range(5):
        g[j] = 0.0
        for i in range(5):
            h[i, j] = 0.0
    rot = (r, rb, rg, rbb, rbg, rgg)
    e = _load(params, rz, rot, q, g, h, want, sc)
    e += _ligaments(params, rot, t, g, h, want, ligf, sc, wr)
    e += _menisci(params, rot, t, g, h, want, menf, sc)
    op = int(params[S_PAT])
    if op > 0:
        st = pw[1]
        _patella.load_state(uw, UW_PATELLA, st)
        tib = (r, rb, rg, rbb, rbg, rgg, t)
        e += _patella.reduce(params, op, alpha, st, tib, g, h, want, pw[0])
        _patella.store_state(st, uw, UW_PATELLA)
        if not math.isfinite(e):
            return math.nan
    ow = int(params[S_WEDGE])
    if ow > 0:
        tib = (r, rb, rg, rbb, rbg, rgg, t)
        e += _meniscus.energy(params, ow, tib, want, g, h, mw[1], mw[0], uw, UW_MENISCUS)
        if not math.isfinite(e):
            return math.nan
    v5 = sc[5]
    gc = v5[1]
    for j in range(5):
        gc[j] = 0.0
    ec = 0.0
    for k in range(2):
        ek, d, f = _contact(params, k, r, rb, rg, t, uw, gc, pt, sc)
        dep[k] = d
        frc[k] = f
        ec += ek
        if not math.isfinite(d):
            return math.nan
    e += ec
    if want >= 1:
        for j in range(5):
            g[j] += gc[j]
    if want >= 2 and (frc[0] > 0.0 or frc[1] > 0.0):
        qq, gp = v5[2], v5[3]
        uw0 = sc[7]
        uw0[:, :] = uw
        pt2 = sc[8]
        d2, f2 = sc[9][0], sc[9][1]
        # the contact Hessian: forward differences of the exact contact gradient in
        # every coordinate (rotations H_ROT rad, translations H_TRANS mm), symmetrised
        dd = sc[10]
        sc[12][0] = 1  # the patch contact visits its candidates only
        for j in range(5):
            for i in range(5):
                qq[i] = q[i]
                gp[i] = 0.0
            hj = H_ROT if j < 2 else H_TRANS
            qq[j] = q[j] + hj
            uw[:, :] = uw0
            _contacts(params, alpha, qq, uw, gp, pt2, d2, f2, sc)
            for i in range(5):
                dd[i, j] = (gp[i] - gc[i]) / hj
        sc[12][0] = 0
        for i in range(5):
            for j in range(5):
                h[i, j] += 0.5 * (dd[i, j] + dd[j, i])
        uw[:, :] = uw0
    return e


@jit
def make_ws(n_lig):
    """Per-path work arrays: the frame outputs (contact points, depths, contact forces,
    meniscus forces, ligament forces) and the scratch tuple of the evaluation."""
    sc = (
        np.zeros((7, 3, 3)),  # rotations of evaluate
        np.zeros((7, 3, 3)),  # rotations of the contact differences
        np.zeros((4, 3)),
        np.zeros((3, 5)),
        np.zeros((3, 3)),
        np.zeros((8, 5)),
        np.zeros((3, 3, 3)),
        np.zeros((UW_ROWS, 2)),
        np.zeros((2, 3)),
        np.zeros((2, 2)),
        np.zeros((5, 5)),
        np.zeros((2, PATCH_CAND_MAX + 1), np.int64),  # the patch's candidates
        np.zeros(1, np.int64),  # 1 while the contact Hessian's differences run
        np.zeros(6),  # the patch's plateau height and derivatives
        np.zeros((6, 4)),  # and its spline basis
        np.zeros((4, 3)),  # its moment and force sums
        np.zeros((4, 4)),  # the spline arrays' stand-in on a quadratic plateau
    )
    nl = max(n_lig, 1)
    wr = (
        np.zeros((nl, _wrap.STATE_SIZE)),  # the ellipsoid wraps' warm starts
        np.zeros((nl, 4, 4)),  # and their chord Jacobians
        _wrap.make_ellipsoid_ws(),
        np.zeros((9, 3)),
        np.zeros((4, 3, 3)),
        np.zeros((3, 5)),
        np.zeros((3, 3)),
        np.zeros((2, 3, 3)),
    )
    return (
        np.zeros((2, 3)),
        np.zeros(2),
        np.zeros(2),
        np.zeros(2),
        np.zeros(nl),
        sc,
        wr,
        (_patella.make_ws(), np.zeros(_patella.STATE_SIZE)),
        (_meniscus.make_ws(), np.zeros(2)),
    )
