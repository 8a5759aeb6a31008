"""The record of one paper-study run that the report's sections read
(:class:`PaperSummary`); :mod:`condyle.paper.report` and
:mod:`condyle.paper.report_ligament` both take it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = ["PaperSummary"]


@dataclass(frozen=True, kw_only=True)
class PaperSummary:
    """Everything the report shows, from one run."""

    name: str
    source: Path
    geometry: object  # KneeGeometry
    stance: dict  # condyle.paper.gait.stance_metrics + band widths
    effects: object  # DataFrame (condyle.paper.stages.oat_effects)
    meniscus: object  # DataFrame
    calibration: dict | None
    oat_spec: object  # StudySpec
    oat_result: object  # StudyResult
    seconds: float
    fig_stance: str = "fig02_stance_vs_in_vivo.png"
    fig_meniscus: str = "fig13_meniscus.png"
    fig_calibration: str = "fig_calibration.png"
    ligament: object = None  # condyle.paper.ligament.LigamentStage
    cohort: object = None  # condyle.paper.ligament.CohortStage
    walking: object = None  # condyle.paper.walking_stage.WalkingStage
