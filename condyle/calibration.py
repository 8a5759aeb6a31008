"""Calibrating condyle parameters to measured kinematics, and propagating fit uncertainty.

Calibration
    :func:`calibrate` fits chosen model parameters (bounded) so that the model's internal
    rotation (and optionally adduction) against flexion matches a target curve: bounded
    least squares (``scipy.optimize.least_squares``, trust-region reflective) with a
    central-difference Jacobian whose columns are solved together by the batch solver.
    Zero offsets of the angles depend on the frames of model and measurement, so each
    fitted curve carries a free constant offset (eliminated analytically: residuals are
    de-meaned), i.e. the fit matches the *pattern* of the curve, not its zero. The
    parameters' covariance is ``s^2 (J^T J)^-1`` at the solution with ``s^2`` the residual
    variance (``n - p - n_offsets`` degrees of freedom); it assumes independent residuals
    of equal variance, which a smooth curve does not have, so read it as a lower bound.

Uncertainty propagation
    :func:`propagate_fit_uncertainty` samples the condyles' ellipse parameters from the
    covariance of their profile fits (multivariate normal per condyle, seeded), solves
    every sample with the batch solver and returns percentile bands of the kinematics:
    what the geometry, as measured, can and cannot determine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from condyle.model.model import KneeModel
from condyle.solver.solve import solve_batch

__all__ = [
    "CalibrationResult",
    "calibrate",
    "parse_bounds",
    "propagate_fit_uncertainty",
    "read_target",
]

OUTPUTS = ("internal_rotation_deg", "adduction_deg")


@dataclass(frozen=True, slots=True, kw_only=True)
class CalibrationResult:
    """Outcome of :func:`calibrate`."""

    names: tuple[str, ...]
    initial: np.ndarray
    fitted: np.ndarray
    stderr: np.ndarray
    cov: np.ndarray
    at_bound: tuple[bool, ...]
    identifiable: bool
    notes: tuple[str, ...]
    rms_initial_deg: float
    rms_deg: float
    success: bool
    message: str
    n_evaluations: int
    flexion_deg: np.ndarray
    target: dict
    model_initial: dict
    model_fitted: dict
    fitted_model: KneeModel

    def table(self):
        """Parameters: initial, fitted, standard error."""
        import pandas as pd

        return pd.DataFrame(
            {
                "parameter": self.names,
                "initial": self.initial,
                "fitted": self.fitted,
                "stderr": self.stderr,
                "at_bound": self.at_bound,
            }
        )

    def __repr__(self) -> str:
        return (
            f"<CalibrationResult: {', '.join(self.names)}; rms {self.rms_initial_deg:.3g}"
            f" -> {self.rms_deg:.3g} deg; {self.message}>"
        )

    def _repr_html_(self) -> str:
        from condyle._display import table

        rows = [
            (n, a, b, e, "at bound" if ab else "")
            for n, a, b, e, ab in zip(
                self.names,
                self.initial,
                self.fitted,
                self.stderr,
                self.at_bound,
                strict=True,
            )
        ]
        notes = [
            f"rms {self.rms_initial_deg:.4g} deg before, {self.rms_deg:.4g} deg after "
            f"({self.n_evaluations} evaluations): {self.message}"
        ]
        if not self.identifiable:
            notes.append("not identifiable from these curves (see notes)")
        notes += list(self.notes)
        return table(
            rows,
            caption="calibration",
            header=("parameter", "initial", "fitted", "standard error", ""),
            notes=notes,
        )

    def plot(self):
        """Target and model curves before and after, each minus its mean, one panel
        per output. Returns the figure."""
        from condyle.plots.paper import plot_calibration

        outputs = tuple(self.target)
        return plot_calibration(
            self.flexion_deg,
            self.target,
            self.model_initial,
            self.model_fitted,
            outputs,
            outputs=outputs,
            target_label="target",
        )


def _curves(models, flex, outputs):
    batch = solve_batch(models, flex)
    out = []
    for i in range(len(models)):
        k = batch[i]
        out.append({o: getattr(k, o) for o in outputs})
    return out


def _residuals(curves, target, outputs, weights):
    res = []
    for o in outputs:
        r = curves[o] - target[o]
        if not np.all(np.isfinite(r)):
            return None
        res.append(weights[o] * (r - r.mean()))
    return np.concatenate(res)


def _covariance(jm, r, names, at_bound, n_offsets):
    """Covariance of the parameters that ended inside their bounds.

    A parameter at a bound has no standard error (the data push it past the bound: NaN).
    Among the free ones, directions that the curves cannot see (a relative singular value
    below 1e-6, e.g. moving both condyle centres together, which only translates the
    femur) make the fit not identifiable: the parameters in such a direction get an
    infinite standard error and a note naming the combination.
    """
    p = len(names)
    cov = np.full((p, p), np.nan)
    se = np.full(p, np.nan)
    notes = [
        f"{names[j]} ended at a bound: no standard error" for j in range(p) if at_bound[j]
    ]
    free = np.flatnonzero(~np.asarray(at_bound))
    if free.size == 0:
        return cov, se, notes
    dof = max(1, r.size - free.size - n_offsets)
    s2 = float(r @ r) / dof
    jf = jm[:, free]
    scale = np.linalg.norm(jf, axis=0)
    scale[scale == 0] = 1.0
    _u, sv, vt = np.linalg.svd(jf / scale, full_matrices=False)
    tol = 1e-6 * max(sv.max(initial=0.0), 1e-300)
    bad = sv <= tol
    good = ~bad
    inv = (vt[good].T / sv[good] ** 2) @ vt[good]
    cf = s2 * inv / np.outer(scale, scale)
    for k in np.flatnonzero(bad):
        v = vt[k]
        involved = [names[free[j]] for j in np.flatnonzero(np.abs(v) > 1e-3)]
        combo = " + ".join(
            f"{v[j]:+.2f}*{names[free[j]]}" for j in np.flatnonzero(np.abs(v) > 1e-3)
        )
        notes.append(
            f"not identifiable: the curves do not change along {combo} "
            f"(fix one of {', '.join(involved)})"
        )
        cf[np.ix_(np.abs(v) > 1e-3, np.abs(v) > 1e-3)] = np.inf
    cov[np.ix_(free, free)] = cf
    se[free] = np.sqrt(np.clip(np.diag(cf), 0, np.inf))
    return cov, se, notes


def _check_inputs(model, flexion_deg, target, parameters, outputs):
    """Validated (flex, names, target curves, start, low, high) of a calibration."""
    flex = np.asarray(flexion_deg, dtype=float)
    names = tuple(parameters)
    flat = model.to_flat_dict()
    for n in names:
        if n not in flat:
            raise ValueError(f"calibrate: unknown model parameter {n!r}")
    for o in outputs:
        if o not in OUTPUTS:
            raise ValueError(f"calibrate: outputs must be among {OUTPUTS}, got {o!r}")
        if o not in target or len(np.asarray(target[o])) != len(flex):
            raise ValueError(
                f"calibrate: target[{o!r}] must have one value per flexion "
                f"angle ({len(flex)})"
            )
    tgt = {o: np.asarray(target[o], dtype=float) for o in outputs}
    x0 = np.array([float(flat[n]) for n in names])
    lo = np.array([float(parameters[n][0]) for n in names])
    hi = np.array([float(parameters[n][1]) for n in names])
    if np.any(lo >= hi) or np.any(x0 < lo) or np.any(x0 > hi):
        raise ValueError(
            "calibrate: every bound must be (low, high) with low < start < high"
        )
    return flex, names, tgt, x0, lo, hi


class _Objective:
    """Residuals of a calibration and their central-difference Jacobian; every
    Jacobian's perturbed models are solved together by the batch solver."""

    FAILED = 1e3  # residual of a failed solve: steers the optimiser away

    def __init__(self, model, names, flex, tgt, outputs, steps, lo, hi) -> None:
        self.model, self.names, self.flex, self.tgt = model, names, flex, tgt
        self.outputs, self.steps, self.lo, self.hi = outputs, steps, lo, hi
        self.weights = {o: 1.0 for o in outputs}
        self.n_eval = 0
        self.cache: dict[tuple, np.ndarray | None] = {}

    def model_at(self, x):
        return self.model.with_params(
            **{n: float(v) for n, v in zip(self.names, x, strict=True)}
        )

    def resid_many(self, xs):
        curves = _curves([self.model_at(x) for x in xs], self.flex, self.outputs)
        self.n_eval += len(xs)
        return [_residuals(c, self.tgt, self.outputs, self.weights) for c in curves]

    def fun(self, x):
        key = tuple(np.round(x, 12))
        if key not in self.cache:
            self.cache[key] = self.resid_many([x])[0]
        r = self.cache[key]
        if r is None:
            return np.full(len(self.flex) * len(self.outputs), self.FAILED)
        return r

    def _plan(self, x):
        # central differences (one-sided next to a bound): forward differences are
        # biased by the curvature, which would hide exact degeneracies such as moving
        # both condyle centres together
        pts, plan = [x], []
        steps, lo, hi = self.steps, self.lo, self.hi
        for j in range(len(x)):
            hp = steps[j] if x[j] + steps[j] <= hi[j] else 0.0
            hm = steps[j] if x[j] - steps[j] >= lo[j] else 0.0
            if hp == 0.0 and hm == 0.0:
                hp = hm = 0.5 * min(hi[j] - x[j], x[j] - lo[j])
            ip = im = 0
            if hp > 0:
                xp = x.copy()
                xp[j] += hp
                pts.append(xp)
                ip = len(pts) - 1
            if hm > 0:
                xm = x.copy()
                xm[j] -= hm
                pts.append(xm)
                im = len(pts) - 1
            plan.append((ip, hp, im, hm))
        return pts, plan

    def jac(self, x):
        pts, plan = self._plan(x)
        rs = self.resid_many(pts)
        jm = np.zeros((len(self.flex) * len(self.outputs), len(x)))
        if rs[0] is None:
            return jm
        for j, (ip, hp, im, hm) in enumerate(plan):
            rp = rs[ip] if ip else rs[0]
            rm = rs[im] if im else rs[0]
            if rp is None or rm is None:
                continue
            jm[:, j] = (rp - rm) / ((hp if ip else 0.0) + (hm if im else 0.0))
        return jm


