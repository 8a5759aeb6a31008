"""Wrapped ligament paths (:mod:`condyle.solver._wrap`) against references built
here by other means: the cylinder against a direct minimisation over its tangent
points, the ellipsoid against a dense polyline shortest path (Richardson-extrapolated),
and every gradient and Hessian against finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq, minimize

from condyle.solver import _wrap as W
from condyle.solver.sliding import GEO_STEP_MM

# ----------------------------------------------------------------- cylinder


def _cylinder_reference(p, s, r):
    """Shortest path outside the cylinder, by constrained minimisation over the two
    tangent points (angle, height; the arc between them a helix on the surface, each
    end on the outer side of its tangent plane), then polished: each angle a root of
    its tangency condition (brentq), the heights by BFGS."""
    p, s = np.asarray(p, float), np.asarray(s, float)

    def point(a, h):
        return np.array([r * math.cos(a), r * math.sin(a), h])

    def length(z):
        a1, h1, a2, h2 = z
        arc = math.hypot(r * (a2 - a1), h2 - h1)
        return np.linalg.norm(p - point(a1, h1)) + arc + np.linalg.norm(s - point(a2, h2))

    def tangency(a, e):  # (e - t(a)) . n(a) in the cross-section
        return (e[0] - r * math.cos(a)) * math.cos(a) + (
            e[1] - r * math.sin(a)
        ) * math.sin(a)

    cons = [
        {"type": "ineq", "fun": lambda z: tangency(z[0], p)},
        {"type": "ineq", "fun": lambda z: tangency(z[2], s)},
    ]
    a_p, a_s = math.atan2(p[1], p[0]), math.atan2(s[1], s[0])
    if a_s - a_p > math.pi:
        a_s -= 2 * math.pi
    if a_p - a_s > math.pi:
        a_s += 2 * math.pi
    z0 = [a_p + 0.3 * (a_s - a_p), p[2], a_s - 0.3 * (a_s - a_p), s[2]]
    z = minimize(length, z0, method="SLSQP", constraints=cons, options={"ftol": 1e-16}).x
    a1 = brentq(tangency, z[0] - 0.05, z[0] + 0.05, args=(p,), xtol=1e-15)
    a2 = brentq(tangency, z[2] - 0.05, z[2] + 0.05, args=(s,), xtol=1e-15)
    res = minimize(
        lambda h: length((a1, h[0], a2, h[1])),
        z[[1, 3]],
        method="BFGS",
        options={"gtol": 1e-13},
    )
    return float(res.fun)


CYLINDER_CASES = [
    ((30.0, 5.0, -10.0), (-25.0, 8.0, 20.0), 18.0),
    ((40.0, -20.0, 0.0), (-10.0, 35.0, 5.0), 18.0),
    ((20.0, 20.0, 30.0), (-22.0, -3.0, -12.0), 10.0),
]


@pytest.mark.parametrize(("p", "s", "r"), CYLINDER_CASES)
def test_cylinder_matches_direct_minimisation(p, s, r):
    up, us = np.zeros(3), np.zeros(3)
    length, wrapped = W.cylinder_wrap(np.array(p), np.array(s), r, up, us)
    assert wrapped
    assert length > math.dist(p, s)
    assert length == pytest.approx(_cylinder_reference(p, s, r), abs=1e-9)


def test_cylinder_clear_line_is_straight():
    up, us = np.zeros(3), np.zeros(3)
    p, s = np.array([30.0, 25.0, 0.0]), np.array([-30.0, 25.0, 4.0])
    length, wrapped = W.cylinder_wrap(p, s, 18.0, up, us)
    assert not wrapped and length == pytest.approx(np.linalg.norm(p - s), abs=1e-12)
    np.testing.assert_allclose(up, (p - s) / length, atol=1e-15)


def _fd_grad(fun, x, h=1e-6):
    g = np.zeros(3)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        g[k] = (fun(x + e) - fun(x - e)) / (2 * h)
    return g


@pytest.mark.parametrize(("p", "s", "r"), CYLINDER_CASES)
def test_cylinder_gradients_and_hessian(p, s, r):
    p, s = np.array(p), np.array(s)
    up, us = np.zeros(3), np.zeros(3)

    def length_p(x):
        return W.cylinder_wrap(x, s, r, np.zeros(3), np.zeros(3))[0]

    def length_s(x):
        return W.cylinder_wrap(p, x, r, np.zeros(3), np.zeros(3))[0]

    W.cylinder_wrap(p, s, r, up, us)
    np.testing.assert_allclose(up, _fd_grad(length_p, p), atol=1e-8)
    np.testing.assert_allclose(us, _fd_grad(length_s, s), atol=1e-8)
    hg = np.zeros((3, 3))
    W.cylinder_hessian(p, s, r, hg, np.zeros(3), np.zeros(3), np.zeros(3))
    fd = np.zeros((3, 3))
    h = 1e-4
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        a, b = np.zeros(3), np.zeros(3)
        W.cylinder_wrap(p + e, s, r, a, np.zeros(3))
        W.cylinder_wrap(p - e, s, r, b, np.zeros(3))
        fd[:, k] = (a - b) / (2 * h)
    np.testing.assert_allclose(hg, fd, atol=1e-7)
    assert np.allclose(hg, hg.T, atol=1e-12)


# ----------------------------------------------------------------- ellipsoid
AX = np.array([30.0, 18.0, 12.0])
ELLIPSOID_CASES = [
    ((-5.0, 30.0, 6.0), (8.0, -30.0, 4.0)),
    ((20.0, 25.0, 10.0), (-15.0, -28.0, -6.0)),
    # a line through the middle: the path over the y side (the side of the line's
    # entry) is a geodesic, but the one over the flatter z side is 0.5 mm shorter; the
    # solver keeps to the side it starts on, like OpenSim's wrap, so this case is for
    # the derivatives only
    ((-40.0, 8.0, 3.0), (38.0, 6.0, -2.0)),
]


def _polyline_reference(p, s, n):
    """The shortest path outside the ellipsoid as a chain p -> x_1 .. x_n -> s of
    minimal energy ``sum |x_{i+1} - x_i|^2`` (its minimisers are the shortest path at
    constant speed), every x_i outside: a surface point (ellipsoidal angles) pushed out
    radially by ``u^2``; analytic gradient. Where the path wraps, the chords between
    surface points cut inside, so the chain's length falls short by O(1/n^2)."""
    p, s = np.asarray(p, float), np.asarray(s, float)
    t = np.linspace(0.0, 1.0, n + 2)[1:-1]
    q = (p + t[:, None] * (s - p)) / AX
    rho = np.linalg.norm(q, axis=1)
    q /= rho[:, None]
    z0 = np.concatenate(
        [
            np.arccos(np.clip(q[:, 2], -1, 1)),
            np.arctan2(q[:, 1], q[:, 0]),
            np.sqrt(np.maximum(rho - 1.0, 0.0)) + 1e-3,
        ]
    )

    def chain(z):
        th, ph, u = z[:n], z[n : 2 * n], z[2 * n :]
        st, ct, sp, cp = np.sin(th), np.cos(th), np.sin(ph), np.cos(ph)
        m = 1.0 + u * u
        x = np.column_stack([st * cp, st * sp, ct]) * AX * m[:, None]
        dth = np.column_stack([ct * cp, ct * sp, -st]) * AX * m[:, None]
        dph = np.column_stack([-st * sp, st * cp, np.zeros(n)]) * AX * m[:, None]
        du = np.column_stack([st * cp, st * sp, ct]) * AX * (2 * u)[:, None]
        return x, dth, dph, du

    def energy(z):
        x, dth, dph, du = chain(z)
        seg = np.diff(np.vstack([p, x, s]), axis=0)
        gx = 2 * (seg[:-1] - seg[1:])
        grad = [(gx * d).sum(1) for d in (dth, dph, du)]
        return (seg**2).sum(), np.concatenate(grad)

    res = minimize(
        energy,
        z0,
        jac=True,
        method="L-BFGS-B",
        options={"ftol": 1e-18, "gtol": 1e-13, "maxiter": 200000, "maxfun": 400000},
    )
    x = chain(res.x)[0]
    return float(np.linalg.norm(np.diff(np.vstack([p, x, s]), axis=0), axis=1).sum())


