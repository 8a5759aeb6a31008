"""Figures and tables of a study folder.

* ``oat_internal_rotation`` / ``oat_adduction``: for each varied parameter, the angle vs
  flexion with one curve per level (paper 001, figures 3-12); failed frames are gaps.
* ``sensitivity``: sensitivity indices vs flexion for internal rotation and adduction:
  Morris mu* and sigma, or first- and total-order Sobol' indices (SALib), or, for the
  other sampling designs, standardised regression coefficients.
* ``meniscus``: the meniscus displacement diagram (paper 001, figure 13): the
  displacement of each horn in the plane of the plateau at one flexion angle (11.459 deg
  by default, the paper's), for the baseline case, with the mean over all cases.
* ``summary.csv``: one row per case: parameters, status, frames failed, ranges of
  internal rotation and adduction over the flexion path.

PNG and PDF, one style (:func:`condyle.plots.paper_style`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from condyle.model.model import HORN_NAMES
from condyle.study.store import load_results

__all__ = ["meniscus_table", "plot_study", "sensitivity_table", "summary_table"]

ANGLES = {
    "internal_rotation_deg": "internal (+) / external rotation (deg)",
    "adduction_deg": "adduction (+) / abduction (deg)",
}


def _manifest(folder: Path) -> dict:
    return json.loads((folder / "manifest.json").read_text())


def summary_table(df, names):
    """One row per case."""
    import pandas as pd

    g = df.groupby("case_id", sort=True)
    out = pd.DataFrame({f"param_{n}": g[f"param_{n}"].first() for n in names})
    out["varied_parameter"] = g["varied_parameter"].first()
    out["case_status"] = g["case_status"].first()
    out["frames"] = g.size()
    out["frames_failed"] = g["converged"].apply(lambda c: int((~c).sum()))
    out["frames_unstable"] = g.apply(
        lambda x: int((x["converged"] & ~x["stable"]).sum()), include_groups=False
    )
    for col in ANGLES:
        out[f"{col.replace('_deg', '')}_range_deg"] = g[col].max() - g[col].min()
        out[f"{col.replace('_deg', '')}_min_deg"] = g[col].min()
        out[f"{col.replace('_deg', '')}_max_deg"] = g[col].max()
    out["error"] = g["error"].first()
    return out.reset_index()


def sensitivity_table(df, man: dict):
    """Sensitivity indices per flexion frame (see the module docstring)."""
    import pandas as pd

    names = man["parameters"]
    design = man["design"]
    flex = np.sort(df["flexion_deg"].unique())
    rows = []
    for f in flex:
        sub = df[df["flexion_deg"] == f].sort_values("case_id")
        x = sub[[f"param_{n}" for n in names]].to_numpy(float)
        for out in ANGLES:
            y = sub[out].to_numpy(float)
            ok = np.isfinite(y)

            def add(*indices, out=out, f=f):
                """Rows per parameter, for each (index name, values per parameter)."""
                for i, n in enumerate(names):
                    for index, values in indices:
                        rows.append(
                            {
                                "flexion_deg": f,
                                "output": out,
                                "parameter": n,
                                "index": index,
                                "value": float(values[i]),
                            }
                        )

            if design in ("morris", "sobol_indices"):
                if not ok.all():
                    add(("incomplete", [np.nan] * len(names)))
                    continue
                problem = {
                    "num_vars": len(names),
                    "names": names,
                    "bounds": [[p["low"], p["high"]] for p in man["study"]["parameters"]],
                }
                if design == "morris":
                    from SALib.analyze import morris

                    res = morris.analyze(problem, x, y, seed=man["seed"])
                    add(("mu_star", res["mu_star"]), ("sigma", res["sigma"]))
                else:
                    from SALib.analyze import sobol

                    res = sobol.analyze(
                        problem, y, calc_second_order=False, seed=man["seed"]
                    )
                    add(("S1", res["S1"]), ("ST", res["ST"]))
            else:
                if ok.sum() < len(names) + 2:
                    continue
                xs = x[ok]
                ys = y[ok]
                sx = xs.std(axis=0)
                sy = ys.std()
                if sy == 0 or np.any(sx == 0):
                    continue
                a = np.c_[(xs - xs.mean(0)) / sx, np.ones(len(xs))]
                coef = np.linalg.lstsq(a, (ys - ys.mean()) / sy, rcond=None)[0][:-1]
                add(("SRC", coef))
    return pd.DataFrame(rows)


def meniscus_table(df, base_horns, flexion_deg: float):
    """Horn displacements at the frame nearest ``flexion_deg``: baseline case and mean
    over the converged cases, plus the change from the first frame."""
    import pandas as pd

    flex = np.sort(df["flexion_deg"].unique())
    f = float(flex[np.argmin(np.abs(flex - flexion_deg))])
    f0 = float(flex[0])
    rows = []
    for h in HORN_NAMES:
        cols = [f"delta_{h}_{ax}_mm" for ax in "xyz"]
        at = df[df["flexion_deg"] == f]
        start = df[df["flexion_deg"] == f0].set_index("case_id")[cols]
        base = at[at["case_id"] == 0][cols].to_numpy(float)
        base0 = start.loc[0].to_numpy(float) if 0 in start.index else np.full(3, np.nan)
        mean = at[cols].mean().to_numpy(float)
        chg = (at.set_index("case_id")[cols] - start).mean().to_numpy(float)
        p = base_horns[h]
        rows.append(
            {
                "horn": h,
                "flexion_deg": f,
                "x_mm": p[0],
                "y_mm": p[1],
                "z_mm": p[2],
                "baseline_dx_mm": base[0, 0] if len(base) else np.nan,
                "baseline_dy_mm": base[0, 1] if len(base) else np.nan,
                "baseline_dz_mm": base[0, 2] if len(base) else np.nan,
                "baseline_change_dx_mm": (base[0, 0] - base0[0]) if len(base) else np.nan,
                "mean_dx_mm": mean[0],
                "mean_dy_mm": mean[1],
                "mean_dz_mm": mean[2],
                "mean_change_dx_mm": chg[0],
                "n_cases": int(at[cols[0]].notna().sum()),
            }
        )
    return pd.DataFrame(rows)


def _save(fig, path_stem: Path) -> list[Path]:
    out = []
    for ext in ("png", "pdf"):
        p = path_stem.with_suffix(f".{ext}")
        fig.savefig(p)
        out.append(p)
    return out


def plot_oat(df, names, output: str, *, fig=None, ncols: int = 5):
    """One panel per varied parameter: ``output`` vs flexion, one curve per level."""
    import matplotlib.pyplot as plt

    n = len(names)
    nrows = math.ceil(n / ncols)
    ncols = min(ncols, n)
    if fig is None:
        fig = plt.figure(figsize=(3.3 * ncols, 2.8 * nrows + 0.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrows, ncols, sharex=True, sharey=True)).ravel()
    base = df[df["case_id"] == 0].sort_values("flexion_deg")
    cmap = plt.get_cmap("coolwarm")
    for ax, name in zip(axes, names, strict=False):
        sub = df[df["varied_parameter"] == name]
        levels = sorted(sub["level"].unique())
        for lv in levels:
            c = sub[sub["level"] == lv].sort_values("flexion_deg")
            val = c[f"param_{name}"].iloc[0]
            ax.plot(
                c["flexion_deg"],
                c[output],
                "-",
                lw=1.0,
                color=cmap(lv / max(1, len(levels) - 1)),
                label=f"{val:.3g}",
            )
        ax.plot(base["flexion_deg"], base[output], "k--", lw=0.9, label="baseline")
        ax.set_title(name)
        ax.legend(fontsize=5.5, ncol=2, handlelength=1.2, title="level", title_fontsize=6)
    for ax in axes[n:]:
        ax.set_visible(False)
    for ax in axes[(nrows - 1) * ncols :]:
        ax.set_xlabel("knee flexion (deg)")
    for r in range(nrows):
        axes[r * ncols].set_ylabel(ANGLES[output])
    return fig


def plot_sensitivity(sens, *, fig=None):
    """Sensitivity indices vs flexion (one panel per output and index)."""
    import matplotlib.pyplot as plt

    combos = [
        (o, i)
        for o in ANGLES
        for i in sorted(sens["index"].unique())
        if i != "incomplete"
    ]
    if fig is None:
        fig = plt.figure(
            figsize=(5.0 * max(1, len(combos) // 2), 7.5), layout="constrained"
        )
    axes = np.atleast_1d(fig.subplots(2, max(1, len(combos) // 2), squeeze=False)).ravel()
    for ax, (o, idx) in zip(axes, combos, strict=False):
        s = sens[(sens["output"] == o) & (sens["index"] == idx)]
        for p in s["parameter"].unique():
            c = s[s["parameter"] == p].sort_values("flexion_deg")
            ax.plot(c["flexion_deg"], c["value"], "-", label=p)
        ax.set_title(f"{o}: {idx}")
        ax.set_xlabel("knee flexion (deg)")
        ax.legend(fontsize=6)
    return fig


def plot_meniscus(table, *, fig=None, scale: float | None = None):
    """Horn displacements in the plane of the plateau (top view, tibial frame)."""
    import matplotlib.pyplot as plt

    if fig is None:
        fig = plt.figure(figsize=(7.5, 5.0), layout="constrained")
    ax = fig.subplots()
    dmax = np.nanmax(np.hypot(table["baseline_dx_mm"], table["baseline_dz_mm"]))
    scale = scale or (8.0 / dmax if dmax > 0 else 1.0)
    for _, r in table.iterrows():
        ax.plot(r["z_mm"], r["x_mm"], "o", color="0.3", ms=7)
        ax.annotate(
            "",
            xy=(
                r["z_mm"] + scale * r["baseline_dz_mm"],
                r["x_mm"] + scale * r["baseline_dx_mm"],
            ),
            xytext=(r["z_mm"], r["x_mm"]),
            arrowprops={"arrowstyle": "->", "color": "#c0392b", "lw": 1.6},
        )
        ax.annotate(
            "",
            xy=(r["z_mm"] + scale * r["mean_dz_mm"], r["x_mm"] + scale * r["mean_dx_mm"]),
            xytext=(r["z_mm"], r["x_mm"]),
            arrowprops={"arrowstyle": "->", "color": "#1f4e79", "lw": 1.0, "ls": "--"},
        )
        ax.text(
            r["z_mm"] + 1.5,
            r["x_mm"] + 1.5,
            f"{r['horn'].replace('_', ' ')}\nAP {r['baseline_dx_mm']:+.2f} mm, "
            f"ML {r['baseline_dz_mm']:+.2f} mm",
            fontsize=7,
        )
    # the arrows do not enter the data limits: set them to hold tips and labels
    xs = np.r_[
        table["z_mm"],
        table["z_mm"] + scale * table["baseline_dz_mm"],
        table["z_mm"] + scale * table["mean_dz_mm"],
    ]
    ys = np.r_[
        table["x_mm"],
        table["x_mm"] + scale * table["baseline_dx_mm"],
        table["x_mm"] + scale * table["mean_dx_mm"],
    ]
    ax.set_xlim(np.nanmin(xs) - 8, np.nanmax(xs) + 22)
    ax.set_ylim(np.nanmin(ys) - 6, np.nanmax(ys) + 8)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("z (mm, + right)")
    ax.set_ylabel("x anterior (mm)")
    f = table["flexion_deg"].iloc[0]
    ax.set_title(
        f"meniscus horn displacement at {f:g} deg flexion\n(arrows x{scale:.1f}; "
        "red: baseline case, blue dashed: mean of all cases)"
    )
    return fig


def plot_study(folder: str | Path, *, meniscus_flexion_deg: float | None = None) -> dict:
    """Write the figures and tables of a study folder into ``folder/figures``."""
    from condyle.plots import paper_style, use_agg_if_headless

    use_agg_if_headless()
    import matplotlib.pyplot as plt

    folder = Path(folder)
    man = _manifest(folder)
    names = man["parameters"]
    df = load_results(folder)
    figs = folder / "figures"
    figs.mkdir(exist_ok=True)
    written: dict[str, list[Path]] = {}
    summary = summary_table(df, names)
    summary.to_csv(figs / "summary.csv", index=False)
    written["summary"] = [figs / "summary.csv"]
    with paper_style():
        if man["design"] == "oat":
            for out in ANGLES:
                fig = plot_oat(df, names, out)
                fig.suptitle(
                    f"{man['name']}: {out.replace('_deg', '').replace('_', ' ')}"
                    " vs flexion, one parameter at a time"
                )
                written[f"oat_{out}"] = _save(
                    fig, figs / f"oat_{out.replace('_deg', '')}"
                )
                plt.close(fig)
        else:
            sens = sensitivity_table(df, man)
            sens.to_csv(figs / "sensitivity.csv", index=False)
            written["sensitivity_csv"] = [figs / "sensitivity.csv"]
            if len(sens) and (sens["index"] != "incomplete").any():
                fig = plot_sensitivity(sens)
                written["sensitivity"] = _save(fig, figs / "sensitivity")
                plt.close(fig)
        mf = meniscus_flexion_deg
        if mf is None:
            mf = float((man.get("report") or {}).get("meniscus_flexion_deg", 11.459))
        horns = man["study"]["base_model"].get("horns") or {}
        if not horns or "delta_medial_anterior_x_mm" not in df:
            return written  # the ligament knee has no horn contacts
        base_horns = {h: (v["x_mm"], v["y_mm"], v["z_mm"]) for h, v in horns.items()}
        men = meniscus_table(df, base_horns, mf)
        men.to_csv(figs / "meniscus.csv", index=False)
        written["meniscus_csv"] = [figs / "meniscus.csv"]
        if np.isfinite(men["baseline_dx_mm"]).any():
            fig = plot_meniscus(men)
            written["meniscus"] = _save(fig, figs / "meniscus")
            plt.close(fig)
    return written
