"""The stance stage under walking loads: both contact modes, with and without the
loads of walking (:mod:`condyle.paper.walking`), against Gray et al. 2019.

Three analyses, each written to the results folder and summarised in the report:

* **The comparison.** Each mode is solved along the in-vivo stance flexion three
  times: under its constant load (today's stance run); under the walking loads
  (peak 2.61 BW); and under the same time course scaled so that its peak is the
  constant load. The third separates the effect of the load's time course from the
  effect of its size. The metrics are those of :func:`condyle.paper.gait.stance_metrics`.
* **What would have to differ.** The internal-rotation moment that would make each
  mode follow the in-vivo rotation (its change from heel strike), frame by frame.
  Each mode is solved under its base load (the ligament mode: the walking loads;
  the paper mode, which folds under them: its constant load) plus a constant extra
  moment at 15 levels, -14..14 N m; each frame's moment that gives the in-vivo
  change is then interpolated (a monotone cubic through the levels). Equilibria here are unique along the path, so a frame's
  answer depends only on its own load. The same is done for the adduction moment.
  Set beside the 10.5 N m peak stem torque of walking (Bergmann 2014).
* **What the answer depends on.** A Morris screening (r trajectories, 4 levels) over
  the load components and four condyle semi-axes, for the rotation's correlation
  with the in-vivo curve and its excursion (:func:`condyle.paper.walking.morris_effects`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from condyle.model.loads import LoadTable
from condyle.paper.gait import stance_metrics
from condyle.paper.walking import (
    WALKING,
    morris_effects,
    morris_trajectories,
    walking_loads,
)

__all__ = ["WalkingStage", "stage_walking"]

log = logging.getLogger(__name__)
EXTRA_MOMENT_NM = np.arange(-14.0, 14.01, 2.0)  # every 2 N m, zero included
MORRIS_LEVELS = 4
SEMI_AXES = ("lateral.a_mm", "lateral.b_mm", "medial.a_mm", "medial.b_mm")
SEMI_AXIS_DELTA_MM = 2.0
# The paper mode's Morris bounds stay within what it can carry: its peak force below
# its limit point (knee A folds near 1.5 kN at full extension), and its adduction
# moment below lift-off of a lateral horn (near 14 N m at 830 N of compression; the
# four-horn mode has no equilibrium on one compartment's two horns alone).
PEAK_BOUNDS_BW = {"paper": (0.6, 1.9), "ligament": (1.5, 3.2)}
ADDUCTION_BOUNDS_PCT_BWM = {"paper": (0.0, 1.0), "ligament": (0.0, 2.91 * 1.5)}


@dataclass(frozen=True)
class WalkingStage:
    """Rows of the comparison, the required moments and the Morris indices."""

    rows: list  # dicts: mode, loads, frames, metrics
    required: dict  # mode -> {"ir": ..., "add": ...}
    morris: object  # DataFrame, or None without the screening
    morris_trajectories: int
    body_weight_n: float
    peak_n: float


def _shape_loads(pct, bw_n: float, peak_n: float):
    """The walking loads at ``pct`` scaled (every component) so that their
    compressive peak is ``peak_n``."""
    scale = peak_n / (WALKING.peak_bw * bw_n)
    sh = replace(
        WALKING,
        peak_bw=WALKING.peak_bw * scale,
        end_bw=WALKING.end_bw * scale,
        adduction_peak_pct_bwm=WALKING.adduction_peak_pct_bwm * scale,
    )
    return walking_loads(pct, shape=sh, body_weight_n=bw_n)


def _with_extra(table, ir_nm: float = 0.0, add_nm: float = 0.0):
    return replace(
        table,
        internal_rotation_moment_nm=np.asarray(table.internal_rotation_moment_nm) + ir_nm,
        adduction_moment_nm=np.asarray(table.adduction_moment_nm) + add_nm,
    )


def required_moments(model, gait, table) -> dict:
    """Per frame, the extra internal-rotation moment (and, separately, adduction
    moment), N m, under which ``model`` follows the in-vivo change from heel strike
    (NaN where no level in -14..14 N m gets there, or the frames failed)."""
    from scipy.interpolate import PchipInterpolator

    from condyle.solver import solve_batch

    flex = gait["flexion_deg"].to_numpy()
    out = {}
    for key, col, vivo in (
        ("ir", "internal_rotation_deg", gait["internal_rotation_deg"].to_numpy()),
        ("add", "adduction_deg", gait["adduction_deg"].to_numpy()),
    ):
        tables = [
            _with_extra(table, **({"ir_nm": m} if key == "ir" else {"add_nm": m}))
            for m in EXTRA_MOMENT_NM
        ]
        # one batch: the same model once per level, each under its own table
        batch = solve_batch([model] * len(tables), flex, loads=tables)
        ang = np.array([getattr(batch[j], col) for j in range(len(tables))])
        i0 = int(np.flatnonzero(EXTRA_MOMENT_NM == 0.0)[0])  # the base load
        target = ang[i0, 0] + (vivo - vivo[0])  # no extra moment at heel strike
        req = np.full(len(flex), np.nan)
        for f in range(len(flex)):
            a = ang[:, f]
            ok = np.isfinite(a)
            if ok.sum() < 2 or not np.all(np.diff(a[ok]) > 0):
                continue
            if a[ok][0] <= target[f] <= a[ok][-1]:
                # the moment as a monotone cubic of the angle through the levels
                req[f] = float(PchipInterpolator(a[ok], EXTRA_MOMENT_NM[ok])(target[f]))
        fin = req[np.isfinite(req)]
        # the knee's stiffness against this moment about the base path (N m/deg),
        # from the two levels either side of zero
        da = ang[i0 + 1] - ang[i0 - 1]
        dm = EXTRA_MOMENT_NM[i0 + 1] - EXTRA_MOMENT_NM[i0 - 1]
        stiff = dm / da[np.isfinite(da) & (np.abs(da) > 0)]
        out[key] = {
            "stiffness_nm_per_deg": float(np.median(stiff)) if stiff.size else None,
            "moment_nm": req,
            "frames_found": int(fin.size),
            "peak_abs_nm": float(np.max(np.abs(fin))) if fin.size else None,
            "range_nm": [float(fin.min()), float(fin.max())] if fin.size else None,
        }
    return out


def _morris(model, mode: str, gait, seed: int, r: int, bw_n: float):
    """Morris screening of the stance answer over the load components and the four
    semi-axes; a DataFrame of mu*, mu, sigma per parameter and output."""
    import pandas as pd

    from condyle.solver import solve_batch

    flex = gait["flexion_deg"].to_numpy()
    pct = gait["gait_cycle_pct"].to_numpy()
    lo_bw, hi_bw = PEAK_BOUNDS_BW[mode]
    lo_add, hi_add = ADDUCTION_BOUNDS_PCT_BWM[mode]
    names = [
        "peak_bw",
        "valley_ratio",
        "adduction_peak_pct_bwm",
        "rotation_peak_nm",
        "drawer_peak_bw",
        *SEMI_AXES,
    ]
    base = [
        (lo_bw, hi_bw),
        (0.4, 0.8),
        (lo_add, hi_add),
        (-10.5, 10.5),  # Bergmann 2014: peak stem torque in walking
        (-0.26, 0.26),  # Kutzner 2010: shear ~1/10 of the axial force, or less
    ]
    axes = [
        (v - SEMI_AXIS_DELTA_MM, v + SEMI_AXIS_DELTA_MM)
        for v in (float(model.to_flat_dict()[n]) for n in SEMI_AXES)
    ]
    bounds = np.array(base + axes)
    x = morris_trajectories(bounds, r, MORRIS_LEVELS, seed)
    ys = {"ir_corr": [], "ir_excursion_model_deg": [], "add_corr": []}
    models, tables, built = [], [], []
    for i, row in enumerate(x):
        kw = dict(zip(names[:5], row[:5], strict=True))
        try:
            models.append(model.with_params(**dict(zip(SEMI_AXES, row[5:], strict=True))))
        except ValueError:  # a semi-axis the model refuses: a failed point
            continue
        tables.append(
            walking_loads(pct, shape=replace(WALKING, **kw), body_weight_n=bw_n)
        )
        built.append(i)
    # every point in one batch, each model under its own loads
    batch = solve_batch(models, flex, loads=tables) if models else []
    res = {i: batch[j] for j, i in enumerate(built)}
    for i in range(len(x)):
        kin = res.get(i)
        ok = kin is not None and bool(kin.converged.all())
        st = stance_metrics(gait, kin) if ok else {}
        for k in ys:
            ys[k].append(st[k] if ok else np.nan)
    rows = []
    for k, y in ys.items():
        eff = morris_effects(x, np.array(y, float), bounds, r)
        for i, n in enumerate(names):
            rows.append(
                {
                    "mode": mode,
                    "output": k,
                    "parameter": n,
                    "low": bounds[i, 0],
                    "high": bounds[i, 1],
                    "mu_star": eff["mu_star"][i],
                    "mu": eff["mu"][i],
                    "sigma": eff["sigma"][i],
                    "effects": int(eff["n"][i]),
                }
            )
    return pd.DataFrame(rows)


def _mode_cases(mode, model, stance, walk, bw_n, out: Path):
    """One mode's stance under its constant load, the walking loads and the walking
    loads scaled to the constant's peak: the comparison rows and the kinematics
    (the walking solves also written as ``stance_kinematics_walking*.csv``)."""
    from condyle.solver import solve

    gait = stance.gait
    flex = gait["flexion_deg"].to_numpy()
    pct = gait["gait_cycle_pct"].to_numpy()
    const_n = float(model.load.force_n[1])
    cases = {
        "constant": None,
        "walking": walk,
        "walking, peak = constant load": _shape_loads(pct, bw_n, const_n),
    }
    rows, curves = [], {}
    for label, table in cases.items():
        if mode == "paper" and table is None:
            kin = stance.kinematics  # the stance stage's own solve
        else:
            kin = solve(model, flex, loads=table)
        if table is not None:
            stem = "stance_kinematics_walking" + ("" if mode == "paper" else "_lig")
            stem += "" if label == "walking" else "_scaled"
            kin.to_dataframe().assign(gait_cycle_pct=pct).to_csv(
                out / f"{stem}.csv", index=False
            )
        st = stance_metrics(gait, kin)
        peak = const_n if table is None else float(np.max(table.force_n[:, 1]))
        rows.append({"mode": mode, "loads": label, "peak_n": peak, **st})
        curves[(mode, label)] = kin
    return rows, curves


def _write_tables(out: Path, rows, required, morris, pct, flex):
    """The comparison, required-moment and Morris tables; returns the Morris one."""
    import pandas as pd

    comp = pd.DataFrame(rows)
    comp.drop(columns=["flexion_range_deg"]).to_csv(
        out / "stance_walking_comparison.csv", index=False
    )
    req = pd.DataFrame({"gait_cycle_pct": pct, "flexion_deg": flex})
    for mode, r in required.items():
        req[f"{mode}_internal_rotation_moment_nm"] = r["ir"]["moment_nm"]
        req[f"{mode}_adduction_moment_nm"] = r["add"]["moment_nm"]
    req.to_csv(out / "stance_walking_required_moments.csv", index=False)
    mor = pd.concat(morris, ignore_index=True) if morris else None
    if mor is not None:
        mor.to_csv(out / "stance_walking_morris.csv", index=False)
    return mor


def stage_walking(cfg, paper_model, ligament_model, stance, out: Path) -> WalkingStage:
    """See the module docstring; writes ``walking_loads.csv``,
    ``stance_walking_comparison.csv``, ``stance_kinematics_walking*.csv``,
    ``stance_walking_required_moments.csv``, ``stance_walking_morris.csv`` and
    ``fig_stance_walking``."""
    from condyle.plots.output import figure_session

    wc = cfg.walking
    bw_n = wc.body_mass_kg * 9.81
    gait = stance.gait
    flex = gait["flexion_deg"].to_numpy()
    pct = gait["gait_cycle_pct"].to_numpy()
    walk = walking_loads(pct, flexion_deg=flex, body_weight_n=bw_n)
    walk.write(
        out / "walking_loads.csv",
        notes=["constructed walking loads (condyle.paper.walking): see its docstring"],
    )
    models = {"paper": paper_model}
    if ligament_model is not None:
        models["ligament"] = ligament_model
    rows, curves, required, morris = [], {}, {}, []
    for mode, model in models.items():
        r, c = _mode_cases(mode, model, stance, walk, bw_n, out)
        rows += r
        curves.update(c)
        # the paper mode folds under the full walking force, and its scaled walking
        # load (80 N at heel strike) holds no extra moment: its required moments are
        # those on top of its constant load
        base_table = (
            walk if mode == "ligament" else LoadTable.constant(model.load, len(flex))
        )
        required[mode] = required_moments(model, gait, base_table)
        if wc.morris_trajectories > 0:
            morris.append(
                _morris(model, mode, gait, cfg.seed, wc.morris_trajectories, bw_n)
            )
    mor = _write_tables(out, rows, required, morris, pct, flex)
    with figure_session():
        from condyle.paper.stages import _save
        from condyle.plots.paper import plot_stance_walking

        fig = plot_stance_walking(gait, curves, walk)
        _save(fig, out, "fig_stance_walking")
    for r in rows:
        if r["frames_converged"] < r["frames"]:
            log.warning(
                "stance under %s loads, %s mode: %d of %d frames converged",
                r["loads"],
                r["mode"],
                r["frames_converged"],
                r["frames"],
            )
    return WalkingStage(
        rows=rows,
        required={
            m: {
                k: {kk: vv for kk, vv in v.items() if kk != "moment_nm"}
                for k, v in r.items()
            }
            for m, r in required.items()
        },
        morris=mor,
        morris_trajectories=wc.morris_trajectories,
        body_weight_n=bw_n,
        peak_n=float(np.max(walk.force_n[:, 1])),
    )
