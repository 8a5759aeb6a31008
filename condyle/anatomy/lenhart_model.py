"""The Lenhart 2015 ligament knee, built: :func:`build_lenhart_model`.

The choices it makes are written down in :mod:`condyle.anatomy.lenhart`, which holds
the source's bundles and their transfer to other knees. The builder sits above both
that module and :mod:`condyle.anatomy.extract`: it fits the condyles with
``extract_knee``, while ``extract_knee`` transfers the Lenhart bundles for a subject's
ligament knee. Kept apart, neither module imports the other's importer.
"""

from __future__ import annotations

from pathlib import Path

from condyle._paths import repo_root
from condyle.anatomy.extract import extract_knee
from condyle.anatomy.femoral_surface import with_femoral_surface
from condyle.anatomy.lenhart import read_lenhart_ligaments, transfer_ligaments
from condyle.anatomy.lenhart_patella import build_lenhart_patella, femoral_points
from condyle.anatomy.menisci import meniscus_wedges
from condyle.anatomy.mesh import load_mesh
from condyle.anatomy.patella_transfer import transfer_patella
from condyle.anatomy.plateau import plateau_surfaces, plateaus_from_mesh
from condyle.model.from_geometry import condyle_with_cartilage
from condyle.model.model import (
    PASSIVE_LOAD_N,
    Cartilage,
    JointLoad,
    KneeModel,
    MLRestraint,
)
from condyle.model.patella import DEFAULT_QUADRICEPS_FORCE_N
from condyle.model.wedges import DEFAULT_ROOT_STIFFNESS_N_PER_MM

__all__ = ["build_lenhart_model", "subject_patella"]


def build_lenhart_model(
    meshes: str | Path | None = None,
    ligaments_csv: str | Path | None = None,
    *,
    femoral_cartilage_mm: float = 2.0,
    wrap: bool | str = True,
    itb: bool = True,
    hip_flexion_deg: float = 0.0,
    load: JointLoad | None = None,
    patella: bool = False,
    quadriceps_force_n: float = DEFAULT_QUADRICEPS_FORCE_N,
    menisci: bool = False,
    meniscus_modulus_mpa: float = 5.0,
    mobile_menisci: bool = True,
    meniscus_root_stiffness_n_per_mm: float = DEFAULT_ROOT_STIFFNESS_N_PER_MM,
    patch_spacing_mm: float = 0.0,
    own_surfaces: bool = False,
) -> KneeModel:
    """The ligament knee of the Lenhart 2015 model (every choice:
    :mod:`condyle.anatomy.lenhart`), with its patella when ``patella`` is true
    (:mod:`condyle.anatomy.lenhart_patella`), with load-bearing menisci when
    ``menisci`` is true (:mod:`condyle.anatomy.menisci`; the source has none), mobile
    on the plateaus unless ``mobile_menisci`` is false (each horn held by a spring of
    ``meniscus_root_stiffness_n_per_mm``: :mod:`condyle.model.wedges`). A positive
    ``patch_spacing_mm`` is the patch contact (``Cartilage``); ``own_surfaces`` presses
    the knee's own surfaces in it (at 1 mm unless given): the tibial cartilage's
    spline height fields (:func:`condyle.anatomy.plateau.plateau_surfaces`) and the
    femur's subchondral mesh plus its cartilage
    (:mod:`condyle.anatomy.femoral_surface`)."""
    d = Path(meshes) if meshes is not None else repo_root() / "meshes"
    fm = load_mesh(d / "jam_lenhart2015_R_femur_subchondral.ply", units="mm")
    tc = load_mesh(d / "jam_lenhart2015_R_tibia_cartilage.ply", units="mm")
    geo = extract_knee(fm, tc, side="right", frames="given")
    conds = {
        k: condyle_with_cartilage(cg, femoral_cartilage_mm)
        for k, cg in geo.condyles.items()
    }
    plats = plateaus_from_mesh(tc.vertices_mm, tc.faces, side="right")
    if own_surfaces:
        plats = plateau_surfaces(tc.vertices_mm, tc.faces, plats, side="right")
        patch_spacing_mm = patch_spacing_mm or 1.0
    model = KneeModel(
        name="OpenSim JAM lenhart2015 right knee, ligament contact",
        side="right",
        contact="ligament",
        medial=conds["medial"],
        lateral=conds["lateral"],
        plateaus=plats,
        cartilage=Cartilage(
            modulus_mpa=5.0,
            poisson=0.45,
            thickness_mm=3.0 + 2.0,
            patch_spacing_mm=patch_spacing_mm,
        ),
        ligaments=tuple(
            read_lenhart_ligaments(
                ligaments_csv, wrap=wrap, itb=itb, hip_flexion_deg=hip_flexion_deg
            )
        ),
        ml_restraint=MLRestraint(stiffness_n_per_mm=0.0),
        load=load or JointLoad.compressive(PASSIVE_LOAD_N),
        reference_translation_mm=(0.0, 0.0, 0.0),
        patella=(
            build_lenhart_patella(
                d,
                femoral_cartilage_mm=femoral_cartilage_mm,
                hip_flexion_deg=hip_flexion_deg,
                quadriceps_force_n=quadriceps_force_n,
            )
            if patella
            else None
        ),
    )
    if own_surfaces:
        model = with_femoral_surface(
            model, fm, cartilage_mm=femoral_cartilage_mm, spacing_mm=patch_spacing_mm
        )
    if menisci:
        tb = load_mesh(d / "jam_lenhart2015_R_tibia_bone.ply", units="mm")
        wedges, _ = meniscus_wedges(
            model,
            tb,
            modulus_mpa=meniscus_modulus_mpa,
            mobile=mobile_menisci,
            root_stiffness_n_per_mm=meniscus_root_stiffness_n_per_mm,
        )
        model = model.replace(wedges=wedges)
    return model


