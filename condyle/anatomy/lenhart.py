"""The ligament knee built on the OpenSim JAM Lenhart 2015 right knee.

Inputs (``meshes/``, Apache-2.0, see ``meshes/PROVENANCE.md``): the femoral subchondral
surface, the tibial cartilage, and the 76 ligament bundles of
``studies/data/lenhart2015_ligaments.csv`` (copied value for value from the model, with
its provenance header). The femur and tibia body frames of that model coincide at zero
knee angles and are already ISB-like (x anterior, y proximal, z right), so they are
used as condyle's femoral and tibial frames as given: no frame is detected.

Interpretations (each one a modelling choice, written down here):

* **Condyles.** The full femur is not available, so each condyle's mid-sagittal ellipse
  is fitted to the profile of the femoral *subchondral* surface in the sagittal plane
  through that condyle's distal-most region (the mean z of the vertices within 3 mm of
  its lowest point), with the mediolateral semi-axis from the frontal curvature:
  :func:`condyle.anatomy.extract_knee` with ``frames="given"``
  (``condyle extract ... --frames given``). The articular surface is the bone plus the femoral
  cartilage: the semi-axes grow by ``femoral_cartilage_mm`` (2 mm; the model places the
  tibial cartilage 1.7-1.9 mm below the femoral subchondral bone at zero pose). An offset
  ellipse is not exactly an ellipse; at radii of 20-40 mm the difference is below 0.1 mm.
* **Plateaus.** Quadratic height fields to the tibial cartilage
  (:mod:`condyle.anatomy.plateau`).
* **Ligaments.** The 55 tibiofemoral bundles (MCLd, MCLs, MCLp, ACLam, ACLpl, PCLal,
  PCLpm, LCL, PFL, pCAP) and the ITB. The patellar tendon and the patellofemoral
  ligaments act on the patella, which is not modelled. Slack lengths and stiffnesses as
  given; transition strain 0.06 (the class default). Straight lines, except:

  - a bundle with a wrap object (MCLd and MCLs: the tibial ellipsoid ``Med_Lig_r``;
    MCLp: ``Med_LigP_r``; pCAP: the femoral cylinder ``Capsule_r``) takes the shortest
    path over it (:mod:`condyle.solver._wrap`), as OpenSim's wrap does. Checked against
    OpenSim 4.6's own paths of the source model at 27 poses
    (``studies/data/lenhart2015_osim_path_lengths.csv``, ``tests/solver/test_wrap.py``):
    within 0.0015 strain (pCAP; MCLs and MCLp within 0.0002), and the zero-pose strains
    come out as the source's round reference strains (0.04, 0.05, 0.02...). The via
    points that stood in for the wraps before (``wrap="via"``: the line's deepest point
    pushed onto the object at zero pose) were right only there: up to 0.16 strain too
    long for MCLs and 0.56 for pCAP at the same poses;
  - the ITB runs pelvis -> femur_r -> tibia_r in the source. With the hip held (neutral
    by default, ``hip_flexion_deg`` otherwise) its pelvic point is fixed in the femur,
    so it is a via-point bundle: the constant pelvis-to-femur segment (143.6 mm) plus
    the straight line from its femoral path point to the tibia. Its zero-pose strain is
    0.020, as in OpenSim.
* **Menisci.** None: the Lenhart model has none.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from condyle._paths import repo_root
from condyle.model.model import (
    PASSIVE_LOAD_N,
    KneeModel,
    Ligament,
)

__all__ = [
    "LIGAMENT_CSV",
    "OSIM_PATHS_CSV",
    "PASSIVE_LOAD_N",
    "TIBIOFEMORAL_GROUPS",
    "WRAPS",
    "path_errors_vs_opensim",
    "read_lenhart_ligaments",
]

LIGAMENT_CSV = "studies/data/lenhart2015_ligaments.csv"
OSIM_PATHS_CSV = "studies/data/lenhart2015_osim_path_lengths.csv"
TIBIOFEMORAL_GROUPS = (
    "MCLd",
    "MCLs",
    "MCLp",
    "ACLam",
    "ACLpl",
    "PCLal",
    "PCLpm",
    "LCL",
    "PFL",
    "pCAP",
)

# wrap objects (lenhart2015_ligaments.csv header): body, translation mm, xyz body
# rotation rad, kind, sizes mm
WRAPS = {
    "Med_Lig_r": (
        "tibia",
        (1.0, -34.6, -18.7),
        (-0.104907, -0.0349066, 0.181613),
        "ellipsoid",
        (30.0, 18.0, 12.0),
    ),
    "Med_LigP_r": (
        "tibia",
        (-10.4, -31.4, -22.7),
        (-0.139813, 0.349066, 0.181613),
        "ellipsoid",
        (25.0, 5.4, 5.3),
    ),
    "Capsule_r": (
        "femur",
        (-4.0, -3.0, 0.0),
        (-0.0299066, 0.02, 0.331613),
        "cylinder",
        (18.0,),
    ),
}


def _rot_xyz(r) -> np.ndarray:
    """OpenSim's body-fixed X-Y-Z rotation (``xyz_body_rotation``)."""
    cx, sx = math.cos(r[0]), math.sin(r[0])
    cy, sy = math.cos(r[1]), math.sin(r[1])
    cz, sz = math.cos(r[2]), math.sin(r[2])
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rx @ ry @ rz


