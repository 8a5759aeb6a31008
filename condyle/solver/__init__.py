"""Quasi-static contact solver: imposed flexion to secondary motions and forces."""

from condyle.solver.solve import (
    STATUS,
    Kinematics,
    KinematicsBatch,
    pack_model,
    solve,
    solve_batch,
)

__all__ = [
    "STATUS",
    "Kinematics",
    "KinematicsBatch",
    "pack_model",
    "solve",
    "solve_batch",
]
