"""Ellipse-fitting benchmark: accuracy and speed on seeded condyle-like partial arcs.

Cases: ellipses with a in [18, 32] mm, b/a in [0.6, 0.95], random centre and rotation;
200 points on an arc of 90-180 degrees (eccentric anomaly), Gaussian noise of 0.1-0.3 mm.
Two scenarios: clean, and with 10% outliers (points pushed 1-5 mm along the normal,
either side).

Profile error of a fit = RMS distance from the true arc (400 points spread over the
data's arc) to the fitted curve. A gross failure is a failed fit or a profile error
above noise + 0.25 mm. The maximum-likelihood reference is an orthogonal-distance fit
by scipy's least_squares on the inliers only (the outliers are known to the oracle),
started from the true ellipse.

Compared, side by side: condyle's batch geometric fit with its default loss ("auto":
plain least squares; soft-L1 with the inliers' refit when the residuals show outliers or
the fit is a needle or a hyperbola, with minimal-subset competitors, kept where the
inliers' fit confirms outliers; the headline numbers), the same with soft-L1 always, condyle's direct fit, a plain per-fit scipy least_squares geometric fit (soft-L1,
analytic Jacobian, started from the direct fit; residuals by a plain numpy Newton foot
point, and again with condyle's compiled foot points) and scikit-image's EllipseModel.
Speeds are on one core; the batch time is the best of three runs.

Then the widened grid (benchmarks/_arcs.py): arcs of 45-360 degrees, noise 0-1 mm,
0/10/20% outliers, uniform and uneven sampling, b/a 0.5-1, fitted with the default
(``loss="auto"``; a bounded, flagged ellipse where no finite least-squares one exists),
with the default at the issue's filing (plain least squares) and scikit-image's EllipseModel on the same sets, per span x noise
cell: gross rate per outlier level, median and 95th percentile of the shape error,
covariance coverage; and the batch speed of each on the grid, as a ratio to
EllipseModel's in the same run (benchmarks/fitting_ab.py times this checkout against an
earlier commit on the same sets).

Coverage is that of the full 5-D 95% ellipsoid over the cell's outlier-free sets whose
fit determines all five parameters (``n_det`` of them). It falls short of 0.95 where
the linearisation does: near-circular truths (b/a > 0.95), where the canonical (a >= b,
theta mod pi) parameters fold the fits' distribution, and 120-degree arcs, where the
per-fit covariance varies along the weakly determined direction (reported, not tuned).

Run:  python benchmarks/fitting.py [--sets 10000] [--subset 300] [--grid-sets 40]
Last line: ``batch_fits_per_s=<N> speedup_vs_scipy=<R> gross_rate=<G>``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import textwrap
import time
import warnings

import numpy as np
from _arcs import NOISES_MM, SPANS_DEG, make_grid, table
from _arcs import shape_error as profile_error
from scipy.optimize import least_squares

from condyle.fitting import fit_ellipse, fit_ellipses
from condyle.geometry import Ellipse


def make_cases(n_sets: int, outliers: bool, seed: int):
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(n_sets):
        a = rng.uniform(18.0, 32.0)
        e = Ellipse(
            xc=rng.uniform(-10, 10),
            yc=rng.uniform(-10, 10),
            a=a,
            b=a * rng.uniform(0.6, 0.95),
            theta=rng.uniform(0, np.pi),
        )
        span = np.radians(rng.uniform(90.0, 180.0))
        t0 = rng.uniform(0, 2 * np.pi)
        t = np.sort(rng.uniform(t0, t0 + span, 200))
        sigma = rng.uniform(0.1, 0.3)
        p = e.points(t) + rng.normal(scale=sigma, size=(200, 2))
        is_out = np.zeros(200, dtype=bool)
        if outliers:
            k = rng.choice(200, 20, replace=False)
            is_out[k] = True
            push = rng.uniform(1.0, 5.0, 20) * rng.choice([-1.0, 1.0], 20)
            p[k] += e.normals(t[k]) * push[:, None]
        cases.append(
            {
                "truth": e,
                "points": p,
                "sigma": sigma,
                "t0": t0,
                "span": span,
                "outlier": is_out,
            }
        )
    return cases


def _np_foot(a, b, u, v, n_iter=30):
    """Foot points on the canonical ellipse by Newton's method on the angle (numpy)."""
    t = np.arctan2(a * v, b * u)
    for _ in range(n_iter):
        ct, st = np.cos(t), np.sin(t)
        f = (a * a - b * b) * ct * st - u * a * st + v * b * ct
        df = (a * a - b * b) * (ct * ct - st * st) - u * a * ct - v * b * st
        step = f / np.where(np.abs(df) < 1e-12, 1e-12, df)
        t = t - step
        if np.max(np.abs(step)) < 1e-12:
            break
    return a * np.cos(t), b * np.sin(t)