def wrap_via_point(p1, p2, wrap: str) -> np.ndarray | None:
    """The via point standing in for ``wrap`` on the straight path ``p1 -> p2`` (zero
    pose, mm), or ``None`` when the straight path clears the object."""
    _, t, rot, kind, size = WRAPS[wrap]
    r = _rot_xyz(rot)
    s = np.linspace(0.0, 1.0, 401)[:, None]
    pts = (np.asarray(p1) + s * (np.asarray(p2) - np.asarray(p1)) - t) @ r  # local
    if kind == "ellipsoid":
        rho = np.sqrt(((pts / np.asarray(size)) ** 2).sum(axis=1))
        i = int(np.argmin(rho))
        if rho[i] >= 1.0:
            return None
        local = pts[i] / rho[i]
    else:
        rad = np.hypot(pts[:, 0], pts[:, 1])
        i = int(np.argmin(rad))
        if rad[i] >= size[0]:
            return None
        local = pts[i].copy()
        local[:2] *= size[0] / max(rad[i], 1e-9)
    return r @ local + t


# frame offsets of the source model (the CSV header): femur_distal_r's origin in femur_r,
# tibia_r's origin in tibia_proximal_r, and femur_r's origin (the hip centre, hip_r's
# pelvis_offset frame, axes parallel to the pelvis at zero hip angles) in the pelvis
FEMUR_DISTAL_IN_FEMUR_MM = (-5.5513564, -374.1814364, -1.1706233)
TIBIA_IN_TIBIA_PROXIMAL_MM = (6.0, 0.0, 0.0)
HIP_IN_PELVIS_MM = (-67.29784863619219, -83.241463212077774, 92.391637387735592)


def _wrap_fields(name: str) -> dict:
    body, t, rot, kind, size = WRAPS[name]
    return {
        "wrap_kind": kind,
        "wrap_body": body,
        "wrap_centre_mm": tuple(float(v) for v in t),
        "wrap_axes": tuple(float(v) for v in _rot_xyz(rot).reshape(-1)),
        "wrap_radii_mm": tuple(float(v) for v in size),
    }


def _itb(row: dict, hip_flexion_deg: float) -> Ligament:
    """The ITB with the hip held: its pelvic point carried into the distal femur's frame
    through the hip at ``hip_flexion_deg`` (hip_r's rotation1 about the pelvis' z axis;
    adduction and rotation zero), its femoral path point a via point on the femur (the
    segment between the two is constant while the hip is held), its tibial point on
    tibia_r moved into tibia_proximal_r."""
    pts = [np.array([float(row[f"p{k}_{a}_mm"]) for a in "xyz"]) for k in (1, 2, 3)]
    th = math.radians(hip_flexion_deg)
    c, sn = math.cos(th), math.sin(th)
    rz = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
    pelvis_in_femur = rz.T @ (pts[0] - np.array(HIP_IN_PELVIS_MM))
    fd = np.array(FEMUR_DISTAL_IN_FEMUR_MM)
    return Ligament(
        name=row["name"],
        femur_mm=tuple(float(v) for v in pelvis_in_femur - fd),
        via_mm=tuple(float(v) for v in pts[1] - fd),
        via_body="femur",
        tibia_mm=tuple(float(v) for v in pts[2] + np.array(TIBIA_IN_TIBIA_PROXIMAL_MM)),
        stiffness_n=float(row["linear_stiffness_N"]),
        linear_strain=0.5 * float(row["transition_strain"]),
        slack_length_mm=float(row["slack_length_mm"]),
    )


