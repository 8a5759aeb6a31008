"""Test helpers: synthetic data with known answers, and hypothesis strategies.

Importing this module needs only numpy; the ``*_strategy`` functions import hypothesis
when called (it is a test-only dependency).
"""

from __future__ import annotations

import numpy as np

from condyle._typing import FloatArray
from condyle.geometry.ellipse import Ellipse

__all__ = [
    "ellipse_strategy",
    "noisy_arc",
]


def noisy_arc(
    ellipse: Ellipse,
    *,
    span_deg: float,
    n: int = 200,
    sigma: float = 0.0,
    start_deg: float = 0.0,
    outlier_fraction: float = 0.0,
    outlier_mm: tuple[float, float] = (1.0, 5.0),
    rng: np.random.Generator | None = None,
) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """Points on an arc of ``ellipse`` with Gaussian noise and optional outliers.

    The arc covers eccentric anomalies ``start_deg .. start_deg + span_deg``; outliers
    are pushed along the normal by a uniform amount in ``outlier_mm`` (either side).

    Returns
    -------
    points : (n, 2) ndarray
    t : (n,) ndarray
        Eccentric anomalies of the noise-free points (radians).
    is_outlier : (n,) bool ndarray
    """
    rng = np.random.default_rng(0) if rng is None else rng
    t = np.radians(start_deg) + np.sort(rng.uniform(0.0, np.radians(span_deg), n))
    p = ellipse.points(t)
    if sigma > 0.0:
        p = p + rng.normal(scale=sigma, size=p.shape)
    is_out = np.zeros(n, dtype=bool)
    m = round(outlier_fraction * n)
    if m:
        k = rng.choice(n, m, replace=False)
        is_out[k] = True
        push = rng.uniform(*outlier_mm, m) * rng.choice([-1.0, 1.0], m)
        p[k] += ellipse.normals(t[k]) * push[:, None]
    return p, t, is_out


def ellipse_strategy(
    *,
    a_range: tuple[float, float] = (5.0, 60.0),
    aspect_range: tuple[float, float] = (0.3, 1.0),
    centre_range: float = 100.0,
):
    """Hypothesis strategy for ellipses in a physiological size range (mm)."""
    from hypothesis import strategies as st

    @st.composite
    def build(draw):
        a = draw(st.floats(*a_range))
        b = a * draw(st.floats(*aspect_range))
        xc = draw(st.floats(-centre_range, centre_range))
        yc = draw(st.floats(-centre_range, centre_range))
        theta = draw(st.floats(0.0, np.pi, exclude_max=True))
        return Ellipse(xc=xc, yc=yc, a=a, b=b, theta=theta)

    return build()
