"""Driving the condyle-contact knee with a limb motion.

A limb simulation gives, frame by frame, the knee flexion and the compressive force the
femur puts on the tibia. :func:`drive_knee` imposes that flexion on a
:class:`~condyle.model.KneeModel` and applies that force as its joint load
(compression along the tibial axis), giving the secondary rotations, translations and
contact forces over time.

With the model's springs as they are (``stiffening="none"``) the frames' forces are a
load table (:func:`limb_load_table`, :mod:`condyle.model.loads`): one solve follows the
flexion and the load together, frame by frame. With proportional stiffening every
frame's springs differ too, which a load table cannot carry: the frames' loads are then
bracketed by ``levels`` load levels between their minimum and maximum, every level is
solved along the whole flexion trajectory in one batch (continuation in time order), and
each frame's outputs are interpolated linearly in load between its two bracketing
levels (exact here, since that pose does not depend on the load). Four point contacts
need compression: a frame whose limb force is below ``min_load_n`` (a swinging leg
pulls its shank away from the femur) is solved at ``min_load_n`` and flagged
``load_clamped``.

Soft tissue under load (``stiffening``)
    A compressive load on point contacts destabilises the knee in proportion to the load
    (its geometric stiffness), while the model's springs (menisci, mediolateral restraint,
    ligaments) are constant: knee A with the default springs folds above about 1000 N.
    Real knees resist laxity more under compressive load (Markolf et al. 1981, J Bone
    Joint Surg Am 63:570). ``stiffening="proportional"`` (the default) scales every
    spring of the model by ``load / model load`` frame by frame; the quasi-static
    equilibrium is then the same pose at every load (forces and stiffnesses scale
    together), so the limb's load changes the contact forces and not the kinematics.
    ``stiffening="none"`` keeps the springs; frames past the fold are reported as such.
"""

from __future__ import annotations

import numpy as np

__all__ = ["drive_from_limb", "drive_knee", "limb_load_table"]


def _stiffened(model, factor: float):
    """``model`` with every spring stiffness multiplied by ``factor``."""
    import dataclasses
    import math

    flat = model.to_flat_dict()
    kw = {}
    for k, v in flat.items():
        if k.startswith("horns.") and "stiffness" in k and math.isfinite(float(v)):
            kw[k] = float(v) * factor
    kw["ml_restraint.stiffness_n_per_mm"] = (
        flat["ml_restraint.stiffness_n_per_mm"] * factor
    )
    out = model.with_params(**kw)
    ligs = tuple(
        dataclasses.replace(lg, stiffness_n=lg.stiffness_n * factor)
        for lg in model.ligaments
    )
    return out.replace(ligaments=ligs) if ligs else out


def _check_drive(time_s, flexion_deg, compression_n, levels, min_load_n, stiffening):
    """Validated (time, flexion, compression) arrays of :func:`drive_knee`."""
    t = np.asarray(time_s, dtype=float)
    flex = np.asarray(flexion_deg, dtype=float)
    comp = np.asarray(compression_n, dtype=float)
    if not (t.shape == flex.shape == comp.shape) or t.ndim != 1 or len(t) == 0:
        raise ValueError(
            "drive_knee: time, flexion and force must be 1-D of equal length"
        )
    for name, v in (("time_s", t), ("flexion_deg", flex), ("compression_n", comp)):
        if not np.all(np.isfinite(v)):
            raise ValueError(f"drive_knee: {name} has NaN or inf")
    if levels < 2:
        raise ValueError("drive_knee: levels must be >= 2")
    if not min_load_n > 0:
        raise ValueError("drive_knee: min_load_n must be > 0")
    if stiffening not in ("proportional", "none"):
        raise ValueError("drive_knee: stiffening must be 'proportional' or 'none'")
    return t, flex, comp