def _ellipsoid(p, s, steps=W.GEO_STEPS):
    st = np.zeros(W.STATE_SIZE)
    jinv = np.zeros((4, 4))
    up, us = np.zeros(3), np.zeros(3)
    ws = W.make_ellipsoid_ws()
    length, wrapped, ok = W.ellipsoid_wrap(
        np.asarray(p, float), np.asarray(s, float), AX, st, jinv, steps, up, us, ws
    )
    return length, wrapped, ok, up, us, st, jinv, ws


@pytest.mark.parametrize(("p", "s"), ELLIPSOID_CASES[:2])
def test_ellipsoid_matches_dense_polyline(p, s):
    length, wrapped, ok, *_ = _ellipsoid(p, s)
    assert wrapped and ok
    # polyline lengths converge as 1/n^2 from below (chords inside the geodesic)
    l1, l2 = _polyline_reference(p, s, 50), _polyline_reference(p, s, 100)
    ref = l2 + (l2 - l1) / 3.0
    assert l1 < l2 < length + 1e-9
    assert length == pytest.approx(ref, abs=1e-4)


@pytest.mark.parametrize(("p", "s"), ELLIPSOID_CASES)
def test_ellipsoid_converges_in_its_steps(p, s):
    """The geodesic's Runge-Kutta steps: GEO_STEPS (8) within 5e-5 mm of 64 steps."""
    l8 = _ellipsoid(p, s, W.GEO_STEPS)[0]
    l64 = _ellipsoid(p, s, 64)[0]
    assert abs(l8 - l64) < 5e-5


