"""The two-link equations of motion against a symbolic Lagrangian, energy conservation,
and inverse dynamics of a forward simulation."""

import math

import numpy as np
import pytest

from condyle.limb.dynamics import TwoLinkLimb
from condyle.limb.starting import paper000_limb

sp = pytest.importorskip("sympy")


def _symbolic(reference, s):
    """M, c, G from sympy's Lagrangian of the limb described in the module docstring."""
    t = sp.symbols("t")
    l1, lc1, lc2, m1, m2, j1, j2, g = sp.symbols(
        "l1 lc1 lc2 m1 m2 j1 j2 g", positive=True
    )
    q1, q2 = sp.Function("q1")(t), sp.Function("q2")(t)
    phi1 = reference + q1
    phi2 = phi1 + s * q2
    c1 = sp.Matrix([lc1 * sp.cos(phi1), lc1 * sp.sin(phi1)])
    c2 = sp.Matrix(
        [l1 * sp.cos(phi1) + lc2 * sp.cos(phi2), l1 * sp.sin(phi1) + lc2 * sp.sin(phi2)]
    )
    v1, v2 = c1.diff(t), c2.diff(t)
    T = (
        m1 * v1.dot(v1)
        + m2 * v2.dot(v2)
        + j1 * phi1.diff(t) ** 2
        + j2 * phi2.diff(t) ** 2
    ) / 2
    V = g * (m1 * c1[1] + m2 * c2[1])
    L = T - V
    eqs = [sp.diff(L.diff(q.diff(t)), t) - L.diff(q) for q in (q1, q2)]
    a1, a2, w1, w2, x1, x2 = sp.symbols("a1 a2 w1 w2 x1 x2")
    subs = {q1.diff(t, 2): a1, q2.diff(t, 2): a2}
    eqs = [e.subs(subs) for e in eqs]
    subs = {q1.diff(t): w1, q2.diff(t): w2}
    eqs = [e.subs(subs).subs({q1: x1, q2: x2}) for e in eqs]
    syms = (l1, lc1, lc2, m1, m2, j1, j2, g, x1, x2, w1, w2, a1, a2)
    return sp.lambdify(syms, eqs, "math")


@pytest.mark.parametrize(("reference", "s"), [(-math.pi / 2, -1), (0.0, 1)])
def test_equations_match_symbolic_lagrangian(reference, s, rng):
    f = _symbolic(sp.pi * sp.Rational(-1, 2) if reference else 0, s)
    limb = TwoLinkLimb(
        l1_m=0.48,
        l2_m=0.36,
        m1_kg=7.7,
        m2_kg=3.1,
        lc1_m=0.23,
        lc2_m=0.17,
        j1_kgm2=0.118,
        j2_kgm2=0.02,
        reference_rad=reference,
        relative_sign=s,
    )
    for _ in range(20):
        q, qd, qdd = rng.uniform(-2, 2, 2), rng.uniform(-5, 5, 2), rng.uniform(-30, 30, 2)
        want = f(
            limb.l1_m,
            limb.lc1_m,
            limb.lc2_m,
            limb.m1_kg,
            limb.m2_kg,
            limb.j1_kgm2,
            limb.j2_kgm2,
            limb.g_m_s2,
            *q,
            *qd,
            *qdd,
        )
        got = limb.generalised_forces(q, qd, qdd)
        np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-10)
        # the pieces separately: M from the qdd-linear part, G at rest
        np.testing.assert_allclose(
            limb.gravity(q),
            f(
                limb.l1_m,
                limb.lc1_m,
                limb.lc2_m,
                limb.m1_kg,
                limb.m2_kg,
                limb.j1_kgm2,
                limb.j2_kgm2,
                limb.g_m_s2,
                *q,
                0,
                0,
                0,
                0,
            ),
            atol=1e-10,
        )


