"""From a femur and a tibia mesh to the knee geometry the model consumes.

:func:`extract_knee` builds the anatomical frames (:mod:`condyle.anatomy.frames`), takes
each condyle's sagittal articular profile and fits an ellipse to it
(:mod:`condyle.anatomy.profiles`, :mod:`condyle.fitting`), estimates the condyle's
mediolateral semi-axis from its frontal curvature, and places the four meniscal horn
points (:mod:`condyle.anatomy.tibia`). The result, :class:`KneeGeometry`, is saved as
JSON. A mesh coarser than a segmentation (median edge above 4 mm, as OpenSim's generic
bones) is first refined to 2 mm edges on its own facets (``BoneMesh.refined``), and
the record's notes say so: its fits then describe those facets.

Condyle numbers (femoral frame, mm; theta in degrees)
    ``a_mm, b_mm, xc_mm, yc_mm, theta_deg``: the geometric least-squares ellipse of the
    profile (``a`` along ``theta``, ``a >= b``) with standard errors and covariance;
    ``plane_z_mm`` the sagittal plane; ``rms_mm`` the orthogonal residual;
    ``short_arc`` the fitter's flag (a and b individually poorly determined).
    ``posterior_radius_mm``: the flexion-facet circle, fitted to the profile points with
    polar angle 10-120 degrees: the facet that articulates from about 10-20 to 120
    degrees of flexion, circular in sagittal section (Iwaki et al. 2000, J Bone Joint
    Surg Br 82:1189-1195; Freeman & Pinskerova 2005, J Biomech 38:197-208). Published
    flexion-facet radii are about 17-22 mm (``studies/data/condyle_geometry_literature.csv``); the
    shipped MRI and atlas femurs give 19.0-21.9 mm. (Narrower arcs such as 45-120
    degrees give 18.3-19.9 mm, the whole -20..120 degree arc 21.4-24.3 mm: the profile
    is not exactly circular, so the arc is part of the definition.)
    ``c_mm``: the mediolateral semi-axis of the condyle ellipsoid, chosen so that the
    ellipsoid's frontal curvature at the distal-most point of the fitted ellipse equals
    the measured one (``frontal_radius_mm``, a circle through the condyle's distal
    outline in the coronal plane through the profile's circle centre, over the middle
    60% of the condyle's width, at most +-8 mm about the sagittal plane; of a point
    cloud, the outline is read off local quadratic height fields through the distal
    points, :func:`_distal_outline_points`). For the ellipsoid ``(u/a)^2 + (v/b)^2 + (w/c)^2 = 1`` the frontal
    radius at an in-plane point ``(u, v)`` is ``c^2 |(u/a^2, v/b^2)|``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from condyle._typing import FloatArray
from condyle.anatomy.bone import BoneSurface, load_bone
from condyle.anatomy.frames import AnatomyError, femur_frame, given_frames, tibia_frame
from condyle.anatomy.mesh import COARSE_EDGE_MM, FINE_EDGE_MM, BoneMesh
from condyle.anatomy.points import BonePoints
from condyle.anatomy.profiles import SagittalProfile, _circle_lsq, bone_profile
from condyle.anatomy.tibia import horns_from_menisci, horns_from_rule
from condyle.fitting import fit_ellipse
from condyle.geometry.frames import RigidTransform
from condyle.model.geometry import (  # the record this module fills in
    CondyleGeometry,
    KneeGeometry,
    load_knee_geometry,
)

__all__ = ["CondyleGeometry", "KneeGeometry", "extract_knee", "load_knee_geometry"]

POSTERIOR_ARC_DEG = (10.0, 120.0)
BONE_PLATEAU_CORE = 0.5


def _frontal_radius(bone, centre_x: float, plane_z: float, half_width: float) -> float:
    """The frontal radius (module docstring) of a bone in the femoral frame."""
    if bone.kind == "points":
        out = _distal_outline_points(bone, centre_x, plane_z, half_width)
    else:
        pts = bone.section_points(
            np.array([centre_x, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
        )
        pts = pts[np.abs(pts[:, 2] - plane_z) < half_width]
        out = _lowest_per_bin(pts, plane_z)
    if out is None or len(out) < 10:
        return float("nan")
    for _ in range(3):
        if len(out) < 6:
            return float("nan")
        c, r = _circle_lsq(out)
        res = np.abs(np.linalg.norm(out - c, axis=1) - r)
        keep = res <= 0.3 + 3.0 * np.median(res)
        if keep.all():
            break
        out = out[keep]
    return float(r)


def _lowest_per_bin(pts: FloatArray, plane_z: float) -> FloatArray:
    """The distal outline, (y, z): the lowest section point per 1 mm bin of z (a bin
    the outline skips would pick up other bone above: such points are dropped by the
    residual test of :func:`_frontal_radius`). (Floor bins: not symmetric under
    z -> -z; centred bins move knee A's medial c by 2 mm, a sensitivity of this
    estimate to the bin phase that is left as it is.)"""
    bins = np.floor((pts[:, 2] - plane_z) / 1.0).astype(int)
    order = np.lexsort((pts[:, 1], bins))
    first = np.r_[True, bins[order][1:] != bins[order][:-1]]
    return pts[order][first][:, 1:]


def _distal_outline_points(bone, centre_x: float, plane_z: float, half: float):
    """The distal outline of a point cloud in the coronal plane ``x = centre_x``, as a
    mesh section gives it: the surface height ``y(centre_x, z)`` every 0.25 mm from a
    quadratic height field fitted to the points within 2 mm (in z) and 5 mm (in x),
    and within 4 mm of their lowest (trimmed at 3 robust SDs), then the lowest of each
    1 mm bin (:func:`_lowest_per_bin`). A slab of points holds too few distal points
    for the section itself."""
    p = bone.points_mm
    band = (np.abs(p[:, 0] - centre_x) < 5.0) & (np.abs(p[:, 2] - plane_z) < half + 2.0)
    p = p[band]
    zs = np.arange(plane_z - half + 0.125, plane_z + half, 0.25)
    out = []
    for z in zs:
        q = p[np.abs(p[:, 2] - z) < 2.0]
        if len(q) < 10:
            continue
        q = q[q[:, 1] < q[:, 1].min() + 4.0]
        y = _height_at(q, centre_x, z)
        if y is not None:
            out.append((y, z))
    if len(out) < 10:
        return None
    return _lowest_per_bin(np.array([(centre_x, y, z) for y, z in out]), plane_z)


def _height_at(q: FloatArray, x0: float, z0: float) -> float | None:
    """``y(x0, z0)`` of the quadratic height field through ``q`` (trimmed)."""
    dx, dz = q[:, 0] - x0, q[:, 2] - z0
    a = np.column_stack([np.ones_like(dx), dx, dz, 0.5 * dx * dx, dx * dz, 0.5 * dz * dz])
    keep = np.ones(len(q), bool)
    coef = None
    for _ in range(3):
        if keep.sum() < 8:
            return None
        coef = np.linalg.lstsq(a[keep], q[keep, 1], rcond=None)[0]
        res = q[:, 1] - a @ coef
        sd = 1.4826 * float(np.median(np.abs(res[keep])))
        new = np.abs(res) <= max(3.0 * sd, 0.05)
        if (new == keep).all():
            break
        keep = new
    return float(coef[0])


def _condyle(bone, prof: SagittalProfile, lobe: tuple[float, float]) -> CondyleGeometry:
    fit = fit_ellipse(prof.points_mm)
    if not fit:
        raise AnatomyError(
            f"ellipse fit of the condyle profile at z = "
            f"{prof.plane_z_mm:.1f} mm failed: {fit.message}"
        )
    se = fit.stderr
    post = (prof.phi_deg >= POSTERIOR_ARC_DEG[0]) & (prof.phi_deg <= POSTERIOR_ARC_DEG[1])
    if post.sum() >= 10:
        c_post, r_post = _circle_lsq(prof.points_mm[post])
    else:
        c_post, r_post = np.full(2, np.nan), float("nan")
    # frontal curvature -> mediolateral semi-axis
    e = fit.ellipse
    t = np.linspace(0, 2 * np.pi, 3600)
    pts = e.points(t)
    k = int(np.argmin(pts[:, 1]))
    u = math.cos(t[k]) * e.a
    v = math.sin(t[k]) * e.b
    g = math.hypot(u / e.a**2, v / e.b**2)
    half = min(8.0, 0.3 * (lobe[1] - lobe[0]))
    r_front = _frontal_radius(bone, float(prof.centre_mm[0]), prof.plane_z_mm, half)
    c = math.sqrt(r_front / g) if math.isfinite(r_front) and r_front > 0 else float("nan")
    cov = [[float(x) for x in row] for row in fit.cov]
    return CondyleGeometry(
        a_mm=fit.a,
        b_mm=fit.b,
        xc_mm=fit.xc,
        yc_mm=fit.yc,
        theta_deg=math.degrees(fit.theta),
        plane_z_mm=prof.plane_z_mm,
        c_mm=c,
        frontal_radius_mm=r_front,
        posterior_radius_mm=r_post,
        rms_mm=fit.rms,
        se_a_mm=float(se[2]),
        se_b_mm=float(se[3]),
        se_xc_mm=float(se[0]),
        se_yc_mm=float(se[1]),
        se_theta_deg=math.degrees(se[4]),
        cov=cov,
        short_arc=fit.short_arc,
        arc_span_deg=fit.arc_span_deg,
        n_points=fit.n_points,
        profile_arc_deg=(float(prof.phi_deg.min()), float(prof.phi_deg.max())),
        circle_centre_mm=(float(prof.centre_mm[0]), float(prof.centre_mm[1])),
        circle_radius_mm=prof.radius_mm,
        posterior_centre_mm=(float(c_post[0]), float(c_post[1])),
    )


def _horns(tf, tm, menisci):
    """The four horn points (from the menisci, or by the rule) and a note on how."""
    notes = []
    if menisci is not None:
        men = [
            m if isinstance(m, BoneSurface) else load_bone(m, units=tm.units)
            for m in menisci
        ]
        horns = horns_from_menisci(tf, men[0], men[1])
    else:
        horns = horns_from_rule(tf)
        notes.append(
            "horn points placed by the rule of condyle.anatomy.tibia.HORN_RULE "
            "(fractions measured on the mskt set-B menisci)"
        )
    return horns, notes


def extract_knee(
    femur: BoneMesh | BonePoints | str | Path,
    tibia: BoneMesh | BonePoints | str | Path,
    *,
    menisci: tuple[BoneMesh | BonePoints | str | Path, ...] | None = None,
    side: str | None = None,
    plane_z_mm: dict[str, float] | None = None,
    units: str = "auto",
    frames: str = "detect",
    ligaments: str | None = None,
    return_profiles: bool = False,
):
    """Knee geometry from a femur and a tibia mesh (and optionally the menisci).

    Parameters
    ----------
    femur, tibia : BoneMesh, BonePoints or path
        Distal femur and proximal tibia (or whole bones), any pose, mm/cm/m: triangle
        meshes, or point clouds (:mod:`condyle.anatomy.points`: sections become slabs,
        normals are estimated; ``inputs`` in the record says what was used).
    menisci : (medial, lateral), optional
        Meniscus meshes in the tibia's coordinates; without them the horn points follow
        :data:`condyle.anatomy.tibia.HORN_RULE`.
    side : {"right", "left"}, optional
        Inferred from the femur when omitted.
    plane_z_mm : {"medial": z, "lateral": z}, optional
        Override the automatic sagittal planes (femoral frame, mm).
    frames : {"detect", "given"}
        ``"given"``: the meshes are already in the knee's femoral and tibial frames
        (a model whose joint frames coincide at zero angles, such as the OpenSim JAM
        knees); no frame is detected (:func:`condyle.anatomy.frames.given_frames`) and
        ``side`` is required.
    ligaments : {"lenhart2015"}, optional
        Also fit the tibial plateaus (:mod:`condyle.anatomy.plateau`, on the tibia's
        proximal surface) and transfer the Lenhart 2015 bundles by registering its
        bones onto these (:func:`condyle.anatomy.lenhart.transfer_ligaments`;
        ``RegistrationError`` when the registration fails or is clearly wrong), for
        ``model_from_geometry(..., contact="ligament")``.
    return_profiles : bool
        Also return ``{"medial": SagittalProfile, "lateral": ...}`` and the tibial frame
        (for figures).

    Raises
    ------
    FileNotFoundError, ValueError, AnatomyError
        Missing or unreadable files, ambiguous units, or meshes that are not a distal
        femur / proximal tibia (the message says which check failed).
    """
    fm = femur if isinstance(femur, BoneSurface) else load_bone(femur, units=units)
    tm = tibia if isinstance(tibia, BoneSurface) else load_bone(tibia, units=units)
    fm, tm = _fine_enough(fm), _fine_enough(tm)
    ff, tf = _knee_frames(fm, tm, frames, side, plane_z_mm)
    local_bone = fm.transformed(ff.transform.rotation, ff.transform.translation)
    local = local_bone.vertices_mm
    profiles = {
        k: bone_profile(local_bone, ff.plane_z_mm[k]) for k in ("medial", "lateral")
    }
    condyles = {k: _condyle(local_bone, p, ff.lobe_z_mm[k]) for k, p in profiles.items()}
    horns, notes = _horns(tf, tm, menisci)
    notes.extend(_refined_notes(fm, tm))
    for k, c in condyles.items():
        if c.short_arc:
            notes.append(
                f"{k} condyle: short arc - a and b individually poorly "
                "determined (the curve is well determined)"
            )
    tib_in_fem = ff.transform @ tf.transform.inverse()
    extra: dict = {}
    if ligaments is not None:
        extra = _ligament_extras(ligaments, ff, tf, fm, tm, local, condyles)
    record = KneeGeometry(
        side=ff.side,
        condyles=condyles,
        horns_mm={k: tuple(float(x) for x in v) for k, v in horns.points_mm.items()},
        horn_method=horns.method,
        plateau_centres_mm={
            k: tuple(float(x) for x in v) for k, v in tf.compartment_centres_mm.items()
        },
        femur_frame=ff.transform.to_list(),
        tibia_frame=tf.transform.to_list(),
        tibia_in_femur=tib_in_fem.to_list(),
        sources={
            "femur": fm.source,
            "tibia": tm.source,
            **({"menisci": ", ".join(str(m) for m in menisci)} if menisci else {}),
        },
        units={"femur": fm.units, "tibia": tm.units},
        side_inferred=ff.side_inferred,
        notes=notes,
        inputs={"femur": _input(fm), "tibia": _input(tm)},
        **extra,
    )
    if return_profiles:
        return record, {
            "profiles": profiles,
            "femur_frame": ff,
            "tibia_frame": tf,
            "femur_local": local,
            "femur_faces": fm.faces,
        }
    return record


def _ligament_extras(which, ff, tf, fm, tm, femur_local, condyles) -> dict:
    """Plateau fits and transferred ligaments for the ligament knee."""
    from dataclasses import asdict as _asdict

    from condyle.anatomy.lenhart import transfer_ligaments
    from condyle.anatomy.plateau import plateaus_from_mesh, plateaus_from_samples

    if which != "lenhart2015":
        raise ValueError(f"ligaments: the only template is 'lenhart2015', got {which!r}")
    tib = tm.transformed(tf.transform.rotation, tf.transform.translation)
    tib_local = tib.vertices_mm
    top = float(tib_local[:, 1].max())
    try:
        # on bone the top 15 mm also hold the eminence and the rim: keep the flatter
        # (normals within 25 deg of proximal) central half of each compartment
        if tib.kind == "mesh":
            # the articular region: faces whose vertices all lie within 15 mm of the top
            near = tib_local[:, 1] > top - 15.0
            faces = tm.faces[near[tm.faces].all(axis=1)]
            plats = plateaus_from_mesh(
                tib_local, faces, side=ff.side, core=BONE_PLATEAU_CORE, min_normal_y=0.9
            )
        else:
            pts, area, nrm = tib.samples()
            near = pts[:, 1] > top - 15.0
            plats = plateaus_from_samples(
                pts[near],
                area[near],
                nrm[near],
                side=ff.side,
                core=BONE_PLATEAU_CORE,
                min_normal_y=0.9,
                what="points",
            )
    except (AnatomyError, ValueError) as exc:
        raise AnatomyError(f"tibia {tm.source}: {exc}") from None
    comps = tf.compartment_centres_mm
    res = transfer_ligaments(
        femur_local,
        fm.faces,
        tib_local,
        tm.faces,
        side=ff.side,
        femur_width_mm=abs(
            condyles["lateral"].plane_z_mm - condyles["medial"].plane_z_mm
        ),
        tibia_width_mm=abs(float(comps["lateral"][2]) - float(comps["medial"][2])),
    )
    return {
        "plateaus": {k: _asdict(v) for k, v in plats.items()},
        "plateau_surface": "bone",
        "ligaments": res["ligaments"],
        "registration": {"template": res["template"], **res["registration"]},
    }


def _knee_frames(fm, tm, frames: str, side, plane_z_mm):
    """The femoral and tibial frames: detected, or the meshes' own (``"given"``)."""
    if frames == "given":
        if side is None:
            raise ValueError("extract_knee(frames='given') needs side='right' or 'left'")
        try:
            return given_frames(fm, tm, side=side, plane_z_mm=plane_z_mm)
        except AnatomyError as exc:
            raise AnatomyError(f"{fm.source} / {tm.source}: {exc}") from None
    if frames != "detect":
        raise ValueError(f"frames must be 'detect' or 'given', got {frames!r}")
    try:
        ff = femur_frame(fm, side=side, plane_z_mm=plane_z_mm)
    except AnatomyError as exc:
        raise AnatomyError(f"femur {fm.source}: {exc}") from None
    try:
        tf = tibia_frame(tm, side=ff.side)
    except AnatomyError as exc:
        raise AnatomyError(f"tibia {tm.source}: {exc}") from None
    return ff, tf


