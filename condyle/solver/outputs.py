"""The solver's outputs, defined once: frame statuses, output columns and the
Grood & Suntay translations.

:class:`condyle.solver.Kinematics` (``to_dataframe``) and the study runner
(:mod:`condyle.study.runner`) both build their tables from these definitions, so a
status name, a column name or a translation formula cannot differ between them.
This module imports neither numba nor the compiled kernels.

Frame status (``status`` column; ``converged`` is True for the first two):

==== ============== ===========================================================
 0   ok             converged, stable equilibrium
 1   unstable       converged to an equilibrium that is NOT stable (a saddle: the
                    reduced Hessian on the tangent space of the active contacts has a
                    negative eigenvalue); reported, never passed off as the answer
-1   no_convergence Newton's method did not converge at this flexion
-2   fold           no equilibrium: the branch ends (a limit point) or could only be
                    continued by jumping to another branch
-3   active_set     contacts kept lifting off and touching down; no settled active set
-4   lost_contact   contacts lifted off and the rest cannot hold the tibia
-5   not_reached    not solved: the path ended at an earlier frame
-6   bad_start      no equilibrium near the reference pose to start from
==== ============== ===========================================================
"""

from __future__ import annotations

import numpy as np

from condyle._typing import FloatArray
from condyle.model.model import COMPARTMENTS, HORN_NAMES

__all__ = [
    "CONVERGED_CODES",
    "FLOAT_COLUMNS",
    "SLIDING_FLOAT_COLUMNS",
    "STATUS",
    "ST_ACTIVE_SET",
    "ST_AFTER_FOLD",
    "ST_BAD_START",
    "ST_FOLD",
    "ST_LOST_CONTACT",
    "ST_NO_CONVERGENCE",
    "ST_OK",
    "ST_UNSTABLE",
    "frame_columns",
    "gs_translations",
    "in_tibia",
    "is_converged",
    "ligament_group_names",
    "sliding_columns",
    "status_names",
]

ST_OK = 0
ST_UNSTABLE = 1
ST_NO_CONVERGENCE = -1
ST_FOLD = -2
ST_ACTIVE_SET = -3
ST_LOST_CONTACT = -4
ST_AFTER_FOLD = -5
ST_BAD_START = -6
CONVERGED_CODES = (ST_OK, ST_UNSTABLE)

STATUS: dict[int, tuple[str, str]] = {
    ST_OK: ("ok", "converged; stable equilibrium"),
    ST_UNSTABLE: (
        "unstable",
        "converged to an unstable equilibrium (saddle): the "
        "reduced Hessian has a negative eigenvalue",
    ),
    ST_NO_CONVERGENCE: ("no_convergence", "Newton's method did not converge"),
    ST_FOLD: (
        "fold",
        "no equilibrium: the equilibrium branch ends here (limit point) "
        "or continues only by jumping to another branch",
    ),
    ST_ACTIVE_SET: ("active_set", "the contact active set did not settle"),
    ST_LOST_CONTACT: (
        "lost_contact",
        "contacts lifted off and the remaining ones cannot hold the tibia",
    ),
    ST_AFTER_FOLD: (
        "not_reached",
        "not solved: the flexion path ended at an earlier "
        "frame (fold, lift-off or active-set failure)",
    ),
    ST_BAD_START: (
        "bad_start",
        "no equilibrium near the reference pose to start the flexion path from",
    ),
}


def is_converged(status: np.ndarray) -> np.ndarray:
    """True where a status code is a converged frame (``ok`` or ``unstable``)."""
    status = np.asarray(status)
    return (status == ST_OK) | (status == ST_UNSTABLE)


def status_names(status: np.ndarray) -> np.ndarray:
    """The status name of each code (object array; an unknown code stays as text)."""
    flat = np.asarray(status).reshape(-1)
    return np.array(
        [STATUS[int(s)][0] if int(s) in STATUS else str(s) for s in flat], dtype=object
    )


