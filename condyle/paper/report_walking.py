"""The report's section on the stance under walking loads (section 2b), from the
walking stage's record (:mod:`condyle.paper.walking_stage`)."""

from __future__ import annotations

import numpy as np

from condyle.paper.walking_stage import MORRIS_LEVELS

__all__ = ["section_walking"]


def _f(x, n: int = 2) -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "n/a"
    return f"{x:.{n}f}"


def _goal_met(w) -> list[str]:
    """The modes whose stance under the full walking loads converges everywhere and
    reaches the issue's goal: rotation correlation >= 0.6, excursion within one SD."""
    sd = w.rows[0]["ir_sd_mean_deg"]
    return [
        r["mode"]
        for r in w.rows
        if r["loads"] == "walking"
        and r["frames_converged"] == r["frames"]
        and r["ir_corr"] >= 0.6
        and abs(r["ir_excursion_model_deg"] - r["ir_excursion_invivo_deg"]) <= sd
    ]


def _row(w, mode: str, loads: str) -> dict | None:
    return next((r for r in w.rows if r["mode"] == mode and r["loads"] == loads), None)


def _claim(w) -> str:
    """Paper 001's stance claim answered from the walking-load numbers."""
    parts = [
        "**Paper 001's claim, that its model 'approximated the average secondary "
        "motion patterns' of stance, under the loads its gait model had, in plain "
        "words.**"
    ]
    for mode in ("paper", "ligament"):
        c, wk = _row(w, mode, "constant"), _row(w, mode, "walking")
        if c is None or wk is None:
            continue
        full = wk["frames_converged"] == wk["frames"]
        if not full:
            sc = _row(w, mode, "walking, peak = constant load")
            parts.append(
                f"The {mode} mode cannot carry the walking force (it converges at "
                f"{wk['frames_converged']} of {wk['frames']} frames); under the same "
                f"time course at its own load its rotation correlates "
                f"{_f(sc['ir_corr'])} with the in-vivo curve (constant load: "
                f"{_f(c['ir_corr'])}), excursion {_f(sc['ir_excursion_model_deg'])} deg "
                f"against {_f(c['ir_excursion_invivo_deg'])}."
            )
        else:
            parts.append(
                f"The {mode} mode carries the walking loads at every frame; its "
                f"rotation correlates {_f(wk['ir_corr'])} with the in-vivo curve "
                f"(constant load: {_f(c['ir_corr'])}) and its excursion is "
                f"{_f(wk['ir_excursion_model_deg'])} deg (constant load: "
                f"{_f(c['ir_excursion_model_deg'])}; in vivo "
                f"{_f(c['ir_excursion_invivo_deg'])})."
            )
    lig = w.required.get("ligament", {}).get("ir")
    met = _goal_met(w)
    verdict = (
        f"Under the walking loads the {', '.join(met)} mode follows the in-vivo "
        "rotation (correlation at least 0.6, excursion within one SD): the loads were "
        "what the constant-load run lacked."
        if met
        else "So the constant load was not what kept the models from the in-vivo "
        "pattern: with walking loads of the measured size the rotation still does "
        "not follow the in-vivo curve."
    )
    if lig and lig["range_nm"]:
        verdict += (
            f" What the ligament mode lacks is a moment that turns the tibia "
            f"internally, up to {_f(lig['range_nm'][1], 1)} N m over stance; that is "
            "within the 10.5 N m peak torque the implants measured in walking "
            "(Bergmann 2014), but its time course and sign are not available here, so "
            "whether walking's own torque supplies it stays open."
        )
    parts.append(verdict)
    return " ".join(parts)


def section_walking(s) -> list[str]:
    """The report's section on the stance under walking loads."""
    w = getattr(s, "walking", None)
    if w is None:
        return []
    L = ["## 2b. Stance under the loads of walking\n"]
    L.append(
        "Paper 001's knee sat in a gait model, so its secondary motions came from "
        "walking loads; the stance run above bears one constant force. Here both modes "
        "are also solved under walking loads: a double-hump compression with the "
        f"measured implant peak of walking (2.61 BW, Kutzner et al. 2010; "
        f"{w.peak_n:.0f} N for {w.body_weight_n / 9.81:.0f} kg) and an adduction moment with its peak of 2.91 % "
        "BW m (Kutzner 2010), and under the same time course scaled to the constant "
        "load. The curves' time course is constructed, not measured: the OrthoLoad "
        "curves (Bergmann et al. 2014) are not available here and their licence "
        "(non-commercial) would not let this repository ship them. The shape's "
        "assumptions are in `condyle.paper.walking` and in the Morris study below. "
        "The implant loads come from replaced knees, which walk with other contact "
        "and soft tissues than Gray's healthy knees.\n"
    )
    L += _walking_table(w)
    L.append(
        "\n(RMS: of the difference between the model's and the in-vivo changes from "
        "heel strike, deg; peaks: where each curve is largest over stance, % of the "
        "gait cycle.)\n"
    )
    sd = w.rows[0]["ir_sd_mean_deg"]
    goal = _goal_met(w)
    L.append(
        f"\nThe goal (a rotation correlation of at least 0.6 and an excursion within "
        f"one SD, {sd:.2f} deg, under the walking loads) is "
        + (
            "met by the " + ", ".join(goal) + " mode."
            if goal
            else "**not met by either mode**."
        )
    )
    paper_walk = [r for r in w.rows if r["mode"] == "paper" and r["loads"] == "walking"]
    if paper_walk and paper_walk[0]["frames_converged"] < paper_walk[0]["frames"]:
        L.append(
            " The paper mode has no equilibrium under the full walking force: its "
            "four-horn knee reaches a limit point (its smallest stiffness falls to zero) "
            "near 1.5 kN at full extension, so the frames past the first that exceeds "
            "it are reported as folds; its other analyses use the walking time course "
            "at its constant load."
        )
    L.append("\n\n" + _claim(w) + "\n")
    L.append("\nWhat would have to differ (`stance_walking_required_moments.csv`):\n")
    L += _required_lines(w)
    mor = w.morris
    if mor is None:
        L.append("\n![stance under walking loads](fig_stance_walking.png)\n")
        return L
    L += _morris_table(w, mor)
    L.append("\n![stance under walking loads](fig_stance_walking.png)\n")
    return L


