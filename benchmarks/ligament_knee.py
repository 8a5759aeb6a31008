"""Ligament knee: validation on the Lenhart 2015 knee, and speed (same run).

Model: ``studies/models/lenhart2015.toml`` (``condyle model lenhart2015``): condyle
ellipsoids from the femoral subchondral surface + 2 mm cartilage, quadratic plateaus
fitted to the tibial cartilage, the 55 tibiofemoral bundles of the OpenSim JAM Lenhart
2015 model wrapped over its wrap obstacles, and its ITB with the hip neutral
(Blankevoort law), elastic-foundation contact (E 5 MPa, nu 0.45, 5 mm of cartilage in
all), no menisci. Passive protocol: 20 N of compression along the tibia.

Prints, for passive flexion 0-120 deg in 1-deg steps, every 10 deg: internal rotation,
adduction, the Grood & Suntay translations, each condyle's contact point and
flexion-facet centre (FFC) AP position on the tibia, each compartment's contact force,
and the force of every ligament group; then the same summary under 700, 1400 and
2100 N; the paths against OpenSim's and the effect of each soft-tissue choice (wraps,
via points, straight lines, the ITB); the laxity envelope; knee A (the transferred
ligament knee); the comparison of each with published data (the must-show lines of
issue 24, each marked MET or NOT MET); and the paper model (four horns) of the same
knee beside it (figure in ``--out``).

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
from condyle.solver import laxity_envelope, solve, solve_batch
from condyle.solver.outputs import ligament_group_names
from condyle.solver.sliding import (
    ligament_layout,
    reference_length_mm,
)
from condyle.solver.sliding_reference import reference_solve_frame
from condyle.solver.solve import pose_from_kinematics

FLEX = np.arange(0.0, 121.0, 1.0)
EVERY = slice(0, None, 10)


def _table(model, kin, title: str) -> None:
    df = kin.to_dataframe()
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
        "ffc_medial_x_mm": "ffcM_x",
        "ffc_lateral_x_mm": "ffcL_x",
        "force_medial_n": "F_med",
        "force_lateral_n": "F_lat",
    }
    print(
        "  deg, mm, N; c*_x = contact point AP on the tibia; ffc*_x = flexion-facet "
        "centre AP"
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
    ln = np.array(
        [
            reference_length_mm(f, t, np.zeros(3), w)
            for f, t, w in zip(lay["femur"], lay["tibia"], lay["wrap"], strict=True)
        ]
    )
    eps = (ln + lay["extra_mm"]) / lay["slack_mm"] - 1.0
    out = {}
    for g in ligament_group_names(lay["names"]):
        idx = [i for i, n in enumerate(lay["names"]) if n.rstrip("0123456789") == g]
        out[g] = float(np.mean(eps[idx]))
    return out


def _against_opensim(variants) -> None:
    """Each variant's paths against OpenSim's at the 27 poses of
    studies/data/lenhart2015_osim_path_lengths.csv (max |strain error| per group)."""
    from condyle.anatomy.lenhart import path_errors_vs_opensim

    print(
        "\npaths against OpenSim 4.6's paths of the source model (27 poses: passive "
        "and 700 N paths, perturbed poses), max |strain error|:"
    )
    for label, m in variants:
        worst = path_errors_vs_opensim(m)
        print(f"  {label}: " + ", ".join(f"{k} {v:.4f}" for k, v in worst.items()))


def _paths_effect(model) -> dict:
    """The soft tissues of the source, one choice at a time: wraps vs via points vs
    straight lines, with and without the ITB; passive and 700 N."""
    from condyle.anatomy.lenhart_model import build_lenhart_model

    variants = [
        ("wraps + ITB (the model)", model),
        ("wraps, no ITB", build_lenhart_model(itb=False)),
        ("via points, no ITB (before)", build_lenhart_model(wrap="via", itb=False)),
        ("straight, no ITB", build_lenhart_model(wrap=False, itb=False)),
    ]
    _against_opensim(variants)
    z = {label: _zero_pose_strains(m) for label, m in variants}
    print("  mean zero-pose strain per wrapped group (wraps | via | straight):")
    for g in ("MCLd", "MCLs", "MCLp", "pCAP", "ITB"):
        vals = [z[label].get(g, float("nan")) for label, _ in variants]
        print(f"    {g}: {vals[0]:+.4f} | {vals[2]:+.4f} | {vals[3]:+.4f}")
    at = [0, 30, 60, 90, 120]
    out = {}
    print("  internal rotation at 0/30/60/90/120 deg (passive 20 N | 700 N):")
    for label, m in variants:
        kp = solve(m, FLEX)
        kl = solve(m.replace(load=JointLoad.compressive(700.0)), FLEX)
        out[label] = (kp, kl)
        print(
            f"    {label}: {np.round(kp.internal_rotation_deg[at], 1).tolist()} | "
            f"{np.round(kl.internal_rotation_deg[at], 1).tolist()}"
        )
    return out


def _anchor(kin) -> None:
    """The passive path against the source model's own passive flexion (its JAM
    example simulation, digitised: studies/data/lenhart2015_jam_passive_flexion_
    digitised.csv, read to about 0.1 deg and 0.5 mm)."""
    import pandas as pd

    ref = pd.read_csv(
        repo_root()
        / "studies"
        / "data"
        / "lenhart2015_jam_passive_flexion_digitised.csv",
        comment="#",
    )
    df = kin.to_dataframe().set_index("flexion_deg")
    print(
        "\nagainst the anchor model, the source's own passive flexion (OpenSim JAM "
        "forward simulation with its mesh contact, patella and passive muscles; "
        "digitised from its published figure), condyle - source:"
    )
    cols = ("adduction_deg", "internal_rotation_deg", "tx_mm", "ty_mm", "tz_mm")
    print("  flex  " + "  ".join(f"{c:>22s}" for c in cols))
    diffs = {c: [] for c in cols}
    for _, r in ref.iterrows():
        f = float(r.flexion_deg)
        cells = []
        for c in cols:
            mine = float(df.loc[f, c])
            diffs[c].append(mine - float(r[c]))
            cells.append(f"{mine:+7.2f} vs {float(r[c]):+6.2f}")
        print(f"  {f:4.0f}  " + "  ".join(f"{x:>22s}" for x in cells))
    rms = {c: float(np.sqrt(np.mean(np.square(v)))) for c, v in diffs.items()}
    print(
        "  RMS difference 0-90 deg: " + ", ".join(f"{c} {v:.2f}" for c, v in rms.items())
    )


def _verdict(ok: bool) -> str:
    return "MET" if ok else "NOT MET"


def _must_show(label: str, m, kp, kl) -> None:
    """Issue 24's kinematic must-show lines for one knee."""
    dp, dl = kp.to_dataframe().set_index("flexion_deg"), kl.to_dataframe()
    dl = dl.set_index("flexion_deg")
    ir0 = dp.loc[0.0, "internal_rotation_deg"]
    drop = ir0 - dp["internal_rotation_deg"].min()
    add_span = (dp["adduction_deg"] - dp.loc[0.0, "adduction_deg"]).abs().max()
    ir90 = dp.loc[90.0, "internal_rotation_deg"] - ir0
    rise = dl["internal_rotation_deg"].max() - dl.loc[0.0, "internal_rotation_deg"]
    lat = dl.loc[120.0, "ffc_lateral_x_mm"] - dl.loc[0.0, "ffc_lateral_x_mm"]
    med = dl.loc[120.0, "ffc_medial_x_mm"] - dl.loc[0.0, "ffc_medial_x_mm"]
    print(f"\n{label}:")
    print(
        f"  passive: IR {ir0:+.1f} at 0, {ir90 + ir0:+.1f} at 90, "
        f"{dp.loc[120.0, 'internal_rotation_deg']:+.1f} at 120 (min "
        f"{dp['internal_rotation_deg'].min():+.1f}); adduction within {add_span:.1f} "
        "deg of its 0-deg value"
    )
    print(
        f"    IR never more than 3 deg below its 0-deg value: {_verdict(drop <= 3)} "
        f"(falls {drop:.1f}); adduction within 5 deg: {_verdict(add_span <= 5)}; "
        f"IR at 90 >= IR at 0 + 3: {_verdict(ir90 >= 3)} ({ir90:+.1f})"
    )
    print(
        f"  700 N: IR rises by {rise:.1f} deg over 0-120 (>= 15: {_verdict(rise >= 15)}); "
        f"FFC 0 -> 120: lateral {lat:+.1f} mm (<= -15: {_verdict(lat <= -15)}), "
        f"medial {med:+.1f} mm (within +-6: {_verdict(abs(med) <= 6)}). Published, "
        "weight-bearing MRI: lateral FFC back ~22 mm by 120, medial barely, tibial IR "
        "~20 deg (Johal et al. 2005, J Biomech 38:269-276; Iwaki et al. 2000, "
        "J Bone Joint Surg Br 82:1189-1195)"
    )
    n_bad = int((~kp.converged).sum() + (~kl.converged).sum())
    print(f"  frames that did not converge (passive + 700 N): {n_bad}")


