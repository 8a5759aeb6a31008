"""The in-vivo reference of the paper study and the comparison metrics
(:mod:`condyle.invivo`, with the paper study's error for a malformed gait file).

Paper 001 compared its model with Lafortune et al.'s bone-pin data (1992), which are not
available here. The study uses the mean and SD of healthy adults walking, measured with
mobile biplane X-ray by Gray et al. (2019, J Orthop Res, doi:10.1002/jor.24226;
``studies/data/gray2019_*.csv``, Supplementary Data S1). Internal rotation = -external
rotation and adduction = -abduction of that table. Model and measurement use different
anatomical frames, so their zeros differ: curves are compared as changes from heel strike
(excursions), as the data's README asks.
"""

from __future__ import annotations

from pathlib import Path

from condyle.invivo import GAIT_COLUMNS, LOADING_END_PCT, stance_metrics
from condyle.invivo import load_gait as _load_gait
from condyle.paper.config import PaperStudyError

__all__ = ["GAIT_COLUMNS", "LOADING_END_PCT", "load_gait", "stance_metrics"]


def load_gait(path: str | Path, stance_end_pct: float = 61.58):
    """:func:`condyle.invivo.load_gait` with the paper study's error
    (``PaperStudyError``)."""
    return _load_gait(path, stance_end_pct, error=PaperStudyError)