def calibrate(
    model: KneeModel,
    flexion_deg,
    target: dict,
    parameters: dict,
    *,
    outputs: tuple[str, ...] = ("internal_rotation_deg",),
    max_evaluations: int = 60,
    step: dict | None = None,
) -> CalibrationResult:
    """Fit ``parameters`` so the model's curves match ``target`` (see the module doc).

    Parameters
    ----------
    model : KneeModel
        Starting model.
    flexion_deg : (n,) array
        The flexion path of the target.
    target : {"internal_rotation_deg": (n,), "adduction_deg": (n,)}
        Target curves (degrees) for the chosen ``outputs``.
    parameters : {dotted name: (low, high)}
        Parameters to fit and their bounds.
    outputs : tuple
        Which curves to match (internal rotation, and optionally adduction).
    step : {dotted name: float}, optional
        Finite-difference steps (default 0.05 mm / 0.2 deg).

    Raises
    ------
    ValueError
        Unknown parameters, bounds not containing the start, target of the wrong length,
        or a starting model that does not solve along the path.
    """
    from scipy.optimize import least_squares

    flex, names, tgt, x0, lo, hi = _check_inputs(
        model, flexion_deg, target, parameters, outputs
    )
    steps = np.array(
        [(step or {}).get(n, 0.2 if n.endswith("_deg") else 0.05) for n in names]
    )
    obj = _Objective(model, names, flex, tgt, outputs, steps, lo, hi)
    fun, jac, model_at = obj.fun, obj.jac, obj.model_at
    r_init = fun(x0)
    if np.all(r_init == obj.FAILED):
        raise ValueError(
            "calibrate: the starting model does not solve along the flexion path"
        )
    sol = least_squares(
        fun,
        x0,
        jac=jac,
        bounds=(lo, hi),
        x_scale=steps * 20,
        max_nfev=max_evaluations,
        method="trf",
    )
    r = fun(sol.x)
    jm = jac(sol.x)
    at_bound = (
        (sol.active_mask != 0)
        | (sol.x <= lo + 1e-9 * (hi - lo))
        | (sol.x >= hi - 1e-9 * (hi - lo))
    )
    cov, se, notes = _covariance(jm, r, names, at_bound, len(outputs))
    identifiable = not any("not identifiable" in n for n in notes)
    fitted_model = model_at(sol.x)
    curves0 = _curves([model], flex, OUTPUTS)[0]
    curves1 = _curves([fitted_model], flex, OUTPUTS)[0]
    return CalibrationResult(
        names=names,
        initial=x0,
        fitted=sol.x,
        stderr=se,
        cov=cov,
        at_bound=tuple(bool(v) for v in at_bound),
        identifiable=identifiable,
        notes=tuple(notes),
        rms_initial_deg=float(np.sqrt(np.mean(r_init**2))),
        rms_deg=float(np.sqrt(np.mean(r**2))),
        success=bool(sol.success),
        message=str(sol.message),
        n_evaluations=obj.n_eval,
        flexion_deg=flex,
        target=tgt,
        model_initial=curves0,
        model_fitted=curves1,
        fitted_model=fitted_model,
    )


