"""Knee models from an extracted :class:`~condyle.model.geometry.KneeGeometry`, in
either contact mode, and the paper-mode knee of a ligament knee."""

from __future__ import annotations

import math

import numpy as np

from condyle.model.model import (
    HORN_NAMES,
    PASSIVE_LOAD_N,
    Cartilage,
    Condyle,
    ContactPoint,
    JointLoad,
    KneeModel,
    Ligament,
    MLRestraint,
    Plateau,
)

__all__ = ["condyle_with_cartilage", "model_from_geometry", "paper_model_from_ligament"]


def condyle_with_cartilage(c, thickness_mm: float) -> Condyle:
    """The articular condyle of a fitted bone condyle ``c`` (a ``CondyleGeometry``):
    every semi-axis grown by the cartilage ``thickness_mm``; a missing or non-positive
    mediolateral semi-axis taken as 20 mm."""
    c_mm = c.c_mm if math.isfinite(c.c_mm) and c.c_mm > 0 else 20.0
    t = thickness_mm
    return Condyle(
        a_mm=c.a_mm + t,
        b_mm=c.b_mm + t,
        xc_mm=c.xc_mm,
        yc_mm=c.yc_mm,
        theta_deg=c.theta_deg,
        z_mm=c.plane_z_mm,
        c_mm=c_mm + t,
    )


def model_from_geometry(
    geometry,
    *,
    meniscus_stiffness_n_per_mm: float | tuple[float, float, float] | None = None,
    joint_consistent: bool = False,
    load: JointLoad | None = None,
    ml_restraint: MLRestraint | None = None,
    name: str | None = None,
    contact: str = "paper",
    femoral_cartilage_mm: float = 2.0,
    tibial_cartilage_mm: float = 3.0,
) -> KneeModel:
    """A knee model from a :class:`condyle.anatomy.KneeGeometry`.

    ``contact="ligament"`` builds the ligament knee from a geometry extracted with
    ``ligaments="lenhart2015"``: the condyles grown by ``femoral_cartilage_mm``, the
    plateau fits raised by ``tibial_cartilage_mm`` when they were fitted to bone, the
    transferred bundles with their slack lengths from the template's reference strains
    in this knee's reference pose (zero angles, the tibia at the height where condyles
    and plateaus touch), the passive protocol (20 N) unless ``load`` is given, and no
    mediolateral spring (the collaterals hold the tibia).

    The condyles and horn points are the extracted ones. With ``joint_consistent``
    (both meshes from one scan) the tibia's scanned position in the femoral frame is the
    reference translation and the neutral position of the mediolateral restraint;
    otherwise the tibial origin starts under the femoral origin, at the height where the
    horns meet the condyles.
    """
    if contact == "ligament":
        return _ligament_model_from_geometry(
            geometry,
            load=load,
            name=name,
            femoral_cartilage_mm=femoral_cartilage_mm,
            tibial_cartilage_mm=tibial_cartilage_mm,
        )
    if contact != "paper":
        raise ValueError(f"contact must be 'paper' or 'ligament', got {contact!r}")
    conds = {}
    for n in ("medial", "lateral"):
        c = geometry.condyles[n]
        c_mm = c.c_mm if math.isfinite(c.c_mm) and c.c_mm > 0 else 20.0
        conds[n] = Condyle(
            a_mm=c.a_mm,
            b_mm=c.b_mm,
            xc_mm=c.xc_mm,
            yc_mm=c.yc_mm,
            theta_deg=c.theta_deg,
            z_mm=c.plane_z_mm,
            c_mm=c_mm,
        )
    if meniscus_stiffness_n_per_mm is None:
        ks: tuple[float, float, float] = ContactPoint(x_mm=0, y_mm=0, z_mm=0).stiffness
    elif isinstance(meniscus_stiffness_n_per_mm, int | float):
        ks = (float(meniscus_stiffness_n_per_mm),) * 3
    else:
        ks = tuple(float(k) for k in meniscus_stiffness_n_per_mm)
    horns = {
        h: ContactPoint(
            x_mm=p[0],
            y_mm=p[1],
            z_mm=p[2],
            stiffness_x_n_per_mm=ks[0],
            stiffness_y_n_per_mm=ks[1],
            stiffness_z_n_per_mm=ks[2],
        )
        for h, p in geometry.horns_mm.items()
        if h in HORN_NAMES
    }
    if joint_consistent:
        t = np.asarray(geometry.tibia_in_femur, dtype=float)[:3, 3]
        ref = tuple(float(v) for v in t)
        neutral = ref[2]
    else:
        # distal-most points of the condyle ellipses vs the horns' mean height
        ys = []
        for c in conds.values():
            th = math.radians(c.theta_deg)
            ys.append(c.yc_mm - math.hypot(c.a_mm * math.sin(th), c.b_mm * math.cos(th)))
        hy = float(np.mean([p.y_mm for p in horns.values()]))
        ref = (0.0, float(np.mean(ys)) - hy, 0.0)
        neutral = 0.0
    mlr = ml_restraint or MLRestraint(neutral_mm=neutral)
    return KneeModel(
        name=name or "knee",
        side=geometry.side,
        medial=conds["medial"],
        lateral=conds["lateral"],
        horns=horns,
        ml_restraint=mlr,
        load=load or JointLoad(),
        reference_translation_mm=ref,
    )


