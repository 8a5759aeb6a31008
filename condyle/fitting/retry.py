"""The fit's policy in one place (:func:`fit_auto`): the compiled fit
(:func:`run_kernel`; ``LOSS_AUTO``'s plain and robust passes run per set inside it,
:func:`condyle.fitting._fit_one.fit_auto`), then the retries: the other loss for fits that found no ellipse or stalled, ten times the iterations for
default fits still at the limit, and the best circle as the bounded answer where the
ellipse search diverged or stalled on a short noisy arc (the kernel's own rule keeps a
hyperbola's verdict)."""

from __future__ import annotations

import numpy as np

from condyle._numba import kernels
from condyle._typing import FloatArray
from condyle.fitting import _kernels as _k

__all__ = ["fit_auto", "kernel_options", "run_kernel"]


def run_kernel(arrays, opts, prior, bounds) -> dict:
    """The compiled batch fit of ``arrays`` (``LOSS_AUTO``'s passes included:
    :func:`condyle.fitting._fit_one.fit_auto`); its outputs by name."""
    n_sets = len(arrays)
    sizes = np.array([a.shape[0] for a in arrays], dtype=np.int64)
    offsets = np.zeros(n_sets + 1, dtype=np.int64)
    np.cumsum(sizes, out=offsets[1:])
    allp = np.concatenate(arrays, axis=0)
    o = {
        "params": np.empty((n_sets, 5)),
        "cov": np.empty((n_sets, 5, 5)),
        "status": np.empty(n_sets, dtype=np.int64),
        "n_iter": np.empty(n_sets, dtype=np.int64),
        "rms": np.empty(n_sets),
        "span": np.empty(n_sets),
        "n_in": np.empty(n_sets, dtype=np.int64),
        "rms_all": np.empty(n_sets),
        "inliers": np.ones(allp.shape[0], dtype=np.bool_),
        "switched": np.zeros(n_sets, dtype=np.int64),
        "sizes": sizes,
        "offsets": offsets,
    }
    kernels(_k).fit_batch(
        np.ascontiguousarray(allp[:, 0]),
        np.ascontiguousarray(allp[:, 1]),
        offsets,
        opts,
        prior,
        bounds,
        tuple(o[k] for k in _OUTPUTS),
    )
    return o


_OUTPUTS = (
    "params",
    "cov",
    "status",
    "n_iter",
    "rms",
    "span",
    "n_in",
    "rms_all",
    "inliers",
    "switched",
)


def kernel_options(mcode, lcode, fs, trim, mi, size_bound):
    """The kernels' options tuple, typed once (a change of a field's type would compile
    the kernels again)."""
    return _k.FitOptions(
        int(mcode),
        int(lcode),
        float(fs),
        bool(trim and lcode != _k.LOSS_LINEAR),
        int(mi),
        float(size_bound),
    )


def _copy_sets(o: dict, idx, r: dict, ridx=None) -> None:
    """Sets ``idx`` of the outputs ``o`` from sets ``ridx`` (default: all, in order)
    of the outputs ``r`` (vectorised: a pass hands thousands of sets back)."""
    idx = np.asarray(idx, dtype=np.int64)
    ridx = np.arange(idx.size) if ridx is None else np.asarray(ridx, dtype=np.int64)
    if idx.size == 0:
        return
    for key in _OUTPUTS:
        if key != "inliers":
            o[key][idx] = r[key][ridx]
    o["inliers"][_points_of(o, idx)] = r["inliers"][_points_of(r, ridx)]


def _points_of(o: dict, idx):
    """The indices of the points of sets ``idx`` (in that order)."""
    lo, hi = o["offsets"][idx], o["offsets"][idx + 1]
    n = hi - lo
    starts = np.repeat(lo - np.cumsum(n) + n, n)
    return starts + np.arange(int(n.sum()))


def _circle(points: FloatArray, o: dict, i: int) -> None:
    """The best-fitting circle (orthogonal distances, Gauss-Newton from Kasa's fit) as
    set ``i`` of ``o``, status CIRCLE; theta is undetermined (infinite variance)."""
    c0 = points.mean(axis=0)
    q = points - c0
    sc = float(np.sqrt(np.mean(np.sum(q * q, axis=1))))
    q = q / sc
    a = np.c_[q, np.ones(len(q))]
    sol = np.linalg.lstsq(a, np.sum(q * q, axis=1), rcond=None)[0]
    cx, cy = sol[0] / 2, sol[1] / 2
    r = float(np.sqrt(max(sol[2] + cx * cx + cy * cy, 1e-12)))
    for _ in range(50):
        d = q - np.array([cx, cy])
        dist = np.hypot(d[:, 0], d[:, 1])
        jac = np.c_[-d / dist[:, None], -np.ones(len(q))]
        step = np.linalg.lstsq(jac, -(dist - r), rcond=None)[0]
        cx, cy, r = cx + step[0], cy + step[1], r + step[2]
        if np.max(np.abs(step)) < 1e-12:
            break
    d = q - np.array([cx, cy])
    dist = np.hypot(d[:, 0], d[:, 1])
    res = (dist - r) * sc
    jac = np.c_[-d / dist[:, None], -np.ones(len(q))]
    s2 = float(res @ res) / max(len(q) - 3, 1)
    # (xc, yc, a, b) = M (cx, cy, r): a = b = r; the orientation of a circle is free
    m = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0, 0, 1.0], [0, 0, 0]])
    cov = m @ (s2 * np.linalg.pinv(jac.T @ jac)) @ m.T
    cov[4, 4] = np.inf
    o["params"][i] = (c0[0] + sc * cx, c0[1] + sc * cy, sc * r, sc * r, 0.0)
    o["cov"][i] = cov
    o["status"][i] = _k.CIRCLE
    o["rms"][i] = o["rms_all"][i] = float(np.sqrt(np.mean(res * res)))
    ang = np.unwrap(np.sort(np.arctan2(d[:, 1], d[:, 0])))
    gaps = np.diff(np.r_[ang, ang[0] + 2 * np.pi])
    o["span"][i] = 2 * np.pi - float(gaps.max())
    o["n_in"][i] = len(q)
    o["n_iter"][i] = 0
    lo, hi = o["offsets"][i], o["offsets"][i + 1]
    o["inliers"][lo:hi] = True


