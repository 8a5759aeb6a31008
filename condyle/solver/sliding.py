"""The ligament knee (``contact = "ligament"``): packing and the batch run.

:func:`condyle.solver.solve` and :func:`condyle.solver.solve_batch` dispatch here for
ligament-mode models; the equations are in :mod:`condyle.solver._sliding`. Left knees
are solved as their mirror image, like the paper mode.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from condyle._typing import FloatArray
from condyle.geometry.frames import side_sign
from condyle.model.model import COMPARTMENTS, KneeModel
from condyle.solver._pack_contact import contact_stiffness, patch_block

__all__ = [
    "bundle_lengths_mm",
    "ligament_layout",
    "pack_sliding",
    "path_length_mm",
    "reference_length_mm",
    "run_sliding",
]


def ligament_layout(model: KneeModel) -> dict[str, np.ndarray]:
    """The bundles' packed ends, stiffness and slack length (right-knee convention),
    as arrays with one row per bundle: ``femur`` and ``tibia`` (n, 3) (a via point
    replaces the end of its bone), ``extra_mm`` (via point to insertion, constant),
    ``stiffness_n``, ``transition_strain`` and ``slack_mm`` with the group scales
    applied."""
    return bundle_layout(
        model.ligaments,
        model.side,
        model.reference_translation_mm,
        model.ligament_groups,
    )


def bundle_layout(ligs, side: str, reference_translation_mm, groups=None) -> dict:
    """:func:`ligament_layout` of bundles ``ligs`` in a knee of ``side`` whose tibial
    origin sits at ``reference_translation_mm`` in the reference pose (no model
    needed: the bundles, their side and their pose make the layout)."""
    n = len(ligs)
    zs = side_sign(side)
    mz = np.array([1.0, 1.0, zs])
    t0 = np.array(reference_translation_mm) * mz
    fm = np.array([lg.femur_mm for lg in ligs], float).reshape(n, 3) * mz
    tb = np.array([lg.tibia_mm for lg in ligs], float).reshape(n, 3) * mz
    extra = np.zeros(n)
    s_slack = np.ones(n)
    s_k = np.ones(n)
    slack = np.full(n, np.nan)
    for i, lg in enumerate(ligs):
        grp = groups.get(lg.group) if groups else None
        if grp is not None:
            s_slack[i], s_k[i] = grp.slack_scale, grp.stiffness_scale
        if lg.slack_length_mm is not None:
            slack[i] = lg.slack_length_mm
        if lg.via_mm is not None:
            # a via point fixed in one bone: the segment from it to that bone's
            # insertion has a constant length
            via = np.array(lg.via_mm) * mz
            if lg.via_body == "tibia":
                extra[i] = math.dist(tb[i], via)
                tb[i] = via
            else:
                extra[i] = math.dist(fm[i], via)
                fm[i] = via
    wraps = np.zeros((n, 18))
    for i, lg in enumerate(ligs):
        if lg.wrap_kind is not None:
            # the ends in the obstacle's body at the reference pose (no rotation)
            if lg.wrap_body == "tibia":
                wraps[i] = wrap_row(lg, mz, fm[i] - t0, tb[i])
            else:
                wraps[i] = wrap_row(lg, mz, fm[i], tb[i] + t0)
    # the reference lengths only where they give the slack length (a wrap's costs a
    # solve)
    l_ref = np.full(n, np.nan)
    for i in np.flatnonzero(np.isnan(slack)):
        l_ref[i] = _cached_length(tuple(fm[i]), tuple(tb[i]), tuple(t0), tuple(wraps[i]))
    l_ref += extra
    ref_strain = np.array([lg.reference_strain for lg in ligs], float)
    slack = np.where(np.isnan(slack), l_ref / (1.0 + ref_strain), slack)
    return {
        "names": [lg.name for lg in ligs],
        "femur": fm,
        "tibia": tb,
        "extra_mm": extra,
        "stiffness_n": np.array([lg.stiffness_n for lg in ligs], float) * s_k,
        "transition_strain": 2.0 * np.array([lg.linear_strain for lg in ligs], float),
        "slack_mm": slack * s_slack,
        "wrap": wraps,
    }


def wrap_row(lg, mz, femur=None, tibia=None) -> np.ndarray:
    """The packed wrap of a bundle (``_sliding.L_WRAP`` layout; ``mz`` the mirror).
    An ellipsoid's geodesic gets ``ceil(arc / GEO_STEP_MM)`` Runge-Kutta steps (4 to
    16), ``arc`` its geodesic's length in the reference pose (``femur``, ``tibia``: the
    packed ends in the obstacle's body there; without them, ``GEO_STEPS``)."""
    from condyle.solver import _wrap

    w = np.asarray(lg.wrap_axes, float).reshape(3, 3) * mz[:, None]
    radii = np.zeros(3)
    radii[: len(lg.wrap_radii_mm)] = lg.wrap_radii_mm
    row = np.concatenate(
        [
            [1.0 if lg.wrap_kind == "cylinder" else 2.0],
            [0.0 if lg.wrap_body == "femur" else 1.0],
            np.asarray(lg.wrap_centre_mm, float) * mz,
            w.reshape(-1),
            radii,
            [float(_wrap.GEO_STEPS)],
        ]
    )
    if lg.wrap_kind == "ellipsoid" and femur is not None:
        arc = _reference_arc_mm(tuple(row), tuple(femur), tuple(tibia))
        row[17] = float(np.clip(math.ceil(arc / GEO_STEP_MM), 4, 16))
    return row