def subject_patella(
    femur,
    tibia,
    model: KneeModel,
    *,
    femoral_cartilage_mm: float = 2.0,
    hip_flexion_deg: float = 0.0,
    quadriceps_force_n: float = DEFAULT_QUADRICEPS_FORCE_N,
):
    """The Lenhart patella carried onto the knee of ``femur`` and ``tibia`` (meshes
    or paths; a right knee), whose ligament-mode ``model`` gives the reference pose:
    :mod:`condyle.anatomy.patella_transfer` (the registrations are those that carry
    the ligaments, :func:`condyle.anatomy.lenhart.transfer_ligaments`). Returns
    ``(patella, registrations)``."""
    fm = femur if not isinstance(femur, (str, Path)) else load_mesh(femur)
    tm = tibia if not isinstance(tibia, (str, Path)) else load_mesh(tibia)
    geo, extra = extract_knee(fm, tm, side=model.side, return_profiles=True)
    ff, tf = extra["femur_frame"], extra["tibia_frame"]
    f_local = fm.transformed(ff.transform.rotation, ff.transform.translation)
    t_local = tm.transformed(tf.transform.rotation, tf.transform.translation)
    comps = geo.plateau_centres_mm
    res = transfer_ligaments(
        f_local.vertices_mm,
        f_local.faces,
        t_local.vertices_mm,
        t_local.faces,
        side=model.side,
        femur_width_mm=abs(
            geo.condyles["lateral"].plane_z_mm - geo.condyles["medial"].plane_z_mm
        ),
        tibia_width_mm=abs(float(comps["lateral"][2]) - float(comps["medial"][2])),
    )
    regs = res["registrations"]
    source = build_lenhart_patella(
        femoral_cartilage_mm=femoral_cartilage_mm,
        hip_flexion_deg=hip_flexion_deg,
        quadriceps_force_n=quadriceps_force_n,
    )
    pat = transfer_patella(
        source,
        regs["femur"],
        regs["tibia"],
        femoral_points(f_local, femoral_cartilage_mm),
        reference_translation_mm=model.reference_translation_mm,
    )
    return pat, regs
