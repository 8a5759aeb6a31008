"""The in-vivo reference of the paper study and the comparison metrics: those of
:mod:`condyle.invivo` (Gray et al. 2019, compared as changes from heel strike), with
the paper study's error (``PaperStudyError``) for a malformed gait file."""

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