def propagate_fit_uncertainty(
    model: KneeModel,
    geometry,
    flexion_deg,
    *,
    n_samples=200,
    seed=0,
    percentiles=(2.5, 50.0, 97.5),
    scale=1.0,
) -> dict:
    """Bands of the kinematics from the condyle fits' covariances (module docstring).

    ``geometry`` is the KneeGeometry the model came from (its per-condyle ``cov`` of
    ``(xc, yc, a, b, theta)``); ``scale`` multiplies the standard deviations (1 = as
    fitted). Returns ``{"flexion_deg", "n_samples", "n_solved", <output>: (3, n)
    percentiles}``.
    """
    rng = np.random.default_rng(seed)
    flex = np.asarray(flexion_deg, dtype=float)
    draws = {}
    for side in ("medial", "lateral"):
        c = geometry.condyles[side]
        mean = np.array([c.xc_mm, c.yc_mm, c.a_mm, c.b_mm, math.radians(c.theta_deg)])
        cov = np.asarray(c.cov, dtype=float) * scale**2
        cov = 0.5 * (cov + cov.T)
        w, v = np.linalg.eigh(cov)
        w = np.clip(w, 0, None)
        z = rng.standard_normal((n_samples, 5))
        draws[side] = mean + (z * np.sqrt(w)) @ v.T
    models = []
    for i in range(n_samples):
        kw = {}
        for side in ("medial", "lateral"):
            xc, yc, a, b, th = draws[side][i]
            kw.update(
                {
                    f"{side}.xc_mm": xc,
                    f"{side}.yc_mm": yc,
                    f"{side}.a_mm": a,
                    f"{side}.b_mm": b,
                    f"{side}.theta_deg": math.degrees(th),
                }
            )
        try:
            models.append(model.with_params(**kw))
        except ValueError:
            continue
    batch = solve_batch(models, flex)
    out = {"flexion_deg": flex, "n_samples": n_samples, "n_solved": 0}
    curves = {
        o: np.array([getattr(batch[i], o) for i in range(len(models))]) for o in OUTPUTS
    }
    ok = np.all(np.isfinite(curves[OUTPUTS[0]]), axis=1)
    out["n_solved"] = int(ok.sum())
    for o in OUTPUTS:
        out[o] = np.percentile(curves[o][ok], percentiles, axis=0) if ok.any() else None
    return out