GEO_STEP_MM = 2.0  # the geodesic's Runge-Kutta step length (at most), reference pose


@functools.lru_cache(maxsize=4096)
def _reference_arc_mm(row, moving, fixed) -> float:
    """The geodesic arc of an ellipsoid wrap (packed ``row``) between its moving and
    fixed ends in the obstacle's body (16 steps; cached: a model's variants share it).
    0 when the path does not wrap there."""
    from condyle.solver._wrap import E_LEN

    _, _, wrapped, ok, st = solve_wrap(
        np.array(row), np.array(moving), np.array(fixed), 16
    )
    return float(st[E_LEN]) if wrapped and ok else 0.0


def solve_wrap(wrap, moving, fixed, steps=None):
    """One wrapped path (packed ``wrap``), its ends in the obstacle's body: returns
    (length, dL/d(moving) in the body frame, wrapped, converged, ellipsoid state). The
    wrap kernels run interpreted: one-off numbers, not worth a compile."""
    from condyle._numba import _twin

    wk = _twin("condyle.solver._wrap")
    c, w, radii = wrap[2:5], wrap[5:14].reshape(3, 3), wrap[14:17]
    ml, fl = (moving - c) @ w, (fixed - c) @ w
    up, us = np.zeros(3), np.zeros(3)
    st = np.zeros(wk.STATE_SIZE)
    if wrap[0] == 1.0:
        length, wrapped = wk.cylinder_wrap(ml, fl, radii[0], up, us)
        ok = True
    else:
        n = int(wrap[17]) if steps is None else steps
        length, wrapped, ok = wk.ellipsoid_wrap(
            ml, fl, radii, st, np.zeros((4, 4)), n, up, us, wk.make_ellipsoid_ws()
        )
    return float(length), w @ up, bool(wrapped), bool(ok), st


@functools.lru_cache(maxsize=4096)
def _cached_length(femur, tibia, t0, wrap) -> float:
    return reference_length_mm(femur, tibia, np.array(t0), np.array(wrap))


def reference_length_mm(femur, tibia, t0, wrap) -> float:
    """Length of a bundle (packed ends, femoral and tibial frames) with the tibia at
    translation ``t0`` and no rotation, over its packed ``wrap`` if it has one."""
    return path_length_mm(femur, tibia, wrap, np.eye(3), np.asarray(t0, float))


def path_length_mm(femur, tibia, wrap, r, t) -> float:
    """Length of a bundle (packed ends and wrap, right-knee convention) with the tibia
    at rotation ``r`` and translation ``t`` (femoral frame): straight, or over its wrap
    obstacle (:func:`solve_wrap`). NaN when a wrap cannot be solved."""
    femur, tibia = np.asarray(femur, float), np.asarray(tibia, float)
    if wrap[0] == 0.0:
        return float(np.linalg.norm(femur - (r @ tibia + t)))
    if wrap[1] == 0.0:  # femoral obstacle: the tibial end moves
        m, fixed = r @ tibia + t, femur
    else:
        m, fixed = r.T @ (femur - t), tibia
    length, _, _, ok, _ = solve_wrap(np.asarray(wrap, float), m, fixed)
    return length if ok else math.nan


