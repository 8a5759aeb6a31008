"""Patch contact benchmark: the ligament knee's elastic foundation integrated over the
contact patch (``Cartilage.patch_spacing_mm > 0``) against the point contact, on the
quadratic plateaus and on the whole-compartment spline surfaces.

Prints:

* the known answer: a sphere (R = 25 mm) pressed into a flat foundation by 350 N,
  depth against ``sqrt(F / (pi K R))``, per sample spacing;
* the Lenhart tibial cartilage's spline fit (RMS; issue 24 asks at most 0.1 mm) and its
  sagittal section through each compartment's centre against the quadratic and the
  mesh (the posterior drop-off);
* the Lenhart knee, passive (20 N) and 700/1400/2100 N, 0-120 deg in 1-deg steps, with
  the point contact, the patch on the quadratics and the patch on the splines:
  convergence, tibial internal rotation, adduction and flexion-facet centres, and
  issue 24's must-show lines;
* the Lenhart knee on its spline plateaus pressed by its own femur (the subchondral mesh
  + 2 mm: :mod:`condyle.anatomy.femoral_surface`) against the condyle ellipsoids,
  passive and 700/1400/2100 N: how much the ellipsoid stand-in moves the path;
* the Lenhart knee with its mobile menisci, the three contacts, passive, 700 and 2100 N;
* knee A's ligament model, point against patch, passive and 700 N; and on its own
  cartilage: the tibial cartilage's spline surfaces and the femoral cartilage mesh,
  both carried into the model's frames by the frames ``extract_knee`` finds;
* a medial plateau as concave as the condyle (sagittal curvature 0.05/mm), which only
  the patch can solve: what a conforming medial compartment does to the path;
* speed: frames/s of the three, 50 models each, in the same run.

Run:  python benchmarks/patch_contact.py
Last line: ``patch_frames_per_s=<N> spline_frames_per_s=<N> point_frames_per_s=<N>``.
"""

from __future__ import annotations

import dataclasses as dc
import math
import time

import numpy as np
from ligament_knee import FLEX, _must_show

from condyle._paths import repo_root
from condyle.anatomy.mesh import load_mesh
from condyle.anatomy.plateau import face_samples, plateau_surfaces
from condyle.model import JointLoad, load_model
from condyle.model.model import Cartilage, Condyle, KneeModel, Meniscus, Plateau
from condyle.solver import solve, solve_batch

AT = [0, 30, 60, 90, 120]


def _patch(m: KneeModel, spacing_mm: float = 1.0) -> KneeModel:
    return m.replace(cartilage=dc.replace(m.cartilage, patch_spacing_mm=spacing_mm))


def _sphere(spacing_mm: float) -> KneeModel:
    r = 25.0
    cond = {
        k: Condyle(a_mm=r, b_mm=r, c_mm=r, xc_mm=0.0, yc_mm=0.0, theta_deg=0.0, z_mm=z)
        for k, z in (("medial", -20.0), ("lateral", 20.0))
    }
    return KneeModel(
        side="right",
        contact="ligament",
        medial=cond["medial"],
        lateral=cond["lateral"],
        plateaus={
            k: Plateau(x0_mm=0.0, z0_mm=z, y0_mm=-r)
            for k, z in (("medial", -20.0), ("lateral", 20.0))
        },
        menisci={
            k: Meniscus(x_mm=0.0, z_mm=z, stiffness_n_per_mm=50.0)
            for k, z in (("medial", -20.0), ("lateral", 20.0))
        },
        cartilage=Cartilage(patch_spacing_mm=spacing_mm),
        load=JointLoad.compressive(700.0),
    )


def known_answer() -> None:
    k_found = Cartilage().foundation_modulus_n_per_mm3
    exact = math.sqrt(350.0 / (math.pi * k_found * 25.0))
    print("sphere (R 25 mm) on a flat foundation, 350 N per compartment:")
    for sp in (1.0, 0.5, 0.25):
        kin = solve(_sphere(sp), [0.0, 90.0])
        d = float(kin.compression_mm[0])
        print(
            f"  spacing {sp:4.2f} mm: depth {d:.5f} mm against {exact:.5f} "
            f"({100 * (d / exact - 1):+.2f}%), converged {bool(kin.converged.all())}"
        )


