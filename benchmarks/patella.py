"""The patella of the Lenhart 2015 ligament knee: validation and speed (same run).

Model: ``condyle model lenhart2015 --patella`` (:mod:`condyle.anatomy.lenhart_patella`):
the ligament knee of ``benchmarks/ligament_knee.py`` plus the source's patella (PT,
lPFL and mPFL bundles, four quadriceps lines over their wrap cylinders, femoral surface
samples in elastic-foundation contact with a fitted patellar surface), the quadriceps
at a passive tone of ``--quadriceps-n`` (50 N).

Prints, for passive flexion 0-120 deg (20 N of compression):

* the tibiofemoral and patellofemoral paths every 10 deg;
* both against the anchor, the source model's own passive flexion (its JAM forward
  simulation with mesh contact and passive muscles, digitised:
  ``studies/data/lenhart2015_jam_passive_flexion_digitised.csv``), with RMS over 0-90;
* the tendon-to-quadriceps force ratio against the published pattern;
* the effect of the quadriceps force (10, 50, 150, 300 N) on the tibia's rotation;
* issue 24/25's must-show lines (passive and 700 N) with the patella, beside the same
  knee without it; convergence at 700, 1400 and 2100 N;
* the laxity envelope with the quadriceps relaxed (10 N), beside the knee without it;
* speed: frames per second of the batch solve with the patella, without it, and of the
  paper model (as ``benchmarks/ligament_knee.py``), best of three.

Last line: ``patella_frames_per_s=<N> ratio_vs_paper=<R> ratio_vs_no_patella=<S>``.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
import pandas as pd

from condyle._paths import repo_root
from condyle.anatomy.lenhart_model import build_lenhart_model
from condyle.model import JointLoad, load_model
from condyle.solver import solve, solve_batch

FLEX = np.arange(0.0, 121.0, 1.0)
ANCHOR = "studies/data/lenhart2015_jam_passive_flexion_digitised.csv"

# the field's pattern for the tendon-to-quadriceps force ratio: about 1 near extension,
# falling to about 0.5-0.7 in mid and deep flexion (cadaver knees, measured with force
# transducers: Huberti, Hayes, Stone & Shybut 1984, J Orthop Res 2:49-54; a planar
# model fitted to cadaver data: van Eijden, Kouwenhoven, Verburg & Weijs 1986,
# J Biomech 19:219-229). Their tables are not in ../shared/reference: the pattern is
# given, not transcribed numbers.
RATIO_PATTERN = (
    "about 1 near extension, falling to about 0.5-0.7 past 60 deg (cadaver: Huberti "
    "et al. 1984; model fitted to cadaver data: van Eijden et al. 1986)"
)


def _with_tone(model, force_n):
    return model.replace(
        patella=dataclasses.replace(model.patella, quadriceps_force_n=float(force_n))
    )


def _paths(df) -> None:
    cols = {
        "flexion_deg": "flex",
        "internal_rotation_deg": "IR",
        "adduction_deg": "add",
        "anterior_drawer_mm": "drawer",
        "ffc_medial_x_mm": "ffcM_x",
        "ffc_lateral_x_mm": "ffcL_x",
        "patella_flexion_deg": "P_flex",
        "patella_tilt_deg": "P_tilt",
        "patella_rotation_deg": "P_rot",
        "patella_shift_mm": "P_shift",
        "patellofemoral_force_n": "F_pf",
        "patellar_tendon_force_n": "F_pt",
        "patellofemoral_depth_mm": "d_pf",
    }
    print(
        "  deg, mm, N; P_* the patella in the femoral frame (tilt + lateral, rotation + "
        "superior pole lateral, shift + lateral); F_pf patellofemoral contact, F_pt "
        "patellar tendon"
    )
    print(df[list(cols)].iloc[::10].rename(columns=cols).round(2).to_string(index=False))


def _anchor(df) -> dict[str, float]:
    """condyle - source at the anchor's flexion angles; RMS per coordinate. The
    source's pf_r angles map as: pf_flex = patella flexion, pf_rot = patella_rotation
    (about the patella's anteroposterior axis), pf_tilt = -patella_tilt (about its long
    axis); pf_tx/ty/tz = the patella origin in the femoral frame."""
    ref = pd.read_csv(repo_root() / ANCHOR, comment="#")
    at = df.set_index("flexion_deg")
    pairs = [
        ("internal_rotation_deg", "internal_rotation_deg", 1.0),
        ("adduction_deg", "adduction_deg", 1.0),
        ("tx_mm", "tx_mm", 1.0),
        ("ty_mm", "ty_mm", 1.0),
        ("tz_mm", "tz_mm", 1.0),
        ("patella_flexion_deg", "pf_flexion_deg", 1.0),
        ("patella_rotation_deg", "pf_rotation_deg", 1.0),
        ("patella_tilt_deg", "pf_tilt_deg", -1.0),
        ("patella_x_mm", "pf_tx_mm", 1.0),
        ("patella_y_mm", "pf_ty_mm", 1.0),
        ("patella_shift_mm", "pf_tz_mm", 1.0),
    ]
    print(
        "\nagainst the anchor, the source's own passive flexion (digitised), condyle vs "
        "source:"
    )
    print("  flex  " + "  ".join(f"{c:>15s}" for c, _, _ in pairs[5:]))
    rms = {}
    for mine, theirs, sign in pairs:
        d = [
            float(at.loc[float(r.flexion_deg), mine]) - sign * float(r[theirs])
            for _, r in ref.iterrows()
        ]
        rms[mine] = float(np.sqrt(np.mean(np.square(d))))
    for _, r in ref.iterrows():
        f = float(r.flexion_deg)
        cells = [
            f"{float(at.loc[f, m]):+6.1f} vs {sign * float(r[t]):+6.1f}"
            for m, t, sign in pairs[5:]
        ]
        print(f"  {f:4.0f}  " + "  ".join(f"{c:>15s}" for c in cells))
    print(
        "  RMS difference 0-90 deg: " + ", ".join(f"{k} {v:.2f}" for k, v in rms.items())
    )
    return rms


def _ratio(df) -> None:
    at = df.set_index("flexion_deg")
    r = [
        float(at.loc[f, "patellar_tendon_force_n"] / at.loc[f, "quadriceps_force_n"])
        for f in (0.0, 30.0, 60.0, 90.0, 120.0)
    ]
    print(
        "\npatellar tendon / quadriceps force at 0/30/60/90/120 deg: "
        + ", ".join(f"{v:.2f}" for v in r)
        + f". Published: {RATIO_PATTERN}"
    )


def _tones(model) -> None:
    print("\nthe quadriceps force's effect (passive, 20 N):")
    at = [0, 30, 60, 90, 120]
    for f in (10.0, 50.0, 150.0, 300.0):
        df = solve(_with_tone(model, f), FLEX).to_dataframe()
        ok = int((df.status == "ok").sum())
        ir = np.round(df.internal_rotation_deg.to_numpy()[at], 1).tolist()
        pf = np.round(df.patella_flexion_deg.to_numpy()[at], 1).tolist()
        print(
            f"  {f:5.0f} N: {ok}/{len(df)} frames; IR at 0/30/60/90/120 {ir}; patellar "
            f"flexion {pf}"
        )


def _must_show(model, base) -> None:
    import ligament_knee as lk  # benchmarks/ligament_knee.py, beside this script

    for label, m in (("with the patella", model), ("without it", base)):
        kp = solve(m, FLEX)
        kl = solve(m.replace(load=JointLoad.compressive(700.0)), FLEX)
        lk._must_show(f"Lenhart knee, {label}", m, kp, kl)
    print("\nconvergence with the patella (frames ok of 121):")
    for tone in (10.0, 50.0, 300.0):
        cells = []
        for f in (20.0, 700.0, 1400.0, 2100.0):
            m = _with_tone(model, tone).replace(load=JointLoad.compressive(f))
            cells.append(f"{f:.0f} N {int(solve(m, FLEX).converged.sum())}")
        print(f"  quadriceps {tone:.0f} N: " + ", ".join(cells))


def _laxity_relaxed(model, base) -> None:
    """Issue 25's laxity protocol with the quadriceps relaxed (a 10 N tone that only
    seats the patella), beside the knee without a patella."""
    from condyle.solver import laxity_envelope

    angles = [0.0, 30.0, 60.0, 90.0]
    print("\nlaxity with the quadriceps relaxed (10 N), at 0/30/60/90 deg:")
    for label, m in (("with the patella", _with_tone(model, 10.0)), ("without", base)):
        env = laxity_envelope(m, angles)
        cells = [
            f"{name} {', '.join(f'{v:.1f}' for v in env[col])}"
            for name, col in (
                ("IE", "ir_range_deg"),
                ("VV", "adduction_range_deg"),
                ("AP mm", "drawer_range_mm"),
            )
        ]
        ok = "every path converged" if env["converged"].all() else "a path FAILED"
        print(f"  {label}: " + "; ".join(cells) + f" ({ok})")
    print(
        "  published (cadaver, intact, 30 deg): IE 22.2 deg by rollimeter, AP 5.8 mm by "
        "KT-1000 (Komzak et al. 2013, The Knee 20:551-555)"
    )


def _speed(model, base, n_models: int, seed: int) -> tuple[float, float, float]:
    rng = np.random.default_rng(seed)

    def variants(m):
        groups = sorted({lg.group for lg in m.ligaments})
        return [
            m.with_params(
                **{
                    f"ligament_groups.{g}.slack_scale": 1 + rng.uniform(-0.02, 0.02)
                    for g in groups
                }
            )
            for _ in range(n_models)
        ]

    with_p, without = variants(model), variants(base)
    knee_a = load_model(repo_root() / "studies" / "models" / "knee_a.toml")
    papers = [
        knee_a.with_params(**{"lateral.a_mm": knee_a.lateral.a_mm + rng.uniform(-1, 1)})
        for _ in range(20 * n_models)
    ]
    for ms in (with_p, without, papers):
        solve_batch(ms[:2], FLEX)
    best = {}
    for _ in range(3):
        for name, ms in (("patella", with_p), ("none", without), ("paper", papers)):
            t = time.perf_counter()
            solve_batch(ms, FLEX)
            best[name] = min(best.get(name, np.inf), time.perf_counter() - t)
    rate = {
        k: (len(ms) * len(FLEX)) / best[k]
        for k, ms in (("patella", with_p), ("none", without), ("paper", papers))
    }
    print(
        f"\nspeed (one core, best of three): with the patella {rate['patella']:,.0f} "
        f"frames/s ({n_models} models x {len(FLEX)} frames in {best['patella']:.2f} s); "
        f"without it {rate['none']:,.0f}; paper model {rate['paper']:,.0f} "
        f"({20 * n_models} models)"
    )
    print(
        f"  ratios: vs paper {rate['patella'] / rate['paper']:.3f} (issue 25's target "
        f">= 0.2), vs no patella {rate['patella'] / rate['none']:.2f}"
    )
    return (
        rate["patella"],
        rate["patella"] / rate["paper"],
        rate["patella"] / rate["none"],
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quadriceps-n", type=float, default=50.0)
    ap.add_argument("--models", type=int, default=100)
    ap.add_argument("--seed", type=int, default=5)
    args = ap.parse_args()
    base = load_model(repo_root() / "studies" / "models" / "lenhart2015.toml")
    model = build_lenhart_model(patella=True, quadriceps_force_n=args.quadriceps_n)
    kin = solve(model, FLEX)
    df = kin.to_dataframe()
    print(
        f"Lenhart knee with its patella, passive flexion (20 N; quadriceps "
        f"{args.quadriceps_n:g} N): {int(kin.converged.sum())}/{len(FLEX)} frames "
        f"converged; patellar surface fit RMS {model.patella.surface_rms_mm:.2f} mm"
    )
    _paths(df)
    _anchor(df)
    _ratio(df)
    _tones(model)
    _must_show(model, base)
    _laxity_relaxed(model, base)
    rate, ratio, vs_none = _speed(model, base, args.models, args.seed)
    print(
        f"patella_frames_per_s={rate:.0f} ratio_vs_paper={ratio:.3f} "
        f"ratio_vs_no_patella={vs_none:.2f}"
    )


if __name__ == "__main__":
    main()
