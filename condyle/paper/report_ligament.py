"""Report sections 6 and 7 of the paper study (``report.md``): the paper's questions
asked of the ligament knee, and the cohort in both modes; with the number format the
report's sections share (:func:`_f`)."""

from __future__ import annotations

import math
from pathlib import Path

from condyle.paper.summary import PaperSummary


def _f(x, nd=2):
    return (
        "n/a"
        if x is None or (isinstance(x, float) and not math.isfinite(x))
        else f"{x:.{nd}f}"
    )


def _stance_row(label: str, st: dict) -> str:
    return (
        f"| {label} | {st['frames_converged']}/{st['frames']} | "
        f"{_f(st['ir_excursion_model_deg'])} (in vivo {_f(st['ir_excursion_invivo_deg'])}) | "
        f"{_f(st['ir_corr'])} | {_f(st['add_excursion_model_deg'])} (in vivo "
        f"{_f(st['add_excursion_invivo_deg'])}) | {_f(st['add_corr'])} |"
    )


def _cal_line(label: str, cal: dict | None) -> str:
    if cal is None:
        return f"- {label}: not run."
    fitted = ", ".join(
        f"{n} {b:.3f}" + (" (at bound)" if bd else f" +- {_f(se, 3)}")
        for n, b, se, bd in zip(
            cal["names"], cal["fitted"], cal["stderr"], cal["at_bound"], strict=True
        )
    )
    return (
        f"- {label}: RMS {cal['rms_initial_deg']:.2f} -> **{cal['rms_deg']:.2f} deg** "
        f"({sum(cal['at_bound'])} of {len(cal['names'])} at a bound); {fitted}."
    )


def section_ligament(s: PaperSummary) -> list[str]:
    """6. The same questions asked of the ligament knee of the same knee."""

    lg = s.ligament
    if lg is None:
        return []
    reg = lg.geometry.registration
    L = ["## 6. The same questions asked of the ligament knee\n"]
    L.append(
        "The four-horn model above is what paper 001 built. The same knee was rebuilt "
        "as a ligament knee (`model_ligament.toml`): its condyle ellipsoids plus 2 mm "
        "of cartilage on quadratic plateau surfaces fitted to its tibia (plus 3 mm), "
        "held by the 55 tibiofemoral bundles and the ITB of the Lenhart 2015 knee "
        "(the collaterals and capsule wrapped over its wrap obstacles), transferred by "
        f"registering the Lenhart bones onto these (femur: scale "
        f"{reg['femur']['scale']:.3f}, residual {reg['femur']['rms_mm']:.2f} mm RMS, "
        f"{reg['femur']['p95_mm']:.2f} mm 95th percentile; tibia: scale "
        f"{reg['tibia']['scale']:.3f}, {reg['tibia']['rms_mm']:.2f} / "
        f"{reg['tibia']['p95_mm']:.2f} mm), slack lengths from the Lenhart reference "
        f"strains in this knee's reference pose, and {lg.model.load.force_n[1]:.0f} N "
        "of compression like the paper mode.\n"
    )
    L.append(
        "| model | frames ok | IR excursion (deg) | IR correlation | "
        "add excursion (deg) | add correlation |"
    )
    L.append("|---|---|---|---|---|---|")
    L.append(_stance_row("paper (four horns)", s.stance))
    L.append(_stance_row("ligament", lg.stance))
    L.append("\n![ligament stance](fig_ligament_stance.png)\n")
    L += _oat_and_claim(s, lg)
    return L


def _rank_correlation(a, b, common) -> float:
    """Pearson correlation of the two effects' ranks over ``common`` (NaN for fewer
    than three)."""
    import numpy as np

    if len(common) <= 2:
        return float("nan")
    ra, rb = a[common].rank(ascending=False), b[common].rank(ascending=False)
    return float(np.corrcoef(ra, rb)[0, 1])


