"""The stages of the paper study, one function each (see :mod:`condyle.paper`).

Each stage takes the validated :class:`~condyle.paper.config.PaperConfig`, what the
earlier stages produced and the output folder; it writes its own tables and figures and
returns a small record of what it computed. Expensive stages go through the one
:class:`~condyle.paper.cache.StageCache`; the parameter study resumes through
:mod:`condyle.study`.
"""

from __future__ import annotations

import logging
import math
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from condyle.paper.cache import StageCache
from condyle.paper.config import PaperConfig, PaperStudyError
from condyle.paper.gait import load_gait, stance_metrics
from condyle.plots.output import figure_session, save_figure

__all__ = [
    "GeometryStage",
    "OatStage",
    "StanceStage",
    "stage_calibration",
    "stage_geometry",
    "stage_meniscus",
    "stage_oat",
    "stage_stance",
    "stage_uncertainty",
]

log = logging.getLogger(__name__)
PAPER_FORMATS = ("png", "pdf")
GEOMETRY_FIELDS = (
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


def _save(fig, out: Path, stem: str) -> str:
    save_figure(fig, out / stem, formats=PAPER_FORMATS)
    return f"{stem}.png"


# ---------------------------------------------------------------------- 1. geometry
@dataclass(frozen=True)
class GeometryStage:
    """The extracted knee, the model built from it, its cache key, whether reused."""

    geometry: object  # KneeGeometry
    model: object  # KneeModel
    key: str
    reused: bool


def stage_geometry(cfg: PaperConfig, out: Path, cache: StageCache) -> GeometryStage:
    """Condyle profiles, ellipse fits and horn points from the meshes (figure 1), and the
    knee model (with the file's ``[model]`` overrides), written to ``model.toml``."""
    from condyle.anatomy import AnatomyError, KneeGeometry, extract_knee
    from condyle.model import model_from_geometry, save_model
    from condyle.plots.anatomy import plot_knee_geometry

    key = cache.key(cfg.femur, cfg.tibia, *(cfg.menisci or ()), cfg.side, 1)
    cached = cache.load("geometry", key)
    fig_done = (out / "fig01_condyles.png").is_file()
    if cached is not None and fig_done:
        geometry = KneeGeometry.from_dict(cached)
    else:
        try:
            geometry, extras = extract_knee(
                cfg.femur,
                cfg.tibia,
                menisci=cfg.menisci,
                side=cfg.side,
                return_profiles=True,
            )
        except (AnatomyError, ValueError) as exc:
            raise PaperStudyError(f"knee extraction failed: {exc}") from None
        cache.store("geometry", key, geometry.to_dict())
        with figure_session():
            fig = plot_knee_geometry(geometry, extras)
            fig.suptitle(
                "Figure 1: sagittal condyle profiles with their least-squares "
                "ellipses, and the tibial contact points"
            )
            _save(fig, out, "fig01_condyles")
    geometry.to_json(out / "geometry.json")
    model = model_from_geometry(geometry, name=cfg.name)
    if cfg.model_overrides:
        try:
            model = model.with_params(**cfg.model_overrides)
        except ValueError as exc:
            raise PaperStudyError(f"[model]: {exc}") from None
    save_model(model, out / "model.toml")
    return GeometryStage(geometry, model, key, cached is not None and fig_done)


# ------------------------------------------------------------------------ 2. stance
@dataclass(frozen=True)
class StanceStage:
    """The in-vivo stance table, the model solved along its flexion, the metrics."""

    gait: object  # DataFrame
    flexion_deg: np.ndarray
    kinematics: object  # Kinematics
    metrics: dict


def stage_stance(cfg: PaperConfig, model, out: Path) -> StanceStage:
    """Solve the model along the in-vivo stance flexion (``stance_kinematics.csv``) and
    compare it with the in-vivo rotation and adduction."""
    from condyle.solver import solve

    gait = load_gait(cfg.gait_file, cfg.stance_end_pct)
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
    return StanceStage(gait, flex, kin, stance_metrics(gait, kin))


def _band_max_width(bands: dict, key: str) -> float | None:
    """Largest width of the (low, mid, high) band ``bands[key]`` (None without one)."""
    if bands.get(key) is None:
        return None
    b = np.asarray(bands[key])
    return float(np.max(b[2] - b[0]))


def stage_uncertainty(
    cfg: PaperConfig,
    geo: GeometryStage,
    stance: StanceStage,
    out: Path,
    cache: StageCache,
) -> tuple[dict, bool]:
    """Bands of the stance curves from the condyle fits' covariances (figure 2 is drawn
    with them); adds the band widths to ``stance.metrics``. Returns (bands, reused)."""
    from condyle.calibration import propagate_fit_uncertainty
    from condyle.plots.paper import plot_stance_vs_in_vivo

    n, seed = cfg.uncertainty_samples, cfg.uncertainty_seed
    key = cache.key(geo.key, cfg.model_overrides, stance.flexion_deg.tolist(), n, seed)

    def compute() -> dict:
        bands = propagate_fit_uncertainty(
            geo.model, geo.geometry, stance.flexion_deg, n_samples=n, seed=seed
        )
        return {
            k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in bands.items()
        }

    bands, reused = cache.get("uncertainty", key, compute)
    kin = stance.kinematics
    with figure_session():
        fig = plot_stance_vs_in_vivo(
            stance.gait,
            {
                "internal_rotation_deg": kin.internal_rotation_deg,
                "adduction_deg": kin.adduction_deg,
            },
            bands,
        )
        _save(fig, out, "fig02_stance_vs_in_vivo")
    stance.metrics.update(
        {
            "band_ir_max_width_deg": _band_max_width(bands, "internal_rotation_deg"),
            "band_add_max_width_deg": _band_max_width(bands, "adduction_deg"),
            "band_samples_solved": bands["n_solved"],
            "band_samples": bands["n_samples"],
        }
    )
    return bands, reused


# --------------------------------------------------------------------------- 3. OAT
@dataclass(frozen=True)
class OatStage:
    """The one-at-a-time study: its spec, what the runner did, the effects table."""

    spec: object  # StudySpec
    result: object  # StudyResult
    effects: object  # DataFrame, sorted by the rotation effect


OAT_FIGURES = ("oat_internal_rotation_deg", "oat_adduction_deg")


def _oat_spec(cfg: PaperConfig, model):
    from condyle.study import study_from_dict

    o = cfg.oat
    d = {
        "name": f"{cfg.name}_oat",
        "seed": cfg.seed,
        "flexion": {"range_deg": list(o.flexion_range_deg)},
        "design": {"kind": "oat"},
        "parameters": {
            p: {"delta": o.delta_of(p), "levels": o.levels} for p in o.parameters
        },
        "report": {"meniscus_flexion_deg": cfg.meniscus_flexion_deg},
    }
    try:
        return study_from_dict(d, src=f"{cfg.source} [oat]", model=model)
    except ValueError as exc:
        raise PaperStudyError(str(exc)) from None


def _fresh_study_folder(folder: Path, spec) -> None:
    """The paper study owns its OAT folder: one holding another study or results of
    another code version is replaced (not mixed, not refused)."""
    import json

    from condyle._provenance import code_version

    man = folder / "manifest.json"
    if not man.is_file():
        return
    try:
        old = json.loads(man.read_text())
    except json.JSONDecodeError:
        old = {}
    if old.get("study_hash") != spec.study_hash() or old.get("code_version") != (
        code_version()
    ):
        log.info("%s: results of another study or code version; recomputing", folder)
        shutil.rmtree(folder)


def oat_effects(df, params) -> object:
    """Per parameter: the largest spread of rotation and adduction across its levels,
    where it happens, and the frames that failed (first failure described)."""
    import pandas as pd

    rows = []
    for p in params:
        sub = df[df["varied_parameter"] == p]
        spread = {}
        for out in ("internal_rotation_deg", "adduction_deg"):
            piv = sub.pivot_table(index="flexion_deg", columns="level", values=out)
            spread[out] = piv.max(axis=1) - piv.min(axis=1)
        fails = sub[~sub["converged"]]
        first_fail = (
            f"{fails['flexion_deg'].min():g} deg ({fails['status'].iloc[0]}) at {p} = "
            + ", ".join(f"{v:.3g}" for v in sorted(fails[f"param_{p}"].unique()))
            if len(fails)
            else ""
        )
        rows.append(
            {
                "parameter": p,
                "ir_spread_max_deg": float(spread["internal_rotation_deg"].max()),
                "ir_spread_at_flexion_deg": float(
                    spread["internal_rotation_deg"].idxmax()
                ),
                "add_spread_max_deg": float(spread["adduction_deg"].max()),
                "frames_failed": int((~sub["converged"]).sum()),
                "failure": first_fail,
            }
        )
    # largest effect first; effects equal to 1e-9 deg (the two centres' x, which are
    # one femur translation) in the order of the parameters, not of rounding noise
    table = pd.DataFrame(rows)
    key = -table["ir_spread_max_deg"].round(9)
    order = sorted(range(len(table)), key=lambda i: (key.iloc[i], i))
    return table.iloc[order].reset_index(drop=True)


def stage_oat(
    cfg: PaperConfig, model, out: Path, progress: bool, mode: str = ""
) -> OatStage:
    """The ten-parameter one-at-a-time study (figures 3-12, ``oat_effects.csv``), built in
    memory from the model and run (or resumed) in ``out/oat``. ``mode`` (e.g.
    ``"ligament"``): the same study of another model, in ``out/oat_<mode>`` with
    ``oat_effects_<mode>.csv`` and without the paper's figures."""
    from condyle.study import plot_study, run_study

    tail = f"_{mode}" if mode else ""
    spec = _oat_spec(cfg, model)
    folder = out / f"oat{tail}"
    _fresh_study_folder(folder, spec)
    res = run_study(spec, output=folder, progress=progress)
    names = [f"fig03_12_{o}.{e}" for o in OAT_FIGURES for e in PAPER_FORMATS]
    if not mode and (res.batches_run or not all((out / f).is_file() for f in names)):
        for k, paths in plot_study(folder).items():
            if k in OAT_FIGURES:
                for src in paths:
                    (out / ("fig03_12_" + src.name)).write_bytes(src.read_bytes())
    effects = study_oat_effects(folder, cfg.oat.parameters)
    effects.to_csv(out / f"oat_effects{tail}.csv", index=False)
    return OatStage(spec, res, effects)


OAT_COLUMNS = ("case_id", "varied_parameter", "level", "flexion_deg")
OAT_COLUMNS += ("internal_rotation_deg", "adduction_deg", "converged", "status")


def study_oat_effects(folder: Path, parameters) -> object:
    """:func:`oat_effects` of the one-at-a-time study in ``folder`` (either mode)."""
    from condyle.study import load_results

    params = list(parameters)
    cols = [*OAT_COLUMNS, *(f"param_{p}" for p in params)]
    return oat_effects(load_results(folder, columns=cols), params)


# ---------------------------------------------------------------------- 4. meniscus
def stage_meniscus(cfg: PaperConfig, model, out: Path):
    """Horn displacements at the paper's flexion (figure 13, ``meniscus.csv``)."""
    import pandas as pd

    from condyle.model.model import HORN_NAMES
    from condyle.solver import solve
    from condyle.study.report import plot_meniscus

    mf = cfg.meniscus_flexion_deg
    mk = solve(model, np.linspace(0.0, mf, max(2, math.ceil(mf) + 1)))
    rows = []
    for k, h in enumerate(HORN_NAMES):
        p = model.horns[h]
        d1 = mk.meniscus_displacement_mm[-1, k]
        d0 = mk.meniscus_displacement_mm[0, k]
        row = {"horn": h, "flexion_deg": mf, "x_mm": p.x_mm, "y_mm": p.y_mm}
        row["z_mm"] = p.z_mm
        for prefix in ("baseline", "mean"):  # one model: the mean of one case
            row.update({f"{prefix}_d{ax}_mm": d1[i] for i, ax in enumerate("xyz")})
            row[f"{prefix}_change_dx_mm"] = d1[0] - d0[0]
        row["force_n"] = mk.contact_forces_n[-1, k]
        row["n_cases"] = 1
        rows.append(row)
    men = pd.DataFrame(rows)
    men.to_csv(out / "meniscus.csv", index=False)
    with figure_session():
        _save(plot_meniscus(men), out, "fig13_meniscus")
    return men


# ------------------------------------------------------------------- 5. calibration
def _calibration_record(r, bounds: dict, outputs) -> dict:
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
        "initial_curve": {k: np.asarray(v).tolist() for k, v in r.model_initial.items()},
        "fitted_curve": {k: np.asarray(v).tolist() for k, v in r.model_fitted.items()},
    }