def _walking_table(w) -> list[str]:
    """The comparison table's lines, one row per mode and load case."""
    out = []
    out.append(
        "| mode | loads | peak (N) | frames ok | IR excursion (in vivo 7.37) | IR corr | "
        "IR RMS | IR peak at (% cycle) | add excursion (in vivo 1.68) | add corr | "
        "add RMS | add peak at |"
    )
    out.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in w.rows:
        out.append(
            f"| {r['mode']} | {r['loads']} | {r['peak_n']:.0f} | "
            f"{r['frames_converged']}/{r['frames']} | "
            f"{_f(r['ir_excursion_model_deg'])} | {_f(r['ir_corr'])} | "
            f"{_f(r['ir_rms_excursion_diff_deg'])} | "
            f"{_f(r['ir_peak_pct_model'], 1)} (in vivo {_f(r['ir_peak_pct_invivo'], 1)}) | "
            f"{_f(r['add_excursion_model_deg'])} | {_f(r['add_corr'])} | "
            f"{_f(r['add_rms_excursion_diff_deg'])} | "
            f"{_f(r['add_peak_pct_model'], 1)} (in vivo {_f(r['add_peak_pct_invivo'], 1)}) |"
        )
    return out


def _required_lines(w) -> list[str]:
    """What each mode would need on top of its loads to follow the in-vivo curve."""
    out = []
    for mode, r in w.required.items():
        ir, ad = r["ir"], r["add"]
        base = "the walking loads" if mode == "ligament" else "its constant load"
        out.append(
            f"- {mode} mode, on top of {base}: an extra internal-rotation moment between "
            f"{_f((ir['range_nm'] or [None])[0], 1)} and "
            f"{_f((ir['range_nm'] or [None, None])[-1], 1)} N m (found at "
            f"{ir['frames_found']} of {w.rows[0]['frames']} frames within +-14 N m) "
            "would make its rotation follow the in-vivo change from heel strike; the "
            "measured peak stem torque of walking is 10.5 N m (Bergmann et al. 2014). "
            f"Its rotational stiffness about that path is "
            f"{_f(ir['stiffness_nm_per_deg'])} N m/deg (median over stance), so the "
            f"in-vivo 7.37 deg excursion would take about "
            f"{_f(abs(ir['stiffness_nm_per_deg'] or np.nan) * 7.37, 0)} N m. "
            f"For the adduction: {_f((ad['range_nm'] or [None])[0], 1)} to "
            f"{_f((ad['range_nm'] or [None, None])[-1], 1)} N m ({ad['frames_found']} "
            "frames)."
        )
    return out


def _morris_table(w, mor) -> list[str]:
    """The Morris screening's table."""
    out = []
    out.append(
        f"\nMorris screening ({w.morris_trajectories} trajectories, {MORRIS_LEVELS} "
        "levels; mu*: the mean absolute change of the output over each parameter's "
        "whole range, for the rotation's correlation with the in-vivo curve and its "
        "excursion in deg; `stance_walking_morris.csv`). The paper mode's ranges of "
        "peak force and adduction moment are narrower: what it can carry.\n"
    )
    modes = list(dict.fromkeys(mor["mode"]))
    head = " | ".join(f"{m}: range, corr mu*, excursion mu*" for m in modes)
    out.append(f"| parameter | {head} |")
    out.append("|---|" + "---|" * len(modes))
    for p in dict.fromkeys(mor["parameter"]):
        cells = []
        for m in modes:
            q = mor[(mor["mode"] == m) & (mor["parameter"] == p)].set_index("output")
            cells.append(
                f"{q['low'].iloc[0]:.3g}..{q['high'].iloc[0]:.3g}, "
                f"{_f(float(q.loc['ir_corr', 'mu_star']), 3)}, "
                f"{_f(float(q.loc['ir_excursion_model_deg', 'mu_star']), 2)}"
            )
        out.append(f"| {p} | " + " | ".join(cells) + " |")
    return out
