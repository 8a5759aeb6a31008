"""Ligament knee: validation on the Lenhart 2015 knee, and speed (same run).

Model: ``studies/models/lenhart2015.toml`` (``condyle model lenhart2015``): condyle
ellipsoids from the femoral subchondral surface + 2 mm cartilage, quadratic plateaus
fitted to the tibial cartilage, the 55 tibiofemoral bundles of the OpenSim JAM Lenhart
2015 model (Blankevoort law, wrap objects as via points), elastic-foundation contact
(E 5 MPa, nu 0.45, 5 mm of cartilage in all), no menisci. Passive protocol: 20 N of
compression along the tibia.

Prints, for passive flexion 0-120 deg in 1-deg steps, every 10 deg: internal rotation,
adduction, the Grood & Suntay translations, each condyle's contact point and condyle
centre AP position on the tibia, each compartment's contact force, and the force of
every ligament group; then the same summary under 700, 1400 and 2100 N; the effect of
the wrap approximation; the comparison with published knee kinematics; and the paper
model (four horns) of the same knee beside it (figure in ``--out``).

Speed: the compiled batch solve of ``--models`` ligament-knee variants (group slack
lengths +-2%, seeded), frames per second, against the paper model's batch solve (the
shipped knee A with lateral a +-1 mm, as ``benchmarks/solver.py``) in the same run, and
against a naive per-frame ``scipy.optimize.root`` on the independent Newton-Euler
equations of ``condyle.solver.sliding_reference``. Best of three; one core.

Last line: ``ligament_frames_per_s=<N> ratio_vs_paper=<R> speedup_vs_naive=<S>``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from condyle._paths import repo_root
from condyle.model import JointLoad, load_model, paper_model_from_ligament
from condyle.solver import solve, solve_batch
from condyle.solver.outputs import ligament_group_names
from condyle.solver.sliding import ligament_layout
from condyle.solver.sliding_reference import reference_solve_frame
from condyle.solver.solve import condyle_centres_in_tibia

FLEX = np.arange(0.0, 121.0, 1.0)
EVERY = slice(0, None, 10)


def _table(model, kin, title: str) -> None:
    df = kin.to_dataframe()
    c = condyle_centres_in_tibia(model, kin)
    df["centre_medial_x_mm"] = c[:, 0, 0]
    df["centre_lateral_x_mm"] = c[:, 1, 0]
    n_ok = int((df["status"] == "ok").sum())
    print(f"\n{title}: {n_ok}/{len(df)} frames converged and stable")
    bad = df[df["status"] != "ok"]
    for _, r in bad.head(5).iterrows():
        print(f"  {r.flexion_deg:g} deg: {r.status}")
    cols = {
        "flexion_deg": "flex",
        "internal_rotation_deg": "IR",
        "adduction_deg": "add",
        "lateral_shift_mm": "shift",
        "anterior_drawer_mm": "drawer",
        "compression_mm": "compr",
        "contact_medial_x_mm": "cM_x",
        "contact_lateral_x_mm": "cL_x",
        "centre_medial_x_mm": "ctrM_x",
        "centre_lateral_x_mm": "ctrL_x",
        "force_medial_n": "F_med",
        "force_lateral_n": "F_lat",
    }
    print(
        "  deg, mm, N; c*_x = contact point AP on the tibia; ctr*_x = condyle centre AP"
    )
    print(df[list(cols)][EVERY].rename(columns=cols).round(2).to_string(index=False))
    groups = [c for c in df.columns if c.startswith("ligament_")]
    print("  ligament group forces (N):")
    lg = df[["flexion_deg", *groups]][EVERY]
    lg.columns = ["flex", *(g[len("ligament_") : -2] for g in groups)]
    print(lg.round(1).to_string(index=False))
    return df


def _zero_pose_strains(model) -> dict[str, float]:
    lay = ligament_layout(model)
    ln = np.linalg.norm(lay["femur"] - lay["tibia"], axis=1) + lay["extra_mm"]
    eps = ln / lay["slack_mm"] - 1.0
    out = {}
    for g in ligament_group_names(lay["names"]):
        idx = [i for i, n in enumerate(lay["names"]) if n.rstrip("0123456789") == g]
        out[g] = float(np.mean(eps[idx]))
    return out


def _wrap_effect(model) -> None:
    from condyle.anatomy.lenhart import build_lenhart_model

    straight = build_lenhart_model(wrap=False)
    sw, ss = _zero_pose_strains(model), _zero_pose_strains(straight)
    print("\nwrap approximation (via points on the wrap objects of the .osim):")
    print("  mean zero-pose strain per group, straight -> with via points:")
    for g in sw:
        if abs(sw[g] - ss[g]) > 1e-9:
            print(f"    {g}: {ss[g]:+.4f} -> {sw[g]:+.4f}")
    k1, k2 = solve(model, FLEX), solve(straight, FLEX)
    d_ir = np.nanmax(np.abs(k1.internal_rotation_deg - k2.internal_rotation_deg))
    d_ad = np.nanmax(np.abs(k1.adduction_deg - k2.adduction_deg))
    d_t = np.nanmax(np.abs(k1.translation_mm - k2.translation_mm))
    print(
        f"  effect on the passive path 0-120 deg: internal rotation up to {d_ir:.2f} deg, "
        f"adduction up to {d_ad:.2f} deg, translations up to {d_t:.2f} mm"
    )


def _literature(df) -> None:
    at = df.set_index("flexion_deg")

    def v(col, f):
        return float(at.loc[f, col])

    ir90 = v("internal_rotation_deg", 90) - v("internal_rotation_deg", 0)
    ir120 = v("internal_rotation_deg", 120) - v("internal_rotation_deg", 0)
    ir_max = float(df["internal_rotation_deg"].max())
    f_max = float(df.loc[df["internal_rotation_deg"].idxmax(), "flexion_deg"])
    med = v("centre_medial_x_mm", 120) - v("centre_medial_x_mm", 0)
    lat = v("centre_lateral_x_mm", 120) - v("centre_lateral_x_mm", 0)
    cm = v("contact_medial_x_mm", 120) - v("contact_medial_x_mm", 0)
    cl = v("contact_lateral_x_mm", 120) - v("contact_lateral_x_mm", 0)
    add = (float(df["adduction_deg"].min()), float(df["adduction_deg"].max()))
    acl = df["ligament_ACLam_n"] + df["ligament_ACLpl_n"]
    pcl = df["ligament_PCLal_n"] + df["ligament_PCLpm_n"]
    print("\nagainst published knee kinematics (passive flexion):")
    print(
        f"  tibial internal rotation: {ir90:+.1f} deg at 90, {ir120:+.1f} deg at 120 "
        f"(peak {ir_max:+.1f} at {f_max:g} deg). Published: internal rotation grows with "
        "flexion, roughly 10-20 deg by 90-120 deg in passive cadaver knees (Wilson et "
        "al. 2000, J Biomech 33:465-473) and about 20 deg by 120 in unloaded MRI knees "
        "(Iwaki et al. 2000, J Bone Joint Surg Br 82:1189-1195). "
        + (
            "AGREES in direction and size."
            if 8 <= ir120 <= 25
            else "DISAGREES past the peak: the model's tibia turns back externally."
        )
    )
    print(
        f"  rollback 0-120 deg (condyle centre AP on the tibia): medial {med:+.1f} mm, "
        f"lateral {lat:+.1f} mm; contact points: medial {cm:+.1f}, lateral {cl:+.1f} mm. "
        "Published (medial pivot): the medial condyle moves little (a few mm) while the "
        "lateral rolls back about 15-20 mm (Iwaki et al. 2000; Freeman & Pinskerova "
        "2005, J Biomech 38:197-208). "
        + (
            "AGREES (lateral > medial)."
            if lat < med - 3
            else "DISAGREES: the medial side rolls back as much or more (no medial pivot)."
        )
    )
    print(
        f"  adduction: {add[0]:+.1f} .. {add[1]:+.1f} deg. Published: within a few "
        "degrees over passive flexion (Wilson et al. 2000). "
        + ("AGREES." if add[1] - add[0] < 6 else "DISAGREES.")
    )
    a0, a30, a90, a120 = (
        float(acl[df.flexion_deg == f].iloc[0]) for f in (0, 30, 90, 120)
    )
    p0, p30, p90, p120 = (
        float(pcl[df.flexion_deg == f].iloc[0]) for f in (0, 30, 90, 120)
    )
    acl_ext = a0 > a30
    pcl_flex = p90 > max(p0, p30)
    acl_deep = a120 > a0
    print(
        f"  ACL (am + pl): {a0:.0f} N at 0, {a30:.0f} N at 30, {a90:.0f} N at 90, "
        f"{a120:.0f} N at 120; PCL (al + pm): {p0:.0f}, {p30:.0f}, {p90:.0f}, "
        f"{p120:.0f} N. Published: the ACL is taut near extension and slackens into "
        "mid-flexion (Amis & Dawkins 1991, J Bone Joint Surg Br 73:260-267); the PCL, "
        "chiefly its anterolateral bundle, tightens with flexion (Race & Amis 1994, "
        "J Biomech 27:13-24). "
        f"ACL near extension: {'AGREES' if acl_ext else 'DISAGREES'}; PCL in flexion: "
        f"{'AGREES' if pcl_flex else 'DISAGREES'}"
        + (
            "; the ACL force rising again in deep flexion (above its extension value) "
            "DISAGREES: straight bundles cut through the notch, whose roof the "
            "cruciates wrap in vivo (not modelled)."
            if acl_deep
            else "."
        )
    )


def _side_by_side(model, kin_l, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paper = paper_model_from_ligament(model)
    kin_p = solve(paper, FLEX)
    loaded = model.replace(load=JointLoad.compressive(700.0))
    kin_l7 = solve(loaded, FLEX)
    runs = [
        ("paper mode (four horns, 700 N)", paper, kin_p, "C3"),
        ("ligament mode, passive (20 N)", model, kin_l, "C0"),
        ("ligament mode, 700 N", loaded, kin_l7, "C2"),
    ]
    fig, ax = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)
    for label, m, k, col in runs:
        c = condyle_centres_in_tibia(m, k)
        ax[0].plot(k.flexion_deg, k.internal_rotation_deg, col, label=label)
        ax[1].plot(k.flexion_deg, k.adduction_deg, col)
        ax[2].plot(k.flexion_deg, c[:, 0, 0] - c[0, 0, 0], col, ls="-")
        ax[2].plot(k.flexion_deg, c[:, 1, 0] - c[0, 1, 0], col, ls="--")
    ax[0].set_ylabel("tibial internal rotation (deg)")
    ax[1].set_ylabel("adduction (deg)")
    ax[2].set_ylabel("condyle centre AP on the tibia, from 0 deg (mm)")
    ax[2].text(0.02, 0.03, "solid medial, dashed lateral", transform=ax[2].transAxes)
    for a in ax:
        a.set_xlabel("flexion (deg)")
        a.grid(alpha=0.3)
    ax[0].legend(fontsize=8)
    fig.suptitle("Lenhart 2015 knee: paper model vs ligament model")
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "paper_vs_ligament.png", dpi=120)
    plt.close(fig)
    i = [0, 30, 60, 90, 120]
    print("\npaper model of the same knee (four horns, 700 N, 200 N/mm ML restraint):")
    print(
        f"  {int(kin_p.converged.sum())}/{len(FLEX)} converged; internal rotation at "
        f"0/30/60/90/120: {np.round(kin_p.internal_rotation_deg[i], 1).tolist()} deg; "
        f"adduction {np.round(kin_p.adduction_deg[i], 1).tolist()} deg"
    )
    print(f"  figure: {out / 'paper_vs_ligament.png'}")


def _speed(model, n_models: int, n_naive: int, seed: int) -> tuple[float, float, float]:
    rng = np.random.default_rng(seed)
    groups = sorted({lg.group for lg in model.ligaments})
    models = [
        model.with_params(
            **{
                f"ligament_groups.{g}.slack_scale": 1 + rng.uniform(-0.02, 0.02)
                for g in groups
            }
        )
        for _ in range(n_models)
    ]
    knee_a = load_model(repo_root() / "studies" / "models" / "knee_a.toml")
    papers = [
        knee_a.with_params(**{"lateral.a_mm": knee_a.lateral.a_mm + rng.uniform(-1, 1)})
        for _ in range(4 * n_models)
    ]
    solve_batch(models[:2], FLEX)
    solve_batch(papers[:2], FLEX)
    t_l = t_p = np.inf
    for _ in range(3):
        t = time.perf_counter()
        b = solve_batch(models, FLEX)
        t_l = min(t_l, time.perf_counter() - t)
        t = time.perf_counter()
        solve_batch(papers, FLEX)
        t_p = min(t_p, time.perf_counter() - t)
    rate_l = len(models) * len(FLEX) / t_l
    rate_p = len(papers) * len(FLEX) / t_p
    ok = int((b.status == 0).sum())
    print(
        f"\nspeed: ligament knee {len(models)} models x {len(FLEX)} frames in {t_l:.2f} s "
        f"-> {rate_l:,.0f} frames/s ({ok} frames ok of {b.status.size}; "
        f"{b.raw['iter'].mean():.2f} Newton iterations per frame)"
    )
    print(
        f"       paper model {len(papers)} models x {len(FLEX)} frames in {t_p:.2f} s -> "
        f"{rate_p:,.0f} frames/s; ratio {rate_l / rate_p:.3f} (target >= 0.333)"
    )
    # naive: per frame, from the previous frame's answer
    kin = b[0]
    x = kin._raw["q"][0] + np.array([0.01, 0.01, 0.3, 0.3, 0.3])
    worst = 0.0
    t = time.perf_counter()
    for f in range(n_naive):
        x, _ = reference_solve_frame(models[0], float(FLEX[f]), x)
        worst = max(worst, float(np.abs(x - kin._raw["q"][f]).max()))
    t_n = time.perf_counter() - t
    rate_n = n_naive / t_n
    print(
        f"       naive per-frame scipy.optimize.root on the Newton-Euler reference: "
        f"{n_naive} frames in {t_n:.1f} s -> {rate_n:.2f} frames/s; speedup "
        f"{rate_l / rate_n:,.0f}x (target >= 300); agreement within {worst:.1e} "
        "(rad, mm)"
    )
    return rate_l, rate_l / rate_p, rate_l / rate_n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", type=int, default=500)
    ap.add_argument("--naive-frames", type=int, default=10)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--out", default="results/ligament_knee")
    args = ap.parse_args()
    out = Path(args.out)
    model = load_model(repo_root() / "studies" / "models" / "lenhart2015.toml")
    kin = solve(model, FLEX)
    df = _table(model, kin, "Lenhart knee, passive flexion (20 N)")
    out.mkdir(parents=True, exist_ok=True)
    df.to_csv(out / "passive.csv", index=False)
    for f in (700.0, 1400.0, 2100.0):
        m = model.replace(load=JointLoad.compressive(f))
        k = solve(m, FLEX)
        folds = int((k.to_dataframe()["status"] == "fold").sum())
        d = _table(m, k, f"Lenhart knee, {f:.0f} N compression (folds: {folds})")
        d.to_csv(out / f"compression_{f:.0f}n.csv", index=False)
    _wrap_effect(model)
    _literature(df)
    _side_by_side(model, kin, out)
    rate, ratio, speedup = _speed(model, args.models, args.naive_frames, args.seed)
    print(
        f"ligament_frames_per_s={rate:.0f} ratio_vs_paper={ratio:.3f} "
        f"speedup_vs_naive={speedup:.0f}"
    )


if __name__ == "__main__":
    main()