def _np_residuals(p, pts):
    a, b = abs(p[2]) + 1e-9, abs(p[3]) + 1e-9
    c, s = np.cos(p[4]), np.sin(p[4])
    d = pts - p[:2]
    u = c * d[:, 0] + s * d[:, 1]
    v = -s * d[:, 0] + c * d[:, 1]
    fu, fv = _np_foot(a, b, u, v)
    dist = np.hypot(u - fu, v - fv)
    return np.where((u / a) ** 2 + (v / b) ** 2 < 1.0, -dist, dist)


def _np_jac(p, pts):
    a, b = abs(p[2]) + 1e-9, abs(p[3]) + 1e-9
    c, s = np.cos(p[4]), np.sin(p[4])
    d = pts - p[:2]
    u = c * d[:, 0] + s * d[:, 1]
    v = -s * d[:, 0] + c * d[:, 1]
    fu, fv = _np_foot(a, b, u, v)
    nu, nv = fu / a**2, fv / b**2
    nn = np.hypot(nu, nv)
    nu, nv = nu / nn, nv / nn
    return np.c_[
        -(c * nu - s * nv),
        -(s * nu + c * nv),
        -nu * fu / a,
        -nv * fv / b,
        nu * fv - nv * fu,
    ]


def _residuals(p, pts):
    return Ellipse(
        xc=p[0], yc=p[1], a=abs(p[2]) + 1e-9, b=abs(p[3]) + 1e-9, theta=p[4]
    ).signed_distance(pts)


def _jac(p, pts):
    e_a, e_b = abs(p[2]) + 1e-9, abs(p[3]) + 1e-9
    c, s = np.cos(p[4]), np.sin(p[4])
    d = pts - p[:2]
    u = c * d[:, 0] + s * d[:, 1]
    v = -s * d[:, 0] + c * d[:, 1]
    # foot points in the ellipse frame from an Ellipse with the same orientation
    ell = Ellipse(xc=0.0, yc=0.0, a=e_a, b=e_b, theta=0.0)
    ell_pts = np.c_[u, v]
    if e_a >= e_b:
        foot, _, _ = ell.foot_points(ell_pts)
    else:
        foot, _, _ = ell.foot_points(ell_pts)
    fu, fv = foot[:, 0], foot[:, 1]
    nu, nv = fu / e_a**2, fv / e_b**2
    nn = np.hypot(nu, nv)
    nu, nv = nu / nn, nv / nn
    return np.c_[
        -(c * nu - s * nv),
        -(s * nu + c * nv),
        -nu * fu / e_a,
        -nv * fv / e_b,
        nu * fv - nv * fu,
    ]


def scipy_geometric(points, x0, loss="soft_l1", f_scale=1.0, compiled=True):
    fun, jac = (_residuals, _jac) if compiled else (_np_residuals, _np_jac)
    r = least_squares(
        fun,
        x0,
        jac=jac,
        args=(points,),
        loss=loss,
        f_scale=f_scale,
        method="trf",
        x_scale="jac",
    )
    return r.x


def ml_reference(case):
    pts = case["points"][~case["outlier"]]
    return scipy_geometric(pts, case["truth"].params, loss="linear")


