"""The loaded squat of the ligament knee: kinematics against weight-bearing imaging, and
cost (same run).

Model: the Lenhart 2015 ligament knee with its patella (``condyle model lenhart2015
--patella``), and the same with its load-bearing menisci, mobile and fixed
(:mod:`condyle.anatomy.menisci`). Protocol (:func:`condyle.solver.solve_squat`): a
700 N body in a double-leg squat (350 N per leg), the ground reaction from the ankle
to the hip (paper 002's posture: the hip kept above the ankle), the quadriceps force
found at every frame so that the knee's flexion moment balances; 0-120 deg, 2-deg
frames. The hip centre is the source model's own (the femur_r origin in
femur_distal_r: 5.55, 374.18, 1.17 mm); the ankle centre is assumed 430 mm below the
tibial frame's origin (condyle's default; the source's ankle is not in its knee
files).

Prints, every 10 deg: the quadriceps force, the ground reaction's flexion moment, the
patellar tendon and patellofemoral forces, the tendon-to-quadriceps ratio, tibial
rotation and adduction, each condyle's flexion-facet centre (FFC) on the tibia, both
compartments' contact forces, the cruciates' forces; then issue 24/25's must-show
lines for a loaded knee (tibial IR rise, lateral and medial FFC excursions) against
weight-bearing MRI of a squat; the same for the meniscus variants; a single-leg squat
(700 N on one leg); and the cost of a squat against one plain path solve of the same
frames.

Last line: ``squat_ir_rise_deg=<R> squat_lateral_ffc_mm=<L> squat_medial_ffc_mm=<M>
squat_s=<T> ratio_vs_path=<P>``.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from condyle.anatomy.lenhart_model import build_lenhart_model
from condyle.solver import solve, solve_squat

FLEX = np.arange(0.0, 121.0, 2.0)
HIP_LENHART_MM = (5.5513564, 374.1814364, 1.1706233)  # femur_r origin, femur_distal_r
PUBLISHED = (
    "weight-bearing MRI of a squat: the lateral FFC moves back ~22 mm by 120 deg, the "
    "medial barely; tibial IR ~20 deg (Johal et al. 2005, J Biomech 38:269-276; "
    "Iwaki et al. 2000, J Bone Joint Surg Br 82:1189-1195)"
)
RATIO_PATTERN = (
    "about 1 near extension, falling to about 0.5-0.7 past 60 deg (cadaver: Huberti "
    "et al. 1984; model fitted to cadaver data: van Eijden et al. 1986)"
)


def _verdict(ok: bool) -> str:
    return "MET" if ok else "NOT MET"


def _squat(model, weight_n=700.0, legs=2):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t = time.perf_counter()
        res = solve_squat(
            model, FLEX, body_weight_n=weight_n, legs=legs, hip_mm=HIP_LENHART_MM
        )
        dt = time.perf_counter() - t
    for w in caught:
        print(f"  warning: {w.message}")
    return res, dt


def _table(res) -> None:
    df = res.to_dataframe()
    df["pt_over_quadriceps"] = df["patellar_tendon_force_n"] / df["quadriceps_force_n"]
    cols = {
        "flexion_deg": "flex",
        "quadriceps_force_n": "Fq N",
        "external_moment_nm": "Mext Nm",
        "patellar_tendon_force_n": "PT N",
        "pt_over_quadriceps": "PT/Fq",
        "patellofemoral_force_n": "PF N",
        "internal_rotation_deg": "IR",
        "adduction_deg": "add",
        "ffc_medial_x_mm": "FFCmed",
        "ffc_lateral_x_mm": "FFClat",
        "force_medial_n": "Fmed N",
        "force_lateral_n": "Flat N",
        "ligament_ACLam_n": "ACLam",
        "ligament_ACLpl_n": "ACLpl",
        "ligament_PCLal_n": "PCLal",
    }
    at = df["flexion_deg"].isin(np.arange(0.0, 121.0, 10.0))
    print(df.loc[at, list(cols)].rename(columns=cols).round(2).to_string(index=False))


def _must_show(label: str, res) -> tuple[float, float, float]:
    df = res.to_dataframe().set_index("flexion_deg")
    ir = df["internal_rotation_deg"]
    rise = float(ir.max() - ir.loc[0.0])
    lat = float(df.loc[120.0, "ffc_lateral_x_mm"] - df.loc[0.0, "ffc_lateral_x_mm"])
    med = float(df.loc[120.0, "ffc_medial_x_mm"] - df.loc[0.0, "ffc_medial_x_mm"])
    lat_min = float((df["ffc_lateral_x_mm"] - df.loc[0.0, "ffc_lateral_x_mm"]).min())
    at_min = float(df["ffc_lateral_x_mm"].idxmin())
    print(
        f"\n{label}: {int(res.balanced.sum())}/{len(FLEX)} frames balanced, "
        f"{res.iterations} iterations, max |flexion residual| "
        f"{np.nanmax(np.abs(res.residual_nm)):.4f} N m"
    )
    print(
        f"  tibial IR rises by {rise:.1f} deg (peak at {float(ir.idxmax()):.0f} deg; "
        f">= 15: {_verdict(rise >= 15)}); FFC 0 -> 120: lateral {lat:+.1f} mm (<= -15: "
        f"{_verdict(lat <= -15)}; furthest back {lat_min:+.1f} at {at_min:.0f} deg), "
        f"medial {med:+.1f} mm (within +-6: {_verdict(abs(med) <= 6)})"
    )
    print(f"  published, {PUBLISHED}")
    return rise, lat, med


def _knee_a() -> None:
    """The squat on a subject knee: knee A's ligament model with the Lenhart patella
    carried over by the ligaments' own registrations (the hip at condyle's default)."""
    from condyle._paths import repo_root
    from condyle.anatomy.lenhart_model import subject_patella
    from condyle.model import JointLoad, load_model

    root = repo_root()
    knee = load_model(root / "studies" / "models" / "knee_a_ligament.toml")
    pat, regs = subject_patella(
        root / "meshes" / "mskt_kneeA_R_femur_bone.ply",
        root / "meshes" / "mskt_kneeA_R_tibia_bone.ply",
        knee,
    )
    knee = knee.replace(patella=pat)
    print(
        f"\nknee A with the transferred patella (femoral scale "
        f"{regs['femur'].scale:.3f}, tibial {regs['tibia'].scale:.3f}):"
    )
    cells = []
    for f in (20.0, 700.0, 1400.0, 2100.0):
        k = solve(knee.replace(load=JointLoad.compressive(f)), FLEX)
        cells.append(f"{f:.0f} N {int(k.converged.sum())}/{len(FLEX)}")
    print("  compression paths converged: " + ", ".join(cells))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t = time.perf_counter()
        res = solve_squat(knee, FLEX, body_weight_n=700.0)
        dt = time.perf_counter() - t
    for w in caught:
        print(f"  warning: {w.message}")
    _table(res)
    _must_show(f"knee A, squat ({dt:.1f} s)", res)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.parse_args()
    model = build_lenhart_model(patella=True)
    res, dt = _squat(model)
    print(
        "Lenhart knee with its patella, double-leg squat of a 700 N body (350 N per "
        f"leg), {len(FLEX)} frames 0-120 deg: {dt:.1f} s"
    )
    _table(res)
    df = res.to_dataframe()
    ratio = df["patellar_tendon_force_n"] / df["quadriceps_force_n"]
    at = df["flexion_deg"].isin([20.0, 60.0, 90.0, 120.0])
    print(
        "tendon-to-quadriceps force ratio at 20/60/90/120 deg: "
        + ", ".join(f"{v:.2f}" for v in ratio[at])
        + f"; published pattern: {RATIO_PATTERN}"
    )
    rise, lat, med = _must_show("Lenhart knee, squat (issue 24/25's loaded lines)", res)
    for label, kw in (
        ("with mobile menisci", {"menisci": True}),
        ("with fixed menisci", {"menisci": True, "mobile_menisci": False}),
    ):
        r, t = _squat(build_lenhart_model(patella=True, **kw))
        _must_show(f"Lenhart knee {label}, squat ({t:.1f} s)", r)
    _knee_a()
    single, t = _squat(model, 700.0, legs=1)
    ok = single.balanced
    last = float(FLEX[ok].max()) if ok.any() else float("nan")
    print(
        f"\nsingle-leg squat, 700 N on one leg ({t:.1f} s): {int(ok.sum())}/{len(FLEX)} "
        f"frames balanced, up to {last:.0f} deg; peak quadriceps "
        f"{np.nanmax(single.quadriceps_force_n[ok]):.0f} N"
    )
    # cost: the squat against one path solve of the same frames (its quadriceps table)
    from dataclasses import replace

    pat = replace(
        model.patella,
        quadriceps_table=tuple(zip(FLEX, res.quadriceps_force_n, strict=True)),
    )
    t = time.perf_counter()
    solve(model.replace(patella=pat), FLEX)
    t_path = time.perf_counter() - t
    print(
        f"\ncost: the squat {dt:.2f} s ({res.iterations} iterations) against one path "
        f"solve of the same {len(FLEX)} frames {t_path:.3f} s: ratio {dt / t_path:.0f}"
    )
    print(
        f"squat_ir_rise_deg={rise:.1f} squat_lateral_ffc_mm={lat:.1f} "
        f"squat_medial_ffc_mm={med:.1f} squat_s={dt:.2f} ratio_vs_path={dt / t_path:.0f}"
    )


if __name__ == "__main__":
    main()