def read_lenhart_ligaments(
    path: str | Path | None = None,
    *,
    wrap: bool | str = True,
    itb: bool = True,
    hip_flexion_deg: float = 0.0,
) -> list[Ligament]:
    """The tibiofemoral bundles of the Lenhart 2015 CSV as :class:`Ligament` objects
    (femoral frame = femur_distal_r, tibial frame = tibia_proximal_r, mm).

    ``wrap``: ``True`` gives every bundle with a wrap object that obstacle (the
    shortest path over it, as OpenSim wraps it); ``"via"`` the earlier stand-in, a via
    point where the zero-pose line passes through the object; ``False`` straight lines.
    ``itb`` adds the iliotibial band with the hip held at ``hip_flexion_deg``."""
    if wrap not in (True, False, "via"):
        raise ValueError(f"wrap must be True, False or 'via', got {wrap!r}")
    p = Path(path) if path is not None else repo_root() / LIGAMENT_CSV
    if not p.is_file():
        raise FileNotFoundError(f"ligament table not found: {p}")
    with p.open() as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    out = []
    for row in rows:
        if row["ligament"] == "ITB" and itb:
            out.append(_itb(row, hip_flexion_deg))
            continue
        if row["ligament"] not in TIBIOFEMORAL_GROUPS:
            continue
        if row["p1_frame"] != "femur_distal_r" or row["p2_frame"] != "tibia_proximal_r":
            raise ValueError(f"{p}: bundle {row['name']} is not femur -> tibia")
        f = tuple(float(row[f"p1_{a}_mm"]) for a in "xyz")
        t = tuple(float(row[f"p2_{a}_mm"]) for a in "xyz")
        extra: dict = {}
        if wrap == "via" and row["wrap_objects"]:
            v = wrap_via_point(f, t, row["wrap_objects"])
            if v is not None:
                extra = {
                    "via_mm": tuple(float(x) for x in v),
                    "via_body": WRAPS[row["wrap_objects"]][0],
                }
        elif wrap is True and row["wrap_objects"]:
            extra = _wrap_fields(row["wrap_objects"])
        out.append(
            Ligament(
                name=row["name"],
                femur_mm=f,
                tibia_mm=t,
                stiffness_n=float(row["linear_stiffness_N"]),
                linear_strain=0.5 * float(row["transition_strain"]),
                slack_length_mm=float(row["slack_length_mm"]),
                **extra,
            )
        )
    return out


def path_errors_vs_opensim(model: KneeModel, path: str | Path | None = None) -> dict:
    """Per bundle group, the largest |strain error| of ``model``'s paths against
    OpenSim 4.6's paths of the source model at the poses of ``OSIM_PATHS_CSV``
    (its header says how they were made). Groups the model lacks are left out."""
    import pandas as pd

    from condyle.solver.sliding import bundle_lengths_mm, ligament_layout

    ref = pd.read_csv(path or repo_root() / OSIM_PATHS_CSV, comment="#")
    lay = ligament_layout(model)
    slack = dict(zip(lay["names"], lay["slack_mm"], strict=True))
    worst: dict[str, float] = {}
    for _, g in ref.groupby("pose"):
        r = g.iloc[0]
        q = [r.adduction_deg, r.internal_rotation_deg, r.tx_mm, r.ty_mm, r.tz_mm]
        lengths = bundle_lengths_mm(model, r.flexion_deg, q)
        for name, ln in zip(g["name"], g["length_mm"], strict=True):
            if name in lengths:
                grp = name.rstrip("0123456789")
                e = abs(lengths[name] - ln) / slack[name]
                worst[grp] = max(worst.get(grp, 0.0), e)
    return worst


# ------------------------------------------------------- transfer to another knee
def _surface_sample(vertices: np.ndarray, faces: np.ndarray, min_points: int = 60000):
    """Vertices, face centroids and a barycentric grid on each face (deterministic)."""
    tri = vertices[faces]
    n = max(1, math.ceil(math.sqrt(2.0 * min_points / max(len(faces), 1))))
    ij = [(i, j) for i in range(n + 1) for j in range(n + 1 - i)]
    w = np.array([(i / n, j / n, 1 - (i + j) / n) for i, j in ij])
    pts = np.einsum("kw,fwd->fkd", w, tri).reshape(-1, 3)
    return np.unique(np.round(np.concatenate([vertices, pts]), 6), axis=0)


