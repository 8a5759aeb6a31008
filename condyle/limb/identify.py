"""Identifying paper 000's hinge constants against its Tables 5-8, and checking the
tables' own consistency (:func:`table_consistency`)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from condyle.limb.starting import (
    PAPER000_TABLES,
    TABLE_NAMES,
    LimbStudyError,
    StartingMotion,
    simulate,
)
from condyle.limb.starting_file import IDENTIFIABLE

__all__ = ["Identification", "identify_hinges", "table_consistency", "table_errors"]


@dataclass(frozen=True, slots=True)
class Identification:
    """Result of :func:`identify_hinges`."""

    setup: StartingMotion
    parameters: dict
    stderr: dict
    rms: dict  # per table
    max_abs: dict
    success: bool
    message: str
    n_simulations: int


def _table_residuals(df, tables, velocity_weight_s):
    r = []
    for k in ("hip_angle_rad", "knee_angle_rad"):
        r.append(df[k].to_numpy() - tables[k])
    for k in ("hip_velocity_rad_s", "knee_velocity_rad_s"):
        r.append(velocity_weight_s * (df[k].to_numpy() - tables[k]))
    return np.concatenate(r)


def identify_hinges(
    setup: StartingMotion,
    parameters=(
        "hip_stiffness_nm_per_rad",
        "hip_damping_nms_per_rad",
        "knee_stiffness_nm_per_rad",
        "knee_damping_nms_per_rad",
    ),
    *,
    tables=None,
    velocity_weight_s: float = 0.05,
) -> Identification:
    """Least-squares hinge constants against Tables 5-8.

    The residual vector is the angle errors (rad) of Tables 5 and 7 and the velocity
    errors of Tables 6 and 8 times ``velocity_weight_s`` (0.05 s, the tables' spacing:
    a velocity error over one interval is an angle error). Stiffness and damping are
    bounded below by 0. Reports the RMS and maximum error against each table.
    """
    from scipy.optimize import least_squares

    tables = tables or PAPER000_TABLES
    names = tuple(parameters)
    bad = [p for p in names if p not in IDENTIFIABLE]
    if bad:
        raise LimbStudyError(f"identify_hinges: {bad} not among {IDENTIFIABLE}")
    t = np.asarray(tables["time_s"], dtype=float)
    n_sim = [0]

    def with_x(x):
        return replace(
            setup,
            hinges=replace(setup.hinges, **dict(zip(names, map(float, x), strict=True))),
        )

    def fun(x):
        n_sim[0] += 1
        try:
            df = simulate(with_x(x), times_s=t, rtol=1e-8, atol=1e-10)
        except LimbStudyError:
            return np.full(4 * len(t), 10.0)
        return _table_residuals(df, tables, velocity_weight_s)

    x0 = np.array([getattr(setup.hinges, n) for n in names], dtype=float)
    lo = np.array([-np.inf if n.endswith("neutral_rad") else 0.0 for n in names])
    scale = np.array(
        [10.0 if "stiffness" in n else (0.5 if "damping" in n else 0.1) for n in names]
    )
    # a start on the bound (the paper's zero constants) stalls the trust region: its
    # bound scaling shrinks every step to the start's distance from the bound
    x0 = np.maximum(x0, lo + 0.01 * scale)
    sol = least_squares(
        fun,
        x0,
        bounds=(lo, np.full(len(names), np.inf)),
        x_scale=scale,
        diff_step=1e-4,
        xtol=1e-10,
        ftol=1e-12,
        max_nfev=200,
    )
    best = with_x(sol.x)
    errs = table_errors(best, tables)
    rms = {k: v["rms"] for k, v in errs.items()}
    mx = {k: v["max_abs"] for k, v in errs.items()}
    jac = sol.jac
    dof = max(1, len(sol.fun) - len(names))
    s2 = float(sol.fun @ sol.fun) / dof
    free = sol.active_mask == 0
    se = np.full(len(names), np.nan)
    if free.any():
        jf = jac[:, free]
        try:
            se[free] = np.sqrt(np.diag(s2 * np.linalg.inv(jf.T @ jf)))
        except np.linalg.LinAlgError:
            pass
    return Identification(
        setup=best,
        parameters=dict(zip(names, map(float, sol.x), strict=True)),
        stderr=dict(zip(names, map(float, se), strict=True)),
        rms=rms,
        max_abs=mx,
        success=bool(sol.success),
        message=str(sol.message),
        n_simulations=n_sim[0],
    )


def table_consistency(tables=None) -> dict:
    """Do the velocity tables agree with the derivative of the angle tables?

    Differentiates each angle table by central differences (one-sided at the ends) and
    by the derivative of a cubic spline through it, and returns, for hip and knee, the
    RMS and maximum differences from the printed velocities (rad/s), and the ratio of
    the printed velocities to the differentiated ones (a units check: 1 for rad/s,
    1/60 would mean rad/min).
    """
    from scipy.interpolate import CubicSpline

    tables = tables or PAPER000_TABLES
    t = np.asarray(tables["time_s"], dtype=float)
    out = {}
    for joint in ("hip", "knee"):
        ang = np.asarray(tables[f"{joint}_angle_rad"], dtype=float)
        vel = np.asarray(tables[f"{joint}_velocity_rad_s"], dtype=float)
        fd = np.gradient(ang, t)
        sp = CubicSpline(t, ang, bc_type="natural")(t, 1)
        ratio = float(np.sum(vel * fd) / np.sum(fd * fd))
        out[joint] = {
            "finite_difference_rad_s": fd,
            "spline_rad_s": sp,
            "rms_vs_finite_difference_rad_s": float(np.sqrt(np.mean((vel - fd) ** 2))),
            "max_vs_finite_difference_rad_s": float(np.max(np.abs(vel - fd))),
            "rms_vs_spline_rad_s": float(np.sqrt(np.mean((vel - sp) ** 2))),
            "scale_printed_over_derivative": ratio,
        }
    return out


def table_errors(setup: StartingMotion, tables: dict | None = None) -> dict:
    """RMS and largest error of a simulation against paper 000's Tables 5-8 (or the
    given ``tables``), per table: ``{key: {"rms": ..., "max_abs": ...}}`` (rad, rad/s)."""
    tables = PAPER000_TABLES if tables is None else tables
    df = simulate(setup, times_s=tables["time_s"])
    out = {}
    for k in TABLE_NAMES:
        e = df[k].to_numpy() - tables[k]
        out[k] = {
            "rms": float(np.sqrt(np.mean(e**2))),
            "max_abs": float(np.max(np.abs(e))),
        }
    return out
