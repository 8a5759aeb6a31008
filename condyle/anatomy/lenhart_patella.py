"""The patella of the Lenhart 2015 knee: :func:`build_lenhart_patella`.

Inputs: the source's patellar tendon and patellofemoral ligaments
(``studies/data/lenhart2015_ligaments.csv``), its quadriceps lines
(``studies/data/lenhart2015_quadriceps.csv``), the patella's cartilage and the femoral
subchondral surface (``meshes/``; all Apache-2.0, provenance in ``meshes/PROVENANCE.md``
and the CSV headers). Interpretations, each a modelling choice:

* **Bundles.** The six PT bundles (patella_r -> tibia_proximal_r) and the eight lPFL
  and six mPFL bundles (femur_distal_r -> patella_r), as given (stiffness, slack
  length, transition strain 0.06). Straight lines: the source wraps the PT over an
  ellipsoid on the patella (``PatTen_r``) which it touches only in deep flexion; that
  wrap is left out (written down in the benchmark's comparison).
* **Quadriceps.** Rectus femoris and the three vasti, each a line from its last
  femoral path point (rectus femoris: its pelvic origin, carried into the femur with the
  hip held, as the ITB) to its first patellar point, over the source's wrap cylinder
  (``KnExt_at_fem_r``; ``KnExt_vasint_at_fem_r`` for vastus intermedius). The source
  restricts those wraps to the cylinder's anterior side (quadrant ``x``); condyle's
  cylinder wrap takes the shorter side, which is the anterior one for these paths. The
  quadriceps force is shared in proportion to the muscles' maximal isometric forces.
* **Patellar surface.** A degree-4 polynomial height field fitted to the articular side
  of the patella's cartilage (its samples whose normals point posteriorly), inside the
  ellipse that spans them. The median ridge is a crease the polynomial rounds off.
* **Femoral surface.** The femoral subchondral surface plus ``femoral_cartilage_mm``
  along its normals (the condyles take the same 2 mm), the part anterior of 30 mm behind
  the frame's origin that does not face posteriorly (the trochlea and the anterior and
  distal condyles, where the patella runs from 0 to 120 deg),
  sampled on a 1.5 mm grid (area-weighted centroids).
* **Contact.** A linear elastic foundation, E 5 MPa, nu 0.45 (the source's contact
  meshes), over the femoral cartilage (2 mm) and the patellar cartilage (2.1 mm: the
  mean distance of its articular samples from the patella bone).
* **Starting pose.** The source's ``pf_r`` defaults: rotations 0, the patella's origin at
  (53, 5, 4) mm in the femoral frame.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from condyle._paths import repo_root
from condyle.anatomy.lenhart import (
    FEMUR_DISTAL_IN_FEMUR_MM,
    HIP_IN_PELVIS_MM,
    LIGAMENT_CSV,
)
from condyle.anatomy.mesh import bin_samples, load_mesh
from condyle.model.model import Cartilage
from condyle.model.patella import (
    DEFAULT_QUADRICEPS_FORCE_N,
    POLY_TERMS,
    Patella,
    PatellarBundle,
    QuadricepsLine,
)

__all__ = [
    "QUADRICEPS_CSV",
    "build_lenhart_patella",
    "femoral_points",
    "fit_patellar_surface",
]

QUADRICEPS_CSV = "studies/data/lenhart2015_quadriceps.csv"
PATELLAR_CARTILAGE_MM = 2.1
POSE0_MM = (53.0, 5.0, 4.0)
GRID_MM = 1.5
FEMORAL_MIN_X_MM = -30.0  # the femoral surface the patella may touch: x > this
POLY_DEG = 4
SCALE_MM = 20.0


def _rows(path: Path) -> list[dict]:
    if not path.is_file():
        raise FileNotFoundError(f"table not found: {path}")
    with path.open() as fh:
        return list(csv.DictReader(line for line in fh if not line.startswith("#")))


def _bundles(path: Path) -> list[PatellarBundle]:
    out = []
    for row in _rows(path):
        grp = row["ligament"]
        if grp not in ("PT", "lPFL", "mPFL"):
            continue
        p1 = tuple(float(row[f"p1_{a}_mm"]) for a in "xyz")
        p2 = tuple(float(row[f"p2_{a}_mm"]) for a in "xyz")
        if grp == "PT":
            pat, other, body = p1, p2, "tibia"
        else:
            pat, other, body = p2, p1, "femur"
        out.append(
            PatellarBundle(
                name=row["name"],
                patella_mm=pat,
                other_mm=other,
                other_body=body,
                stiffness_n=float(row["linear_stiffness_N"]),
                linear_strain=0.5 * float(row["transition_strain"]),
                slack_length_mm=float(row["slack_length_mm"]),
            )
        )
    return out


def _quadriceps(path: Path, hip_flexion_deg: float) -> list[QuadricepsLine]:
    rows = _rows(path)
    total = sum(float(r["max_isometric_force_N"]) for r in rows)
    fd = np.array(FEMUR_DISTAL_IN_FEMUR_MM)
    th = math.radians(hip_flexion_deg)
    rz = np.array(
        [[math.cos(th), -math.sin(th), 0.0], [math.sin(th), math.cos(th), 0.0], [0, 0, 1]]
    )
    out = []
    for r in rows:
        p = np.array([float(r[f"femoral_{a}_mm"]) for a in "xyz"])
        if r["femoral_frame"] == "pelvis":
            p = rz.T @ (p - np.array(HIP_IN_PELVIS_MM))
        rot = [float(v) for v in r["wrap_xyz_body_rotation_rad"].split(";")]
        if any(rot):
            raise ValueError(f"{path}: {r['muscle']}: rotated wrap cylinders not read")
        c = np.array([float(r[f"wrap_t{a}_mm"]) for a in "xyz"]) - fd
        out.append(
            QuadricepsLine(
                name=r["muscle"],
                patella_mm=tuple(float(r[f"patellar_{a}_mm"]) for a in "xyz"),
                femur_mm=tuple(float(v) for v in p - fd),
                share=float(r["max_isometric_force_N"]) / total,
                wrap_centre_mm=tuple(float(v) for v in c),
                wrap_axes=tuple(float(v) for v in np.eye(3).reshape(-1)),
                wrap_radius_mm=float(r["wrap_radius_mm"]),
            )
        )
    return out


def _basis(y, z, y0, z0):
    u, v = (y - y0) / SCALE_MM, (z - z0) / SCALE_MM
    return np.stack(
        [u**i * v**j for i in range(POLY_DEG + 1) for j in range(POLY_DEG + 1 - i)],
        axis=1,
    )


def fit_patellar_surface(centres, areas, normals) -> dict:
    """The patellar surface's height field and window from cartilage samples (patella
    frame, mm): the articular side (normals posterior), area-weighted least squares."""
    art = normals[:, 0] < -0.3
    c, a = centres[art], areas[art]
    if len(c) < 3 * POLY_TERMS:
        raise ValueError(
            f"patellar cartilage: {len(c)} articular samples, need {3 * POLY_TERMS}"
        )
    y0, z0 = float(np.average(c[:, 1], weights=a)), float(np.average(c[:, 2], weights=a))
    b = _basis(c[:, 1], c[:, 2], y0, z0)
    w = np.sqrt(a)
    coef, *_ = np.linalg.lstsq(b * w[:, None], c[:, 0] * w, rcond=None)
    res = b @ coef - c[:, 0]
    return {
        "surface_coefficients": tuple(float(v) for v in coef),
        "surface_origin_mm": (y0, z0),
        "surface_scale_mm": SCALE_MM,
        "window_centre_mm": (y0, z0),
        "window_semi_axes_mm": (
            float(np.abs(c[:, 1] - y0).max()),
            float(np.abs(c[:, 2] - z0).max()),
        ),
        "surface_rms_mm": float(np.sqrt(np.average(res**2, weights=a))),
    }


def femoral_points(mesh, cartilage_mm: float) -> np.ndarray:
    """The femoral surface the patella may touch (module docstring): rows of x, y, z,
    area from ``mesh`` (femoral frame) offset by ``cartilage_mm`` along its normals."""
    c, a, n = mesh.samples()
    c = c + cartilage_mm * n
    keep = (c[:, 0] > FEMORAL_MIN_X_MM) & (n[:, 0] > -0.5)
    return bin_samples(c[keep], a[keep], GRID_MM)


def build_lenhart_patella(
    meshes: str | Path | None = None,
    *,
    femoral_cartilage_mm: float = 2.0,
    hip_flexion_deg: float = 0.0,
    quadriceps_force_n: float = DEFAULT_QUADRICEPS_FORCE_N,
) -> Patella:
    """The Lenhart 2015 patella (every choice: this module's docstring)."""
    d = Path(meshes) if meshes is not None else repo_root() / "meshes"
    root = repo_root()
    pc = load_mesh(d / "jam_lenhart2015_R_patella_cartilage.ply", units="mm")
    fm = load_mesh(d / "jam_lenhart2015_R_femur_subchondral.ply", units="mm")
    surf = fit_patellar_surface(*pc.samples())
    cart = Cartilage(
        modulus_mpa=5.0,
        poisson=0.45,
        thickness_mm=femoral_cartilage_mm + PATELLAR_CARTILAGE_MM,
    )
    return Patella(
        bundles=tuple(_bundles(root / LIGAMENT_CSV)),
        quadriceps=tuple(_quadriceps(root / QUADRICEPS_CSV, hip_flexion_deg)),
        femoral_points_mm=tuple(map(tuple, femoral_points(fm, femoral_cartilage_mm))),
        foundation_modulus_n_per_mm3=cart.foundation_modulus_n_per_mm3,
        quadriceps_force_n=quadriceps_force_n,
        initial_translation_mm=POSE0_MM,
        name="lenhart2015 patella",
        **surf,
    )
