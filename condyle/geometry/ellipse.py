"""Planar ellipses: the value type, conic coefficients, points and exact distances.

Conventions
-----------
An ellipse has semi-axes ``a`` and ``b``, centre ``(xc, yc)`` and rotation ``theta``
(radians, counter-clockwise): ``a`` is the semi-axis along ``(cos theta, sin theta)``.
Points are ``X(t) = c + R(theta) (a cos t, b sin t)`` with ``t`` the eccentric anomaly.
The canonical form has ``a >= b`` and ``theta`` in ``[0, pi)``; :class:`Ellipse` always
stores its canonical form.

The implicit (conic) form is ``A x^2 + B x y + C y^2 + D x + E y + F = 0``; coefficients
are returned with unit Euclidean norm and ``A + C > 0`` so that the conic is negative
inside the ellipse.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from condyle._numba import kernels
from condyle._typing import ArrayLike, BoolArray, FloatArray
from condyle.geometry import _ellipse_kernels

__all__ = [
    "Ellipse",
    "canonical_ellipse_params",
    "conic_to_ellipse_params",
    "ellipse_params_to_conic",
]

_TWO_PI = 2.0 * math.pi


def canonical_ellipse_params(
    xc: float, yc: float, a: float, b: float, theta: float
) -> tuple[float, float, float, float, float, bool]:
    """Return ``(xc, yc, a, b, theta, swapped)`` with ``a >= b`` and ``theta in [0, pi)``.

    ``swapped`` tells whether the semi-axes were exchanged (then ``theta`` moved by
    ``pi/2``), which callers need to permute covariances.
    """
    swapped = False
    if b > a:
        a, b = b, a
        theta = theta + 0.5 * math.pi
        swapped = True
    theta = math.fmod(theta, math.pi)
    if theta < 0.0:
        theta += math.pi
    if theta >= math.pi:  # fmod rounding
        theta -= math.pi
    return float(xc), float(yc), float(a), float(b), float(theta), swapped


def ellipse_params_to_conic(
    xc: float, yc: float, a: float, b: float, theta: float
) -> FloatArray:
    """Conic coefficients ``(A, B, C, D, E, F)``, unit norm, negative inside."""
    c = math.cos(theta)
    s = math.sin(theta)
    a2 = a * a
    b2 = b * b
    A = a2 * s * s + b2 * c * c
    B = 2.0 * (b2 - a2) * s * c
    C = a2 * c * c + b2 * s * s
    D = -2.0 * A * xc - B * yc
    E = -B * xc - 2.0 * C * yc
    F = A * xc * xc + B * xc * yc + C * yc * yc - a2 * b2
    coef = np.array([A, B, C, D, E, F], dtype=float)
    return coef / np.linalg.norm(coef)


def conic_to_ellipse_params(coef: ArrayLike) -> tuple[float, float, float, float, float]:
    """Canonical ``(xc, yc, a, b, theta)`` of the ellipse with conic ``coef``.

    Raises
    ------
    ValueError
        If the coefficients are not finite, or the conic is not a real ellipse
        (a hyperbola, a parabola, an imaginary or a point ellipse).
    """
    c = np.asarray(coef, dtype=float).reshape(-1)
    if c.shape != (6,):
        raise ValueError(f"conic coefficients must have 6 entries, got shape {c.shape}")
    if not np.all(np.isfinite(c)):
        raise ValueError("conic coefficients contain NaN or inf")
    A, B, C, D, E, F = (float(v) for v in c)
    disc = B * B - 4.0 * A * C
    scale = max(A * A, B * B, C * C, 1e-300)
    if disc >= -1e-14 * scale:
        kind = "parabola" if abs(disc) <= 1e-14 * scale else "hyperbola"
        raise ValueError(
            f"conic is a {kind} (B^2 - 4AC = {disc:.3g} >= 0), not an ellipse"
        )
    if A + C < 0.0:
        A, B, C, D, E, F = -A, -B, -C, -D, -E, -F
    q = np.array([[A, 0.5 * B], [0.5 * B, C]])
    centre = -0.5 * np.linalg.solve(q, np.array([D, E]))
    f0 = F + 0.5 * (D * centre[0] + E * centre[1])
    if not f0 < 0.0:
        raise ValueError("conic is an imaginary or point ellipse (no real curve)")
    w, v = np.linalg.eigh(q)  # ascending: w[0] belongs to the major axis
    a = math.sqrt(-f0 / w[0])
    b = math.sqrt(-f0 / w[1])
    theta = math.atan2(v[1, 0], v[0, 0])
    xc, yc, a, b, theta, _ = canonical_ellipse_params(centre[0], centre[1], a, b, theta)
    return xc, yc, a, b, theta


def _as_points(points: ArrayLike, name: str = "points") -> FloatArray:
    p = np.asarray(points, dtype=float)
    if p.ndim == 1 and p.shape[0] == 2:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"{name} must have shape (n, 2), got {p.shape}")
    return np.ascontiguousarray(p)


@dataclass(frozen=True, slots=True, kw_only=True)
class Ellipse:
    """A planar ellipse in canonical form.

    Parameters
    ----------
    xc, yc : float
        Centre.
    a, b : float
        Semi-axes, > 0. ``a`` lies along ``(cos theta, sin theta)``. If ``b > a`` the two
        are exchanged and ``theta`` turned by ``pi/2`` so that the stored form is
        canonical (``a >= b``, ``theta`` in ``[0, pi)``); the curve is unchanged.
    theta : float
        Rotation of the ``a`` axis, radians, counter-clockwise.

    Examples
    --------
    >>> e = Ellipse(xc=0.0, yc=0.0, a=1.0, b=2.0, theta=0.0)
    >>> (e.a, e.b, round(e.theta, 6))
    (2.0, 1.0, 1.570796)
    >>> float(e.signed_distance([[3.0, 0.0]])[0])
    2.0
    >>> Ellipse(xc=0.0, yc=0.0, a=-1.0, b=1.0, theta=0.0)
    Traceback (most recent call last):
    ...
    ValueError: Ellipse: semi-axes must be finite and > 0, got a=-1.0, b=1.0
    """

    xc: float
    yc: float
    a: float
    b: float
    theta: float

    def __post_init__(self) -> None:
        vals = (self.xc, self.yc, self.a, self.b, self.theta)
        if not all(math.isfinite(float(v)) for v in vals):
            raise ValueError(f"Ellipse: parameters must be finite, got {vals}")
        if not (float(self.a) > 0.0 and float(self.b) > 0.0):
            raise ValueError(
                f"Ellipse: semi-axes must be finite and > 0, got a={self.a}, b={self.b}"
            )
        xc, yc, a, b, theta, _ = canonical_ellipse_params(*vals)
        object.__setattr__(self, "xc", xc)
        object.__setattr__(self, "yc", yc)
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "theta", theta)

    # ---- construction -------------------------------------------------------------
    @classmethod
    def from_conic(cls, coef: ArrayLike) -> Ellipse:
        """Ellipse from conic coefficients ``(A, B, C, D, E, F)`` (any scale).

        Raises ``ValueError`` for a hyperbola, a parabola or an imaginary ellipse.
        """
        xc, yc, a, b, theta = conic_to_ellipse_params(coef)
        return cls(xc=xc, yc=yc, a=a, b=b, theta=theta)

    @classmethod
    def from_params(cls, params: ArrayLike) -> Ellipse:
        """Ellipse from the vector ``(xc, yc, a, b, theta)``."""
        p = np.asarray(params, dtype=float).reshape(-1)
        if p.shape != (5,):
            raise ValueError(f"params must be (xc, yc, a, b, theta), got shape {p.shape}")
        return cls(xc=p[0], yc=p[1], a=p[2], b=p[3], theta=p[4])

    # ---- representations ----------------------------------------------------------
    @property
    def params(self) -> FloatArray:
        """``(xc, yc, a, b, theta)`` as an array."""
        return np.array([self.xc, self.yc, self.a, self.b, self.theta])

    @property
    def centre(self) -> FloatArray:
        """Centre ``(xc, yc)``."""
        return np.array([self.xc, self.yc])

    @property
    def rotation(self) -> FloatArray:
        """2x2 rotation matrix of the axes (columns: a axis, b axis)."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return np.array([[c, -s], [s, c]])

    def to_conic(self) -> FloatArray:
        """Conic coefficients ``(A, B, C, D, E, F)``: unit norm, negative inside."""
        return ellipse_params_to_conic(self.xc, self.yc, self.a, self.b, self.theta)

    def conic_value(self, points: ArrayLike) -> FloatArray:
        """Value of the normalised conic at ``points`` (negative inside), shape (n,)."""
        p = _as_points(points)
        A, B, C, D, E, F = self.to_conic()
        x, y = p[:, 0], p[:, 1]
        return A * x * x + B * x * y + C * y * y + D * x + E * y + F

    def algebraic_residual(self, points: ArrayLike) -> FloatArray:
        """Paper 001 eq. 1 before squaring: ``(u/a)^2 + (v/b)^2 - 1`` (ellipse frame)."""
        p = _as_points(points)
        c, s = math.cos(self.theta), math.sin(self.theta)
        dx = p[:, 0] - self.xc
        dy = p[:, 1] - self.yc
        u = c * dx + s * dy
        v = -s * dx + c * dy
        return (u / self.a) ** 2 + (v / self.b) ** 2 - 1.0

    # ---- points on the curve ------------------------------------------------------
    def points(self, t: ArrayLike) -> FloatArray:
        """Points at eccentric anomalies ``t`` (radians), shape (n, 2)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        local = np.stack([self.a * np.cos(t), self.b * np.sin(t)], axis=-1)
        return local @ self.rotation.T + self.centre

    def tangents(self, t: ArrayLike) -> FloatArray:
        """Unit tangents (direction of increasing ``t``) at ``t``, shape (n, 2)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        local = np.stack([-self.a * np.sin(t), self.b * np.cos(t)], axis=-1)
        g = local @ self.rotation.T
        return g / np.linalg.norm(g, axis=1, keepdims=True)

    def normals(self, t: ArrayLike) -> FloatArray:
        """Outward unit normals at ``t``, shape (n, 2)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        local = np.stack([self.b * np.cos(t), self.a * np.sin(t)], axis=-1)
        g = local @ self.rotation.T
        return g / np.linalg.norm(g, axis=1, keepdims=True)

    def curvature(self, t: ArrayLike) -> FloatArray:
        """Curvature (1/length) at ``t``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        num = self.a * self.b
        den = (self.a**2 * np.sin(t) ** 2 + self.b**2 * np.cos(t) ** 2) ** 1.5
        return num / den

    def angle_of(self, t: ArrayLike) -> FloatArray:
        """Polar angle (about the centre, radians) of the points at parameters ``t``."""
        p = self.points(t) - self.centre
        return np.arctan2(p[:, 1], p[:, 0])

    # ---- distances -----------------------------------------------------------------
    def foot_points(self, points: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Exact nearest points on the curve.

        Returns
        -------
        foot : (n, 2) ndarray
            Nearest point of the ellipse to each query point.
        distance : (n,) ndarray
            Signed orthogonal distance, negative inside.
        t : (n,) ndarray
            Eccentric anomaly of each foot point (``foot == self.points(t)``).
        """
        p = _as_points(points)
        n = p.shape[0]
        fx, fy, d, t = (np.empty(n) for _ in range(4))
        kernels(_ellipse_kernels).foot_points_kernel(
            np.ascontiguousarray(p[:, 0]),
            np.ascontiguousarray(p[:, 1]),
            (
                float(self.xc),
                float(self.yc),
                float(self.a),
                float(self.b),
                float(self.theta),
            ),
            fx,
            fy,
            d,
            t,
        )
        return np.stack([fx, fy], axis=1), d, t

    def signed_distance(self, points: ArrayLike) -> FloatArray:
        """Signed orthogonal distance of each point (negative inside), shape (n,)."""
        p = _as_points(points)
        d = np.empty(p.shape[0])
        kernels(_ellipse_kernels).signed_distances_kernel(
            np.ascontiguousarray(p[:, 0]),
            np.ascontiguousarray(p[:, 1]),
            self.xc,
            self.yc,
            self.a,
            self.b,
            self.theta,
            d,
        )
        return d

    def distance(self, points: ArrayLike) -> FloatArray:
        """Unsigned orthogonal distance of each point, shape (n,)."""
        return np.abs(self.signed_distance(points))

    def contains(self, points: ArrayLike) -> BoolArray:
        """True for points strictly inside the ellipse."""
        return self.algebraic_residual(points) < 0.0

    # ---- derived quantities --------------------------------------------------------
    @property
    def area(self) -> float:
        """Enclosed area."""
        return math.pi * self.a * self.b

    @property
    def eccentricity(self) -> float:
        """Eccentricity ``sqrt(1 - (b/a)^2)``."""
        return math.sqrt(max(0.0, 1.0 - (self.b / self.a) ** 2))

    def transformed(
        self,
        *,
        rotation: float = 0.0,
        translation: ArrayLike = (0.0, 0.0),
        scale: float = 1.0,
    ) -> Ellipse:
        """The image under ``x -> scale * R(rotation) x + translation``."""
        if not scale > 0.0:
            raise ValueError(f"scale must be > 0, got {scale}")
        c, s = math.cos(rotation), math.sin(rotation)
        tr = np.asarray(translation, dtype=float).reshape(2)
        x = scale * (c * self.xc - s * self.yc) + tr[0]
        y = scale * (s * self.xc + c * self.yc) + tr[1]
        return Ellipse(
            xc=x, yc=y, a=scale * self.a, b=scale * self.b, theta=self.theta + rotation
        )

    def to_dict(self) -> dict[str, float]:
        """Parameters as a plain dict (theta in radians)."""
        return {
            "xc": self.xc,
            "yc": self.yc,
            "a": self.a,
            "b": self.b,
            "theta": self.theta,
        }