@pytest.mark.parametrize(("p", "s"), ELLIPSOID_CASES)
def test_ellipsoid_gradient_and_hessian(p, s):
    p, s = np.array(p), np.array(s)
    # the steps the packer gives this arc (sliding.wrap_row: at most GEO_STEP_MM each)
    arc = _ellipsoid(p, s, 16)[5][W.E_LEN]
    n = int(np.clip(np.ceil(arc / GEO_STEP_MM), 4, 16))
    _length, _, ok, up, us, st, jinv, ws = _ellipsoid(p, s, n)
    assert ok

    def length_p(x):
        return _ellipsoid(x, s, n)[0]

    def length_s(x):
        return _ellipsoid(p, x, n)[0]

    # the envelope gradient is exact for the exact geodesic; the packer's 7-16 steps
    # leave the discrete length's differences within 2e-6 of it on these 13-30 mm arcs
    np.testing.assert_allclose(up, _fd_grad(length_p, p, 1e-4), atol=5e-6)
    np.testing.assert_allclose(us, _fd_grad(length_s, s, 1e-4), atol=5e-6)
    hg = np.zeros((3, 3))
    assert W.ellipsoid_hessian(p, s, AX, st, jinv, n, hg, ws)
    fd = np.zeros((3, 3))
    h = 1e-4
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        fd[:, k] = (_ellipsoid(p + e, s, n)[3] - _ellipsoid(p - e, s, n)[3]) / (2 * h)
    # the differences of the discrete gradient are symmetric only to the step error;
    # the Hessian is their symmetric part, its length column from the geodesic
    # continued past its end (within 8e-8 here)
    np.testing.assert_allclose(hg, fd, atol=2e-7)


def test_ellipsoid_warm_start_gives_the_same_answer():
    p, s = np.array(ELLIPSOID_CASES[0][0]), np.array(ELLIPSOID_CASES[0][1])
    _length, _, _, up, us, st, jinv, ws = _ellipsoid(p, s)
    # a nearby end, from the stored solution (chord method) and from scratch
    p2 = p + np.array([0.5, -0.3, 0.2])
    a = W.ellipsoid_wrap(p2, s, AX, st, jinv, W.GEO_STEPS, up, us, ws)
    b = _ellipsoid(p2, s)
    assert a[2] and a[0] == pytest.approx(b[0], abs=1e-10)


