"""The widened arc grid of the fitting benchmark (benchmarks/fitting.py).

Cells: arc span (eccentric anomaly) x noise. In each cell, sets with 0, 10 and 20%
outliers (points pushed 1-5 mm along the normal, either side), half of them sampled
uniformly and half unevenly (dense and sparse stretches, as sliced meshes give: 60% of
the points on a third of the arc), ellipses with a in [18, 32] mm and b/a in [0.5, 1].

Shape error of a fit = RMS distance from the true arc (400 points over the sampled span)
to the fitted curve; gross = no result, or a shape error above noise + 0.25 mm.
Coverage = the fraction of outlier-free sets whose true parameters fall inside the
fit's 95% confidence ellipsoid, over the fits that determine all five parameters
(not capped, not flagged short_arc).
"""

from __future__ import annotations

import numpy as np
from scipy.stats import chi2

from condyle.geometry import Ellipse

SPANS_DEG = (45, 60, 90, 120, 180, 270, 360)
NOISES_MM = (0.0, 0.1, 0.3, 1.0)
OUTLIERS = (0.0, 0.1, 0.2)
N_POINTS = 200


def _angles(rng, t0, span, uneven):
    if not uneven:
        return np.sort(rng.uniform(t0, t0 + span, N_POINTS))
    n_dense = int(0.6 * N_POINTS)
    start = rng.uniform(0, 2 / 3) * span
    dense = rng.uniform(t0 + start, t0 + start + span / 3, n_dense)
    sparse = rng.uniform(t0, t0 + span, N_POINTS - n_dense)
    return np.sort(np.r_[dense, sparse])


def make_grid(per_level: int, seed: int) -> list[dict]:
    """Every cell's sets: ``per_level`` sets for each outlier level."""
    rng = np.random.default_rng(seed)
    cases = []
    for span_deg in SPANS_DEG:
        for sigma in NOISES_MM:
            for frac in OUTLIERS:
                for k in range(per_level):
                    a = rng.uniform(18.0, 32.0)
                    e = Ellipse(
                        xc=rng.uniform(-10, 10),
                        yc=rng.uniform(-10, 10),
                        a=a,
                        b=a * rng.uniform(0.5, 1.0),
                        theta=rng.uniform(0, np.pi),
                    )
                    span = np.radians(span_deg)
                    t0 = rng.uniform(0, 2 * np.pi)
                    t = _angles(rng, t0, span, uneven=k % 2 == 1)
                    p = e.points(t) + rng.normal(scale=sigma, size=(N_POINTS, 2))
                    m = round(frac * N_POINTS)
                    if m:
                        idx = rng.choice(N_POINTS, m, replace=False)
                        push = rng.uniform(1.0, 5.0, m) * rng.choice([-1.0, 1.0], m)
                        p[idx] += e.normals(t[idx]) * push[:, None]
                    cases.append(
                        {
                            "truth": e,
                            "points": p,
                            "sigma": sigma,
                            "t0": t0,
                            "span": span,
                            "span_deg": span_deg,
                            "outliers": frac,
                        }
                    )
    return cases


def shape_error(case, params) -> float:
    """RMS distance from the true arc to the fitted curve (inf without a curve)."""
    if params is None or not np.all(np.isfinite(params)) or min(params[2:4]) <= 0:
        return np.inf
    ref = case["truth"].points(np.linspace(case["t0"], case["t0"] + case["span"], 400))
    return float(np.sqrt(np.mean(Ellipse.from_params(params).signed_distance(ref) ** 2)))


def covered(case, params, cov) -> bool:
    """True parameters inside the 95% confidence ellipsoid of the fit."""
    e = case["truth"]
    truth = np.array([e.xc, e.yc, e.a, e.b, e.theta])
    r = np.asarray(params, float) - truth
    r[4] = (r[4] + np.pi / 2) % np.pi - np.pi / 2
    try:
        d2 = r @ np.linalg.solve(cov, r)
    except np.linalg.LinAlgError:
        return False
    return bool(d2 < chi2.ppf(0.95, 5))


def table(cases, params, has_result, cov=None, determined=None) -> list[dict]:
    """Per (span, noise) cell: gross rate per outlier level, median and 95th percentile
    of the shape error (outlier-free and 20% outliers), coverage (outlier-free)."""
    err = np.array(
        [
            shape_error(c, params[i]) if has_result[i] else np.inf
            for i, c in enumerate(cases)
        ]
    )
    gross = np.array([err[i] > c["sigma"] + 0.25 for i, c in enumerate(cases)])
    rows = []
    for span in SPANS_DEG:
        for sigma in NOISES_MM:
            row = {"span_deg": span, "noise_mm": sigma}
            for frac in OUTLIERS:
                sel = np.array(
                    [
                        c["span_deg"] == span
                        and c["sigma"] == sigma
                        and c["outliers"] == frac
                        for c in cases
                    ]
                )
                row[f"gross_{int(100 * frac)}"] = float(gross[sel].mean())
                row[f"no_result_{int(100 * frac)}"] = float((~has_result[sel]).mean())
                if frac in (0.0, 0.2):
                    e = err[sel]
                    row[f"median_{int(100 * frac)}"] = float(np.median(e))
                    row[f"p95_{int(100 * frac)}"] = float(np.percentile(e, 95))
                if frac == 0.0 and cov is not None:
                    idx = [i for i in np.flatnonzero(sel) if determined[i]]
                    row["coverage"] = (
                        float(
                            np.mean([covered(cases[i], params[i], cov[i]) for i in idx])
                        )
                        if idx
                        else float("nan")
                    )
                    row["n_determined"] = len(idx)
            rows.append(row)
    return rows
