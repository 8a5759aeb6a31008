"""``condyle run studies/paper.toml``: the orchestrator of the paper study."""

from __future__ import annotations

import json
import logging
import sys
import time
from pathlib import Path
from typing import NamedTuple

from condyle import _coldstart
from condyle._numba import interpreted
from condyle.paper.cache import StageCache, jsonable
from condyle.paper.config import PaperConfig, load_paper_config
from condyle.paper.ligament import prefetch_geometries, stage_cohort, stage_ligament
from condyle.paper.report import PaperSummary, render_report
from condyle.paper.stages import (
    GEOMETRY_FIELDS,
    stage_calibration,
    stage_geometry,
    stage_meniscus,
    stage_oat,
    stage_stance,
    stage_uncertainty,
)
from condyle.paper.walking_stage import stage_walking

__all__ = ["run_paper_study"]

log = logging.getLogger(__name__)


class _Progress:
    """Stage lines with the elapsed time, on stderr (``progress=True``) and the log."""

    def __init__(self, show: bool) -> None:
        self.show = show
        self.t0 = time.perf_counter()

    @property
    def seconds(self) -> float:
        return time.perf_counter() - self.t0

    def __call__(self, msg: str) -> None:
        text = f"[{self.seconds:6.1f} s] {msg}"
        if self.show:
            sys.stderr.write(text + "\n")
            sys.stderr.flush()
        log.info(text)


def _summary_json(s: PaperSummary, reused: dict) -> dict:
    return {
        "stance": s.stance,
        "oat_effects": s.effects.to_dict(orient="records"),
        "meniscus": s.meniscus.to_dict(orient="records"),
        "calibration": s.calibration,
        "geometry": {
            k: {f: getattr(v, f) for f in GEOMETRY_FIELDS}
            for k, v in s.geometry.condyles.items()
        },
        "horn_method": s.geometry.horn_method,
        "seconds": s.seconds,
        "ligament": None
        if s.ligament is None
        else {
            "stance": s.ligament.stance,
            "oat_effects": s.ligament.effects.to_dict(orient="records"),
            "calibration": s.ligament.calibration,
            "calibration_slack": s.ligament.calibration_slack,
            "registration": s.ligament.geometry.registration,
        },
        "cohort": None if s.cohort is None else s.cohort.table.to_dict(orient="records"),
        "walking": None
        if s.walking is None
        else {
            "comparison": s.walking.rows,
            "required_moments": s.walking.required,
            "morris": None
            if s.walking.morris is None
            else s.walking.morris.to_dict(orient="records"),
        },
        "oat_cases": s.oat_result.n_cases,
        "oat_batches_skipped": s.oat_result.batches_skipped,
        "reused": reused,
    }


class _Stages(NamedTuple):
    """What stages 1-6 give the report."""

    geo: object
    stance: object
    lig: object
    oat: object
    men: object
    cal: object
    cohort: object
    reused_bands: object
    reused_cal: object
    walk: object