def surfaces(lenhart: KneeModel) -> KneeModel:
    tc = load_mesh(repo_root() / "meshes" / "jam_lenhart2015_R_tibia_cartilage.ply")
    pl = plateau_surfaces(tc.vertices_mm, tc.faces, lenhart.plateaus, side="right")
    print("\nLenhart tibial cartilage, whole-compartment spline surfaces (2 mm cells):")
    cen, _, nrm = face_samples(tc.vertices_mm, tc.faces)
    up = nrm[:, 1] > 0.3
    for k, p in pl.items():
        print(
            f"  {k}: RMS {p.surface_rms_mm:.3f} mm (target <= 0.1: "
            f"{'MET' if p.surface_rms_mm <= 0.1 else 'NOT MET'}); the quadratic's on "
            f"its core region {p.rms_mm:.3f} mm"
        )
        xs = p.x0_mm + np.arange(-20.0, 21.0, 5.0)
        zs = np.full_like(xs, p.z0_mm)
        spl = p.surface(xs, zs)[:, 0]
        quad = p.height(xs, zs)
        mesh = []  # the upward face nearest in (x, z), where one lies within 1 mm
        for x in xs:
            dist = np.hypot(cen[up, 0] - x, cen[up, 2] - p.z0_mm)
            i = int(np.argmin(dist))
            mesh.append(cen[up][i, 1] if dist[i] < 1.0 else np.nan)
        print(f"    sagittal section at z = {p.z0_mm:.1f} mm, x - x0 = -20..20 by 5 mm:")
        print(f"      mesh      {np.round(mesh, 2).tolist()}")
        print(f"      spline    {np.round(spl, 2).tolist()}")
        print(f"      quadratic {np.round(quad, 2).tolist()}")
    return lenhart.replace(plateaus=pl)


def _path_line(label: str, kin) -> str:
    df = kin.to_dataframe()
    return (
        f"  {label}: {int(kin.converged.sum())}/{len(FLEX)} converged; IR "
        f"{np.round(kin.internal_rotation_deg[AT], 1).tolist()}; adduction "
        f"{np.round(kin.adduction_deg[AT], 1).tolist()}; FFC medial "
        f"{np.round(df['ffc_medial_x_mm'].to_numpy()[AT], 1).tolist()}, lateral "
        f"{np.round(df['ffc_lateral_x_mm'].to_numpy()[AT], 1).tolist()} mm"
    )


def lenhart_paths(lenhart: KneeModel, spline: KneeModel) -> None:
    variants = [
        ("point contact", lenhart),
        ("patch, quadratic plateaus", _patch(lenhart)),
        ("patch, spline plateaus", _patch(spline)),
    ]
    out = {}
    for load in (None, 700.0, 1400.0, 2100.0):
        print(f"\nLenhart knee, {'passive (20 N)' if load is None else f'{load:.0f} N'}:")
        for label, m in variants:
            mm = m if load is None else m.replace(load=JointLoad.compressive(load))
            kin = solve(mm, FLEX)
            out[(label, load)] = kin
            print(_path_line(label, kin))
            if not kin.converged.all():
                bad = kin.to_dataframe()[~kin.converged]
                print(
                    f"    first frame lost at {bad.flexion_deg.min():.0f} deg: "
                    f"{bad.status.iloc[0]}"
                )
    print("\nissue 24's must-show lines (benchmarks/ligament_knee.py's), Lenhart knee:")
    for label, m in variants:
        _must_show(f"Lenhart knee, {label}", m, out[(label, None)], out[(label, 700.0)])