def test_paper002_printed_equation_comes_from_its_wrong_kinetic_energy(rng):
    """Paper 002's MATLAB example (m1 = 10, m2 = 8 kg, l1 = 1, l2 = 0.8 m, uniform rods)
    prints, for theta1: 12753/100 cos(theta1) + 3924/125 cos(theta1 + theta2)
    - 16/5 sin(theta2) theta2'^2 + 32/5 cos(theta2) theta1'' + 16/5 cos(theta2) theta2''
    + 946/75 theta1'' + 32/25 theta2'' - 32/5 sin(theta2) theta1' theta2'. Its kinetic
    energy of link 2 uses (1/2) I2 theta2'^2 instead of (1/2) I2 (theta1' + theta2')^2:
    the printed equation is exactly what that error gives, and the correct one differs
    by I2 (theta1'' + theta2'')."""
    t = sp.symbols("t")
    q1, q2 = sp.Function("q1")(t), sp.Function("q2")(t)
    m1, m2 = sp.Integer(10), sp.Integer(8)
    l1, l2, g = sp.Integer(1), sp.Rational(4, 5), sp.Rational(981, 100)
    i1, i2 = m1 * l1**2 / 12, m2 * l2**2 / 12
    x1, y1 = l1 / 2 * sp.cos(q1), l1 / 2 * sp.sin(q1)
    x2 = l1 * sp.cos(q1) + l2 / 2 * sp.cos(q1 + q2)
    y2 = l1 * sp.sin(q1) + l2 / 2 * sp.sin(q1 + q2)

    def v2(x, y):
        return x.diff(t) ** 2 + y.diff(t) ** 2

    ep = m1 * g * y1 + m2 * g * y2
    ek1 = m1 * v2(x1, y1) / 2 + i1 * q1.diff(t) ** 2 / 2
    syms = sp.symbols("x1 x2 w1 w2 a1 a2")

    def eq1(ek2):
        lag = ek1 + ek2 - ep
        e = sp.diff(lag.diff(q1.diff(t)), t) - lag.diff(q1)
        e = e.subs({q1.diff(t, 2): syms[4], q2.diff(t, 2): syms[5]})
        e = e.subs({q1.diff(t): syms[2], q2.diff(t): syms[3]}).subs(
            {q1: syms[0], q2: syms[1]}
        )
        return sp.lambdify(syms, e, "math")

    wrong = eq1(m2 * v2(x2, y2) / 2 + i2 * q2.diff(t) ** 2 / 2)
    right = eq1(m2 * v2(x2, y2) / 2 + i2 * (q1.diff(t) + q2.diff(t)) ** 2 / 2)

    def printed(x1, x2, w1, w2, a1, a2):
        return (
            12753 / 100 * math.cos(x1)
            + 3924 / 125 * math.cos(x1 + x2)
            - 16 / 5 * math.sin(x2) * w2**2
            + 32 / 5 * math.cos(x2) * a1
            + 16 / 5 * math.cos(x2) * a2
            + 946 / 75 * a1
            + 32 / 25 * a2
            - 32 / 5 * math.sin(x2) * w1 * w2
        )

    limb = TwoLinkLimb(
        l1_m=1.0,
        l2_m=0.8,
        m1_kg=10,
        m2_kg=8,
        lc1_m=0.5,
        lc2_m=0.4,
        j1_kgm2=10 / 12,
        j2_kgm2=8 * 0.64 / 12,
        reference_rad=0.0,
        relative_sign=1,
    )
    for _ in range(10):
        st = rng.uniform(-3, 3, 6)
        assert wrong(*st) == pytest.approx(printed(*st), rel=1e-12, abs=1e-9)
        assert right(*st) - wrong(*st) == pytest.approx(
            float(i2) * (st[4] + st[5]), abs=1e-9
        )
        ours = limb.generalised_forces(st[:2], st[2:4], st[4:])[0]
        assert ours == pytest.approx(right(*st), rel=1e-12, abs=1e-9)


def test_paper002_printed_velocity_has_the_wrong_sign():
    """x = l cos(theta) gives x' = -l theta' sin(theta) (printed: + l theta' sin theta)
    and x'' = -l theta'' sin(theta) - l theta'^2 cos(theta) (printed: l theta'' cos theta)."""
    limb = TwoLinkLimb(
        l1_m=1.0,
        l2_m=0.8,
        m1_kg=10,
        m2_kg=8,
        lc1_m=1.0,
        lc2_m=0.4,
        j1_kgm2=0.1,
        j2_kgm2=0.1,
        reference_rad=0.0,
        relative_sign=1,
    )
    th, w, a = 0.7, 1.3, -2.0
    acc = limb.com_acceleration([th, 0.0], [w, 0.0], [a, 0.0], 1)  # the tip of link 1
    assert acc[0] == pytest.approx(-a * math.sin(th) - w * w * math.cos(th))
    assert acc[1] == pytest.approx(a * math.cos(th) - w * w * math.sin(th))
    assert acc[0] != pytest.approx(a * math.cos(th))  # the printed form


def test_point_jacobian_and_acceleration_by_finite_differences(rng):
    limb = TwoLinkLimb(
        l1_m=0.48,
        l2_m=0.36,
        m1_kg=7.7,
        m2_kg=3.1,
        lc1_m=0.23,
        lc2_m=0.17,
        j1_kgm2=0.118,
        j2_kgm2=0.02,
    )
    q = rng.uniform(-1, 1, 2)
    for link, local in ((1, (0.03, 0.1)), (2, (-0.06, 0.12))):
        jac = limb.point_jacobian(q, link, local)
        h = 1e-6
        for k in range(2):
            dq = np.zeros(2)
            dq[k] = h
            fd = (limb.point(q + dq, link, local) - limb.point(q - dq, link, local)) / (
                2 * h
            )
            np.testing.assert_allclose(jac[:, k], fd, atol=1e-8)
    # the COM is the body frame's origin
    np.testing.assert_allclose(
        limb.point(q, 2, (0, 0)),
        limb.joints(q)[1]
        + limb.lc2_m * (limb.joints(q)[2] - limb.joints(q)[1]) / limb.l2_m,
    )
    # COM acceleration: second derivative along q(t) = q0 + w t + a t^2 / 2
    w, a = rng.uniform(-2, 2, 2), rng.uniform(-5, 5, 2)
    h = 1e-4
    pos = [limb.point(q + w * s + 0.5 * a * s * s, 2, (0, 0)) for s in (-h, 0, h)]
    fd = (pos[0] - 2 * pos[1] + pos[2]) / h**2
    np.testing.assert_allclose(limb.com_acceleration(q, w, a, 2), fd, atol=1e-5)