def test_ellipsoid_clear_line_and_inside_end():
    length, wrapped, ok, _up, *_ = _ellipsoid((40.0, 30.0, 0.0), (-40.0, 30.0, 0.0))
    assert not wrapped and ok and length == pytest.approx(80.0, abs=1e-12)
    # an end inside the obstacle: no wrap (OpenSim's rule as well)
    length, wrapped, ok, *_ = _ellipsoid((0.0, 5.0, 0.0), (8.0, -30.0, 4.0))
    assert not wrapped and ok


# ----------------------------------------------------------------- against the source
def test_lenhart_paths_match_opensim():
    """The shipped Lenhart model's wrapped bundles against OpenSim 4.6's own paths of
    the source model at 27 poses (studies/data/lenhart2015_osim_path_lengths.csv:
    passive and 700 N paths, and perturbed poses): within 0.002 strain, where the
    via points that stood in for the wraps were off by up to 0.56."""
    import pandas as pd

    from condyle._paths import repo_root
    from condyle.anatomy.lenhart import OSIM_PATHS_CSV, path_errors_vs_opensim
    from condyle.anatomy.lenhart_model import build_lenhart_model
    from condyle.model import load_model

    ref = pd.read_csv(repo_root() / OSIM_PATHS_CSV, comment="#")
    assert ref["pose"].nunique() == 27
    model = load_model(repo_root() / "studies" / "models" / "lenhart2015.toml")
    wrapped = path_errors_vs_opensim(model)
    assert set(wrapped) == {"MCLd", "MCLs", "MCLp", "pCAP", "ITB", "ACLam"}
    assert max(wrapped.values()) < 0.002, wrapped
    via = path_errors_vs_opensim(build_lenhart_model(wrap="via"))
    assert via["MCLs"] > 0.1 and via["pCAP"] > 0.5


# ----------------------------------------------------------------- the slack bound


def _exact(kind, m, s, st=None):
    """The wrapped length with the moving end at ``m`` (from scratch, or from ``st``)."""
    up, us = np.zeros(3), np.zeros(3)
    if kind == 1.0:
        return W.cylinder_wrap(m, s, 12.0, up, us)[0]
    st = np.zeros(W.STATE_SIZE) if st is None else st
    return W.ellipsoid_wrap(
        m, s, AX, st, np.zeros((4, 4)), 16, up, us, W.make_ellipsoid_ws()
    )[0]


@pytest.mark.parametrize("kind", [1.0, 2.0])
def test_slack_bound_is_an_upper_bound(kind):
    """``L(m) <= L(m_b) + |m - m_b|`` whenever the bound is finite (the segment
    ``m_b -> m`` outside the obstacle), on ends around it that wrap, clear it, and
    move past it; the bound is infinite without an anchor and when the segment
    passes through the obstacle."""
    ax = np.array([12.0, 0.0, 0.0]) if kind == 1.0 else AX
    rng = np.random.default_rng(3)
    st = np.zeros(W.STATE_SIZE)
    assert W.slack_bound(np.array([40.0, 0.0, 0.0]), st, kind, ax) == math.inf
    s = np.array([8.0, -30.0, 4.0])
    finite = 0
    for _ in range(200):
        mb = rng.uniform(-1.0, 1.0, 3) * np.array([45.0, 45.0, 30.0])
        if (mb[:2] / ax[0] if kind == 1.0 else mb / ax) @ (
            mb[:2] / ax[0] if kind == 1.0 else mb / ax
        ) <= 1.05:
            continue  # inside or touching the obstacle
        m = mb + rng.normal(0.0, 4.0, 3)
        W.slack_anchor(mb, _exact(kind, mb, s), st)
        b = W.slack_bound(m, st, kind, ax)
        if math.isfinite(b):
            finite += 1
            assert _exact(kind, m, s) <= b + 1e-9
            assert b == pytest.approx(_exact(kind, mb, s) + np.linalg.norm(m - mb))
    assert finite > 100
    # a segment straight through the obstacle gives no bound
    W.slack_anchor(np.array([40.0, 0.0, 0.0]), 50.0, st)
    assert W.slack_bound(np.array([-40.0, 0.0, 0.0]), st, kind, ax) == math.inf