def _fine_enough(bone):
    """A mesh coarser than ``COARSE_EDGE_MM`` refined to ``FINE_EDGE_MM`` (its own
    facets, split); anything else as it is."""
    if isinstance(bone, BoneMesh) and bone.median_edge_mm() > COARSE_EDGE_MM:
        return bone.refined(FINE_EDGE_MM)
    return bone


def _refined_notes(femur, tibia) -> list[str]:
    """A note for each bone that :func:`_fine_enough` refined."""
    out = []
    for label, bone in (("femur", femur), ("tibia", tibia)):
        r = getattr(bone, "refined_from", None)
        if r:
            out.append(
                f"{label} mesh is coarse (median edge {r['median_edge_mm']:.1f} mm, "
                f"{r['vertices']} vertices): its facets were split to edges of at most "
                f"{r['max_edge_mm']:g} mm before the extraction; the profiles follow "
                "its flat facets, so the fits describe the mesh, not a smoother bone"
            )
    return out


def _input(bone) -> dict:
    """How a bone was given: a mesh (its size) or points (what cleaning and the slabs
    used: :meth:`condyle.anatomy.points.BonePoints.summary`)."""
    return {"kind": bone.kind, **bone.summary()}


def _tibia_in_femur(record: KneeGeometry) -> RigidTransform:
    return RigidTransform.from_matrix(record.tibia_in_femur)
