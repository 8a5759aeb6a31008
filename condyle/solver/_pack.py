"""Packing a model into the solvers' parameter vectors: the pieces both contact
modes share (a condyle's row, the load rows) and the paper mode's whole vector
(:func:`pack_model`); the ligament mode's is ``condyle.solver.sliding.pack_sliding``.
Left knees are packed as their mirror image (z -> -z)."""

from __future__ import annotations

import math

import numpy as np

from condyle._typing import FloatArray
from condyle.geometry.frames import side_sign
from condyle.model.model import HORN_NAMES, KneeModel
from condyle.solver import _kernels as K

__all__ = ["condyle_row", "load_rows", "pack_model"]


def condyle_row(c, zs: float) -> tuple[float, ...]:
    """A condyle as the kernels pack it: (xc, yc, z, a, b, c, theta rad), z mirrored by
    ``zs`` (-1 for a left knee). Both contact modes use this layout."""
    return (
        c.xc_mm,
        c.yc_mm,
        zs * c.z_mm,
        c.a_mm,
        c.b_mm,
        c.c_mm,
        math.radians(c.theta_deg),
    )


def load_rows(model: KneeModel, zs: float):
    """The packed load (force, point, moments: 8), mediolateral spring (2) and
    reference translation (3) of either contact mode, z mirrored by ``zs``."""
    f = model.load.force_n
    a = model.load.point_mm
    load = (
        f[0],
        f[1],
        zs * f[2],
        a[0],
        a[1],
        zs * a[2],
        model.load.adduction_moment_nmm,
        model.load.internal_rotation_moment_nmm,
    )
    ml = (model.ml_restraint.stiffness_n_per_mm, zs * model.ml_restraint.neutral_mm)
    t0 = np.array(model.reference_translation_mm) * np.array([1.0, 1.0, zs])
    return load, ml, t0


def pack_model(model: KneeModel) -> FloatArray:
    """The packed parameter vector of the compiled solver (right-knee convention)."""
    zs = side_sign(model.side)
    n_lig = len(model.ligaments)
    p = np.zeros(K.P_LIG + K.LIG_SIZE * n_lig)
    for k, c in enumerate((model.medial, model.lateral)):
        o = K.P_COND + K.COND_SIZE * k
        p[o : o + K.COND_SIZE] = condyle_row(c, zs)
    for k, h in enumerate(HORN_NAMES):
        cp = model.horns[h]
        comp = cp.compliance
        if not (all(c > 0 for c in comp) or all(c == 0 for c in comp)):
            raise ValueError(
                f"horns.{h}: meniscus stiffness must be finite in every "
                "direction or infinite (rigid) in every direction"
            )
        o = K.P_HORN + K.HORN_SIZE * k
        p[o : o + K.HORN_SIZE] = (cp.x_mm, cp.y_mm, zs * cp.z_mm, *comp)
    load, ml, t0 = load_rows(model, zs)
    p[K.P_LOAD : K.P_LOAD + 8] = load
    p[K.P_ML : K.P_ML + 2] = ml
    p[K.P_REF : K.P_REF + 3] = t0
    p[K.P_NLIG] = n_lig
    for i, lg in enumerate(model.ligaments):
        o = K.P_LIG + K.LIG_SIZE * i
        fm = np.array(lg.femur_mm) * np.array([1.0, 1.0, zs])
        tb = np.array(lg.tibia_mm) * np.array([1.0, 1.0, zs])
        l_ref = float(np.linalg.norm(fm - (tb + t0)))
        if l_ref <= 0:
            raise ValueError(f"ligament {lg.name}: zero length in the reference pose")
        if lg.via_mm is not None:
            raise ValueError(
                f"ligament {lg.name}: via points belong to contact = 'ligament'; the "
                "paper mode's bundles are straight"
            )
        l0 = (
            lg.slack_length_mm
            if lg.slack_length_mm is not None
            else l_ref / (1.0 + lg.reference_strain)
        )
        p[o : o + K.LIG_SIZE] = (
            *fm,
            *tb,
            lg.stiffness_n,
            lg.linear_strain,
            l0,
            float(lg.isometric),
            l_ref,
        )
    return p
