"""Quasi-static contact solver: imposed flexion to secondary motions and forces."""

from condyle.solver.laxity import laxity_envelope
from condyle.solver.outputs import STATUS, gs_translations, status_names
from condyle.solver.solve import (
    Kinematics,
    KinematicsBatch,
    pack_model,
    solve,
    solve_batch,
)
from condyle.solver.squat import SquatResult, solve_squat

__all__ = [
    "STATUS",
    "Kinematics",
    "KinematicsBatch",
    "SquatResult",
    "gs_translations",
    "laxity_envelope",
    "pack_model",
    "solve",
    "solve_batch",
    "solve_squat",
    "status_names",
]
