"""Load-bearing menisci on the Lenhart 2015 ligament knee, with and without the patella:
load share, kinematics, convergence and speed (same run).

Model: ``build_lenhart_model(menisci=True)`` (:mod:`condyle.anatomy.menisci`: the
set-B menisci registered onto the Lenhart tibia, lowered onto the condyles where they
would overlap at the reference pose, a linear foundation over their own thickness,
each horn sliding on the plateau on a spring of 50 N/mm), the same with the patella
(``patella=True``, quadriceps 50 N), and fixed menisci (``mobile_menisci=False``).

Prints:

* each meniscus's share of its compartment's load at 0/30/60/90/120 deg under 700 N
  and passively (20 N), against the published range;
* the share's dependence on the meniscus's modulus (1, 5, 25 MPa) at 700 N;
* mobile menisci at horn stiffnesses from the root attachment's 2000 N/mm down to
  20 N/mm against fixed ones (700 N): horn excursions from 0 to 90 deg against weight-bearing MRI
  (Vedi 1999), root forces, load share, internal rotation, time;
* issue 24/25's must-show lines (passive and 700 N) for the knee with menisci, and
  with menisci and patella, beside the knee with neither and with fixed menisci;
* the main job's cohort (knee A, the GIAS mean left knee, myo-sim) in ligament mode
  with the menisci registered onto each one's tibia: convergence, share and internal
  rotation at 20, 700, 1400 and 2100 N;
* convergence at 20, 700, 1400 and 2100 N;
* speed: frames per second of the batch solve of each variant and of the paper model.

Last line: ``full_frames_per_s=<N> ratio_vs_paper=<R>`` (menisci and patella).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from condyle._paths import repo_root
from condyle.anatomy.lenhart_model import build_lenhart_model
from condyle.model import JointLoad, load_model
from condyle.solver import solve, solve_batch

FLEX = np.arange(0.0, 121.0, 1.0)
AT = [0, 30, 60, 90, 120]
SHARE_PUBLISHED = (
    "the menisci carry about half or more of each compartment's load, more laterally "
    "(cadaver knees: Walker & Erkman 1975, Clin Orthop 109:184-192; Seedhom, Dowson & "
    "Wright 1974, Ann Rheum Dis 33:111)"
)


def _shares(label, model) -> None:
    print(f"\n{label}: meniscus share of the compartment load at 0/30/60/90/120 deg")
    for f in (20.0, 700.0):
        df = solve(model.replace(load=JointLoad.compressive(f)), FLEX).to_dataframe()
        ok = int((df.status == "ok").sum())
        cells = []
        for c in ("medial", "lateral"):
            sh = df[f"meniscus_share_{c}"].to_numpy()[AT]
            wf = df[f"wedge_force_{c}_n"].to_numpy()[AT]
            cells.append(
                f"{c} {np.round(sh, 2).tolist()} (meniscus force {np.round(wf).tolist()} N)"
            )
        print(f"  {f:4.0f} N ({ok}/{len(df)} frames): " + "; ".join(cells))
    print(f"  published: {SHARE_PUBLISHED}")


def _moduli() -> None:
    print(
        "\nthe meniscus modulus's effect (700 N; share medial | lateral at 0/30/60/90):"
    )
    for e in (1.0, 5.0, 25.0):
        m = build_lenhart_model(menisci=True, meniscus_modulus_mpa=e)
        df = solve(m.replace(load=JointLoad.compressive(700.0)), FLEX).to_dataframe()
        sm = np.round(df.meniscus_share_medial.to_numpy()[AT[:4]], 2).tolist()
        sl = np.round(df.meniscus_share_lateral.to_numpy()[AT[:4]], 2).tolist()
        ok = int((df.status == "ok").sum())
        print(f"  E = {e:4.0f} MPa ({ok}/{len(df)} frames): {sm} | {sl}")


VEDI_1999_MM = {
    # mean horn excursion from 0 to 90 deg, weight-bearing (open MRI, 16 knees):
    # Vedi et al. 1999, J Bone Joint Surg Br 81:37-41
    "medial_anterior": 7.1,
    "medial_posterior": 3.9,
    "lateral_anterior": 9.5,
    "lateral_posterior": 5.6,
}


def _mobile(men) -> None:
    """Mobile menisci against fixed ones: horn excursions, share, IR, roots, speed."""
    print(
        "\nmobile menisci (700 N; horn excursion 0 -> 90 deg along the plateau's AP "
        "axis, + anterior; root force at 90 deg):"
    )
    print(
        "  published excursions (Vedi 1999, weight-bearing MRI, magnitudes; the horns "
        "move posteriorly with flexion): "
        + ", ".join(f"{k} {v}" for k, v in VEDI_1999_MM.items())
        + " mm"
    )
    load = JointLoad.compressive(700.0)
    fixed = men.replace(
        load=load,
        wedges={k: dataclasses.replace(w, mobile=False) for k, w in men.wedges.items()},
    )
    t = time.perf_counter()
    dff = solve(fixed, FLEX).to_dataframe()
    t_fixed = time.perf_counter() - t
    ir_f = dff.internal_rotation_deg.to_numpy()
    print(
        f"  fixed: {int((dff.status == 'ok').sum())}/{len(FLEX)} frames, IR at "
        f"0/60/120 {np.round(ir_f[[0, 60, 120]], 1).tolist()} deg, share medial "
        f"{np.round(dff.meniscus_share_medial.to_numpy()[AT[:4]], 2).tolist()} lateral "
        f"{np.round(dff.meniscus_share_lateral.to_numpy()[AT[:4]], 2).tolist()}, "
        f"{t_fixed:.2f} s"
    )
    for kr in (2000.0, 500.0, 200.0, 50.0, 20.0):
        m = men.replace(
            load=load,
            wedges={
                k: dataclasses.replace(w, root_stiffness_n_per_mm=kr)
                for k, w in men.wedges.items()
            },
        )
        solve(m, [0.0, 1.0])
        t = time.perf_counter()
        df = solve(m, FLEX).to_dataframe()
        dt = time.perf_counter() - t
        ir = df.internal_rotation_deg.to_numpy()
        exc = [
            f"{h} {df[f'delta_{h}_x_mm'][90] - df[f'delta_{h}_x_mm'][0]:+.2f}"
            for h in VEDI_1999_MM
        ]
        roots = [f"{df[f'root_force_{h}_n'][90]:.0f}" for h in VEDI_1999_MM]
        print(
            f"  roots {kr:6.0f} N/mm: {int((df.status == 'ok').sum())}/{len(FLEX)} "
            f"frames, excursion {', '.join(exc)} mm; root forces {'/'.join(roots)} N; "
            f"IR at 0/60/120 {np.round(ir[[0, 60, 120]], 1).tolist()} deg; share "
            f"medial {np.round(df.meniscus_share_medial.to_numpy()[AT[:4]], 2).tolist()}"
            f" lateral "
            f"{np.round(df.meniscus_share_lateral.to_numpy()[AT[:4]], 2).tolist()}; "
            f"{dt:.2f} s ({t_fixed / dt:.2f}x fixed's speed)"
        )


COHORT = {
    # the main job's cohort (studies/paper.toml): femur, tibia
    "knee A (MRI, right)": ("mskt_kneeA_R_femur_bone.ply", "mskt_kneeA_R_tibia_bone.ply"),
    "GIAS mean (atlas, left)": (
        "gias_LLP26mean_L_distal_femur.ply",
        "gias_LLP26mean_L_proximal_tibia.ply",
    ),
    "myo-sim (coarse, right)": ("myosim_r_femur.ply", "myosim_r_tibia.ply"),
}


def cohort_with_menisci(name: str):
    """A cohort knee in ligament mode (geometry extracted from its meshes, the Lenhart
    tissues transferred: ``model_from_geometry``) with the set-B menisci registered
    onto its own tibia (its tibial frame from the geometry)."""
    from condyle.anatomy.extract import extract_knee
    from condyle.anatomy.menisci import meniscus_wedges
    from condyle.anatomy.mesh import load_mesh
    from condyle.model import model_from_geometry

    d = repo_root() / "meshes"
    fm, tb = (load_mesh(d / f, units="mm") for f in COHORT[name])
    geo = extract_knee(fm, tb, ligaments="lenhart2015")
    m = model_from_geometry(geo, contact="ligament", name=name)
    wedges, report = meniscus_wedges(m, tb, tibia_frame=geo.tibia_frame)
    return m.replace(wedges=wedges), report


def _cohort() -> None:
    print(
        "\nthe cohort in ligament mode with mobile menisci registered onto each tibia "
        "(share at 0/30/60/90 deg, IR at 0-120 every 30 deg):"
    )
    for name in COHORT:
        try:
            m, report = cohort_with_menisci(name)
        except ValueError as exc:
            print(f"  {name}: not built: {exc}")
            continue
        reg = report["registration"]
        print(
            f"  {name}: registration scale {reg['scale']:.2f}, {reg['rms_mm']:.2f} mm "
            f"RMS; lowered mean {report['medial']['lowered_mean_mm']:.1f} / "
            f"{report['lateral']['lowered_mean_mm']:.1f} mm"
        )
        for f in (20.0, 700.0, 1400.0, 2100.0):
            df = solve(m.replace(load=JointLoad.compressive(f)), FLEX).to_dataframe()
            ok = int((df.status == "ok").sum())
            sm = np.round(df.meniscus_share_medial.to_numpy()[AT[:4]], 2).tolist()
            sl = np.round(df.meniscus_share_lateral.to_numpy()[AT[:4]], 2).tolist()
            ir = np.round(df.internal_rotation_deg.to_numpy()[AT], 1).tolist()
            print(
                f"    {f:4.0f} N: {ok}/{len(FLEX)} frames; share medial {sm} lateral "
                f"{sl}; IR {ir}"
            )


def _must_show(variants) -> None:
    import ligament_knee as lk  # benchmarks/ligament_knee.py, beside this script

    for label, m in variants:
        kp = solve(m, FLEX)
        kl = solve(m.replace(load=JointLoad.compressive(700.0)), FLEX)
        lk._must_show(f"Lenhart knee, {label}", m, kp, kl)
        cells = []
        for f in (1400.0, 2100.0):
            k = solve(m.replace(load=JointLoad.compressive(f)), FLEX)
            cells.append(f"{f:.0f} N {int(k.converged.sum())}/{len(FLEX)}")
        print("  converged at " + ", ".join(cells))


def _speed(variants, n_models: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    knee_a = load_model(repo_root() / "studies" / "models" / "knee_a.toml")
    runs = {}
    for label, m in variants:
        groups = sorted({lg.group for lg in m.ligaments})
        runs[label] = [
            m.with_params(
                **{
                    f"ligament_groups.{g}.slack_scale": 1 + rng.uniform(-0.02, 0.02)
                    for g in groups
                }
            )
            for _ in range(n_models)
        ]
    runs["paper model"] = [
        knee_a.with_params(**{"lateral.a_mm": knee_a.lateral.a_mm + rng.uniform(-1, 1)})
        for _ in range(20 * n_models)
    ]
    best = {}
    for ms in runs.values():
        solve_batch(ms[:2], FLEX)
    for _ in range(3):
        for label, ms in runs.items():
            t = time.perf_counter()
            solve_batch(ms, FLEX)
            best[label] = min(best.get(label, np.inf), time.perf_counter() - t)
    rate = {k: len(runs[k]) * len(FLEX) / best[k] for k in runs}
    print("\nspeed (one core, best of three, frames/s):")
    for k, v in rate.items():
        print(f"  {k}: {v:,.0f} ({len(runs[k])} models x {len(FLEX)} frames)")
    return rate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", type=int, default=40)
    ap.add_argument("--seed", type=int, default=5)
    args = ap.parse_args()
    base = load_model(repo_root() / "studies" / "models" / "lenhart2015.toml")
    men = build_lenhart_model(menisci=True)
    full = build_lenhart_model(menisci=True, patella=True)
    for k, w in men.wedges.items():
        print(
            f"{k} meniscus: {len(w.points)} surface points, modulus {w.modulus_mpa} MPa"
        )
    _shares("Lenhart knee with menisci", men)
    _shares("Lenhart knee with menisci and patella", full)
    _moduli()
    _mobile(men)
    _cohort()
    variants = [
        ("neither (the shipped model)", base),
        ("menisci", men),
        ("menisci and patella", full),
        ("fixed menisci", build_lenhart_model(menisci=True, mobile_menisci=False)),
    ]
    _must_show(variants)
    rate = _speed(variants, args.models, args.seed)
    r = rate["menisci and patella"]
    print(
        f"full_frames_per_s={r:.0f} ratio_vs_paper={r / rate['paper model']:.3f} "
        "(issue 25's target >= 0.2)"
    )


if __name__ == "__main__":
    main()
