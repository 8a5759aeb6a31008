"""The paper's study end to end: meshes -> condyles -> knee model -> stance kinematics vs
in-vivo data -> ten-parameter study -> meniscus displacements -> calibration -> report.

``condyle run studies/paper.toml`` runs :func:`run_paper_study`. Every stage writes its
figures and tables into the results folder; stages are cached by a hash of their inputs
(``cache/*.json``, the parameter study resumes through :mod:`condyle.study`), so a second
run with the same inputs reuses what is already computed.

In-vivo comparison: paper 001 compared its model with Lafortune et al.'s bone-pin data
(1992), which are not available here. This study uses the mean and SD of healthy adults
walking, measured with mobile biplane X-ray by Gray et al. (2019, J Orthop Res,
doi:10.1002/jor.24226; ``studies/data/gray2019_*.csv``, Supplementary Data S1). Internal
rotation = -external rotation and adduction = -abduction of that table. Model and
measurement use different anatomical frames, so their zeros differ: curves are compared
as changes from heel strike (excursions), as the data's README asks.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import sys
import time
from pathlib import Path

import numpy as np

from condyle.io import read_toml

__all__ = ["load_gait", "run_paper_study"]

log = logging.getLogger(__name__)

TEN = [
    f"{s}.{p}"
    for s in ("lateral", "medial")
    for p in ("a_mm", "b_mm", "xc_mm", "yc_mm", "theta_deg")
]


class PaperStudyError(ValueError):
    """A missing or malformed input of the paper study (the message names it)."""


# ---------------------------------------------------------------------- inputs
def load_gait(path: str | Path, stance_end_pct: float = 61.58):
    """Stance phase of the Gray et al. (2019) table: flexion, internal rotation and
    adduction (mean, SD), degrees, by gait cycle %."""
    import pandas as pd

    p = Path(path)
    if not p.is_file():
        raise PaperStudyError(f"gait data file not found: {p}")
    try:
        df = pd.read_csv(p, comment="#")
    except Exception as exc:
        raise PaperStudyError(f"{p}: cannot read the gait table ({exc})") from None
    need = [
        "gait_cycle_pct",
        "mean_flexion_deg",
        "mean_external_rotation_deg",
        "mean_abduction_deg",
        "sd_external_rotation_deg",
        "sd_abduction_deg",
        "sd_flexion_deg",
    ]
    missing = [c for c in need if c not in df.columns]
    if missing:
        raise PaperStudyError(f"{p}: missing columns {missing}")
    s = df[df["gait_cycle_pct"] <= stance_end_pct + 1e-9].copy()
    if len(s) < 5 or not np.all(np.isfinite(s[need].to_numpy(float))):
        raise PaperStudyError(f"{p}: the stance rows are missing or not numeric")
    return pd.DataFrame(
        {
            "gait_cycle_pct": s["gait_cycle_pct"].to_numpy(float),
            "flexion_deg": s["mean_flexion_deg"].to_numpy(float),
            "sd_flexion_deg": s["sd_flexion_deg"].to_numpy(float),
            "internal_rotation_deg": -s["mean_external_rotation_deg"].to_numpy(float),
            "sd_internal_rotation_deg": s["sd_external_rotation_deg"].to_numpy(float),
            "adduction_deg": -s["mean_abduction_deg"].to_numpy(float),
            "sd_adduction_deg": s["sd_abduction_deg"].to_numpy(float),
        }
    )


def _read_config(path: Path) -> dict:
    cfg = read_toml(
        path, "study file", missing=PaperStudyError, malformed=PaperStudyError
    )
    allowed = {
        "name",
        "seed",
        "knee",
        "model",
        "gait",
        "oat",
        "meniscus",
        "uncertainty",
        "calibration",
    }
    for key in ("knee", "gait"):
        if key not in cfg or not isinstance(cfg[key], dict):
            raise PaperStudyError(f"{path}: missing table [{key}]")
    bad = sorted(set(cfg) - allowed)
    if bad:
        raise PaperStudyError(f"{path}: unknown keys {bad} (allowed: {sorted(allowed)})")
    for key in ("femur", "tibia"):
        if key not in cfg["knee"]:
            raise PaperStudyError(f"{path}: [knee] needs {key} = mesh path")
    if "file" not in cfg["gait"]:
        raise PaperStudyError(f"{path}: [gait] needs file = the in-vivo table")
    for table, keys in _TABLE_KEYS.items():
        sub = cfg.get(table, {})
        if not isinstance(sub, dict):
            raise PaperStudyError(f"{path}: [{table}] must be a table")
        extra = sorted(set(sub) - keys)
        if extra:
            raise PaperStudyError(
                f"{path}: [{table}] has unknown keys {extra} (allowed: {sorted(keys)})"
            )
    return cfg


_TABLE_KEYS = {
    "knee": {"femur", "tibia", "menisci", "side"},
    "gait": {"file", "stance_end_pct"},
    "oat": {"parameters", "levels", "delta_mm", "delta_deg", "flexion_range_deg"},
    "meniscus": {"flexion_deg"},
    "uncertainty": {"samples", "seed"},
    "calibration": {"parameters", "outputs"},
}


def _resolve(base: Path, p: str) -> Path:
    q = Path(p)
    if q.is_absolute() or q.exists():
        return q
    return base / q


def _sha(*parts) -> str:
    h = hashlib.sha256()
    for p in parts:
        if isinstance(p, Path):
            h.update(p.read_bytes())
        else:
            h.update(json.dumps(p, sort_keys=True, default=str).encode())
    return h.hexdigest()


def _cached(folder: Path, name: str, key: str, compute):
    path = folder / "cache" / f"{name}.json"
    if path.is_file():
        try:
            d = json.loads(path.read_text())
            if d.get("key") == key:
                return d["value"], True
        except json.JSONDecodeError:
            pass
    value = compute()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({"key": key, "value": value}, default=_jsonable))
    tmp.replace(path)
    return value, False


def _jsonable(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.floating | np.integer):
        return o.item()
    raise TypeError(type(o).__name__)


# -------------------------------------------------------------------- figures
def _save(fig, folder: Path, stem: str) -> str:
    for ext in ("png", "pdf"):
        fig.savefig(folder / f"{stem}.{ext}")
    return f"{stem}.png"


def _fig_stance(gait, kin_rot, kin_add, bands, folder):
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(11, 8), layout="constrained")
    axes = fig.subplots(2, 2)
    flex = gait["flexion_deg"].to_numpy()
    pct = gait["gait_cycle_pct"].to_numpy()
    for col, (name, model, label) in enumerate(
        (
            ("internal_rotation_deg", kin_rot, "internal (+) / external rotation"),
            ("adduction_deg", kin_add, "adduction (+) / abduction"),
        )
    ):
        meas = gait[name].to_numpy()
        sd = gait[f"sd_{name}"].to_numpy()
        m0, k0 = meas[0], model[0]
        for row, x, xl in ((0, flex, "knee flexion (deg)"), (1, pct, "gait cycle (%)")):
            ax = axes[row, col]
            ax.fill_between(
                x if row else flex,
                meas - m0 - sd,
                meas - m0 + sd,
                alpha=0.2,
                color="0.4",
                label="in vivo mean +- SD (Gray et al. 2019)",
            )
            ax.plot(x, meas - m0, "-", color="0.2", lw=1.2, label="in vivo mean")
            ax.plot(x, model - k0, "-", color="#c0392b", lw=1.6, label="model")
            if bands is not None and bands.get(name) is not None:
                b = np.asarray(bands[name])
                ax.fill_between(
                    x,
                    b[0] - k0,
                    b[2] - k0,
                    alpha=0.35,
                    color="#c0392b",
                    label="model, 95% band from the condyle fits",
                )
            ax.set_xlabel(xl)
            ax.set_ylabel(f"{label}, change from heel strike (deg)")
            ax.legend(fontsize=7)
        axes[0, col].set_title(f"{label} during stance")
    return _save(fig, folder, "fig02_stance_vs_in_vivo")


def _band_max_width(bands: dict, key: str) -> float | None:
    """Largest width of the (low, mid, high) band ``bands[key]`` (None without one)."""
    if bands.get(key) is None:
        return None
    b = np.asarray(bands[key])
    return float(np.max(b[2] - b[0]))


# ------------------------------------------------------------------- pipeline
def run_paper_study(
    study: str | Path, *, output: str | Path | None = None, progress: bool = True
) -> dict:
    """Run the paper's study end to end (module docstring). Returns a summary dict with
    the paths written and the headline numbers."""
    from condyle.anatomy import AnatomyError, KneeGeometry, extract_knee
    from condyle.calibration import calibrate, propagate_fit_uncertainty
    from condyle.model import model_from_geometry, save_model
    from condyle.plots import paper_style, use_agg_if_headless
    from condyle.plots.anatomy import plot_knee_geometry
    from condyle.solver import solve
    from condyle.study import plot_study, run_study, study_from_dict

    use_agg_if_headless()
    import matplotlib.pyplot as plt
    import pandas as pd

    t_start = time.perf_counter()
    path = Path(study)
    cfg = _read_config(path)
    base = path.parent
    name = cfg.get("name", path.stem)
    out = Path(output) if output else Path("results") / name
    out.mkdir(parents=True, exist_ok=True)
    figs = out

    def say(msg: str) -> None:
        text = f"[{time.perf_counter() - t_start:6.1f} s] {msg}"
        if progress:
            sys.stderr.write(text + "\n")
            sys.stderr.flush()
        log.info(text)

    knee = cfg["knee"]
    femur = _resolve(base, knee["femur"])
    tibia = _resolve(base, knee["tibia"])
    menisci = [_resolve(base, m) for m in knee.get("menisci", [])] or None
    for p in [femur, tibia, *(menisci or [])]:
        if not p.is_file():
            raise PaperStudyError(f"mesh file not found: {p}")
    # ---- 1. geometry -----------------------------------------------------------
    say("1/7 condyle profiles, ellipse fits and horn points from the meshes")
    from condyle import _warmup

    warm = _warmup.start()  # the solver compiles in a child while we fit (cold start)
    gkey = _sha(femur, tibia, *(menisci or []), knee.get("side"), 1)
    gpath = out / "geometry.json"
    reuse = False
    extras = None
    if (
        gpath.is_file()
        and (out / "cache" / "geometry.key").is_file()
        and (out / "cache" / "geometry.key").read_text() == gkey
    ):
        from condyle.anatomy import load_knee_geometry

        geometry = load_knee_geometry(gpath)
        reuse = True
    if not reuse or not (out / "fig01_condyles.png").is_file():
        try:
            geometry, extras = extract_knee(
                femur, tibia, menisci=menisci, side=knee.get("side"), return_profiles=True
            )
        except (AnatomyError, ValueError) as exc:
            raise PaperStudyError(f"knee extraction failed: {exc}") from None
        geometry.to_json(gpath)
        (out / "cache").mkdir(exist_ok=True)
        (out / "cache" / "geometry.key").write_text(gkey)
        with paper_style():
            fig = plot_knee_geometry(geometry, extras)
            fig.suptitle(
                "Figure 1: sagittal condyle profiles with their least-squares "
                "ellipses, and the tibial contact points"
            )
            _save(fig, figs, "fig01_condyles")
            plt.close(fig)
    assert isinstance(geometry, KneeGeometry)
    model = model_from_geometry(geometry, name=name)
    overrides = cfg.get("model", {})
    if overrides:
        try:
            model = model.with_params(**overrides)
        except ValueError as exc:
            raise PaperStudyError(f"[model]: {exc}") from None
    save_model(model, out / "model.toml")
    # ---- 2. stance vs in vivo -------------------------------------------------------
    _warmup.finish(warm)
    say("2/7 stance-phase kinematics vs in-vivo data")
    g = cfg["gait"]
    gait = load_gait(_resolve(base, g["file"]), float(g.get("stance_end_pct", 61.58)))
    flex = gait["flexion_deg"].to_numpy()
    kin = solve(model, flex)
    if not kin.converged.all():
        bad = [
            f"{f:.1f} deg: {m}"
            for f, m, c in zip(flex, kin.messages, kin.converged, strict=True)
            if not c
        ]
        log.warning("stance solve: %d frames failed (%s)", len(bad), "; ".join(bad[:3]))
    kin.to_dataframe().assign(gait_cycle_pct=gait["gait_cycle_pct"].to_numpy()).to_csv(
        out / "stance_kinematics.csv", index=False
    )
    ucfg = cfg.get("uncertainty", {})
    n_samples = int(ucfg.get("samples", 200))
    ukey = _sha(gkey, overrides, flex.tolist(), n_samples, int(ucfg.get("seed", 1)))
    bands, reused_bands = _cached(
        out,
        "uncertainty",
        ukey,
        lambda: {
            k: (v.tolist() if isinstance(v, np.ndarray) else v)
            for k, v in propagate_fit_uncertainty(
                model, geometry, flex, n_samples=n_samples, seed=int(ucfg.get("seed", 1))
            ).items()
        },
    )
    with paper_style():
        fig02 = _fig_stance(
            gait, kin.internal_rotation_deg, kin.adduction_deg, bands, figs
        )
        plt.close("all")
    meas_ir = gait["internal_rotation_deg"].to_numpy()
    meas_add = gait["adduction_deg"].to_numpy()
    mod_ir = kin.internal_rotation_deg
    mod_add = kin.adduction_deg
    k_peak = int(np.argmax(flex[gait["gait_cycle_pct"].to_numpy() <= 25.0]))

    def rng_(a):
        return float(np.nanmax(a) - np.nanmin(a))

    def corr(a, b):
        ok = np.isfinite(a) & np.isfinite(b)
        return float(np.corrcoef(a[ok], b[ok])[0, 1]) if ok.sum() > 2 else float("nan")

    stance = {
        "frames": len(flex),
        "frames_converged": int(kin.converged.sum()),
        "frames_stable": int(kin.stable.sum()),
        "flexion_range_deg": [float(flex.min()), float(flex.max())],
        "ir_excursion_model_deg": rng_(mod_ir),
        "ir_excursion_invivo_deg": rng_(meas_ir),
        "add_excursion_model_deg": rng_(mod_add),
        "add_excursion_invivo_deg": rng_(meas_add),
        "ir_loading_model_deg": float(mod_ir[k_peak] - mod_ir[0]),
        "ir_loading_invivo_deg": float(meas_ir[k_peak] - meas_ir[0]),
        "add_loading_model_deg": float(mod_add[k_peak] - mod_add[0]),
        "add_loading_invivo_deg": float(meas_add[k_peak] - meas_add[0]),
        "loading_flexion_deg": float(flex[k_peak] - flex[0]),
        "ir_corr": corr(mod_ir, meas_ir),
        "add_corr": corr(mod_add, meas_add),
        "ir_rms_excursion_diff_deg": float(
            np.sqrt(np.nanmean(((mod_ir - mod_ir[0]) - (meas_ir - meas_ir[0])) ** 2))
        ),
        "add_rms_excursion_diff_deg": float(
            np.sqrt(np.nanmean(((mod_add - mod_add[0]) - (meas_add - meas_add[0])) ** 2))
        ),
        "ir_sd_mean_deg": float(np.mean(gait["sd_internal_rotation_deg"])),
        "band_ir_max_width_deg": _band_max_width(bands, "internal_rotation_deg"),
        "band_add_max_width_deg": _band_max_width(bands, "adduction_deg"),
        "band_samples_solved": bands["n_solved"],
        "band_samples": bands["n_samples"],
    }
    # ---- 3. the ten-parameter study ---------------------------------------------------
    say("3/7 ten-parameter one-at-a-time study (figures 3-12)")
    ocfg = cfg.get("oat", {})
    params = ocfg.get("parameters", TEN)
    levels = int(ocfg.get("levels", 11))
    d_mm = float(ocfg.get("delta_mm", 2.5))
    d_deg = float(ocfg.get("delta_deg", 10.0))
    oat_flex = ocfg.get("flexion_range_deg", [0, 60, 1])
    study_dict = {
        "name": f"{name}_oat",
        "seed": int(cfg.get("seed", 0)),
        "model": {"file": str((out / "model.toml").resolve())},
        "flexion": {"range_deg": oat_flex},
        "design": {"kind": "oat"},
        "parameters": {
            p: {"delta": d_deg if p.endswith("_deg") else d_mm, "levels": levels}
            for p in params
        },
        "report": {
            "meniscus_flexion_deg": float(
                cfg.get("meniscus", {}).get("flexion_deg", 11.459)
            )
        },
    }
    try:
        spec = study_from_dict(study_dict, src=f"{path} [oat]")
    except ValueError as exc:
        raise PaperStudyError(str(exc)) from None
    res = run_study(spec, output=out / "oat", progress=progress)
    fig_names = [
        f"fig03_12_oat_{o}.{e}"
        for o in ("internal_rotation", "adduction")
        for e in ("png", "pdf")
    ]
    if res.batches_run == 0 and all((out / f).is_file() for f in fig_names):
        written = {}  # nothing new: the figures already show these results
    else:
        written = plot_study(out / "oat")
    from condyle.study import load_results

    df = load_results(
        out / "oat",
        columns=[
            "case_id",
            "varied_parameter",
            "level",
            "flexion_deg",
            "internal_rotation_deg",
            "adduction_deg",
            "converged",
            "status",
        ]
        + [f"param_{p}" for p in params],
    )
    effect = []
    for p in params:
        sub = df[df["varied_parameter"] == p]
        piv = sub.pivot_table(
            index="flexion_deg", columns="level", values="internal_rotation_deg"
        )
        piv_a = sub.pivot_table(
            index="flexion_deg", columns="level", values="adduction_deg"
        )
        spread = piv.max(axis=1) - piv.min(axis=1)
        spread_a = piv_a.max(axis=1) - piv_a.min(axis=1)
        fails = sub[~sub["converged"]]
        first_fail = (
            (
                f"{fails['flexion_deg'].min():g} deg ({fails['status'].iloc[0]}) "
                f"at {p} = "
                + ", ".join(f"{v:.3g}" for v in sorted(fails[f"param_{p}"].unique()))
            )
            if len(fails)
            else ""
        )
        effect.append(
            {
                "parameter": p,
                "ir_spread_max_deg": float(spread.max()),
                "ir_spread_at_flexion_deg": float(spread.idxmax()),
                "add_spread_max_deg": float(spread_a.max()),
                "frames_failed": int((~sub["converged"]).sum()),
                "failure": first_fail,
            }
        )
    effect = pd.DataFrame(effect).sort_values("ir_spread_max_deg", ascending=False)
    effect.to_csv(out / "oat_effects.csv", index=False)
    for k in ("oat_internal_rotation_deg", "oat_adduction_deg"):
        for src in written.get(k, []):
            dst = out / ("fig03_12_" + src.name)
            dst.write_bytes(src.read_bytes())
    # ---- 4. meniscus displacement ----------------------------------------------------
    say("4/7 meniscus displacement at the paper's flexion (figure 13)")
    from condyle.study.report import plot_meniscus

    mf = float(cfg.get("meniscus", {}).get("flexion_deg", 11.459))
    mpath = np.linspace(0.0, mf, max(2, math.ceil(mf) + 1))
    mk = solve(model, mpath)
    rows = []
    for k_, h in enumerate(
        ("medial_anterior", "medial_posterior", "lateral_anterior", "lateral_posterior")
    ):
        p = model.horns[h]
        d1 = mk.meniscus_displacement_mm[-1, k_]
        d0 = mk.meniscus_displacement_mm[0, k_]
        rows.append(
            {
                "horn": h,
                "flexion_deg": mf,
                "x_mm": p.x_mm,
                "y_mm": p.y_mm,
                "z_mm": p.z_mm,
                "baseline_dx_mm": d1[0],
                "baseline_dy_mm": d1[1],
                "baseline_dz_mm": d1[2],
                "baseline_change_dx_mm": d1[0] - d0[0],
                "mean_dx_mm": d1[0],
                "mean_dy_mm": d1[1],
                "mean_dz_mm": d1[2],
                "mean_change_dx_mm": d1[0] - d0[0],
                "force_n": mk.contact_forces_n[-1, k_],
                "n_cases": 1,
            }
        )
    men = pd.DataFrame(rows)
    men.to_csv(out / "meniscus.csv", index=False)
    with paper_style():
        fig = plot_meniscus(men)
        fig13 = _save(fig, figs, "fig13_meniscus")
        plt.close(fig)
    # ---- 5. calibration ---------------------------------------------------------------
    ccfg = cfg.get("calibration", {})
    cal = None
    reused_cal = False
    if ccfg:
        say("5/7 calibration of condyle parameters to the in-vivo rotation")
        cparams = ccfg.get("parameters", {"lateral.xc_mm": 2.0, "medial.xc_mm": 2.0})
        flat = model.to_flat_dict()
        bounds = {
            p: (float(flat[p]) - float(dv), float(flat[p]) + float(dv))
            for p, dv in cparams.items()
        }
        outputs = tuple(ccfg.get("outputs", ["internal_rotation_deg"]))
        target = {"internal_rotation_deg": meas_ir, "adduction_deg": meas_add}
        ckey = _sha(gkey, overrides, flex.tolist(), bounds, outputs, "v2")

        def do_cal():
            r = calibrate(model, flex, target, bounds, outputs=outputs)
            return {
                "names": list(r.names),
                "initial": r.initial.tolist(),
                "fitted": r.fitted.tolist(),
                "stderr": r.stderr.tolist(),
                "rms_initial_deg": r.rms_initial_deg,
                "rms_deg": r.rms_deg,
                "success": r.success,
                "message": r.message,
                "n_evaluations": r.n_evaluations,
                "at_bound": list(r.at_bound),
                "notes": list(r.notes),
                "bounds": [list(bounds[n]) for n in r.names],
                "outputs": list(outputs),
                "initial_curve": {
                    k: np.asarray(v).tolist() for k, v in r.model_initial.items()
                },
                "fitted_curve": {
                    k: np.asarray(v).tolist() for k, v in r.model_fitted.items()
                },
            }

        cal, reused_cal = _cached(out, "calibration", ckey, do_cal)
        with paper_style():
            fig = plt.figure(figsize=(11, 4.2), layout="constrained")
            axes = fig.subplots(1, 2)
            for ax, o in zip(
                axes, ("internal_rotation_deg", "adduction_deg"), strict=True
            ):
                meas = target[o]
                ax.plot(
                    flex, meas - np.mean(meas), "-", color="0.2", label="in vivo mean"
                )
                for lab, key, col in (
                    ("model before", "initial_curve", "#1f4e79"),
                    ("model after", "fitted_curve", "#c0392b"),
                ):
                    cv = np.asarray(cal[key][o], dtype=float)
                    ax.plot(flex, cv - np.nanmean(cv), "-", color=col, label=lab)
                ax.set_xlabel("knee flexion (deg)")
                ax.set_ylabel(
                    f"{o.replace('_deg', '').replace('_', ' ')} minus its mean (deg)"
                )
                ax.set_title(
                    ("fitted: " if o in outputs else "not fitted: ")
                    + o.replace("_deg", "").replace("_", " ")
                )
                ax.legend(fontsize=7)
            figc = _save(fig, figs, "fig_calibration")
            plt.close(fig)
    else:
        figc = None
    # ---- 6. report ---------------------------------------------------------------------
    say("6/7 report")
    seconds = time.perf_counter() - t_start
    summary = {
        "stance": stance,
        "oat_effects": effect.to_dict(orient="records"),
        "meniscus": men.to_dict(orient="records"),
        "calibration": cal,
        "geometry": {
            k: {
                f: getattr(v, f)
                for f in (
                    "a_mm",
                    "b_mm",
                    "xc_mm",
                    "yc_mm",
                    "theta_deg",
                    "plane_z_mm",
                    "posterior_radius_mm",
                    "c_mm",
                    "rms_mm",
                    "se_a_mm",
                    "se_b_mm",
                    "short_arc",
                )
            }
            for k, v in geometry.condyles.items()
        },
        "horn_method": geometry.horn_method,
        "seconds": seconds,
        "oat_cases": res.n_cases,
        "oat_batches_skipped": res.batches_skipped,
        "reused": {
            "geometry": reuse,
            "uncertainty": reused_bands,
            "oat_batches": f"{res.batches_skipped} of {res.n_batches}",
            "calibration": reused_cal,
        },
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_jsonable))
    report = _report(
        name,
        path,
        geometry,
        model,
        stance,
        effect,
        men,
        cal,
        fig02,
        fig13,
        figc,
        spec,
        res,
        seconds,
    )
    (out / "report.md").write_text(report)
    say(f"7/7 done: {out / 'report.md'}")
    return {"folder": out, "report": out / "report.md", "summary": summary}


def _f(x, nd=2):
    return (
        "n/a"
        if x is None or (isinstance(x, float) and not math.isfinite(x))
        else f"{x:.{nd}f}"
    )


def _report(
    name,
    path,
    geometry,
    model,
    st,
    effect,
    men,
    cal,
    fig02,
    fig13,
    figc,
    spec,
    res,
    seconds,
) -> str:
    L = []
    L.append(
        f"# {name}: paper 001's knee-model study, reproduced from the shipped meshes\n"
    )
    L.append(
        f"Generated by `condyle run {path}` in {seconds:.1f} s. Every number below is "
        "computed by this run; figures are in this folder (PNG and PDF).\n"
    )
    L.append("## 1. Condyle geometry (paper figure 1)\n")
    L.append(
        f"Meshes: `{geometry.sources.get('femur')}`, `{geometry.sources.get('tibia')}` "
        f"({geometry.side} knee{', side inferred' if geometry.side_inferred else ''}). "
        "Each condyle's sagittal profile (polar angle -20..120 deg about its "
        "flexion-facet circle) was fitted with an orthogonal-distance ellipse.\n"
    )
    L.append(
        "| condyle | a (mm) | b (mm) | xc (mm) | yc (mm) | theta (deg) | plane z (mm) | "
        "flexion-facet r (mm) | c (mm) | rms (mm) |"
    )
    L.append("|---|---|---|---|---|---|---|---|---|---|")
    for k, c in geometry.condyles.items():
        L.append(
            f"| {k} | {c.a_mm:.2f} +- {c.se_a_mm:.2f} | {c.b_mm:.2f} +- {c.se_b_mm:.2f} | "
            f"{c.xc_mm:.2f} | {c.yc_mm:.2f} | {c.theta_deg:.1f} | {c.plane_z_mm:.1f} | "
            f"{c.posterior_radius_mm:.1f} | {c.c_mm:.1f} | {c.rms_mm:.3f} |"
        )
    L.append(
        "\nPublished flexion-facet radii are about 19-23 mm "
        "(`condyle_geometry_literature.csv`). Tibial contact points: "
        f"{geometry.horn_method}.\n"
    )
    L.append("![figure 1](fig01_condyles.png)\n")
    L.append("## 2. Stance phase against in-vivo kinematics (paper figure 2)\n")
    L.append(
        "Paper 001 compared its model with Lafortune et al.'s bone-pin data, which we do "
        "not have. We impose the mean stance-phase flexion of Gray et al. (2019, mobile "
        "biplane X-ray, healthy adults walking; `studies/data/`) and compare the "
        "predicted internal rotation and adduction with their mean +- SD, as changes "
        "from heel strike (the two use different anatomical frames, so only changes "
        "are comparable).\n"
    )
    L.append(
        f"- Frames: {st['frames']} (flexion {st['flexion_range_deg'][0]:.1f}-"
        f"{st['flexion_range_deg'][1]:.1f} deg); converged {st['frames_converged']}, "
        f"stable {st['frames_stable']}."
    )
    L.append(
        f"- Internal/external rotation excursion over stance: model "
        f"**{_f(st['ir_excursion_model_deg'])} deg**, in vivo "
        f"**{_f(st['ir_excursion_invivo_deg'])} deg** (mean curve; the between-subject "
        f"SD is {_f(st['ir_sd_mean_deg'])} deg on average)."
    )
    L.append(
        f"- Loading response (heel strike to peak stance flexion, "
        f"{_f(st['loading_flexion_deg'], 1)} deg of flexion): internal rotation model "
        f"{_f(st['ir_loading_model_deg'])} deg vs in vivo {_f(st['ir_loading_invivo_deg'])}"
        f" deg; adduction model {_f(st['add_loading_model_deg'])} deg vs in vivo "
        f"{_f(st['add_loading_invivo_deg'])} deg."
    )
    L.append(
        f"- Adduction excursion: model **{_f(st['add_excursion_model_deg'])} deg**, in "
        f"vivo **{_f(st['add_excursion_invivo_deg'])} deg**."
    )
    L.append(
        f"- Shape of the curves: correlation model vs in vivo over stance "
        f"{_f(st['ir_corr'])} (rotation), {_f(st['add_corr'])} (adduction); RMS "
        f"difference of the excursion curves {_f(st['ir_rms_excursion_diff_deg'])} deg "
        f"(rotation), {_f(st['add_rms_excursion_diff_deg'])} deg (adduction)."
    )
    L.append(
        f"- What the measured geometry can determine: propagating the covariance of "
        f"the condyle fits ({st['band_samples_solved']} of {st['band_samples']} samples "
        f"solved), the 95% band of the model's rotation is at most "
        f"{_f(st['band_ir_max_width_deg'], 3)} deg wide and of its adduction "
        f"{_f(st['band_add_max_width_deg'], 3)} deg: the fits' uncertainty is far "
        "smaller than the model-measurement differences, which therefore come from the "
        "model (four point contacts, no ligaments or muscles) and from comparing one "
        "knee with a cohort mean, not from the ellipse fits."
    )
    verdict_ir = st["ir_excursion_model_deg"] / max(st["ir_excursion_invivo_deg"], 1e-9)
    L.append(
        f"\nVerdict: the model's rotation excursion is {verdict_ir:.2f} times the "
        "in-vivo mean excursion"
        + (
            " and the curves move in the same direction"
            if st["ir_corr"] > 0
            else " and the curves do NOT follow the in-vivo pattern "
            "(negative correlation)"
        )
        + ". The paper's statement that its model 'approximated the average secondary "
        "motion patterns' is checked here against different in-vivo data and a "
        "different knee; the numbers above are what this model gives.\n"
    )
    L.append(f"![figure 2]({fig02})\n")
    L.append("## 3. Ten-parameter study (paper figures 3-12)\n")
    L.append(
        f"{spec.design} design: {len(spec.parameters)} parameters x "
        f"{len(spec.parameters[0].levels)} levels + baseline = {res.n_cases} cases, "
        f"flexion {spec.flexion_deg[0]:g}-{spec.flexion_deg[-1]:g} deg. Semi-axes and "
        "centres varied by +-2.5 mm, rotations by +-10 deg (the paper gives no numeric "
        "ranges).\n"
    )
    L.append(
        "| parameter | largest spread of internal rotation across levels (deg) | "
        "at flexion (deg) | largest spread of adduction (deg) | failed frames |"
    )
    L.append("|---|---|---|---|---|")
    for _, r in effect.iterrows():
        L.append(
            f"| {r['parameter']} | {r['ir_spread_max_deg']:.2f} | "
            f"{r['ir_spread_at_flexion_deg']:.0f} | {r['add_spread_max_deg']:.2f} | "
            f"{r['frames_failed']}{' (' + r['failure'] + ')' if r['failure'] else ''} |"
        )
    top = effect.iloc[0]
    L.append(
        f"\nThe parameter that moves internal rotation most is **{top['parameter']}** "
        f"({top['ir_spread_max_deg']:.2f} deg across its levels). Paper 001 states that "
        "the anterior-posterior (x) centre has the largest effect; here the x centres "
        "rank "
        + ", ".join(
            f"{p}: {list(effect['parameter']).index(p) + 1}"
            for p in ("lateral.xc_mm", "medial.xc_mm")
            if p in list(effect["parameter"])
        )
        + " of "
        + str(len(effect))
        + ". Frames that failed (no equilibrium: the "
        "four-contact branch folds) are listed above and are gaps in the figures.\n"
    )
    eff = effect.set_index("parameter")
    twins = [
        q
        for q in ("xc_mm", "yc_mm")
        if f"lateral.{q}" in eff.index
        and f"medial.{q}" in eff.index
        and abs(
            eff.loc[f"lateral.{q}", "ir_spread_max_deg"]
            - eff.loc[f"medial.{q}", "ir_spread_max_deg"]
        )
        < 1e-6 * max(1.0, eff.loc[f"lateral.{q}", "ir_spread_max_deg"])
    ]
    if twins:
        L.append(
            "The lateral and medial "
            + " and ".join(q.split("_")[0] for q in twins)
            + " centres have identical effects, to solver precision. This is a property "
            "of the model, not a coincidence: moving one condyle's centre by +d is the "
            "same as moving the other's by -d and translating the whole femur by +d, and "
            "the femur's translations are free secondary motions. Only the relative "
            "position of the two condyles moves the rotations, so the paper's figures for "
            "the medial and lateral centres must mirror each other.\n"
        )
    L.append("![internal rotation](fig03_12_oat_internal_rotation.png)\n")
    L.append("![adduction](fig03_12_oat_adduction.png)\n")
    L.append("## 4. Meniscus displacement (paper figure 13)\n")
    f_m = men["flexion_deg"].iloc[0]
    L.append(
        f"Displacement of each meniscal point in the plane of the plateau at "
        f"{f_m:g} deg of flexion (model default meniscus stiffness 1000 N/mm per "
        "direction, a modelling choice; the paper gives none):\n"
    )
    L.append(
        "| horn | AP (mm, + anterior) | ML (mm, + right) | change in AP from 0 deg (mm) "
        "| contact force (N) |"
    )
    L.append("|---|---|---|---|---|")
    for _, r in men.iterrows():
        L.append(
            f"| {r['horn']} | {r['baseline_dx_mm']:+.3f} | {r['baseline_dz_mm']:+.3f} | "
            f"{r['baseline_change_dx_mm']:+.3f} | {r['force_n']:.0f} |"
        )
    ant = men[men["horn"].str.endswith("anterior")]["baseline_dx_mm"].abs().mean()
    post = men[men["horn"].str.endswith("posterior")]["baseline_dx_mm"].abs().mean()
    L.append(
        f"\nMean AP displacement magnitude: anterior horns {ant:.3f} mm, posterior horns "
        f"{post:.3f} mm. Paper 001 reports that the posterior horns move less than the "
        "anterior ones: "
        + (
            "consistent here."
            if post < ant
            else "not reproduced here (the posterior horns move as much or more)."
        )
        + " Displacements scale with the assumed "
        "compliance (1/1000 mm/N) and the contact forces.\n"
    )
    L.append(f"![figure 13]({fig13})\n")
    if cal is not None:
        L.append("## 5. Calibration to the in-vivo rotation\n")
        L.append(
            "Paper 001 claims inter-individual differences follow from condylar shape. "
            "Fitting condyle parameters (bounded) so that the model's "
            + ", ".join(cal["outputs"])
            + " pattern matches the in-vivo mean "
            "(offsets free):\n"
        )
        L.append("| parameter | initial | bounds | fitted +- SE |")
        L.append("|---|---|---|---|")
        for n, a, b, s, bd, lim in zip(
            cal["names"],
            cal["initial"],
            cal["fitted"],
            cal["stderr"],
            cal["at_bound"],
            cal["bounds"],
            strict=True,
        ):
            se_txt = "at a bound" if bd else _f(s, 3)
            L.append(
                f"| {n} | {a:.3f} | {lim[0]:.2f}..{lim[1]:.2f} | {b:.3f} +- {se_txt} |"
            )
        gain = 1.0 - cal["rms_deg"] / max(cal["rms_initial_deg"], 1e-12)
        L.append(
            f"\nRMS residual (offsets removed) {cal['rms_initial_deg']:.3f} deg before, "
            f"{cal['rms_deg']:.3f} deg after, {100 * gain:.0f}% lower "
            f"({cal['n_evaluations']} model solves; {cal['message']}). The SEs treat the "
            "residuals as independent, which a smooth curve is not: read them as lower "
            "bounds."
        )
        for note in cal["notes"]:
            L.append(f"- {note}")
        n_b = sum(cal["at_bound"])
        L.append(
            "\nVerdict: "
            + (
                f"{n_b} of {len(cal['names'])} parameters ran to their bounds, so "
                "within these anatomically plausible ranges the condyle shape does not "
                "reproduce the in-vivo pattern; the remaining residual is model error "
                "(or this knee differs from the cohort mean)."
                if n_b
                else "every parameter ended inside its bounds; the residual left is "
                "what shape changes of this size cannot explain."
            )
            + "\n"
        )
        L.append(f"![calibration]({figc})\n")
    L.append("## Notes\n")
    L.append(
        "- Model: four point contacts on elastic menisci (1000 N/mm), a 200 N/mm "
        "mediolateral restraint, 700 N compression along the tibial axis, no ligaments "
        "or muscles (as paper 001). Quasi-static: the same flexion gives the same pose "
        "whether the knee flexes or extends, so this model cannot show the "
        "flexion/extension difference the paper attributes to elasticity."
    )
    L.append(
        "- Every frame's status, stability and solver residual are in "
        "`stance_kinematics.csv` and `oat/parts/*.parquet`."
    )
    return "\n".join(L) + "\n"