def _run_stages(cfg, out, cache, say, progress, cold_start) -> _Stages:
    """Stages 1-6, with the cold-start policy of the main job (:mod:`condyle._coldstart`):
    the solver kernels that are not compiled yet compile in child processes while the
    fits and the stance solve run interpreted; each batch stage waits for the family
    it needs (or compiles it here, if its child failed)."""
    cold: tuple[str, ...] = ()
    if cold_start == "background" and _coldstart.policy() != "compiled":
        fams = ("solver", "sliding") if cfg.ligament or cfg.cohort else ("solver",)
        cold = _coldstart.cold_families(("fitting", *fams))
        started = _coldstart.start_compiles([f for f in fams if f in cold])
        if started:
            say(
                f"compiling the {_coldstart.names(started)} kernels in the background "
                "(once per installation); fits and the stance solve run interpreted "
                "meanwhile"
            )
    say("1/8 condyle profiles, ellipse fits and horn points from the meshes")
    fit = [f for f in cold if f == "fitting"]  # fits stay interpreted until compiled
    with interpreted(cold):
        geo = stage_geometry(cfg, out, cache)
        say("2/8 stance-phase kinematics vs in-vivo data")
        stance = stage_stance(cfg, geo.model, out)
        if any(f != "fitting" for f in cold):
            # work that needs no solver kernels, while they compile
            prefetch_geometries(cfg, cache)
    lig = cohort = None
    if cfg.ligament is not None:
        # the ligament knee's kernels compile faster than the paper mode's: use them first
        _coldstart.wait_compiles([f for f in cold if f == "sliding"])
        say("3/8 the ligament knee: stance, OAT and calibration in the second mode")
        with interpreted(fit + [f for f in cold if f == "solver"]):
            lig = stage_ligament(cfg, geo, stance, out, cache, progress)
    _coldstart.wait_compiles([f for f in cold if f != "fitting"])
    with interpreted(fit):
        say("3/8 stance bands from the condyle fits' covariances")
        _, reused_bands = stage_uncertainty(cfg, geo, stance, out, cache)
        walk = None
        if cfg.walking is not None:
            say("3/8 stance under walking loads, both contact modes")
            walk = stage_walking(
                cfg, geo.model, None if lig is None else lig.model, stance, out
            )
        say("4/8 ten-parameter one-at-a-time study (figures 3-12)")
        oat = stage_oat(cfg, geo.model, out, progress)
        say("5/8 meniscus displacement at the paper's flexion (figure 13)")
        men = stage_meniscus(cfg, geo.model, out)
        if cfg.calibration is not None:
            say("6/8 calibration of condyle parameters to the in-vivo rotation")
        cal, reused_cal = stage_calibration(cfg, geo, stance, out, cache)
        if cfg.cohort:
            say(f"6/8 cohort: {len(cfg.cohort)} knees in both contact modes")
            cohort = stage_cohort(cfg, out, cache)
    return _Stages(
        geo, stance, lig, oat, men, cal, cohort, reused_bands, reused_cal, walk
    )


def run_paper_study(
    study: str | Path | PaperConfig,
    *,
    output: str | Path | None = None,
    progress: bool = True,
    cold_start: str = "compile",
) -> dict:
    """Run the paper's study end to end (see :mod:`condyle.paper`).

    The study file is validated completely first (``PaperStudyError`` names the problem
    before any work). Returns ``{"folder", "report", "summary"}``: the results folder,
    the report path and the summary written to ``summary.json``.

    ``cold_start="background"`` (the command line's choice): kernels that are not
    compiled yet compile in child processes while the first stages (the fits and the
    stance solve: small work) run interpreted; the batch stages wait for them, and the
    children end with the job (:mod:`condyle._coldstart`).
    ``"compile"``: kernels compile in this process on first use.
    """
    say = _Progress(progress)
    cfg = study if isinstance(study, PaperConfig) else load_paper_config(study)
    out = Path(output) if output else Path("results") / cfg.name
    out.mkdir(parents=True, exist_ok=True)
    cache = StageCache(out)
    if cold_start not in ("compile", "background"):
        raise ValueError(
            f"cold_start must be 'compile' or 'background', got {cold_start!r}"
        )
    try:
        st = _run_stages(cfg, out, cache, say, progress, cold_start)
    finally:
        _coldstart.stop_compiles()  # nothing started here outlives the job
    say("7/8 report")
    summary = PaperSummary(
        name=cfg.name,
        source=cfg.source,
        geometry=st.geo.geometry,
        stance=st.stance.metrics,
        effects=st.oat.effects,
        meniscus=st.men,
        calibration=st.cal,
        oat_spec=st.oat.spec,
        oat_result=st.oat.result,
        seconds=say.seconds,
        ligament=st.lig,
        cohort=st.cohort,
        walking=st.walk,
    )
    oat_result = st.oat.result
    reused = {
        "geometry": st.geo.reused,
        "uncertainty": st.reused_bands,
        "oat_batches": f"{oat_result.batches_skipped} of {oat_result.n_batches}",
        "calibration": st.reused_cal,
    }
    data = _summary_json(summary, reused)
    (out / "summary.json").write_text(json.dumps(data, indent=2, default=jsonable))
    (out / "report.md").write_text(render_report(summary))
    say(f"8/8 done: {out / 'report.md'}")
    return {"folder": out, "report": out / "report.md", "summary": data}