# Cadaver laxity. The protocol (I-E under +-3 N m, V-V under +-5 N m at 0-120 deg every
# 15 deg) is that of Roth, Hull & Howell 2015 (J Orthop Res 33:1594-1602), whose
# abstract gives the between-knee spread: I-E limits differ by more than 3.6 deg
# between knees, varus limits by more than 1.4 deg (their A-P load is +-45 N, not
# +-100 N). Their means, and those of the +-100 N drawer (Markolf et al. 1976, J Bone
# Joint Surg Am 58:583-594), are not in ../shared/reference, so no number of theirs is
# printed as if transcribed: the lines below give the model's values and the published
# pattern (rotational laxity smallest in extension and larger in flexion: Blankevoort
# et al. 1988, J Biomech 21:705-720; Markolf 1976).
LAXITY_PUBLISHED = {
    "ir_range_deg": (
        "IE range under +-3 N m",
        "smallest in extension, larger in flexion (Blankevoort 1988; Roth 2015); "
        "intact cadaver knees at 30 deg: IR 12.1 + ER 10.1 = 22.2 deg by rollimeter, "
        "at its own torque (Komzak et al. 2013, The Knee 20:551-555)",
    ),
    "adduction_range_deg": (
        "VV range under +-5 N m",
        "a few degrees, smallest in extension (Markolf 1976; Roth 2015)",
    ),
    "drawer_range_mm": (
        "AP range under +-100 N",
        "a few mm in extension, larger at 20-30 deg (Markolf 1976); intact cadaver "
        "knees at 30 deg: 5.8 mm by KT-1000 (Komzak et al. 2013)",
    ),
}