def own_femur(spline: KneeModel) -> None:
    """The spline-plateau knee pressed by the femur's own surface against the condyle
    ellipsoids: the largest differences of the path over 0-120 deg."""
    from condyle.anatomy.femoral_surface import with_femoral_surface

    fm = load_mesh(repo_root() / "meshes" / "jam_lenhart2015_R_femur_subchondral.ply")
    own = with_femoral_surface(spline, fm, cartilage_mm=2.0, spacing_mm=1.0)
    n_med, n_lat = (len(s) for s in own.cartilage.femoral_samples_mm)
    print(
        "\nLenhart knee on its spline plateaus, its own femur (subchondral mesh + 2 mm, "
        f"{n_med} + {n_lat} samples of 1 mm) against the condyle ellipsoids:"
    )
    for load in (None, 700.0, 1400.0, 2100.0):
        tag = "passive" if load is None else f"{load:.0f} N"
        kin = {}
        for label, m in (("ellipsoids", _patch(spline)), ("own femur", own)):
            mm = m if load is None else m.replace(load=JointLoad.compressive(load))
            kin[label] = solve(mm, FLEX)
            print(_path_line(f"{label}, {tag}", kin[label]))
        a, b = (k.to_dataframe() for k in kin.values())
        both = (a["converged"] & b["converged"]).to_numpy()
        diff = {
            c: float(np.abs(a[c] - b[c])[both].max())
            for c in (
                "internal_rotation_deg",
                "adduction_deg",
                "ffc_medial_x_mm",
                "ffc_lateral_x_mm",
                "contact_medial_x_mm",
                "contact_lateral_x_mm",
            )
        }
        print(
            f"    largest difference over {int(both.sum())} frames: IR "
            f"{diff['internal_rotation_deg']:.2f} deg, adduction "
            f"{diff['adduction_deg']:.2f} deg, FFC medial {diff['ffc_medial_x_mm']:.2f} / "
            f"lateral {diff['ffc_lateral_x_mm']:.2f} mm, contact point medial "
            f"{diff['contact_medial_x_mm']:.2f} / lateral "
            f"{diff['contact_lateral_x_mm']:.2f} mm"
        )


def with_menisci(spline: KneeModel) -> None:
    """The Lenhart knee with its load-bearing mobile menisci (set-B menisci
    registered: :mod:`condyle.anatomy.menisci`), point, patch and splines."""
    from condyle.anatomy.lenhart_model import build_lenhart_model

    m = build_lenhart_model(menisci=True)
    print("\nLenhart knee with mobile menisci:")
    for label, mm in (
        ("point contact", m),
        ("patch, quadratic plateaus", _patch(m)),
        ("patch, spline plateaus", _patch(m.replace(plateaus=spline.plateaus))),
    ):
        for load in (None, 700.0, 2100.0):
            ml = mm if load is None else mm.replace(load=JointLoad.compressive(load))
            tag = "passive" if load is None else f"{load:.0f} N"
            print(_path_line(f"{label}, {tag}", solve(ml, FLEX)))


def knee_a() -> None:
    """Knee A's ligament model (its own cartilage's quadratic plateaus, the Lenhart
    tissues transferred): point against patch."""
    m = load_model(repo_root() / "studies" / "models" / "knee_a_ligament.toml")
    print("\nknee A (ligament mode), point against patch (quadratic plateaus):")
    kins = {}
    for label, mm in (("point contact", m), ("patch", _patch(m))):
        kp = solve(mm, FLEX)
        kl = solve(mm.replace(load=JointLoad.compressive(700.0)), FLEX)
        kins[label] = (kp, kl)
        print(_path_line(f"{label}, passive", kp))
        print(_path_line(f"{label}, 700 N", kl))
    for label, (kp, kl) in kins.items():
        _must_show(f"knee A, {label}", m, kp, kl)