def stage_calibration(
    cfg: PaperConfig,
    geo: GeometryStage,
    stance: StanceStage,
    out: Path,
    cache: StageCache,
) -> tuple[dict | None, bool]:
    """Fit condyle parameters to the in-vivo curves (``fig_calibration``); ``(None,
    False)`` when the study file has no ``[calibration]``. Returns (record, reused)."""
    from condyle.calibration import calibrate
    from condyle.plots.paper import plot_calibration

    if cfg.calibration is None:
        return None, False
    flat = geo.model.to_flat_dict()
    bounds = {
        p: (float(flat[p]) - dv, float(flat[p]) + dv)
        for p, dv in cfg.calibration.half_widths.items()
    }
    outputs = cfg.calibration.outputs
    gait = stance.gait
    target = {o: gait[o].to_numpy() for o in ("internal_rotation_deg", "adduction_deg")}
    flex = stance.flexion_deg
    key = cache.key(geo.key, cfg.model_overrides, flex.tolist(), bounds, outputs, "v2")
    cal, reused = cache.get(
        "calibration",
        key,
        lambda: _calibration_record(
            calibrate(geo.model, flex, target, bounds, outputs=outputs), bounds, outputs
        ),
    )
    with figure_session():
        fig = plot_calibration(
            flex, target, cal["initial_curve"], cal["fitted_curve"], outputs
        )
        _save(fig, out, "fig_calibration")
    return cal, reused