def _laxity(model, label: str) -> None:
    env = laxity_envelope(model, np.arange(0.0, 120.5, 15.0))
    print(f"\nlaxity envelope, {label} (neutral = the passive 20 N path):")
    cols = ["flexion_deg", *LAXITY_PUBLISHED, "converged"]
    print(env[cols].round(2).to_string(index=False))
    at = env.set_index("flexion_deg")
    for col, (what, pub) in LAXITY_PUBLISHED.items():
        v = [float(at.loc[f, col]) for f in (0.0, 30.0, 60.0, 90.0)]
        pattern = min(v[1:]) > v[0]
        print(
            f"  {what} at 0/30/60/90 deg: {', '.join(f'{x:.1f}' for x in v)}; larger "
            f"in flexion than in extension: {'yes' if pattern else 'no'}. Published "
            f"(cadaver): {pub}"
        )
    print(
        f"  every laxity path converged at every angle: "
        f"{_verdict(bool(env['converged'].all()))}"
    )


def _ffc_in_tibia(model, kin) -> np.ndarray:
    """(n, 2, 3): the flexion-facet centres in the tibial frame, either mode."""
    out = np.full((len(kin.flexion_deg), 2, 3), np.nan)
    ffc = [np.array(c.flexion_facet_centre_mm()) for c in (model.medial, model.lateral)]
    for i in range(len(kin.flexion_deg)):
        if kin.converged[i]:
            r, t = pose_from_kinematics(kin, i)
            for k in range(2):
                out[i, k] = r.T @ (ffc[k] - t)
    return out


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
        c = _ffc_in_tibia(m, k)
        ax[0].plot(k.flexion_deg, k.internal_rotation_deg, col, label=label)
        ax[1].plot(k.flexion_deg, k.adduction_deg, col)
        ax[2].plot(k.flexion_deg, c[:, 0, 0] - c[0, 0, 0], col, ls="-")
        ax[2].plot(k.flexion_deg, c[:, 1, 0] - c[0, 1, 0], col, ls="--")
    ax[0].set_ylabel("tibial internal rotation (deg)")
    ax[1].set_ylabel("adduction (deg)")
    ax[2].set_ylabel("flexion-facet centre AP on the tibia, from 0 deg (mm)")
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
    runs = _paths_effect(model)
    kp, kl = runs["wraps + ITB (the model)"]
    _anchor(kp)
    _must_show("Lenhart knee (must-show lines of issue 24)", model, kp, kl)
    knee_a = load_model(repo_root() / "studies" / "models" / "knee_a_ligament.toml")
    ka_p = solve(knee_a, FLEX)
    ka_l = solve(knee_a.replace(load=JointLoad.compressive(700.0)), FLEX)
    _must_show("knee A, ligament mode (transferred Lenhart tissues)", knee_a, ka_p, ka_l)
    _laxity(model, "Lenhart knee")
    _laxity(knee_a, "knee A")
    _side_by_side(model, kin, out)
    rate, ratio, speedup = _speed(model, args.models, args.naive_frames, args.seed)
    print(
        f"ligament_frames_per_s={rate:.0f} ratio_vs_paper={ratio:.3f} "
        f"speedup_vs_naive={speedup:.0f}"
    )


if __name__ == "__main__":
    main()