def knee_a_own_cartilage() -> None:
    """Knee A's ligament model on its own cartilage meshes (scan coordinates, carried
    into the femoral and tibial frames that ``extract_knee`` finds on its bones): the
    ellipsoids on the tibial splines, and the femoral cartilage on them."""
    from condyle.anatomy import extract_knee
    from condyle.anatomy.femoral_surface import with_femoral_surface
    from condyle.anatomy.mesh import mesh_from_arrays
    from condyle.geometry.frames import RigidTransform

    d = repo_root() / "meshes"
    g = extract_knee(d / "mskt_kneeA_R_femur_bone.ply", d / "mskt_kneeA_R_tibia_bone.ply")
    m = load_model(repo_root() / "studies" / "models" / "knee_a_ligament.toml")

    tib = RigidTransform.from_matrix(g.tibia_frame)
    fem = RigidTransform.from_matrix(g.femur_frame)
    parts = [
        load_mesh(d / f"mskt_kneeA_R_tibia_cartilage_{k}.ply", units="mm")
        for k in ("medial", "lateral")
    ]
    verts = np.vstack([tib.apply(c.vertices_mm) for c in parts])
    faces = np.vstack([parts[0].faces, parts[1].faces + len(parts[0].vertices_mm)])
    spline = m.replace(plateaus=plateau_surfaces(verts, faces, m.plateaus, side="right"))
    fc = load_mesh(d / "mskt_kneeA_R_femur_cartilage.ply", units="mm")
    femur = mesh_from_arrays(fem.apply(fc.vertices_mm), fc.faces, units="mm")
    own = with_femoral_surface(spline, femur, cartilage_mm=0.0, spacing_mm=1.0)
    rms = ", ".join(f"{k} {p.surface_rms_mm:.3f}" for k, p in spline.plateaus.items())
    print(f"\nknee A on its own cartilage (tibial spline fit RMS {rms} mm):")
    for label, mm in (("ellipsoids on the splines", _patch(spline)), ("own", own)):
        for load in (None, 700.0):
            x = mm if load is None else mm.replace(load=JointLoad.compressive(load))
            tag = "passive" if load is None else f"{load:.0f} N"
            print(_path_line(f"{label}, {tag}", solve(x, FLEX)))


def conforming(lenhart: KneeModel) -> None:
    pl = dict(lenhart.plateaus)
    print(
        "\na medial plateau as concave as the condyle (sagittal curvature 0.05/mm, "
        f"the fit's {pl['medial'].curvature_sagittal_per_mm:+.4f}), patch contact:"
    )
    pl["medial"] = dc.replace(pl["medial"], curvature_sagittal_per_mm=0.05)
    cup = lenhart.replace(plateaus=pl)
    kin = solve(cup, FLEX)
    print(f"  point contact: {int(kin.converged.sum())}/{len(FLEX)} frames converge")
    kp = solve(_patch(cup), FLEX)
    kl = solve(_patch(cup).replace(load=JointLoad.compressive(700.0)), FLEX)
    print(_path_line("patch, passive", kp))
    print(_path_line("patch, 700 N", kl))
    _must_show("Lenhart knee with a medial cup, patch", cup, kp, kl)


def speed(lenhart: KneeModel, spline: KneeModel) -> tuple[float, float, float]:
    rng = np.random.default_rng(5)
    groups = sorted({lg.group for lg in lenhart.ligaments})

    def family(m):
        return [
            m.with_params(
                **{
                    f"ligament_groups.{g}.slack_scale": 1 + rng.uniform(-0.02, 0.02)
                    for g in groups
                }
            )
            for _ in range(50)
        ]

    rates = []
    for m in (lenhart, _patch(lenhart), _patch(spline)):
        ms = family(m)
        solve_batch(ms[:2], FLEX)
        best = np.inf
        for _ in range(2):
            t = time.perf_counter()
            solve_batch(ms, FLEX)
            best = min(best, time.perf_counter() - t)
        rates.append(len(ms) * len(FLEX) / best)
    print(
        f"\nspeed (50 models x 121 frames, one core): point {rates[0]:,.0f} frames/s, "
        f"patch {rates[1]:,.0f} ({rates[1] / rates[0]:.2f} of it), patch on splines "
        f"{rates[2]:,.0f} ({rates[2] / rates[0]:.2f})"
    )
    return rates[0], rates[1], rates[2]


def main() -> None:
    known_answer()
    lenhart = load_model(repo_root() / "studies" / "models" / "lenhart2015.toml")
    spline = surfaces(lenhart)
    lenhart_paths(lenhart, spline)
    own_femur(spline)
    with_menisci(spline)
    knee_a()
    knee_a_own_cartilage()
    conforming(lenhart)
    r_point, r_patch, r_spline = speed(lenhart, spline)
    print(
        f"patch_frames_per_s={r_patch:.0f} spline_frames_per_s={r_spline:.0f} "
        f"point_frames_per_s={r_point:.0f}"
    )


if __name__ == "__main__":
    main()