def _oat_full(lg) -> list[str]:
    """The same OAT of the full ligament knee (menisci and patella), beside the
    ligament mode's (nothing when it was not run)."""
    full = lg.effects_full
    if full is None:
        return []
    e2 = lg.effects.set_index("parameter")["ir_spread_max_deg"]
    e3 = full.set_index("parameter")["ir_spread_max_deg"]
    fails = full.set_index("parameter")["frames_failed"]
    common = [p for p in e2.index if p in e3.index]
    rho = _rank_correlation(e2, e3, common)
    L = [
        "The same study of the full ligament knee: its load-bearing menisci (mobile) "
        "and the Lenhart patella (quadriceps at its passive tone), both carried over "
        "by registration (`model_ligament_full.toml`):\n",
        "| parameter | ligament mode | with menisci and patella | failed frames (full) |",
        "|---|---|---|---|",
    ]
    for p in common:
        L.append(f"| {p} | {e2[p]:.2f} | {e3[p]:.2f} | {int(fails[p])} |")
    top3 = list(e3[common].sort_values(ascending=False).index[:3])
    L.append(
        f"\nRank correlation with the ligament mode's effects: {rho:.2f}; the menisci "
        f"and patella scale the total effect by {e3[common].sum() / max(e2[common].sum(), 1e-9):.2f}. "
        f"Largest three with them: {', '.join(top3)}.\n"
    )
    return L


def _oat_and_claim(s: PaperSummary, lg) -> list[str]:
    """Section 6's OAT table of both modes, the calibrations, and the verdict on
    paper 001's claim."""

    L = []
    e1 = s.effects.set_index("parameter")["ir_spread_max_deg"]
    e2 = lg.effects.set_index("parameter")["ir_spread_max_deg"]
    common = [p for p in e1.index if p in e2.index]
    rho = _rank_correlation(e1, e2, common)
    L.append(
        "One-at-a-time study of the ten ellipse parameters in both modes (largest "
        "spread of the internal rotation across the levels, deg; same levels and "
        "flexion range):\n"
    )
    L.append("| parameter | paper mode | ligament mode | failed frames (ligament) |")
    L.append("|---|---|---|---|")
    fails = lg.effects.set_index("parameter")["frames_failed"]
    for p in common:
        L.append(f"| {p} | {e1[p]:.2f} | {e2[p]:.2f} | {int(fails[p])} |")
    top1 = list(e1[common].sort_values(ascending=False).index[:3])
    top2 = list(e2[common].sort_values(ascending=False).index[:3])
    L.append(
        f"\nRank correlation of the parameters' effects between the modes: {rho:.2f}. "
        f"Largest three in the paper mode: {', '.join(top1)}; in the ligament mode: "
        f"{', '.join(top2)}.\n"
    )
    L += _oat_full(lg)
    L.append(
        "Calibration to the in-vivo rotation (offsets free, same bounds as above):\n"
    )
    L.append(_cal_line("paper mode, condyle shape", s.calibration))
    L.append(_cal_line("ligament mode, condyle shape", lg.calibration))
    L.append(
        _cal_line("ligament mode, condyle shape and slack lengths", lg.calibration_slack)
    )
    if lg.effects_full is not None:
        L.append(
            _cal_line(
                "ligament mode with menisci and patella, condyle shape",
                lg.calibration_full,
            )
        )
    ratio = e2[common].sum() / max(e1[common].sum(), 1e-9)
    c_p = s.calibration["rms_deg"] if s.calibration else float("nan")
    c_l = lg.calibration["rms_deg"] if lg.calibration else float("nan")
    c_ls = lg.calibration_slack["rms_deg"] if lg.calibration_slack else float("nan")
    soft = c_ls < 0.8 * c_l or ratio < 0.5 or rho < 0.6
    L.append(
        "\n**Paper 001's claim, that inter-individual differences could be fully "
        "explained by differences in condylar shape, in plain words.** "
        f"In the ligament knee the ten ellipse parameters move the rotation "
        f"{ratio:.2f} times as much in total as in the four-horn model, and the order "
        f"of what matters {'stays much the same' if rho > 0.6 else 'changes'} (rank "
        f"correlation {rho:.2f}). Fitted to the in-vivo rotation, condyle shape alone "
        f"leaves {c_p:.2f} deg RMS in the paper mode and {c_l:.2f} deg in the ligament "
        f"mode; letting the ligament slack lengths move too leaves {c_ls:.2f} deg. "
        + (
            "Shape is not the only lever: in a knee held by ligaments the soft tissues "
            "change the answer as much as the shape does, so 'fully explained by "
            "condylar shape' does not hold."
            if soft
            else "Here condyle shape does most of the work, but one knee cannot "
            "separate shape from soft tissue across individuals (see the cohort)."
        )
        + "\n"
    )
    return L