def skimage_fit(points):
    from skimage.measure import EllipseModel

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = EllipseModel()
        if hasattr(EllipseModel, "from_estimate"):
            m = EllipseModel.from_estimate(points)
            if not m:
                return None
            xc, yc = m.center
            a, b = m.axis_lengths
            th = m.theta
        else:
            if not m.estimate(points):
                return None
            xc, yc, a, b, th = m.params
    return np.array([xc, yc, a, b, th])


def startup_times() -> tuple[float, float]:
    """Wall time of a fresh interpreter doing one fit: cold (empty cache) and warm."""
    code = textwrap.dedent("""
        import numpy as np, time
        t = time.perf_counter()
        from condyle.fitting import fit_ellipse
        t_ = np.linspace(0, 2, 50)
        fit_ellipse(np.c_[np.cos(t_), 0.7 * np.sin(t_)])
        print(time.perf_counter() - t)
    """)
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = []
        for _ in range(2):
            r = subprocess.run(
                [sys.executable, "-c", code],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            )
            out.append(float(r.stdout.strip().splitlines()[-1]))
    return out[0], out[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sets", type=int, default=10000)
    ap.add_argument(
        "--subset",
        type=int,
        default=300,
        help="cases for the slow per-fit baselines and the ML reference",
    )
    ap.add_argument("--seed", type=int, default=20261213)
    ap.add_argument(
        "--grid-sets", type=int, default=40, help="sets per grid cell and outlier level"
    )
    args = ap.parse_args()

    cold, warm = startup_times()
    print(
        f"start-up (fresh interpreter, import + one fit): cold {cold:.2f} s "
        f"(compiles and caches the kernels), warm {warm:.2f} s (cached)"
    )
    fit_ellipses([np.c_[np.cos(np.linspace(0, 2, 50)), np.sin(np.linspace(0, 2, 50))]])

    rows = []
    summary = {}
    for scenario, outl in (("clean", False), ("10% outliers", True)):
        cases = make_cases(args.sets, outl, args.seed + int(outl))
        sets = [c["points"] for c in cases]
        t_batch = np.inf
        for _ in range(3):  # best of three: the machine is shared
            t = time.perf_counter()
            batch = fit_ellipses(sets)  # the default: loss="auto"
            t_batch = min(t_batch, time.perf_counter() - t)
        rate = len(sets) / t_batch
        t_soft = np.inf
        for _ in range(3):
            t = time.perf_counter()
            soft = fit_ellipses(sets, loss="soft_l1")
            t_soft = min(t_soft, time.perf_counter() - t)
        err_soft = np.array(
            [profile_error(c, soft.params[i]) for i, c in enumerate(cases[: args.subset])]
        )
        # a capped fit (no finite least-squares ellipse exists) is a bounded answer: its
        # accuracy counts like any other
        has_curve = batch.success
        err = np.array(
            [
                profile_error(c, batch.params[i]) if has_curve[i] else np.inf
                for i, c in enumerate(cases)
            ]
        )
        gross = np.array([err[i] > c["sigma"] + 0.25 for i, c in enumerate(cases)])
        t = time.perf_counter()
        direct = fit_ellipses(sets, method="direct")
        rate_direct = len(sets) / (time.perf_counter() - t)
        err_d = np.array(
            [
                profile_error(c, direct.params[i]) if direct.success[i] else np.inf
                for i, c in enumerate(cases)
            ]
        )
        gross_d = np.array([err_d[i] > c["sigma"] + 0.25 for i, c in enumerate(cases)])

        sub = cases[: args.subset]
        ml = np.array([profile_error(c, ml_reference(c)) for c in sub])
        sp_rates = {}
        sp_errs = {}
        for compiled in (False, True):
            t = time.perf_counter()
            sp_params = []
            for c in sub:
                f0 = fit_ellipse(c["points"], method="direct")
                x0 = f0.params if f0 else np.r_[c["points"].mean(0), 20.0, 18.0, 0.0]
                sp_params.append(
                    scipy_geometric(c["points"], x0, f_scale=0.3, compiled=compiled)
                )
            sp_rates[compiled] = len(sub) / (time.perf_counter() - t)
            sp_errs[compiled] = np.array(
                [profile_error(c, p) for c, p in zip(sub, sp_params, strict=True)]
            )
        rate_scipy = sp_rates[False]
        err_sp = sp_errs[False]
        gross_sp = np.array([err_sp[i] > c["sigma"] + 0.25 for i, c in enumerate(sub)])
        err_spc = sp_errs[True]
        gross_spc = np.array([err_spc[i] > c["sigma"] + 0.25 for i, c in enumerate(sub)])
        t = time.perf_counter()
        sk = [skimage_fit(c["points"]) for c in sub]
        rate_sk = len(sub) / (time.perf_counter() - t)
        err_sk = np.array([profile_error(c, p) for c, p in zip(sub, sk, strict=True)])
        gross_sk = np.array([err_sk[i] > c["sigma"] + 0.25 for i, c in enumerate(sub)])

        n_sub = len(sub)
        med_ml = float(np.median(ml))
        print(
            f"\n== {scenario}: {len(cases)} sets x 200 points; table on the first "
            f"{n_sub} (the per-fit baselines' and ML reference's sample) =="
        )
        print(
            f"{'method':38s} {'fits/s':>10s} {'gross':>8s} {'median err mm':>14s} "
            f"{'median/ML':>10s}"
        )

        def line(name, r, g, e, n, med_ml=med_ml):
            med = float(np.median(e))
            print(
                f"{name:38s} {r:10.0f} {g:8.4f} {med:14.4f} {med / med_ml:10.3f}"
                f"   (n={n})"
            )

        line(
            "condyle batch geometric (default auto)",
            rate,
            gross[:n_sub].mean(),
            err[:n_sub],
            n_sub,
        )
        gross_soft = np.array(
            [err_soft[i] > c["sigma"] + 0.25 for i, c in enumerate(cases[:n_sub])]
        )
        line(
            "condyle batch geometric (soft_l1+trim)",
            len(sets) / t_soft,
            gross_soft.mean(),
            err_soft,
            n_sub,
        )
        line(
            "condyle direct (Halir-Flusser)",
            rate_direct,
            gross_d[:n_sub].mean(),
            err_d[:n_sub],
            n_sub,
        )
        line(
            "scipy least_squares, numpy residuals",
            rate_scipy,
            gross_sp.mean(),
            err_sp,
            n_sub,
        )
        line(
            "scipy least_squares, compiled resid.",
            sp_rates[True],
            gross_spc.mean(),
            err_spc,
            n_sub,
        )
        line("scikit-image EllipseModel", rate_sk, gross_sk.mean(), err_sk, n_sub)
        print(
            f"{'ML reference (oracle inliers)':38s} {'':>10s} {'':>8s} {med_ml:14.4f} "
            f"{1.0:10.3f}   (n={n_sub})"
        )
        print(
            f"all {len(cases)} sets: condyle geometric gross rate {gross.mean():.4f}, "
            f"median error {np.median(err):.4f} mm, failed fits "
            f"{int((~has_curve).sum())}, capped (no finite LS ellipse) "
            f"{int(np.sum(batch.capped))}, switched to soft-L1 {int(np.sum(batch.switched))}, "
            f"mean iterations {batch.n_iter.mean():.1f}, "
            f"short_arc flagged {batch.short_arc.mean():.3f}; direct fit gross rate "
            f"{gross_d.mean():.4f}"
        )
        rows.append((scenario, rate, rate_scipy))
        summary[scenario] = {
            "rate": rate,
            "gross": float(gross.mean()),
            "scipy": rate_scipy,
            "ratio_ml": float(np.median(err[:n_sub])) / med_ml,
        }
    grid_benchmark(args.grid_sets, args.seed + 7)
    rate = min(summary[s]["rate"] for s in summary)
    scipy_rate = max(summary[s]["scipy"] for s in summary)
    gross = max(summary[s]["gross"] for s in summary)
    print(
        f"\nbatch_fits_per_s={rate:.0f} speedup_vs_scipy={rate / scipy_rate:.0f} "
        f"gross_rate={gross:.4f}"
    )


def _timed(fn, repeats=3):
    best, out = np.inf, None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return out, best


def grid_benchmark(per_level: int, seed: int) -> None:
    """The widened grid: per-cell accuracy of the default fit, the plain least-squares
    fit and scikit-image's EllipseModel, and their speeds (module docstring)."""
    cases = make_grid(per_level, seed)
    sets = [c["points"] for c in cases]
    n = len(sets)
    auto, t_auto = _timed(lambda: fit_ellipses(sets))
    plain, t_plain = _timed(lambda: fit_ellipses(sets, loss="linear"))
    sk, t_sk = _timed(lambda: [skimage_fit(p) for p in sets], repeats=1)
    sk_params = np.array([p if p is not None else np.full(5, np.nan) for p in sk])
    sk_ok = np.array([p is not None for p in sk])
    det = np.asarray(auto.success) & ~np.asarray(auto.short_arc)
    rows = {
        "default (auto)": table(
            cases, auto.params, np.asarray(auto.success), auto.cov, det
        ),
        "plain least squares": table(cases, plain.params, np.asarray(plain.success)),
        "scikit-image EllipseModel": table(cases, sk_params, sk_ok),
    }
    print(
        f"\n== widened grid: {len(SPANS_DEG)} spans x {len(NOISES_MM)} noise levels x "
        f"3 outlier levels x {per_level} sets = {n} sets of 200 points =="
    )
    print(
        f"speed: default {n / t_auto:,.0f} fits/s, plain least squares "
        f"{n / t_plain:,.0f}, scikit-image {n / t_sk:,.0f}; default / scikit-image "
        f"{t_sk / t_auto:.2f}, plain / scikit-image {t_sk / t_plain:.2f}"
    )
    for name, tab in rows.items():
        print(f"\n{name}: gross rate at 0/10/20% outliers; shape error median and 95th")
        print(
            "percentile (mm) at 0% and 20% outliers; coverage of the 95% ellipsoid (0%)"
        )
        print(
            f"{'span':>5s} {'noise':>5s} {'g0':>5s} {'g10':>5s} {'g20':>5s} "
            f"{'med0':>7s} {'p95_0':>7s} {'med20':>7s} {'p95_20':>7s} {'cover':>6s}"
            f" {'n_det':>5s}"
        )
        for r in tab:
            cov = r.get("coverage", float("nan"))
            cov_s = (
                "  n/a" if not np.isfinite(cov) or r["noise_mm"] == 0 else f"{cov:5.2f}"
            )
            print(
                f"{r['span_deg']:5d} {r['noise_mm']:5.1f} {r['gross_0']:5.2f} "
                f"{r['gross_10']:5.2f} {r['gross_20']:5.2f} {r['median_0']:7.3f} "
                f"{r['p95_0']:7.3f} {r['median_20']:7.3f} {r['p95_20']:7.3f} {cov_s}"
                f" {r.get('n_determined', 0):5d}"
            )
    d = rows["default (auto)"]
    long_ = [r for r in d if r["span_deg"] >= 90]
    short = [r for r in d if r["span_deg"] < 90]
    print(
        "\ndefault: worst gross rate on spans >= 90 deg: "
        f"{max(r['gross_0'] for r in long_):.3f} (0% outliers), "
        f"{max(r['gross_10'] for r in long_):.3f} (10%), "
        f"{max(r['gross_20'] for r in long_):.3f} (20%); "
        "no result on spans < 90 deg: "
        f"{max(max(r['no_result_0'], r['no_result_10'], r['no_result_20']) for r in short):.3f}"
        f"; capped fits {int(np.sum(auto.capped))} of {n}; switched to the robust loss "
        f"{int(np.sum(auto.switched))} of {n}"
    )


if __name__ == "__main__":
    main()
