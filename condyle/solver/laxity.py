"""Laxity envelopes: the knee's secondary motions under the standard clinical loads.

The field reports a knee's passive path together with its laxity: how far the tibia
rotates, tilts and translates under a moderate load applied on top of the neutral
(here: the model's own) load. The three tests and their default loads are those of
the cadaver literature (e.g. Markolf et al. 1976, J Bone Joint Surg Am 58:583-594, for
drawer and rotation; varus-valgus moments of 5 N m in robotic test protocols):

* internal / external rotation under ``+- ie_moment_nm`` (3 N m) about the tibial axis;
* varus / valgus (adduction / abduction) under ``+- vv_moment_nm`` (5 N m);
* anterior / posterior drawer under ``+- ap_force_n`` (100 N) along the tibial x axis.

Each loaded case is the whole flexion path solved with the extra load held from 0
deg on (continuation, as every path), so the envelope is a set of paths, not of
isolated frames. Moments are the generalised moments conjugate to the adduction and
rotation angles (:class:`condyle.model.JointLoad`); the drawer force acts at the
model's load point in the tibial frame of the flexed reference pose.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from condyle.model import KneeModel

__all__ = ["LAXITY_TESTS", "laxity_envelope"]

# test: (output column of the solve, the envelope's column stem, unit)
LAXITY_TESTS = {
    "internal_external": ("internal_rotation_deg", "ir", "deg"),
    "varus_valgus": ("adduction_deg", "adduction", "deg"),
    "anterior_posterior": ("anterior_drawer_mm", "drawer", "mm"),
}


def _loaded(model: KneeModel, test: str, amount: float) -> KneeModel:
    """``model`` with ``amount`` added to the load component of ``test``."""
    ld = model.load
    if test == "internal_external":
        new = replace(
            ld, internal_rotation_moment_nmm=ld.internal_rotation_moment_nmm + amount
        )
    elif test == "varus_valgus":
        new = replace(ld, adduction_moment_nmm=ld.adduction_moment_nmm + amount)
    else:
        f = ld.force_n
        new = replace(ld, force_n=(f[0] + amount, f[1], f[2]))
    return model.replace(load=new)


def laxity_envelope(
    model: KneeModel,
    flexion_deg=None,
    *,
    ie_moment_nm: float = 3.0,
    vv_moment_nm: float = 5.0,
    ap_force_n: float = 100.0,
):
    """The laxity envelope of ``model`` (a pandas DataFrame, one row per flexion angle,
    0-120 deg every 15 deg by default).

    Columns: ``flexion_deg``; for each test its neutral value, the values under the
    positive and negative load and their difference (the range):
    ``ir_neutral_deg, ir_internal_deg, ir_external_deg, ir_range_deg`` (+-3 N m),
    ``adduction_neutral_deg, adduction_varus_deg, adduction_valgus_deg,
    adduction_range_deg`` (+-5 N m), ``drawer_neutral_mm, drawer_anterior_mm,
    drawer_posterior_mm, drawer_range_mm`` (+-100 N); and ``converged`` (every one of
    the seven paths converged at that angle; a failed one leaves NaN in its columns)."""
    import pandas as pd

    from condyle.solver.solve import solve_batch

    for name, v in (
        ("ie_moment_nm", ie_moment_nm),
        ("vv_moment_nm", vv_moment_nm),
        ("ap_force_n", ap_force_n),
    ):
        if not np.isfinite(v) or v <= 0:
            raise ValueError(f"{name} must be a positive number, got {v!r}")
    flex = np.arange(0.0, 120.5, 15.0) if flexion_deg is None else flexion_deg
    flex = np.asarray(flex, float).reshape(-1)
    loads = {
        "internal_external": 1000.0 * ie_moment_nm,
        "varus_valgus": 1000.0 * vv_moment_nm,
        "anterior_posterior": float(ap_force_n),
    }
    models = [model]
    for test, amount in loads.items():
        models += [_loaded(model, test, amount), _loaded(model, test, -amount)]
    batch = solve_batch(models, flex)
    frames = [batch[i].to_dataframe() for i in range(len(models))]
    names = {
        "internal_external": ("internal", "external"),
        "varus_valgus": ("varus", "valgus"),
        "anterior_posterior": ("anterior", "posterior"),
    }
    out = {"flexion_deg": flex}
    conv = np.ones(len(flex), bool)
    for j, (test, (col, stem, unit)) in enumerate(LAXITY_TESTS.items()):
        neutral = frames[0][col].to_numpy(float)
        plus = frames[1 + 2 * j][col].to_numpy(float)
        minus = frames[2 + 2 * j][col].to_numpy(float)
        pos, neg = names[test]
        out[f"{stem}_neutral_{unit}"] = neutral
        out[f"{stem}_{pos}_{unit}"] = plus
        out[f"{stem}_{neg}_{unit}"] = minus
        out[f"{stem}_range_{unit}"] = plus - minus
        for k in (1 + 2 * j, 2 + 2 * j):
            conv &= batch[k].converged
    out["converged"] = conv & batch[0].converged
    return pd.DataFrame(out)