def _frames_cell(r, n_frames: int) -> str:
    """``ok / ok`` of ``n_frames``, with the first failure of a mode that stops early."""
    parts = []
    for mode in ("paper", "ligament"):
        ok = int(r[f"{mode}_frames_ok"])
        why = r.get(f"{mode}_first_failure")
        first = (
            f" ({mode}: first failure at {why})" if isinstance(why, str) and why else ""
        )
        parts.append((ok, first))
    cell = f"{parts[0][0]} / {parts[1][0]} of {n_frames}"
    return cell + "".join(p[1] for p in parts)


def section_cohort(s: PaperSummary) -> list[str]:
    """7. Every shipped knee in both modes."""
    c = s.cohort
    if c is None:
        return []
    t = c.table
    n_frames = max((len(kin.flexion_deg) for kin in c.curves.values()), default=0)
    L = ["## 7. Cohort: every shipped knee in both contact modes\n"]
    L.append(
        "Each knee built in both modes from its meshes (the ligament bundles transferred "
        "from the Lenhart knee by registration) and solved over 0-120 deg under the "
        "same compression; internal rotation (IR) and adduction (add) in degrees. "
        "`cohort.csv` has every column (ellipses, plateau curvatures, registration).\n"
    )
    L.append(
        "| knee | side | med / lat plateau sagittal curvature (1/mm) | registration "
        "RMS femur / tibia (mm) | paper IR 30/60/90 | ligament IR 30/60/90 | paper add "
        "30/60/90 | ligament add 30/60/90 | frames converged paper / ligament |"
    )
    L.append("|---|---|---|---|---|---|---|---|---|")
    for _, r in t.iterrows():
        if isinstance(r.get("error"), str) and r["error"]:
            L.append(f"| {r['knee']} | | not built: {r['error']} | | | | | | |")
            continue

        def trio(prefix, r=r):
            return " / ".join(f"{r[f'{prefix}_{f}_deg']:.1f}" for f in (30, 60, 90))

        L.append(
            f"| {r['knee']} | {r['side']} | {r['medial_plateau_sagittal_per_mm']:+.4f} / "
            f"{r['lateral_plateau_sagittal_per_mm']:+.4f} | "
            f"{r['femur_registration_rms_mm']:.2f} / {r['tibia_registration_rms_mm']:.2f} | "
            f"{trio('paper_ir')} | {trio('ligament_ir')} | {trio('paper_add')} | "
            f"{trio('ligament_add')} | {_frames_cell(r, n_frames)} |"
        )
    L.append("\n![cohort](fig_cohort_rotation.png)\n")
    pics = [
        (r["knee"], r.get("pictures"))
        for _, r in t.iterrows()
        if isinstance(r.get("pictures"), list) and r.get("pictures")
    ]
    if pics:
        L.append(
            "Each knee in its solved poses at 0/30/60/90/120 deg (front and side, "
            "femoral frame; condyle ellipses red, contacts black, ligaments coloured by "
            "force), and an interactive 3-D view with a flexion slider:\n"
        )
        for name, files in pics:
            links = ", ".join(f"[{Path(f).name}]({f})" for f in files)
            L.append(f"- {name}: {links}")
        L.append("")
    return L