GRAY2019 = "studies/data/gray2019_biplane_tibiofemoral_gait_mean_sd.csv"


def read_target(target: str):
    """A calibration target: ``"gray2019"`` (the in-vivo stance mean, Gray et al. 2019)
    or a CSV with ``flexion_deg, internal_rotation_deg[, adduction_deg]``.

    Returns ``(flexion_deg, {output: curve})``; ``ConfigError`` names a missing file or
    column.
    """
    import pandas as pd

    from condyle._paths import find_shipped
    from condyle.config import ConfigError

    if target == "gray2019":
        from condyle.invivo import load_gait

        try:
            gait = load_gait(find_shipped(GRAY2019))
        except FileNotFoundError as exc:
            raise ConfigError(str(exc)) from None
        return gait["flexion_deg"].to_numpy(), {o: gait[o].to_numpy() for o in OUTPUTS}
    p = Path(target)
    if not p.is_file():
        raise ConfigError(f"target file not found: {p}")
    try:
        t = pd.read_csv(p, comment="#")
        flex = t["flexion_deg"].to_numpy(float)
        curves = {c: t[c].to_numpy(float) for c in OUTPUTS if c in t.columns}
    except (KeyError, ValueError, pd.errors.ParserError) as exc:
        raise ConfigError(
            f"{p}: needs columns flexion_deg, internal_rotation_deg [, adduction_deg] "
            f"({exc})"
        ) from None
    if "internal_rotation_deg" not in curves:
        raise ConfigError(f"{p}: needs a column internal_rotation_deg")
    return flex, curves


def parse_bounds(items) -> dict[str, tuple[float, float]]:
    """``["lateral.xc_mm=-1:4", ...]`` -> ``{"lateral.xc_mm": (-1.0, 4.0)}`` (ConfigError
    for a malformed item or low >= high)."""
    from condyle.config import ConfigError

    bounds = {}
    for item in items:
        try:
            name, rng = item.split("=")
            lo, hi = (float(v) for v in rng.split(":"))
        except ValueError:
            raise ConfigError(f"--parameters {item!r}: expected name=low:high") from None
        if not lo < hi:
            raise ConfigError(f"--parameters {item!r}: needs low < high")
        bounds[name] = (lo, hi)
    return bounds