def gs_translations(
    t_mm: FloatArray, flexion_rad: FloatArray, adduction_rad: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Grood & Suntay translations of the tibial origin, the floating-axis decomposition.

    Parameters
    ----------
    t_mm : (n, 3) array
        The tibial origin in the femoral frame, in the right-knee convention of the
        compiled solver (a left knee mirrored, so +z is lateral for either side).
    flexion_rad, adduction_rad : (n,) arrays
        The joint angles.

    Returns
    -------
    lateral_shift_mm, anterior_drawer_mm, compression_mm : (n,) arrays
        ``q1, q2, q3`` of ``t = q1 e1 + q2 e2 + q3 e3`` (Grood & Suntay 1983), with
        ``e1 = (0, 0, 1)`` the femoral flexion axis, ``e3 = (sin a cos b, cos a cos b,
        sin b)`` the tibial long axis and ``e2 = e3 x e1 / |e3 x e1| = (cos a, -sin a, 0)``
        the floating axis (a flexion, b adduction). ``e1`` and ``e3`` are not orthogonal
        (``e1 . e3 = sin b``), so ``q1`` and ``q3`` are the components along them, not the
        projections ``t . e1`` and ``t . e3`` (which differ by ``sin b`` times the other
        component: several mm at 15 deg of adduction); ``q2 = t . e2`` since ``e2`` is
        orthogonal to both.
    """
    t = np.asarray(t_mm, float).reshape(-1, 3)
    a = np.asarray(flexion_rad, float).reshape(-1)
    b = np.asarray(adduction_rad, float).reshape(-1)
    sa, ca, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    t_e1 = t[:, 2]
    t_e3 = t[:, 0] * sa * cb + t[:, 1] * ca * cb + t[:, 2] * sb
    drawer = t[:, 0] * ca - t[:, 1] * sa
    det = cb * cb  # 1 - (e1 . e3)^2
    shift = (t_e1 - sb * t_e3) / det
    compression = (t_e3 - sb * t_e1) / det
    return shift, drawer, compression


def _pose_columns(flexion_deg, q, zs, conv) -> dict[str, np.ndarray]:
    """Angles, tibial origin and Grood & Suntay translations of ``n`` frames (NaN where
    a frame did not converge); ``q`` in the kernels' right-knee convention."""
    q = np.array(q, float).reshape(-1, 5)
    q[~conv] = np.nan
    flex = np.asarray(flexion_deg, float).reshape(-1)
    t = q[:, 2:5]
    shift, drawer, comp = gs_translations(t, np.radians(flex), q[:, 0])
    return {
        "adduction_deg": np.degrees(q[:, 0]),
        "internal_rotation_deg": np.degrees(q[:, 1]),
        "tx_mm": t[:, 0],
        "ty_mm": t[:, 1],
        "tz_mm": t[:, 2] * zs,
        "lateral_shift_mm": shift,
        "anterior_drawer_mm": drawer,
        "compression_mm": comp,
    }


def _status_columns(
    status, conv, stable, kmin, n_iter, residual
) -> dict[str, np.ndarray]:
    """Convergence, stability, status name, iterations and residual of ``n`` frames."""
    km = np.array(kmin, float).reshape(-1)
    km[~conv] = np.nan
    return {
        "converged": conv,
        "stable": np.asarray(stable, bool).reshape(-1) & conv,
        "stiffness_min_n_per_mm": km,
        "status": status_names(status),
        "n_iter": np.asarray(n_iter).reshape(-1).astype(np.int64),
        "residual_norm": np.asarray(residual, float).reshape(-1),
    }


# The float output columns of a frame table, in order (study runner and Kinematics).
FLOAT_COLUMNS: tuple[str, ...] = (
    "adduction_deg",
    "internal_rotation_deg",
    "tx_mm",
    "ty_mm",
    "tz_mm",
    "lateral_shift_mm",
    "anterior_drawer_mm",
    "compression_mm",
    *(f"force_{h}_n" for h in HORN_NAMES),
    *(f"delta_{h}_{ax}_mm" for h in HORN_NAMES for ax in "xyz"),
    "stiffness_min_n_per_mm",
    "residual_norm",
)


def frame_columns(
    *,
    flexion_deg: FloatArray,
    q: FloatArray,
    side_sign: FloatArray,
    status: np.ndarray,
    stable: np.ndarray,
    forces_n: FloatArray,
    delta_mm: FloatArray,
    kmin: FloatArray,
    n_iter: np.ndarray,
    residual: FloatArray,
    contact_points_mm: FloatArray | None = None,
    active: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """The output columns of ``n`` solved frames, from the compiled solver's raw arrays.

    ``q`` (n, 5) = (adduction, internal rotation, tx, ty, tz) in the kernel's right-knee
    convention, ``side_sign`` (n,) = +1 right, -1 left, ``forces_n`` (n, 4), ``delta_mm``
    and ``contact_points_mm`` (n, 4, 3) in the kernel's convention. Frames that did not
    converge get NaN outputs. Contact points and active flags are added when given.
    """
    status = np.asarray(status).reshape(-1)
    conv = is_converged(status)
    zs = np.asarray(side_sign, float).reshape(-1)
    cols = _pose_columns(flexion_deg, q, zs, conv)
    lam = np.array(forces_n, float).reshape(-1, 4)
    lam[~conv] = np.nan
    delta = np.array(delta_mm, float).reshape(-1, 4, 3)
    delta[~conv] = np.nan
    delta[:, :, 2] *= zs[:, None]
    for k, h in enumerate(HORN_NAMES):
        cols[f"force_{h}_n"] = lam[:, k]
    for k, h in enumerate(HORN_NAMES):
        for i, ax in enumerate("xyz"):
            cols[f"delta_{h}_{ax}_mm"] = delta[:, k, i]
    if contact_points_mm is not None:
        x = np.array(contact_points_mm, float).reshape(-1, 4, 3)
        x[~conv] = np.nan
        x[:, :, 2] *= zs[:, None]
        for k, h in enumerate(HORN_NAMES):
            for i, ax in enumerate("xyz"):
                cols[f"contact_{h}_{ax}_mm"] = x[:, k, i]
    if active is not None:
        act = np.asarray(active, bool).reshape(-1, 4) & conv[:, None]
        for k, h in enumerate(HORN_NAMES):
            cols[f"active_{h}"] = act[:, k]
    cols.update(_status_columns(status, conv, stable, kmin, n_iter, residual))
    return cols


# The float output columns of the ligament knee (contact = "ligament"), before the
# per-group ligament forces (``ligament_<group>_n``), which depend on the model.
SLIDING_FLOAT_COLUMNS: tuple[str, ...] = (
    "adduction_deg",
    "internal_rotation_deg",
    "tx_mm",
    "ty_mm",
    "tz_mm",
    "lateral_shift_mm",
    "anterior_drawer_mm",
    "compression_mm",
    *(f"contact_{c}_{ax}_mm" for c in ("medial", "lateral") for ax in "xyz"),
    *(f"force_{c}_n" for c in ("medial", "lateral")),
    *(f"depth_{c}_mm" for c in ("medial", "lateral")),
    *(f"meniscus_force_{c}_n" for c in ("medial", "lateral")),
    *(f"ffc_{c}_{ax}_mm" for c in ("medial", "lateral") for ax in "xz"),
    "stiffness_min_n_per_mm",
    "residual_norm",
)


def on_fit_columns(contact_points_mm, plateau_fit, conv) -> dict[str, np.ndarray]:
    """``contact_<condyle>_on_fit`` (bool): the contact point (right-knee convention)
    inside the ellipse its plateau was fitted on."""
    x = np.asarray(contact_points_mm, float).reshape(-1, 2, 3)
    b = np.broadcast_to(np.asarray(plateau_fit, float), (len(x), 2, 4))
    r2 = ((x[:, :, 0] - b[:, :, 0]) / b[:, :, 2]) ** 2 + (
        (x[:, :, 2] - b[:, :, 1]) / b[:, :, 3]
    ) ** 2
    inside = (r2 <= 1.0) & np.asarray(conv).reshape(-1)[:, None]
    return {f"contact_{c}_on_fit": inside[:, k] for k, c in enumerate(COMPARTMENTS)}


def in_tibia(points_mm: FloatArray, flexion_deg: FloatArray, q: FloatArray) -> FloatArray:
    """Femur-fixed points (n, k, 3) in the tibial frame at the poses ``q`` (n, 5;
    the kernels' right-knee convention: ``R = Rz(-flexion) Rx(adduction) Ry(rotation)``,
    ``x_femur = R x_tibia + t``): ``R^T (p - t)``, vectorised over frames."""
    q = np.asarray(q, float).reshape(-1, 5)
    a = np.radians(np.asarray(flexion_deg, float).reshape(-1))
    b, g = q[:, 0], q[:, 1]
    n = len(a)
    one, zero = np.ones(n), np.zeros(n)
    rz = np.stack(
        [
            np.stack([np.cos(a), np.sin(a), zero], -1),
            np.stack([-np.sin(a), np.cos(a), zero], -1),
            np.stack([zero, zero, one], -1),
        ],
        1,
    )
    rx = np.stack(
        [
            np.stack([one, zero, zero], -1),
            np.stack([zero, np.cos(b), -np.sin(b)], -1),
            np.stack([zero, np.sin(b), np.cos(b)], -1),
        ],
        1,
    )
    ry = np.stack(
        [
            np.stack([np.cos(g), zero, np.sin(g)], -1),
            np.stack([zero, one, zero], -1),
            np.stack([-np.sin(g), zero, np.cos(g)], -1),
        ],
        1,
    )
    r = rz @ rx @ ry
    p = np.asarray(points_mm, float).reshape(n, -1, 3) - q[:, None, 2:5]
    return np.einsum("nji,nkj->nki", r, p)


def ligament_group_names(names) -> tuple[str, ...]:
    """The bundle groups in order of first appearance (``ACLam3`` -> ``ACLam``)."""
    out: list[str] = []
    for n in names:
        g = n.rstrip("0123456789") or n
        if g not in out:
            out.append(g)
    return tuple(out)


def sliding_columns(
    *,
    flexion_deg: FloatArray,
    q: FloatArray,
    side_sign: FloatArray,
    status: np.ndarray,
    stable: np.ndarray,
    contact_points_mm: FloatArray,
    forces_n: FloatArray,
    depth_mm: FloatArray,
    meniscus_n: FloatArray,
    ligament_n: FloatArray,
    ligament_names,
    kmin: FloatArray,
    n_iter: np.ndarray,
    residual: FloatArray,
    ffc_mm: FloatArray | None = None,
    plateau_fit: FloatArray | None = None,
    wedge: FloatArray | None = None,
    horns: tuple[FloatArray, FloatArray] | None = None,
) -> dict[str, np.ndarray]:
    """The output columns of ``n`` frames of the ligament knee (compiled solver's raw
    arrays, right-knee convention; see :func:`frame_columns`). Ligament forces are
    summed per group (``ligament_ACLam_n``). ``ffc_mm`` (n, 2, 3): each frame's
    flexion-facet centres in the femoral frame, given as ``ffc_<condyle>_x_mm`` (their
    anteroposterior position on the tibia, the rollback imaging studies measure) and
    ``ffc_<condyle>_z_mm`` in the tibial frame. ``plateau_fit`` (n, 2, 4): each
    plateau's fitted region (``x0, z0, half_length, half_width``, right-knee
    convention), given as ``contact_<condyle>_on_fit``: False where the contact point
    lies outside the ellipse the plateau was fitted on (its quadratic is then
    extrapolated) or the frame failed (the patella's columns:
    :func:`condyle.solver.patella.patella_columns`). ``wedge`` (n, 2): each load-bearing
    meniscus's contact force, given as ``wedge_force_<condyle>_n`` and
    ``meniscus_share_<condyle>``, its share of the compartment's load (meniscus and
    plateau contact forces added as magnitudes). ``horns``: the mobile menisci's
    horn segments' displacements on the tibia (n, 4, 3, kernel frame) and root forces
    (n, 4), given as ``delta_<horn>_<axis>_mm`` (the paper mode's names) and
    ``root_force_<horn>_n``."""
    status = np.asarray(status).reshape(-1)
    conv = is_converged(status)
    zs = np.asarray(side_sign, float).reshape(-1)
    cols = _pose_columns(flexion_deg, q, zs, conv)
    x = np.array(contact_points_mm, float).reshape(-1, 2, 3)
    x[~conv] = np.nan
    x[:, :, 2] *= zs[:, None]
    comps = ("medial", "lateral")
    for k, c in enumerate(comps):
        for i, ax in enumerate("xyz"):
            cols[f"contact_{c}_{ax}_mm"] = x[:, k, i]
    for name, arr in (("force", forces_n), ("depth", depth_mm)):
        a = np.array(arr, float).reshape(-1, 2)
        a[~conv] = np.nan
        unit = "n" if name == "force" else "mm"
        for k, c in enumerate(comps):
            cols[f"{name}_{c}_{unit}"] = a[:, k]
    mn = np.array(meniscus_n, float).reshape(-1, 2)
    mn[~conv] = np.nan
    for k, c in enumerate(comps):
        cols[f"meniscus_force_{c}_n"] = mn[:, k]
    if plateau_fit is not None:
        cols.update(on_fit_columns(contact_points_mm, plateau_fit, conv))
    if ffc_mm is not None:
        f = in_tibia(ffc_mm, flexion_deg, q)
        f[~conv] = np.nan
        f[:, :, 2] *= zs[:, None]
        for k, c in enumerate(comps):
            cols[f"ffc_{c}_x_mm"] = f[:, k, 0]
            cols[f"ffc_{c}_z_mm"] = f[:, k, 2]
    lig = np.array(ligament_n, float).reshape(len(status), -1)
    lig[~conv] = np.nan
    names = list(ligament_names)
    for grp in ligament_group_names(names):
        idx = [i for i, n in enumerate(names) if (n.rstrip("0123456789") or n) == grp]
        cols[f"ligament_{grp}_n"] = lig[:, idx].sum(axis=1)
    if wedge is not None:
        wf = np.array(wedge, float).reshape(-1, 2)
        wf[~conv] = np.nan
        for k, c in enumerate(comps):
            cols[f"wedge_force_{c}_n"] = wf[:, k]
            total = wf[:, k] + cols[f"force_{c}_n"]
            with np.errstate(invalid="ignore", divide="ignore"):
                share = np.where(total > 0, wf[:, k] / total, 0.0)
            share[~conv] = np.nan
            cols[f"meniscus_share_{c}"] = share
    if horns is not None:
        delta = np.array(horns[0], float).reshape(-1, 4, 3)
        root = np.array(horns[1], float).reshape(-1, 4)
        delta[~conv] = np.nan
        root[~conv] = np.nan
        delta[:, :, 2] *= zs[:, None]
        for k, hn in enumerate(HORN_NAMES):
            for i, ax in enumerate("xyz"):
                cols[f"delta_{hn}_{ax}_mm"] = delta[:, k, i]
            cols[f"root_force_{hn}_n"] = root[:, k]
    cols.update(_status_columns(status, conv, stable, kmin, n_iter, residual))
    return cols