def _template() -> dict:
    """The Lenhart bones in their frames, their landmarks, and the bundles with their
    zero-pose reference strains (cached per process)."""
    global _TEMPLATE
    if _TEMPLATE is not None:
        return _TEMPLATE
    from condyle.anatomy.frames import _compartments, given_frames
    from condyle.anatomy.mesh import load_mesh
    from condyle.solver.sliding import bundle_layout, reference_length_mm

    d = repo_root() / "meshes"
    fm = load_mesh(d / "jam_lenhart2015_R_femur_subchondral.ply", units="mm")
    tb = load_mesh(d / "jam_lenhart2015_R_tibia_bone.ply", units="mm")
    ff, _ = given_frames(
        fm, load_mesh(d / "jam_lenhart2015_R_tibia_cartilage.ply"), side="right"
    )
    cen, area, nrm = tb.samples()
    comps, _, _ = _compartments(cen, nrm, area, "right")
    top = float(tb.vertices_mm[:, 1].max())
    prox = tb.vertices_mm[tb.vertices_mm[:, 1] > top - 30.0]
    # the template's bundles, as build_lenhart_model gives them (right knee, tibial
    # origin at the femoral origin in the reference pose)
    ligaments = tuple(read_lenhart_ligaments())
    lay = bundle_layout(ligaments, "right", (0.0, 0.0, 0.0))
    l_ref = (
        np.array(
            [
                reference_length_mm(f, t, np.zeros(3), w)
                for f, t, w in zip(lay["femur"], lay["tibia"], lay["wrap"], strict=True)
            ]
        )
        + lay["extra_mm"]
    )
    _TEMPLATE = {
        "femur_points": fm.vertices_mm,
        "tibia_points": prox,
        "femur_centre": 0.5
        * (ff.circle_centres_mm["medial"] + ff.circle_centres_mm["lateral"]),
        "femur_width": abs(ff.plane_z_mm["lateral"] - ff.plane_z_mm["medial"]),
        "tibia_centre": 0.5 * (comps["medial"] + comps["lateral"]),
        "tibia_width": abs(comps["lateral"][2] - comps["medial"][2]),
        "ligaments": ligaments,
        "reference_strain": l_ref / lay["slack_mm"] - 1.0,
    }
    return _TEMPLATE


_TEMPLATE: dict | None = None