def drive_knee(
    model,
    time_s,
    flexion_deg,
    compression_n,
    *,
    levels: int = 12,
    min_load_n: float = 50.0,
    stiffening: str = "proportional",
):
    """Solve ``model`` along a limb's knee flexion and knee force (module docstring).

    Returns a DataFrame: ``time_s, flexion_deg, limb_compression_n, load_n,
    load_clamped``, the kinematics (``internal_rotation_deg, adduction_deg``,
    translations), the four contact forces and ``status`` (the worse of the two
    bracketing levels).
    """
    import pandas as pd

    from condyle.model.model import HORN_NAMES, JointLoad
    from condyle.solver import solve_batch
    from condyle.solver.outputs import status_names

    t, flex, comp = _check_drive(
        time_s, flexion_deg, compression_n, levels, min_load_n, stiffening
    )
    f_ref = float(np.linalg.norm(model.load.force_n))
    if stiffening == "proportional" and f_ref <= 0:
        raise ValueError("drive_knee: proportional stiffening needs a model with a load")
    load = np.maximum(comp, min_load_n)
    lo, hi = float(load.min()), float(load.max())
    if hi - lo < 1e-9 * max(1.0, hi):
        hi = lo * (1.0 + 1e-6) + 1e-6
    if stiffening == "none":
        from condyle.model.loads import LoadTable

        table = LoadTable.from_loads([JointLoad.compressive(float(f)) for f in load])
        # one path under the frames' own loads: the "interpolation" below is the
        # identity (both brackets are this path, weight 0)
        kin = [solve_batch([model], flex, loads=table)[0]] * 2
        j, w = np.zeros(len(t), int), np.zeros(len(t))
    else:
        grid = np.linspace(lo, hi, levels)
        models = [
            _stiffened(model, f / f_ref).replace(load=JointLoad.compressive(float(f)))
            for f in grid
        ]
        batch = solve_batch(models, flex)
        kin = [batch[i] for i in range(levels)]
        j = np.clip(np.searchsorted(grid, load, side="right") - 1, 0, levels - 2)
        w = (load - grid[j]) / (grid[j + 1] - grid[j])
    frames = np.arange(len(t))

    def interp(get):
        vals = np.array([get(k) for k in kin])  # (levels, frames, ...)
        a = vals[j, frames]
        b = vals[j + 1, frames]
        ww = w.reshape((-1,) + (1,) * (a.ndim - 1))
        return (1.0 - ww) * a + ww * b

    df = pd.DataFrame(
        {
            "time_s": t,
            "flexion_deg": flex,
            "limb_compression_n": comp,
            "load_n": load,
            "load_clamped": comp < min_load_n,
        }
    )
    for name in ("internal_rotation_deg", "adduction_deg"):
        df[name] = interp(lambda k, n=name: getattr(k, n))
    tr = interp(lambda k: k.translation_mm)
    for c, axis in enumerate("xyz"):
        df[f"translation_{axis}_mm"] = tr[:, c]
    forces = interp(lambda k: k.contact_forces_n)
    for c, h in enumerate(HORN_NAMES):
        df[f"force_{h}_n"] = forces[:, c]
    ok = np.array([k.converged for k in kin])
    status = np.array([status_names(k.status) for k in kin], dtype=object)
    good = ok[j, frames] & ok[j + 1, frames]
    df["converged"] = good
    df["status"] = np.where(
        good,
        status[j, frames],
        np.where(ok[j, frames], status[j + 1, frames], status[j, frames]),
    )
    return df


def drive_from_limb(model, limb_df, **kw):
    """:func:`drive_knee` on a limb result table: flexion from ``knee_angle_rad``
    (paper 000's simulation), ``squat_angle_deg`` (a squat) or ``flexion_deg``; the knee
    force from ``tibiofemoral_force_n``, ``knee_compression_n`` or ``compression_n``."""
    t, flex, force = _limb_columns(limb_df)
    return drive_knee(model, t, flex, force, **kw)


def limb_load_table(limb_df):
    """A limb result table as a :class:`~condyle.model.loads.LoadTable`: its knee
    force as compression along the tibial axis, frame by frame, with the flexion and
    ``time_s`` (columns as :func:`drive_from_limb`). ``condyle solve --loads`` and
    study files take it once written (``LoadTable.write``)."""
    from condyle.model.loads import LoadTable

    t, flex, force = _limb_columns(limb_df)
    n = len(t)
    f = np.zeros((n, 3))
    f[:, 1] = force
    return LoadTable(
        force_n=f,
        point_mm=np.zeros((n, 3)),
        adduction_moment_nm=np.zeros(n),
        internal_rotation_moment_nm=np.zeros(n),
        flexion_deg=flex,
        time=t,
        time_column="time_s",
        source="condyle.limb (knee compression)",
    )


def _limb_columns(limb_df):
    """(time, flexion deg, knee force N) of a limb result table."""
    cols = set(limb_df.columns)
    if "time_s" not in cols:
        raise ValueError("limb table: needs a time_s column")
    if "knee_angle_rad" in cols:
        flex = np.degrees(limb_df["knee_angle_rad"].to_numpy(float))
    elif "squat_angle_deg" in cols:
        flex = limb_df["squat_angle_deg"].to_numpy(float)
    elif "flexion_deg" in cols:
        flex = limb_df["flexion_deg"].to_numpy(float)
    else:
        raise ValueError(
            "limb table: needs knee_angle_rad, squat_angle_deg or flexion_deg"
        )
    for c in ("tibiofemoral_force_n", "knee_compression_n", "compression_n"):
        if c in cols:
            force = limb_df[c].to_numpy(float)
            break
    else:
        raise ValueError(
            "limb table: needs tibiofemoral_force_n, knee_compression_n or compression_n"
        )
    return limb_df["time_s"].to_numpy(float), flex, force