def paper_model_from_ligament(
    model: KneeModel, *, horn_fraction: float = 0.8, name: str | None = None
) -> KneeModel:
    """The paper's four-horn model of the same knee as a ligament-mode model, for side
    by side comparisons: the same condyles; each compartment's two horn points at
    ``x0 +- horn_fraction * half_length`` of its plateau, in the condyle's sagittal
    plane, on the condyle's mid-sagittal ellipse at the reference pose (where the
    meniscal horns hold the condyle in paper 001). Default menisci (1000 N/mm),
    mediolateral restraint (200 N/mm) and load (700 N); no ligaments."""
    if model.contact != "ligament":
        raise ValueError("paper_model_from_ligament needs a contact = 'ligament' model")
    t0 = np.array(model.reference_translation_mm)
    horns = {}
    for comp in ("medial", "lateral"):
        c = getattr(model, comp)
        pl = model.plateaus[comp]
        th = math.radians(c.theta_deg)
        for end, sgn in (("anterior", 1.0), ("posterior", -1.0)):
            x = pl.x0_mm + sgn * horn_fraction * pl.half_length_mm + t0[0]
            # lowest y of the ellipse at this x: points c + a cos s u + b sin s v
            s = np.linspace(0.0, 2.0 * np.pi, 20001)
            ex = (
                c.xc_mm
                + c.a_mm * np.cos(s) * math.cos(th)
                - c.b_mm * np.sin(s) * math.sin(th)
            )
            ey = (
                c.yc_mm
                + c.a_mm * np.cos(s) * math.sin(th)
                + c.b_mm * np.sin(s) * math.cos(th)
            )
            lower = ey < c.yc_mm
            i = int(np.argmin(np.where(lower, np.abs(ex - x), np.inf)))
            horns[f"{comp}_{end}"] = ContactPoint(
                x_mm=float(ex[i] - t0[0]), y_mm=float(ey[i] - t0[1]), z_mm=c.z_mm - t0[2]
            )
    return KneeModel(
        name=name or f"{model.name} (paper mode, four horns)",
        side=model.side,
        medial=model.medial,
        lateral=model.lateral,
        horns=horns,
        reference_translation_mm=model.reference_translation_mm,
    )


def _wrap_of(d: dict) -> dict:
    """The wrap fields of a transferred bundle (:func:`condyle.anatomy.lenhart.
    transfer_ligaments`), or none for geometries extracted before wraps."""
    if d.get("wrap_kind") is None:
        return {}
    return {
        "wrap_kind": d["wrap_kind"],
        "wrap_body": d["wrap_body"],
        "wrap_centre_mm": tuple(d["wrap_centre_mm"]),
        "wrap_axes": tuple(d["wrap_axes"]),
        "wrap_radii_mm": tuple(d["wrap_radii_mm"]),
    }


def _ligament_model_from_geometry(
    geometry, *, load, name, femoral_cartilage_mm, tibial_cartilage_mm
) -> KneeModel:
    from dataclasses import replace as _replace

    if not geometry.plateaus or not geometry.ligaments:
        raise ValueError(
            "model_from_geometry(contact='ligament') needs plateaus and ligaments in the "
            "geometry: extract it with ligaments='lenhart2015' "
            "(condyle extract ... --ligaments lenhart2015)"
        )
    conds = {
        n: condyle_with_cartilage(geometry.condyles[n], femoral_cartilage_mm)
        for n in ("medial", "lateral")
    }
    lift = tibial_cartilage_mm if geometry.plateau_surface == "bone" else 0.0
    plats = {}
    for n in ("medial", "lateral"):
        pl = Plateau(**geometry.plateaus[n])
        plats[n] = _replace(pl, y0_mm=pl.y0_mm + lift)
    # reference pose: zero angles, condyles touching the plateaus (mean of the two)
    gaps = []
    for n in ("medial", "lateral"):
        c = conds[n]
        th = math.radians(c.theta_deg)
        s = np.linspace(0.0, 2.0 * np.pi, 7201)
        ex = (
            c.xc_mm
            + c.a_mm * np.cos(s) * math.cos(th)
            - c.b_mm * np.sin(s) * math.sin(th)
        )
        ey = (
            c.yc_mm
            + c.a_mm * np.cos(s) * math.sin(th)
            + c.b_mm * np.sin(s) * math.cos(th)
        )
        i = int(np.argmin(ey))
        gaps.append(float(ey[i] - plats[n].height(ex[i], c.z_mm)))
    ref = (0.0, float(np.mean(gaps)), 0.0)
    ligs = tuple(
        Ligament(
            name=d["name"],
            femur_mm=tuple(d["femur_mm"]),
            tibia_mm=tuple(d["tibia_mm"]),
            via_mm=None if d.get("via_mm") is None else tuple(d["via_mm"]),
            via_body=d.get("via_body", "tibia"),
            stiffness_n=d["stiffness_n"],
            linear_strain=d["linear_strain"],
            reference_strain=d["reference_strain"],
            **_wrap_of(d),
        )
        for d in geometry.ligaments
    )
    return KneeModel(
        name=name or "knee (ligament contact)",
        side=geometry.side,
        contact="ligament",
        medial=conds["medial"],
        lateral=conds["lateral"],
        plateaus=plats,
        cartilage=Cartilage(thickness_mm=femoral_cartilage_mm + tibial_cartilage_mm),
        ligaments=ligs,
        ml_restraint=MLRestraint(stiffness_n_per_mm=0.0),
        load=load or JointLoad.compressive(PASSIVE_LOAD_N),
        reference_translation_mm=ref,
    )