def _thin(p: np.ndarray, n: int) -> np.ndarray:
    step = max(1, len(p) // n)
    return p[::step]


def _mapped_wrap(lg: Ligament, regs: dict) -> dict:
    """A bundle's wrap obstacle carried by its bone's similarity registration: the
    centre mapped, the axes rotated (and mirrored), the radii scaled."""
    if lg.wrap_kind is None:
        return {}
    from condyle.anatomy.register import MIRROR

    reg = regs[lg.wrap_body]
    w = np.asarray(lg.wrap_axes, float).reshape(3, 3)
    if reg.mirrored:
        w = MIRROR.T @ w
    return {
        "wrap_kind": lg.wrap_kind,
        "wrap_body": lg.wrap_body,
        "wrap_centre_mm": [float(v) for v in reg.apply(lg.wrap_centre_mm)[0]],
        "wrap_axes": [float(v) for v in (reg.rotation @ w).reshape(-1)],
        "wrap_radii_mm": [float(reg.scale * v) for v in lg.wrap_radii_mm],
    }


def _register_bone(name, src, verts_all, faces_all, template, subject, side):
    """The template bone ``src`` registered onto the subject's (its vertices, or
    points when ``faces_all`` is None); ``template`` and ``subject`` are (centre,
    width) pairs that start the scale and translation. Refused when the mirrored
    template fits clearly better (the wrong side)."""
    from condyle.anatomy.register import (
        MIRROR_GAIN,
        RegistrationError,
        check_registration,
        register_points,
    )

    (c_t, w_t), (c_s, w_s) = template, subject
    left = side == "left"
    verts_all = np.asarray(verts_all, float)
    if faces_all is None:  # a point cloud: its points are the surface samples
        surf = verts_all
    else:
        surf = _surface_sample(verts_all, np.asarray(faces_all))
    keep = (
        surf[:, 1] < surf[:, 1].min() + 70.0
        if name == "femur"
        else surf[:, 1] > surf[:, 1].max() - 45.0
    )
    surf = surf[keep]
    s0 = float(w_s / w_t)
    src_n = _thin(src, 1500)

    def run(mirror, quick=False):
        c = np.asarray(c_t) * (np.array([1, 1, -1]) if mirror else 1.0)
        return register_points(
            src_n,
            surf,
            initial_scale=s0,
            initial_translation_mm=np.asarray(c_s) - s0 * c,
            mirrored=mirror,
            name=name,
            max_iter=40 if quick else 200,
            require_convergence=not quick,
        )

    reg = run(left)
    check_registration(reg, f"{name} (Lenhart 2015 template)")
    other = run(not left, quick=True)
    if other.rms_mm < MIRROR_GAIN * reg.rms_mm:
        raise RegistrationError(
            f"{name}: the mirrored template fits better ({other.rms_mm:.2f} vs "
            f"{reg.rms_mm:.2f} mm RMS): the bone looks like a "
            f"{'right' if left else 'left'} knee but side = {side!r}"
        )
    return reg


def _mapped_bundle(lg, eps, regs) -> dict:
    """A template bundle with its insertions, via point and wrap mapped onto the
    subject's bones, and its zero-pose reference strain ``eps``."""
    f = regs["femur"].apply(lg.femur_mm)[0]
    t = regs["tibia"].apply(lg.tibia_mm)[0]
    via = None
    if lg.via_mm is not None:
        via = regs[lg.via_body].apply(lg.via_mm)[0]
    return {
        "name": lg.name,
        "femur_mm": [float(v) for v in f],
        "tibia_mm": [float(v) for v in t],
        "via_mm": None if via is None else [float(v) for v in via],
        "via_body": lg.via_body,
        "stiffness_n": float(lg.stiffness_n),
        "linear_strain": float(lg.linear_strain),
        "reference_strain": float(eps),
        **_mapped_wrap(lg, regs),
    }


def transfer_ligaments(
    femur_local: np.ndarray,
    femur_faces: np.ndarray,
    tibia_local: np.ndarray,
    tibia_faces: np.ndarray,
    *,
    side: str,
    femur_width_mm: float,
    tibia_width_mm: float,
    femur_centre_mm=(0.0, 0.0, 0.0),
    tibia_centre_mm=(0.0, 0.0, 0.0),
) -> dict:
    """The Lenhart bundles on a subject knee whose bones are given in its femoral and
    tibial frames (mm): registrations (:mod:`condyle.anatomy.register`), the bundles
    with their insertions and via points mapped, and their zero-pose reference strains
    (the subject's slack lengths follow from its own reference pose; ``registrations``
    holds the two :class:`~condyle.anatomy.register.Registration`). ``*_width_mm``
    are the subject's condyle-plane and compartment-centre separations, ``*_centre_mm``
    the flexion-facet and compartment midpoints (the frames' origins by default)."""
    from condyle.anatomy.register import MAX_SCALE_MISMATCH, RegistrationError

    tpl = _template()
    regs = {
        "femur": _register_bone(
            "femur",
            tpl["femur_points"],
            femur_local,
            femur_faces,
            (tpl["femur_centre"], tpl["femur_width"]),
            (femur_centre_mm, femur_width_mm),
            side,
        ),
        "tibia": _register_bone(
            "tibia",
            tpl["tibia_points"],
            tibia_local,
            tibia_faces,
            (tpl["tibia_centre"], tpl["tibia_width"]),
            (tibia_centre_mm, tibia_width_mm),
            side,
        ),
    }
    ratio = regs["femur"].scale / regs["tibia"].scale
    if abs(ratio - 1.0) > MAX_SCALE_MISMATCH:
        raise RegistrationError(
            f"the femur registers at scale {regs['femur'].scale:.3f} and the tibia at "
            f"{regs['tibia'].scale:.3f} (ratio {ratio:.2f}, limit 1 +- "
            f"{MAX_SCALE_MISMATCH}): the meshes look like bones of different knees"
        )
    out = [
        _mapped_bundle(lg, eps, regs)
        for lg, eps in zip(tpl["ligaments"], tpl["reference_strain"], strict=True)
    ]
    return {
        "template": "lenhart2015",
        "registration": {k: r.summary() for k, r in regs.items()},
        "registrations": regs,
        "ligaments": out,
    }
