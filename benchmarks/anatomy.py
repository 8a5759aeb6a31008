"""Anatomy benchmark: end-to-end extraction time of a 40,000-triangle femur and tibia.

The shipped MRI knee: the tibia has 40,000 triangles, the femur (20,000) is subdivided
once to 80,000 (at least the target size); ``extract_knee`` runs end to end (frames,
profiles, ellipse fits, horn points), in a warm process (kernels compiled), best of 5.
Also reports re-posed/re-scaled invariance on the same meshes.

Last line: ``extract_s=<T> target_s=2.0``.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
from scipy.spatial.transform import Rotation

from condyle.anatomy import extract_knee, load_mesh, mesh_from_arrays
from condyle.geometry import Ellipse


def _subdivide_to(mesh, target):
    """Subdivide the whole mesh (each face into 4) until it has >= ``target`` triangles.

    (Subdividing only part of the faces would leave T-junctions, i.e. cracks that look
    like an open cut.)
    """
    import trimesh

    tm = trimesh.Trimesh(mesh.vertices_mm, mesh.faces, process=False)
    while len(tm.faces) < target:
        tm = tm.subdivide()
    return mesh_from_arrays(np.asarray(tm.vertices), np.asarray(tm.faces), units="mm")


def _curve_rms(c1, c2):
    e1 = Ellipse(
        xc=c1.xc_mm, yc=c1.yc_mm, a=c1.a_mm, b=c1.b_mm, theta=np.radians(c1.theta_deg)
    )
    e2 = Ellipse(
        xc=c2.xc_mm, yc=c2.yc_mm, a=c2.a_mm, b=c2.b_mm, theta=np.radians(c2.theta_deg)
    )
    _, _, t = e1.foot_points(
        np.array([c1.circle_centre_mm])
        + 30
        * np.c_[
            -np.sin(np.radians(np.linspace(-20, 120, 141))),
            -np.cos(np.radians(np.linspace(-20, 120, 141))),
        ]
    )
    return float(np.sqrt(np.mean(e2.signed_distance(e1.points(t)) ** 2)))


def main() -> None:
    import tempfile
    from pathlib import Path

    import trimesh

    femur = _subdivide_to(load_mesh("meshes/mskt_kneeA_R_femur_bone.ply"), 40000)
    tibia = load_mesh("meshes/mskt_kneeA_R_tibia_bone.ply")
    print(f"femur {femur.n_faces} triangles, tibia {tibia.n_faces} triangles")
    tmp = Path(tempfile.mkdtemp())
    fpath, tpath = tmp / "femur.ply", tmp / "tibia.ply"
    trimesh.Trimesh(femur.vertices_mm, femur.faces, process=False).export(fpath)
    trimesh.Trimesh(tibia.vertices_mm, tibia.faces, process=False).export(tpath)
    extract_knee(fpath, tpath)  # warm-up (loads the compiled fitting kernels)
    times = []
    for _ in range(5):  # end to end: reading the files included
        t = time.perf_counter()
        rec = extract_knee(fpath, tpath)
        times.append(time.perf_counter() - t)
    best = min(times)
    print(f"extract_knee: best {best:.3f} s, median {np.median(times):.3f} s over 5 runs")
    rng = np.random.default_rng(1)
    worst_curve, worst_horn = 0.0, 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for k in range(4):
            r = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
            sh = rng.normal(size=3) * 300
            s = 1e-3 if k % 2 else 1.0
            f2 = mesh_from_arrays((femur.vertices_mm @ r.T + sh) * s, femur.faces)
            t2 = mesh_from_arrays((tibia.vertices_mm @ r.T + sh) * s, tibia.faces)
            rec2 = extract_knee(f2, t2)
            for n in ("medial", "lateral"):
                worst_curve = max(
                    worst_curve, _curve_rms(rec.condyles[n], rec2.condyles[n])
                )
            for h in rec.horns_mm:
                worst_horn = max(
                    worst_horn,
                    float(np.linalg.norm(np.subtract(rec.horns_mm[h], rec2.horns_mm[h]))),
                )
    print(
        f"re-posed / re-scaled (4 copies, 2 in metres): worst ellipse-curve RMS "
        f"{worst_curve:.2e} mm (target 0.1), worst horn shift {worst_horn:.2e} mm "
        "(target 0.5)"
    )
    print(f"extract_s={best:.3f} target_s=2.0")


if __name__ == "__main__":
    main()
