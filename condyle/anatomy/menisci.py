"""Load-bearing menisci for a ligament knee: :func:`meniscus_wedges`.

Inputs: the menisci of a real right knee with that knee's tibia (``meshes/mskt_setB_R_*``,
MIT, provenance in ``meshes/PROVENANCE.md``). Interpretations, each a modelling choice:

* **Placement.** The set-B tibia's proximal 35 mm is registered onto the model's tibia
  (similarity ICP, :func:`condyle.anatomy.register.register_points`), and the menisci go
  with it. The registration's residual and scale are returned.
* **Femoral surface.** The menisci's superior faces (normals within 72 deg of the
  tibial axis after the registration), on a 1 mm grid (area-weighted centroids).
* **Fit to the joint.** Menisci of another knee do not fit this joint's space: on the
  Lenhart knee the registered set-B menisci would overlap the condyles by up to 3.9 mm
  (medial) and 2.1 mm (lateral) at the reference pose. A meniscus fills the gap between
  condyle and plateau, so each point is lowered, where it would overlap, onto the
  condyle's surface at the reference pose (the wedge conforms there and carries load as
  soon as the condyle presses into it); where the mesh lies below the condyle it is
  kept. The lowering is returned per compartment (mean and largest).
* **Stiffness.** A linear elastic foundation over the meniscus's own thickness (its
  height above the plateau's fitted surface) plus the femoral cartilage: ``K = E (1 -
  nu) / ((1 + nu) (1 - 2 nu) h)``, with ``E`` = ``modulus_mpa`` (5 MPa by default, the
  cartilage's: the meniscus's contact stiffness in the joint comes mostly from its hoop
  tension, which a foundation cannot carry, so no single modulus is right; the
  benchmark shows the load share's dependence on it) and nu = 0.45.
* **Mobile, or fixed** (``mobile``, true by default): the equations in
  :mod:`condyle.solver._meniscus`, the horn stiffness in :mod:`condyle.model.wedges`.
  Mobile because fixed wedges cannot let the condyles roll back: in flexion the
  condyles climb onto the fixed posterior horns, which then carry the whole
  compartment's load (1.0 of it from 60 deg on at 700 N, and 1,046 N on the medial
  meniscus in passive flexion under 20 N); on horns of the default stiffness the
  share stays between 0.36 and 0.68 at 0-90 deg, in the published range, at about half the fixed
  wedges' speed (``benchmarks/menisci.py``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from condyle._paths import repo_root
from condyle.anatomy.mesh import load_mesh
from condyle.geometry.frames import side_sign
from condyle.model.model import COMPARTMENTS, KneeModel
from condyle.model.wedges import DEFAULT_ROOT_STIFFNESS_N_PER_MM, MeniscusWedge

__all__ = ["MENISCUS_MESHES", "meniscus_wedges"]

MENISCUS_MESHES = {
    "tibia": "mskt_setB_R_tibia_bone.ply",
    "medial": "mskt_setB_R_meniscus_medial.ply",
    "lateral": "mskt_setB_R_meniscus_lateral.ply",
}
GRID_MM = 1.0
FEMORAL_CARTILAGE_MM = 2.0
MIN_THICKNESS_MM = 0.5


def _grid(c: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    cell = np.floor(c / GRID_MM).astype(np.int64)
    _, inv = np.unique(cell, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    area = np.bincount(inv, weights=a)
    xyz = np.stack([np.bincount(inv, weights=a * c[:, i]) / area for i in range(3)], 1)
    return xyz, area


def _condyle_bottom(cond, x, z, t0) -> np.ndarray:
    """The lower surface of the condyle's ellipsoid over the tibial points ``(x, z)``
    at the reference pose (tibial frame = femoral frame shifted by ``-t0``); NaN where
    the vertical line misses it."""
    th = math.radians(cond.theta_deg)
    r = np.array(
        [[math.cos(th), -math.sin(th), 0], [math.sin(th), math.cos(th), 0], [0, 0, 1]]
    )
    g = r @ np.diag([1 / cond.a_mm**2, 1 / cond.b_mm**2, 1 / cond.c_mm**2]) @ r.T
    dx = x + t0[0] - cond.xc_mm
    dz = z + t0[2] - cond.z_mm
    # g11 u^2 + 2 (g10 dx + g12 dz) u + (g00 dx^2 + 2 g02 dx dz + g22 dz^2) - 1 = 0
    a2 = g[1, 1]
    b2 = g[1, 0] * dx + g[1, 2] * dz
    c2 = g[0, 0] * dx**2 + 2 * g[0, 2] * dx * dz + g[2, 2] * dz**2 - 1.0
    disc = b2**2 - a2 * c2
    u = np.where(disc >= 0, (-b2 - np.sqrt(np.maximum(disc, 0))) / a2, np.nan)
    return u + cond.yc_mm - t0[1]


def _lowering(cond, xyz, t0) -> np.ndarray:
    """How far each meniscus point (tibial frame) must come down to sit on or below
    the condyle's lower surface at the reference pose: 0 below it, and 0 where the
    condyle is not above the point."""
    bottom = _condyle_bottom(cond, xyz[:, 0], xyz[:, 2], t0)
    return np.where(np.isfinite(bottom), np.maximum(xyz[:, 1] - bottom, 0.0), 0.0)


def meniscus_wedges(
    model: KneeModel,
    tibia_mesh,
    *,
    modulus_mpa: float = 5.0,
    poisson: float = 0.45,
    meshes: str | Path | None = None,
    mobile: bool = True,
    root_stiffness_n_per_mm: float = DEFAULT_ROOT_STIFFNESS_N_PER_MM,
    tibia_frame=None,
) -> tuple[dict[str, MeniscusWedge], dict]:
    """The two menisci of a ligament knee whose tibia is ``tibia_mesh`` (in its tibial
    frame): the wedges and a report (registration, lowering per compartment). The
    shipped menisci are a right knee's: a left knee's tibia is mirrored (z -> -z) for
    the registration and the registered menisci mirrored back.
    ``mobile``: each meniscus's horn segments slide on the plateau, held by their
    roots (:class:`~condyle.model.wedges.MeniscusWedge`). ``tibia_frame``: the 4x4 map
    from the mesh's coordinates into the tibial frame (a subject knee's
    ``KneeGeometry.tibia_frame``) when the mesh is still in its scan's coordinates."""
    from condyle.anatomy.register import check_registration, register_points

    mz = np.array([1.0, 1.0, side_sign(model.side)])
    if tibia_frame is not None:
        t = np.asarray(tibia_frame, float)
        if t.shape != (4, 4) or not np.isfinite(t).all():
            raise ValueError(f"tibia_frame must be a finite 4x4 matrix, got {t.shape}")
        tibia_mesh = tibia_mesh.transformed(t[:3, :3], t[:3, 3])
    d = Path(meshes) if meshes is not None else repo_root() / "meshes"
    src = load_mesh(d / MENISCUS_MESHES["tibia"], units="mm").vertices_mm
    src = src[src[:, 1] > src[:, 1].max() - 35.0][::3]
    dst, _, _ = tibia_mesh.samples()
    dst = dst[dst[:, 1] > dst[:, 1].max() - 45.0] * mz
    t0 = np.array([0.0, dst[:, 1].max() - src[:, 1].max(), 0.0]) + (
        dst.mean(0) - src.mean(0)
    ) * np.array([1.0, 0.0, 1.0])
    reg = register_points(src, dst, initial_translation_mm=t0, name="tibia (menisci)")
    check_registration(reg, "tibia (set-B menisci)")
    ref = np.asarray(model.reference_translation_mm, float)
    kf = modulus_mpa * (1 - poisson) / ((1 + poisson) * (1 - 2 * poisson))
    wedges, report = {}, {"registration": reg.summary()}
    for k in COMPARTMENTS:
        mesh = load_mesh(d / MENISCUS_MESHES[k], units="mm")
        c, a, n = mesh.samples()
        c = reg.apply(c)
        n = n @ reg.rotation.T
        up = n[:, 1] > 0.3
        xyz, area = _grid(c[up], a[up] * reg.scale**2)
        xyz *= mz  # gridded in the right knee's frame, so a mirror's grid is the mirror
        lower = _lowering(getattr(model, k), xyz, ref)
        xyz[:, 1] -= lower
        base = model.plateaus[k].height(xyz[:, 0], xyz[:, 2])
        h = np.maximum(xyz[:, 1] - base, MIN_THICKNESS_MM) + FEMORAL_CARTILAGE_MM
        wedges[k] = MeniscusWedge(
            points=tuple(map(tuple, np.column_stack([xyz, kf / h * area]))),
            modulus_mpa=modulus_mpa,
            source=f"mskt set-B {k} meniscus, registered and fitted to the joint",
            mobile=mobile,
            root_stiffness_n_per_mm=root_stiffness_n_per_mm,
        )
        report[k] = {
            "points": len(xyz),
            "area_mm2": float(area.sum()),
            "lowered_mean_mm": float(lower.mean()),
            "lowered_max_mm": float(lower.max()),
            "thickness_median_mm": float(np.median(h - FEMORAL_CARTILAGE_MM)),
        }
    return wedges, report