def test_passive_undamped_limb_conserves_energy():
    from scipy.integrate import solve_ivp

    limb = paper000_limb()

    def rhs(t, y):
        return np.concatenate([y[2:], limb.accelerations(y[:2], y[2:], np.zeros(2))])

    y0 = np.array([0.9, 1.2, -0.5, 2.0])
    sol = solve_ivp(
        rhs, (0, 2.0), y0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True
    )
    e = np.array(
        [sum(limb.energy(y[:2], y[2:])) for y in sol.sol(np.linspace(0, 2, 401)).T]
    )
    ke0, pe0 = limb.energy(y0[:2], y0[2:])
    scale = ke0 + abs(pe0)
    assert np.max(np.abs(e - e[0])) / scale < 1e-6
    # it really moved (a chaotic double pendulum, not a trivial test)
    assert np.ptp(sol.y[1]) > 1.0


def test_inverse_dynamics_of_a_forward_simulation_returns_its_torques():
    from scipy.integrate import solve_ivp
    from scipy.interpolate import CubicSpline

    limb = paper000_limb()

    def tau(t):
        return np.array([20 * math.sin(7 * t) + 5, -8 * math.cos(5 * t)])

    def rhs(t, y):
        return np.concatenate([y[2:], limb.accelerations(y[:2], y[2:], tau(t))])

    ts = np.linspace(0, 1.0, 2001)
    sol = solve_ivp(
        rhs,
        (0, 1.0),
        [0.1, 0.4, 0, 0],
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        t_eval=ts,
    )
    # the simulated states only: accelerations by differentiating the velocity samples
    spl = [CubicSpline(ts, sol.y[k]) for k in range(4)]
    worst = 0.0
    for t in ts[100:-100:50]:
        q = np.array([spl[k](t) for k in range(2)])
        qd = np.array([spl[k](t) for k in range(2, 4)])
        qdd = np.array([spl[k](t, 1) for k in range(2, 4)])
        worst = max(
            worst, float(np.max(np.abs(limb.generalised_forces(q, qd, qdd) - tau(t))))
        )
    assert worst < 1e-4  # N m, against torques of 5-25 N m


def test_with_tip_mass_conserves_mass_and_moment():
    limb = TwoLinkLimb(
        l1_m=0.43,
        l2_m=0.43,
        m1_kg=3.5,
        m2_kg=7.5,
        lc1_m=0.24,
        lc2_m=0.24,
        j1_kgm2=0.05,
        j2_kgm2=0.13,
        reference_rad=0.0,
        relative_sign=1,
    )
    t = limb.with_tip_mass(25.0)
    assert t.m2_kg == pytest.approx(32.5)
    assert t.m2_kg * t.lc2_m == pytest.approx(7.5 * 0.24 + 25 * 0.43)
    # moment of inertia about the knee is unchanged by where we put the COM
    assert t.j2_kgm2 + t.m2_kg * t.lc2_m**2 == pytest.approx(
        0.13 + 7.5 * 0.24**2 + 25 * 0.43**2
    )


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"l1_m": -1}, "l1_m must be a positive"),
        ({"lc1_m": 0.6}, "centre of mass must lie on its link"),
        ({"m2_kg": float("nan")}, "m2_kg must be a positive finite"),
        ({"relative_sign": 2}, "relative_sign"),
    ],
)
def test_bad_limb_parameters(kw, match):
    base = dict(
        l1_m=0.48,
        l2_m=0.36,
        m1_kg=7.7,
        m2_kg=3.1,
        lc1_m=0.23,
        lc2_m=0.17,
        j1_kgm2=0.118,
        j2_kgm2=0.02,
    )
    base.update(kw)
    with pytest.raises(ValueError, match=match):
        TwoLinkLimb(**base)


def test_joints_are_the_pivot_and_the_ends_of_the_links(rng):
    limb = paper000_limb()
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, 2)
        j = limb.joints(q)
        np.testing.assert_array_equal(j[0], [0.0, 0.0])
        assert np.linalg.norm(j[1] - j[0]) == pytest.approx(limb.l1_m)
        assert np.linalg.norm(j[2] - j[1]) == pytest.approx(limb.l2_m)