def _conic_rms(points: FloatArray) -> float:
    """RMS Sampson distance of the points to their best general conic (algebraic fit on
    normalised data: the smallest right singular vector)."""
    q = points - points.mean(axis=0)
    sc = float(np.sqrt(np.mean(np.sum(q * q, axis=1))))
    x, y = q[:, 0] / sc, q[:, 1] / sc
    d = np.c_[x * x, x * y, y * y, x, y, np.ones_like(x)]
    c = np.linalg.svd(d, full_matrices=False)[2][-1]
    f = d @ c
    gx = 2 * c[0] * x + c[1] * y + c[3]
    gy = c[1] * x + 2 * c[2] * y + c[4]
    return float(np.sqrt(np.mean(f * f / np.maximum(gx * gx + gy * gy, 1e-300)))) * sc


def fit_auto(arrays, opts, prior, bounds, rescue: bool) -> dict:
    """The whole fit of ``arrays`` and every retry, in one place.

    1. The compiled fit (``LOSS_AUTO``'s hand-offs between its plain and robust
       passes happen per set inside it: :func:`condyle.fitting._fit_one.fit_auto`).
    2. With ``rescue`` (geometric fits without bounds or priors on the semi-axes):
       fits that found no ellipse (and, under the default loss, fits that reached the
       iteration limit) get the other loss (plain least squares after a robust fit,
       soft-L1 after a plain one); default fits still at the iteration limit then run
       for ten times as many iterations; for a fit that diverges (not for points on a
       hyperbola), the best circle is the bounded answer.
    """
    o = run_kernel(arrays, opts, prior, bounds)
    if not rescue:
        return o
    auto = opts.loss == _k.LOSS_AUTO
    bad = [_k.NOT_ELLIPSE, _k.DIVERGED] + ([_k.MAX_ITER] if auto else [])
    failed = np.flatnonzero(np.isin(o["status"], bad))
    robust_first = (opts.loss not in (_k.LOSS_LINEAR, _k.LOSS_AUTO)) | (o["switched"] > 0)
    for alt in (_k.LOSS_LINEAR, _k.LOSS_SOFT_L1):
        sel = [i for i in failed if robust_first[i] == (alt == _k.LOSS_LINEAR)]
        if not sel:
            continue
        alt_opts = opts._replace(loss=alt, trim=alt != _k.LOSS_LINEAR)
        r = run_kernel([arrays[i] for i in sel], alt_opts, prior, bounds)
        for j, i in enumerate(sel):
            done = (_k.OK, _k.BOUNDED)
            if r["status"][j] in done or (
                r["status"][j] == _k.MAX_ITER and o["status"][i] != _k.MAX_ITER
            ):
                _copy_sets(o, [i], r, [j])
                o["switched"][i] = int(alt != _k.LOSS_LINEAR)
            elif o["status"][i] == _k.DIVERGED and r["status"][j] == _k.DIVERGED:
                _circle(arrays[i], o, i)
    if auto:
        # where both losses stopped at the iteration limit (slow progress along a
        # valley, on short noisy arcs), the default fit goes on for ten times as long
        still = np.flatnonzero(o["status"] == _k.MAX_ITER)
        if still.size:
            long_opts = opts._replace(trim=True, max_iter=10 * opts.max_iter)
            r = run_kernel([arrays[i] for i in still], long_opts, prior, bounds)
            took = np.isin(r["status"], (_k.OK, _k.BOUNDED))
            _copy_sets(o, still[took], r, np.flatnonzero(took))
    for i in np.flatnonzero(o["status"] == _k.NOT_ELLIPSE):
        # the verdict "hyperbola" stands when the best circle (an ellipse too) fits
        # more than twice as badly as the best conic, the kernel's own rule; otherwise
        # (short noisy arcs, where the ellipse-only search stalled) the circle is the
        # bounded answer
        keep = {k: o[k][i].copy() for k in ("params", "cov", "status", "span", "rms")}
        _circle(arrays[i], o, i)
        if o["rms"][i] > 2.0 * _conic_rms(arrays[i]):
            for k, v in keep.items():
                o[k][i] = v
    return o
