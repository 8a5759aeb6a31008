"""Planar lower-limb dynamics of papers 000 (starting motion) and 002 (squat)."""

from condyle.limb.dynamics import TwoLinkLimb
from condyle.limb.starting import (
    PAPER000_TABLES,
    Hinges,
    LimbStudyError,
    Muscle,
    StartingMotion,
    simulate,
)

__all__ = [
    "PAPER000_TABLES",
    "Hinges",
    "LimbStudyError",
    "Muscle",
    "StartingMotion",
    "TwoLinkLimb",
    "simulate",
]
