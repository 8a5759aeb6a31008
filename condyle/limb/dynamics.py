"""Equations of motion of a planar two-link limb, written out once.

Coordinates
    A global frame with x forward and y up (gravity along -y); angles counter-clockwise
    in that view. Link 1 (proximal) turns about a fixed pivot; its direction from the
    pivot to its distal joint is ``u1 = (cos phi1, sin phi1)`` with
    ``phi1 = reference_rad + q1``. Link 2 hangs from the end of link 1 with
    ``phi2 = phi1 + s q2`` (``s = relative_sign``, +1 or -1). Paper 000's leg (hip at the
    pivot, thigh hanging at q1 = 0, knee flexion q2 > 0 turning the shank backwards) is
    ``reference_rad = -pi/2, s = -1``; paper 002's squat (ankle at the pivot, angles from
    the horizontal, ``theta_2`` counter-clockwise) is ``reference_rad = 0, s = +1``.

Mass properties
    Link k has mass ``m_k``, its centre of mass at ``lc_k`` from its proximal joint on
    the link's axis, and moment of inertia ``j_k`` about its centre of mass.

Equations (Lagrange; T kinetic, V potential energy)
    With ``A = j1 + m1 lc1^2 + m2 l1^2``, ``B = j2 + m2 lc2^2``, ``d = m2 l1 lc2``::

        T = 1/2 A q1'^2 + 1/2 B phi2'^2 + d cos(q2) q1' phi2',   phi2' = q1' + s q2'
        V = g [(m1 lc1 + m2 l1) sin(phi1) + m2 lc2 sin(phi2)]

        M(q) q'' + c(q, q') + G(q) = Q

        M = [[A + B + 2 d cos q2,  s (B + d cos q2)],
             [s (B + d cos q2),    B               ]]
        c = [-d sin q2 (2 q1' q2' + s q2'^2),   d sin q2 q1'^2]
        G = [g (m1 lc1 + m2 l1) cos phi1 + g m2 lc2 cos phi2,   s g m2 lc2 cos phi2]

    ``Q`` are the generalised forces: a torque ``tau1`` from the pivot on link 1 and a
    torque ``tau2`` between the links (positive along ``q2``) enter as ``Q = (tau1,
    tau2)``; a force ``F`` at a body point ``P`` as ``J_P^T F`` with ``J_P = dr_P/dq``
    (:meth:`TwoLinkLimb.point_jacobian`). The symbolic derivation in the tests checks
    ``M``, ``c`` and ``G`` against sympy's Lagrangian for both sign conventions.

Body frames
    Each link carries a frame with its origin at the centre of mass, ``y_b`` along the
    link towards its proximal joint and ``x_b`` perpendicular, forward when the link
    hangs (``x_b = (-sin phi, cos phi)``, ``y_b = -u``). Paper 000 gives muscle
    attachment points and directions in these frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["G_M_S2", "TwoLinkLimb"]

G_M_S2 = 9.81


def _pos(name: str, v: float) -> float:
    v = float(v)
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be a positive finite number, got {v!r}")
    return v


@dataclass(frozen=True, slots=True, kw_only=True)
class TwoLinkLimb:
    """Mass and geometry of a planar two-link limb (SI units; module docstring)."""

    l1_m: float
    l2_m: float
    m1_kg: float
    m2_kg: float
    lc1_m: float
    lc2_m: float
    j1_kgm2: float
    j2_kgm2: float
    reference_rad: float = -math.pi / 2
    relative_sign: int = -1
    g_m_s2: float = G_M_S2

    def __post_init__(self) -> None:
        for f in (
            "l1_m",
            "l2_m",
            "m1_kg",
            "m2_kg",
            "lc1_m",
            "lc2_m",
            "j1_kgm2",
            "j2_kgm2",
        ):
            object.__setattr__(self, f, _pos(f, getattr(self, f)))
        if self.lc1_m > self.l1_m or self.lc2_m > self.l2_m:
            raise ValueError(
                "a centre of mass must lie on its link: need lc1_m <= l1_m and "
                f"lc2_m <= l2_m (got {self.lc1_m} > {self.l1_m} or {self.lc2_m} > {self.l2_m})"
            )
        if self.relative_sign not in (1, -1):
            raise ValueError(
                f"relative_sign must be +1 or -1, got {self.relative_sign!r}"
            )
        if not math.isfinite(self.g_m_s2) or self.g_m_s2 < 0:
            raise ValueError(f"g_m_s2 must be finite and >= 0, got {self.g_m_s2!r}")

    # ------------------------------------------------------------------ helpers
    @property
    def _abd(self) -> tuple[float, float, float]:
        a = self.j1_kgm2 + self.m1_kg * self.lc1_m**2 + self.m2_kg * self.l1_m**2
        b = self.j2_kgm2 + self.m2_kg * self.lc2_m**2
        d = self.m2_kg * self.l1_m * self.lc2_m
        return a, b, d

    def angles(self, q) -> tuple[float, float]:
        """Absolute link directions (phi1, phi2), radians from +x."""
        phi1 = self.reference_rad + q[0]
        return phi1, phi1 + self.relative_sign * q[1]

    def with_tip_mass(self, mass_kg: float) -> TwoLinkLimb:
        """The same limb with a point mass at the distal end of link 2 (e.g. the upper
        body carried at the hip in a squat), folded into link 2's mass properties."""
        mt = float(mass_kg)
        if not math.isfinite(mt) or mt < 0:
            raise ValueError(f"tip mass must be finite and >= 0, got {mass_kg!r}")
        m = self.m2_kg + mt
        lc = (self.m2_kg * self.lc2_m + mt * self.l2_m) / m
        j = (
            self.j2_kgm2
            + self.m2_kg * (self.lc2_m - lc) ** 2
            + mt * (self.l2_m - lc) ** 2
        )
        from dataclasses import replace

        return replace(self, m2_kg=m, lc2_m=lc, j2_kgm2=j)

    # --------------------------------------------------------------- dynamics
    def mass_matrix(self, q) -> np.ndarray:
        a, b, d = self._abd
        s = self.relative_sign
        c2 = math.cos(q[1])
        return np.array([[a + b + 2.0 * d * c2, s * (b + d * c2)], [s * (b + d * c2), b]])

    def velocity_terms(self, q, qd) -> np.ndarray:
        """c(q, q'): Coriolis and centripetal terms."""
        _, _, d = self._abd
        s = self.relative_sign
        s2 = math.sin(q[1])
        return np.array(
            [-d * s2 * (2.0 * qd[0] * qd[1] + s * qd[1] ** 2), d * s2 * qd[0] ** 2]
        )

    def gravity(self, q) -> np.ndarray:
        """G(q) = dV/dq."""
        phi1, phi2 = self.angles(q)
        g = self.g_m_s2
        w1 = g * (self.m1_kg * self.lc1_m + self.m2_kg * self.l1_m)
        w2 = g * self.m2_kg * self.lc2_m
        return np.array(
            [
                w1 * math.cos(phi1) + w2 * math.cos(phi2),
                self.relative_sign * w2 * math.cos(phi2),
            ]
        )

    def accelerations(self, q, qd, generalised_forces) -> np.ndarray:
        """Forward dynamics: q'' = M^-1 (Q - c - G)."""
        rhs = np.asarray(generalised_forces, dtype=float) - self.velocity_terms(q, qd)
        rhs = rhs - self.gravity(q)
        m = self.mass_matrix(q)
        det = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
        return np.array(
            [
                (m[1, 1] * rhs[0] - m[0, 1] * rhs[1]) / det,
                (m[0, 0] * rhs[1] - m[1, 0] * rhs[0]) / det,
            ]
        )

    def generalised_forces(self, q, qd, qdd) -> np.ndarray:
        """Inverse dynamics: Q = M q'' + c + G (the torques that produce the motion)."""
        return (
            self.mass_matrix(q) @ np.asarray(qdd, dtype=float)
            + self.velocity_terms(q, qd)
            + self.gravity(q)
        )

    def energy(self, q, qd) -> tuple[float, float]:
        """(kinetic, potential) energy in joules (potential zero at the pivot height)."""
        t = 0.5 * float(np.asarray(qd) @ self.mass_matrix(q) @ np.asarray(qd))
        phi1, phi2 = self.angles(q)
        g = self.g_m_s2
        v = g * (
            (self.m1_kg * self.lc1_m + self.m2_kg * self.l1_m) * math.sin(phi1)
            + self.m2_kg * self.lc2_m * math.sin(phi2)
        )
        return t, v

    # -------------------------------------------------------------- kinematics
    def body_axes(self, q, link: int) -> tuple[np.ndarray, np.ndarray]:
        """(x_b, y_b) of link 1 or 2 in the global frame."""
        phi = self.angles(q)[link - 1]
        u = np.array([math.cos(phi), math.sin(phi)])
        return np.array([-u[1], u[0]]), -u

    def joints(self, q) -> np.ndarray:
        """(3, 2): pivot, the joint between the links, the distal end of link 2."""
        phi1, phi2 = self.angles(q)
        p1 = self.l1_m * np.array([math.cos(phi1), math.sin(phi1)])
        p2 = p1 + self.l2_m * np.array([math.cos(phi2), math.sin(phi2)])
        return np.array([[0.0, 0.0], p1, p2])

    def point(self, q, link: int, local) -> np.ndarray:
        """Global position of a point given in link ``link``'s body frame (origin at its
        centre of mass)."""
        x_b, y_b = self.body_axes(q, link)
        base = np.zeros(2) if link == 1 else self.joints(q)[1]
        lc = self.lc1_m if link == 1 else self.lc2_m
        return base - lc * y_b + local[0] * x_b + local[1] * y_b

    def point_jacobian(self, q, link: int, local) -> np.ndarray:
        """(2, 2) dr_P/dq of a body point of link ``link`` (columns: q1, q2)."""
        px, py = float(local[0]), float(local[1])
        x1, y1 = self.body_axes(q, 1)
        if link == 1:
            col = (self.lc1_m - py) * x1 + px * y1
            return np.column_stack([col, np.zeros(2)])
        x2, y2 = self.body_axes(q, 2)
        own = (self.lc2_m - py) * x2 + px * y2
        return np.column_stack([self.l1_m * x1 + own, self.relative_sign * own])

    def com_acceleration(self, q, qd, qdd, link: int) -> np.ndarray:
        """Acceleration of a link's centre of mass (global frame)."""
        phi1, phi2 = self.angles(q)
        w1, a1 = qd[0], qdd[0]
        s = self.relative_sign
        w2, a2 = w1 + s * qd[1], a1 + s * qdd[1]

        def acc(r, phi, w, a):
            u = np.array([math.cos(phi), math.sin(phi)])
            n = np.array([-u[1], u[0]])
            return r * (a * n - w * w * u)

        if link == 1:
            return acc(self.lc1_m, phi1, w1, a1)
        return acc(self.l1_m, phi1, w1, a1) + acc(self.lc2_m, phi2, w2, a2)