def bundle_lengths_mm(model: KneeModel, flexion_deg: float, q) -> dict[str, float]:
    """Every bundle's path length (mm; via segments included) at the pose ``q`` =
    (adduction deg, internal rotation deg, tx, ty, tz mm) of a right-knee model."""
    from condyle.geometry.frames import jcs_rotation

    if model.side != "right":
        raise ValueError("bundle_lengths_mm takes right knees (mirror a left one)")
    lay = ligament_layout(model)
    r = jcs_rotation(
        math.radians(flexion_deg), math.radians(q[0]), math.radians(q[1]), "right"
    )
    t = np.asarray(q[2:5], float)
    return {
        n: path_length_mm(lay["femur"][i], lay["tibia"][i], lay["wrap"][i], r, t)
        + float(lay["extra_mm"][i])
        for i, n in enumerate(lay["names"])
    }


def _pack_wedges(model: KneeModel, zs: float) -> FloatArray:
    """The menisci's block (:mod:`condyle.solver._meniscus`): each meniscus's points
    split at its centroid into the anterior and posterior horn segments, each with its
    root stiffness (0 when fixed) and the plateau's slopes at its centroid."""
    from condyle.solver import _meniscus as W

    head = np.zeros(W.HEAD)
    segs = []
    for k, n in enumerate(COMPARTMENTS):
        w = model.wedges.get(n)
        pts = np.zeros((0, 4)) if w is None else np.array(w.points, float)
        pts[:, 2] *= zs
        head[W.H_K + k] = 0.0 if w is None else w.stiffness_scale
        pl = model.plateaus[n]
        cx = float(np.average(pts[:, 0], weights=pts[:, 3])) if len(pts) else 0.0
        for j, part in enumerate((pts[pts[:, 0] >= cx], pts[pts[:, 0] < cx])):
            s = 2 * k + j
            head[W.H_N + s] = len(part)
            if w is not None and w.mobile:
                head[W.H_ROOT + s] = w.root_stiffness_n_per_mm
            c = (
                np.average(part[:, :3], axis=0, weights=part[:, 3])
                if len(part)
                else np.zeros(3)
            )
            # the slopes in the knee's own frame; z (and dy/dz) mirrored for the kernel
            hx, hz = pl.slopes(c[0], zs * c[2])
            head[W.H_TAN + 2 * s] = hx
            head[W.H_TAN + 2 * s + 1] = zs * hz
            segs.append(part.reshape(-1))
    return np.concatenate([head, *segs])


def _horn_motion(params_all: FloatArray, extra: FloatArray):
    """Each mobile horn segment's displacement on the tibia (n_m, n_f, 4, 3; kernel
    frame: along the plateau's tangent plane) and its root's force (n_m, n_f, 4; zero
    for fixed menisci)."""
    from condyle.solver import _meniscus as W
    from condyle.solver import _sliding as S

    u = extra[:, :, S.EXT_HORN : S.EXT_SIZE].reshape((*extra.shape[:2], W.N_SEG, 2))
    delta = np.zeros((*u.shape[:3], 3))
    root = np.zeros(u.shape[:3])
    for m, params in enumerate(params_all):
        o = int(params[S.S_WEDGE])
        if o == 0:
            continue
        tan = params[o + W.H_TAN : o + W.H_TAN + 2 * W.N_SEG].reshape(W.N_SEG, 2)
        kr = params[o + W.H_ROOT : o + W.H_ROOT + W.N_SEG]
        delta[m, :, :, 0] = u[m, :, :, 0]
        delta[m, :, :, 1] = u[m, :, :, 0] * tan[:, 0] + u[m, :, :, 1] * tan[:, 1]
        delta[m, :, :, 2] = u[m, :, :, 1]
        root[m] = kr * np.hypot(u[m, :, :, 0], u[m, :, :, 1])
    return delta, root


