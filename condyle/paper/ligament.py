"""The paper's questions asked of both contact modes, and the cohort of shipped knees.

* :func:`stage_ligament` builds the ligament knee of the study's knee (plateaus fitted to
  its tibia, the Lenhart 2015 bundles transferred by registration,
  :func:`condyle.model.model_from_geometry` with ``contact="ligament"``), then repeats
  on it what the paper study does on the four-horn model: the stance comparison with
  Gray 2019, the one-at-a-time study of the ten ellipse parameters, and the calibration
  of the condyle shape, plus a calibration that may also move ligament slack lengths.
  The ligament knee carries ``[ligament] load_n`` of compression (700 N by default, the
  paper mode's load) so the two modes are compared under the same load.
* :func:`stage_cohort` builds every knee of ``[[cohort.knees]]`` in both modes and solves
  0-120 deg: one table row per knee (ellipses, plateau shapes, registration residuals,
  secondary motions at 30/60/90 deg in each mode) and one figure of all knees' rotation
  curves per mode. A knee that cannot be built gets a row that says why.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from condyle.anatomy import AnatomyError
from condyle.model.model import DEFAULT_LOAD_N
from condyle.paper.cache import StageCache
from condyle.paper.config import PaperConfig, PaperStudyError
from condyle.paper.stages import _save
from condyle.plots.output import figure_session, save_figure
from condyle.solver.outputs import status_names

__all__ = ["CohortStage", "LigamentStage", "stage_cohort", "stage_ligament"]

log = logging.getLogger(__name__)
COHORT_FLEXION = np.arange(0.0, 121.0, 2.0)
COHORT_AT = (30.0, 60.0, 90.0)


def _extract_cached(cache: StageCache, key_parts, **kw):
    from condyle.anatomy import KneeGeometry, extract_knee

    key = cache.key(*key_parts, "ligaments-v1")
    cached = cache.load("ligament_geometry", key)
    if cached is not None:
        return KneeGeometry.from_dict(cached), key
    geo = extract_knee(ligaments="lenhart2015", **kw)
    cache.store("ligament_geometry", key, geo.to_dict())
    return geo, key


# ---------------------------------------------------------------- the study's knee
@dataclass(frozen=True)
class LigamentStage:
    """The ligament knee of the study's knee and the paper's questions asked of it."""

    geometry: object
    model: object
    stance: dict
    effects: object  # DataFrame (condyle.paper.stages.oat_effects)
    calibration: dict | None
    calibration_slack: dict | None
    effects_full: object = None  # the same OAT of the knee with menisci and patella
    calibration_full: dict | None = None  # its condyle-shape calibration


def stage_ligament(cfg: PaperConfig, geo, stance, out: Path, cache: StageCache, progress):
    """See the module docstring; writes ``model_ligament.toml``,
    ``stance_kinematics_ligament.csv``, ``oat_effects_ligament.csv`` and
    ``fig_ligament_*``."""
    from condyle.paper.stages import stage_oat

    lgeo, key, model = _ligament_model(cfg, cache, out)
    metrics = _ligament_stance(model, stance, out)
    # the OAT of the ten ellipse parameters: the paper's stage, of this model
    effects = stage_oat(cfg, model, out, progress, mode="ligament").effects
    effects_full = full = cal_full = None
    if cfg.ligament.full_knee:
        full = _full_model(cfg, model, lgeo, out)
        if full is not None:
            effects_full = stage_oat(
                cfg, full, out, progress, mode="ligament_full"
            ).effects
    cal = cal_slack = None
    if cfg.calibration is not None:
        cal, cal_slack = _ligament_calibrations(cfg, model, stance, key, cache, out)
        if full is not None:
            cal_full, _ = _ligament_calibrations(
                cfg, full, stance, key, cache, out, tags=("shape",), suffix="_full"
            )
    return LigamentStage(
        lgeo, model, metrics, effects, cal, cal_slack, effects_full, cal_full
    )


def _full_model(cfg: PaperConfig, model, lgeo, out: Path):
    """The ligament knee with its load-bearing menisci (mobile) and the Lenhart
    patella, both carried over by registration (``model_ligament_full.toml``); None
    for a left knee, whose patella transfer is not supported (logged)."""
    from condyle.anatomy.bone import load_bone
    from condyle.anatomy.lenhart_model import subject_patella
    from condyle.anatomy.menisci import meniscus_wedges
    from condyle.model import save_model

    if model.side != "right":
        log.info("full ligament knee: a left knee's patella is not transferred; skipped")
        return None
    try:
        wedges, _ = meniscus_wedges(
            model, load_bone(cfg.tibia), tibia_frame=lgeo.tibia_frame
        )
        patella, _ = subject_patella(cfg.femur, cfg.tibia, model)
    except (AnatomyError, ValueError) as exc:
        raise PaperStudyError(f"full ligament knee: {exc}") from None
    full = model.replace(
        wedges=wedges, patella=patella, name=f"{model.name}, menisci and patella"
    )
    save_model(full, out / "model_ligament_full.toml")
    return full


def _ligament_model(cfg: PaperConfig, cache: StageCache, out: Path):
    """The study knee's geometry with the transferred ligaments (cached), and its
    ligament-mode model (``geometry_ligament.json``, ``model_ligament.toml``)."""
    from condyle.anatomy import AnatomyError
    from condyle.model import JointLoad, model_from_geometry, save_model

    try:
        lgeo, key = _extract_cached(
            cache,
            (cfg.femur, cfg.tibia, cfg.side, "detect"),
            femur=cfg.femur,
            tibia=cfg.tibia,
            side=cfg.side,
        )
    except (AnatomyError, ValueError) as exc:
        raise PaperStudyError(f"ligament knee: {exc}") from None
    lgeo.to_json(out / "geometry_ligament.json")
    model = model_from_geometry(
        lgeo,
        contact="ligament",
        name=f"{cfg.name} knee, ligament contact",
        load=JointLoad.compressive(cfg.ligament.load_n),
    )
    save_model(model, out / "model_ligament.toml")
    return lgeo, key, model


def _ligament_stance(model, stance, out: Path) -> dict:
    """The stance solve of the ligament knee against the in-vivo curves
    (``stance_kinematics_ligament.csv``, ``fig_ligament_stance``)."""
    from condyle.paper.gait import stance_metrics
    from condyle.plots.paper import plot_stance_vs_in_vivo
    from condyle.solver import solve

    kin = solve(model, stance.flexion_deg)
    kin.to_dataframe().to_csv(out / "stance_kinematics_ligament.csv", index=False)
    metrics = stance_metrics(stance.gait, kin)
    with figure_session():
        fig = plot_stance_vs_in_vivo(
            stance.gait,
            {
                "internal_rotation_deg": kin.internal_rotation_deg,
                "adduction_deg": kin.adduction_deg,
            },
            None,
        )
        fig.suptitle(
            "Ligament knee: stance-phase kinematics vs in vivo (Gray et al. 2019)"
        )
        _save(fig, out, "fig_ligament_stance")
    return metrics


def _ligament_calibrations(
    cfg: PaperConfig,
    model,
    stance,
    key,
    cache,
    out: Path,
    tags=("shape", "shape_slack"),
    suffix: str = "",
):
    """The calibration of the condyle shape, and of the shape with the ligament
    groups' slack lengths (those of ``tags``; cached; ``fig_ligament_calibration_*``,
    with ``suffix`` for another model of the same knee)."""
    from condyle.calibration import calibrate
    from condyle.paper.stages import _calibration_record
    from condyle.plots.paper import plot_calibration

    lc = cfg.ligament
    gait = stance.gait
    target = {o: gait[o].to_numpy() for o in ("internal_rotation_deg", "adduction_deg")}
    flex = stance.flexion_deg
    flat = model.to_flat_dict()
    outputs = cfg.calibration.outputs
    bounds = {
        p: (float(flat[p]) - dv, float(flat[p]) + dv)
        for p, dv in cfg.calibration.half_widths.items()
    }
    slack = {
        f"ligament_groups.{g}.slack_scale": (1.0 - h, 1.0 + h)
        for g, h in lc.slack_half_widths.items()
    }
    runs = {"shape": bounds, "shape_slack": {**bounds, **slack}}
    recs = {}
    for tag, b in runs.items():
        if tag not in tags or (tag == "shape_slack" and not slack):
            continue
        steps = {p: 0.002 for p in slack} if tag == "shape_slack" else None
        k2 = cache.key(key, lc.load_n, flex.tolist(), b, outputs, tag + suffix, "v1")
        recs[tag], _ = cache.get(
            f"calibration_ligament_{tag}{suffix}",
            k2,
            lambda b=b, steps=steps: _calibration_record(
                calibrate(model, flex, target, b, outputs=outputs, step=steps),
                b,
                outputs,
            ),
        )
        with figure_session():
            fig = plot_calibration(
                flex,
                target,
                recs[tag]["initial_curve"],
                recs[tag]["fitted_curve"],
                outputs,
            )
            _save(fig, out, f"fig_ligament_calibration_{tag}{suffix}")
    return recs.get("shape"), recs.get("shape_slack")


# ---------------------------------------------------------------------- the cohort
def _pictures(model, kin, bones, out: Path, stem: str) -> list[str]:
    """The solved-pose figure and the interactive view of one knee in one mode."""
    from condyle.plots.knee3d import plot_solved_knee, write_knee_html

    with figure_session():
        fig = plot_solved_knee(model, kin, *bones)
        save_figure(fig, out / "knees" / stem, formats=("png",), dpi=110)
    write_knee_html(model, kin, *bones, out / "knees" / f"{stem}.html")
    return [f"knees/{stem}.png", f"knees/{stem}.html"]


@dataclass(frozen=True)
class CohortStage:
    """One row per knee (DataFrame) and the curves per knee and mode."""

    table: object
    curves: dict


def _cohort_models(k, cache: StageCache, load_n: float):
    """(paper model, ligament model, bones ((v, f) femur, (v, f) tibia) in their
    frames, registration dict)."""
    from condyle.anatomy.bone import load_bone
    from condyle.anatomy.lenhart_model import build_lenhart_model
    from condyle.anatomy.mesh import load_mesh
    from condyle.geometry.frames import RigidTransform
    from condyle.model import JointLoad, model_from_geometry, paper_model_from_ligament

    load = JointLoad.compressive(load_n)
    if k.template:
        from condyle._paths import repo_root

        lig = build_lenhart_model(load=load)
        d = repo_root() / "meshes"
        fm = load_mesh(d / "jam_lenhart2015_R_femur_subchondral.ply")
        tm = load_mesh(d / "jam_lenhart2015_R_tibia_bone.ply")
        bones = ((fm.vertices_mm, fm.faces), (tm.vertices_mm, tm.faces))
        return paper_model_from_ligament(lig), lig, bones, {"template": "itself"}
    geo, _ = _extract_cached(
        cache,
        (k.femur, k.tibia, k.side, k.frames),
        femur=k.femur,
        tibia=k.tibia,
        side=k.side,
        frames=k.frames,
    )
    paper = model_from_geometry(geo, name=f"{k.name} (paper)")
    lig = model_from_geometry(
        geo, contact="ligament", name=f"{k.name} (ligament)", load=load
    )
    fm, tm = load_bone(k.femur), load_bone(k.tibia)  # meshes or point clouds
    bones = (
        (RigidTransform.from_matrix(geo.femur_frame).apply(fm.vertices_mm), fm.faces),
        (RigidTransform.from_matrix(geo.tibia_frame).apply(tm.vertices_mm), tm.faces),
    )
    return paper, lig, bones, geo.registration


def _first_failure(kin) -> str:
    """``"<flexion> deg: <status>"`` of the first frame that did not converge to a
    stable equilibrium, or ``""``."""
    bad = np.flatnonzero(~np.asarray(kin.stable, bool))
    if not len(bad):
        return ""
    i = int(bad[0])
    return f"{kin.flexion_deg[i]:.0f} deg: {status_names(kin.status[i : i + 1])[0]}"


def stage_cohort(cfg: PaperConfig, out: Path, cache: StageCache) -> CohortStage | None:
    """See the module docstring; writes ``cohort.csv`` and ``fig_cohort_rotation``."""
    import pandas as pd

    from condyle.anatomy import AnatomyError
    from condyle.solver import solve

    if not cfg.cohort:
        return None
    load_n = cfg.ligament.load_n if cfg.ligament else DEFAULT_LOAD_N
    rows, curves = [], {}
    for k in cfg.cohort:
        row: dict = {"knee": k.name}
        try:
            paper, lig, bones, reg = _cohort_models(k, cache, load_n)
        except (AnatomyError, ValueError, FileNotFoundError) as exc:
            row["error"] = str(exc).split("\n")[0]
            rows.append(row)
            log.warning("cohort %s: %s", k.name, row["error"])
            continue
        row["side"] = lig.side
        for c in ("medial", "lateral"):
            cm = getattr(paper, c)
            row[f"{c}_a_mm"], row[f"{c}_b_mm"] = cm.a_mm, cm.b_mm
            row[f"{c}_theta_deg"] = cm.theta_deg
            pl = lig.plateaus[c]
            row[f"{c}_plateau_sagittal_per_mm"] = pl.curvature_sagittal_per_mm
            row[f"{c}_plateau_frontal_per_mm"] = pl.curvature_frontal_per_mm
            row[f"{c}_plateau_rms_mm"] = pl.rms_mm
        for bone in ("femur", "tibia"):
            r = reg.get(bone) or {}
            row[f"{bone}_registration_rms_mm"] = r.get(
                "rms_mm", 0.0 if k.template else math.nan
            )
            row[f"{bone}_registration_p95_mm"] = r.get(
                "p95_mm", 0.0 if k.template else math.nan
            )
            row[f"{bone}_scale"] = r.get("scale", 1.0 if k.template else math.nan)
        slug = "".join(ch if ch.isalnum() else "_" for ch in k.name.lower()).strip("_")
        row["pictures"] = []
        for mode, m in (("paper", paper), ("ligament", lig)):
            kin = solve(m, COHORT_FLEXION)
            curves[(k.name, mode)] = kin
            row[f"{mode}_frames_ok"] = int(kin.stable.sum())
            row[f"{mode}_first_failure"] = _first_failure(kin)
            if row[f"{mode}_frames_ok"]:  # the views show solved frames only
                row["pictures"] += _pictures(m, kin, bones, out, f"knee_{slug}_{mode}")
            else:
                log.warning(
                    "cohort %s, %s mode: no frame converged (%s)",
                    k.name,
                    mode,
                    row[f"{mode}_first_failure"],
                )
            for f in COHORT_AT:
                i = int(np.argmin(np.abs(COHORT_FLEXION - f)))
                row[f"{mode}_ir_{f:.0f}_deg"] = float(kin.internal_rotation_deg[i])
                row[f"{mode}_add_{f:.0f}_deg"] = float(kin.adduction_deg[i])
        row["error"] = ""
        rows.append(row)
    table = pd.DataFrame(rows)
    table.drop(columns=["pictures"], errors="ignore").to_csv(
        out / "cohort.csv", index=False
    )
    with figure_session():
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(
            1, 2, figsize=(11, 4), sharey=True, constrained_layout=True
        )
        for j, mode in enumerate(("paper", "ligament")):
            for (name, md), kin in curves.items():
                if md == mode:
                    ax[j].plot(kin.flexion_deg, kin.internal_rotation_deg, label=name)
            ax[j].set_title(f"{mode} mode ({load_n:.0f} N)")
            ax[j].set_xlabel("flexion (deg)")
            ax[j].grid(alpha=0.3)
        ax[0].set_ylabel("tibial internal rotation (deg)")
        ax[1].legend(fontsize=8)
        fig.suptitle("Cohort: every shipped knee in both contact modes")
        _save(fig, out, "fig_cohort_rotation")
    return CohortStage(table, curves)


def prefetch_geometries(cfg: PaperConfig, cache: StageCache) -> None:
    """Extract (and cache) the ligament geometries the later stages need: the study's
    knee and every cohort knee. Registration and fits only (no solver kernels), so a
    cold run does this while the solver kernels compile; failures are left for the
    stages to report."""
    from condyle.anatomy import AnatomyError

    jobs = []
    if cfg.ligament is not None:
        jobs.append(
            (
                (cfg.femur, cfg.tibia, cfg.side, "detect"),
                cfg.femur,
                cfg.tibia,
                cfg.side,
                "detect",
            )
        )
    for k in cfg.cohort:
        if not k.template:
            jobs.append(
                ((k.femur, k.tibia, k.side, k.frames), k.femur, k.tibia, k.side, k.frames)
            )
    for parts, femur, tibia, side, frames in jobs:
        kw = {"femur": femur, "tibia": tibia, "side": side}
        if frames != "detect":
            kw["frames"] = frames
        try:
            _extract_cached(cache, parts, **kw)
        except (AnatomyError, ValueError, FileNotFoundError):
            continue