def pack_sliding(model: KneeModel) -> FloatArray:
    """The packed parameter vector of :mod:`condyle.solver._sliding`."""
    from condyle.solver import _sliding as S
    from condyle.solver._pack import condyle_row, load_rows

    if model.contact != "ligament":
        raise ValueError(f"model {model.name!r} has contact = {model.contact!r}")
    zs = side_sign(model.side)
    ligs = ligament_layout(model)
    p = np.zeros(S.S_LIG + S.LIG_SIZE * len(model.ligaments))
    if getattr(model, "patella", None) is not None:
        from condyle.solver.patella import pack_patella

        p[S.S_PAT] = len(p)
        p = np.concatenate([p, pack_patella(model.patella, zs)])
    if getattr(model, "wedges", None):
        p[S.S_WEDGE] = len(p)
        p = np.concatenate([p, _pack_wedges(model, zs)])
    kc = contact_stiffness(model)
    for k, n in enumerate(COMPARTMENTS):
        c = getattr(model, n)
        o = S.S_COND + S.COND_SIZE * k
        p[o : o + S.COND_SIZE] = condyle_row(c, zs)
    if model.cartilage.patch_spacing_mm > 0.0:
        p[S.S_PATCH] = len(p)
        p = np.concatenate([p, patch_block(model, zs, len(p))])
    for k, n in enumerate(COMPARTMENTS):
        pl = model.plateaus[n]
        o = S.S_PLAT + S.PLAT_SIZE * k
        p[o : o + S.PLAT_SIZE] = (
            pl.x0_mm,
            zs * pl.z0_mm,
            pl.y0_mm,
            pl.slope_sagittal,
            zs * pl.slope_frontal,
            pl.curvature_sagittal_per_mm,
            zs * pl.curvature_twist_per_mm,
            pl.curvature_frontal_per_mm,
            kc[n],
        )
        men = model.menisci.get(n)
        if men is not None:
            o = S.S_MEN + S.MEN_SIZE * k
            p[o : o + S.MEN_SIZE] = (men.x_mm, zs * men.z_mm, men.stiffness_n_per_mm)
    for k, n in enumerate(COMPARTMENTS):
        pl = model.plateaus[n]
        p[S.S_FIT + 2 * k : S.S_FIT + 2 * k + 2] = (pl.half_length_mm, pl.half_width_mm)
        fx, fy, fz = getattr(model, n).flexion_facet_centre_mm()
        p[S.S_FFC + 3 * k : S.S_FFC + 3 * k + 3] = (fx, fy, zs * fz)
    load, ml, t0 = load_rows(model, zs)
    p[S.S_LOAD : S.S_LOAD + 8] = load
    p[S.S_ML : S.S_ML + 2] = ml
    p[S.S_REF : S.S_REF + 3] = t0
    n = len(ligs["names"])
    p[S.S_NLIG] = n
    if n:
        block = np.column_stack(
            [
                ligs["femur"],
                ligs["tibia"],
                ligs["stiffness_n"],
                ligs["transition_strain"],
                ligs["slack_mm"],
                ligs["extra_mm"],
                ligs["wrap"],
            ]
        )
        p[S.S_LIG : S.S_LIG + S.LIG_SIZE * n] = block.reshape(-1)
    return p


def run_sliding(
    params_all: FloatArray, alphas: FloatArray, loads: FloatArray, n_lig: int, opts
) -> dict:
    """Solve packed ligament-knee models (rows) on one flexion grid, under their
    per-frame ``loads`` ((n_models, n_frames or 0, 8)); the raw arrays."""
    from condyle.solver import _patella as P
    from condyle.solver import _sliding as S

    n_m, n_f = params_all.shape[0], alphas.shape[0]
    o = {
        "q": np.full((n_m, n_f, 5), np.nan),
        "status": np.zeros((n_m, n_f), np.int64),
        "iter": np.zeros((n_m, n_f), np.int64),
        "res": np.full((n_m, n_f), np.nan),
        "stable": np.zeros((n_m, n_f), bool),
        "kmin": np.full((n_m, n_f), np.nan),
        "x": np.full((n_m, n_f, 2, 3), np.nan),
        "depth": np.full((n_m, n_f, 2), np.nan),
        "lam": np.full((n_m, n_f, 2), np.nan),
        "meniscus": np.full((n_m, n_f, 2), np.nan),
        "ligament": np.full((n_m, n_f, max(n_lig, 1)), np.nan),
        "extra": np.full((n_m, n_f, S.EXT_SIZE), np.nan),
    }
    from condyle._numba import kernels

    kernels(S).solve_batch(
        np.ascontiguousarray(params_all),
        np.ascontiguousarray(alphas),
        np.ascontiguousarray(loads),
        opts.kernel_steps(),
        tuple(o[k] for k in S.OUTPUTS),
    )
    o["patella"] = o["extra"][:, :, S.EXT_PATELLA : S.EXT_PATELLA + P.OUT_SIZE]
    o["wedge"] = o["extra"][:, :, S.EXT_WEDGE : S.EXT_WEDGE + 2]
    o["delta"], o["root"] = _horn_motion(params_all, o["extra"])
    o["contact"] = "ligament"
    o["ffc"] = params_all[:, S.S_FFC : S.S_FFC + 6].reshape(n_m, 2, 3).copy()
    fit = np.empty((n_m, 2, 4))
    for k in range(2):
        o_p = S.S_PLAT + S.PLAT_SIZE * k
        fit[:, k, 0:2] = params_all[:, o_p : o_p + 2]
        fit[:, k, 2:4] = params_all[:, S.S_FIT + 2 * k : S.S_FIT + 2 * k + 2]
    o["plateau_fit"] = fit
    return o
