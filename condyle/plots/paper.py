"""Figures of the paper study (:mod:`condyle.paper`): stance against in-vivo data and
the calibration before/after. Each returns the figure; the caller saves it."""

from __future__ import annotations

import numpy as np

__all__ = ["plot_calibration", "plot_stance_vs_in_vivo", "plot_stance_walking"]

_MODEL = "#c0392b"
_LABELS = {
    "internal_rotation_deg": "internal (+) / external rotation",
    "adduction_deg": "adduction (+) / abduction",
}


def plot_stance_vs_in_vivo(gait, model_curves: dict, bands: dict | None):
    """Model and in-vivo curves as changes from heel strike, against flexion (top row)
    and gait cycle (bottom row); ``bands[name] = (low, mid, high)`` from the fits."""
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(11, 8), layout="constrained")
    axes = fig.subplots(2, 2)
    flex = gait["flexion_deg"].to_numpy()
    pct = gait["gait_cycle_pct"].to_numpy()
    for col, (name, label) in enumerate(_LABELS.items()):
        model = model_curves[name]
        meas = gait[name].to_numpy()
        sd = gait[f"sd_{name}"].to_numpy()
        m0, k0 = meas[0], model[0]
        for row, x, xl in ((0, flex, "knee flexion (deg)"), (1, pct, "gait cycle (%)")):
            ax = axes[row, col]
            ax.fill_between(
                x if row else flex,
                meas - m0 - sd,
                meas - m0 + sd,
                alpha=0.2,
                color="0.4",
                label="in vivo mean +- SD (Gray et al. 2019)",
            )
            ax.plot(x, meas - m0, "-", color="0.2", lw=1.2, label="in vivo mean")
            ax.plot(x, model - k0, "-", color=_MODEL, lw=1.6, label="model")
            if bands is not None and bands.get(name) is not None:
                b = np.asarray(bands[name])
                ax.fill_between(
                    x,
                    b[0] - k0,
                    b[2] - k0,
                    alpha=0.35,
                    color=_MODEL,
                    label="model, 95% band from the condyle fits",
                )
            ax.set_xlabel(xl)
            ax.set_ylabel(f"{label}, change from heel strike (deg)")
            ax.legend(fontsize=7)
        axes[0, col].set_title(f"{label} during stance")
    return fig


def plot_calibration(
    flexion_deg,
    target: dict,
    initial: dict,
    fitted: dict,
    fitted_outputs,
    *,
    outputs=tuple(_LABELS),
    centre=np.mean,
    target_label: str = "in vivo mean",
):
    """Target and model curves before and after a calibration, each minus its mean, one
    panel per output in ``outputs`` (titled fitted / not fitted)."""
    import matplotlib.pyplot as plt

    outputs = tuple(outputs)
    fig = plt.figure(figsize=(5.5 * len(outputs), 4.2), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(outputs)))
    for ax, o in zip(axes, outputs, strict=True):
        meas = np.asarray(target[o], dtype=float)
        ax.plot(flexion_deg, meas - centre(meas), "-", color="0.2", label=target_label)
        for lab, curves, col in (
            ("model before", initial, "#1f4e79"),
            ("model after", fitted, _MODEL),
        ):
            cv = np.asarray(curves[o], dtype=float)
            ax.plot(flexion_deg, cv - np.nanmean(cv), "-", color=col, label=lab)
        ax.set_xlabel("knee flexion (deg)")
        ax.set_ylabel(f"{o.replace('_deg', '').replace('_', ' ')} minus its mean (deg)")
        ax.set_title(
            ("fitted: " if o in fitted_outputs else "not fitted: ")
            + o.replace("_deg", "").replace("_", " ")
        )
        ax.legend(fontsize=7)
    return fig


def plot_stance_walking(gait, curves: dict, loads):
    """Stance rotation and adduction (changes from heel strike) against the gait
    cycle under each load case, ``curves[(mode, loads)] = Kinematics``, with the
    in-vivo mean +- SD; the bottom panel shows the walking loads."""
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(12, 8), layout="constrained")
    axes = fig.subplots(2, 2)
    pct = gait["gait_cycle_pct"].to_numpy()
    styles = {"constant": "-", "walking": "--", "walking, peak = constant load": ":"}
    colours = {"paper": _MODEL, "ligament": "#2471a3"}
    for col, (name, label) in enumerate(_LABELS.items()):
        ax = axes[0, col]
        meas = gait[name].to_numpy()
        sd = gait[f"sd_{name}"].to_numpy()
        ax.fill_between(
            pct,
            meas - meas[0] - sd,
            meas - meas[0] + sd,
            alpha=0.2,
            color="0.4",
            label="in vivo mean +- SD (Gray et al. 2019)",
        )
        ax.plot(pct, meas - meas[0], "-", color="0.2", lw=1.2, label="in vivo mean")
        for (mode, case), kin in curves.items():
            y = np.asarray(getattr(kin, name), float)
            ok = np.isfinite(y)
            if not ok.any():
                continue
            ax.plot(
                pct,
                y - y[ok][0],
                styles.get(case, "-"),
                color=colours.get(mode, "k"),
                lw=1.4,
                label=f"{mode}, {case}",
            )
        ax.set_xlabel("gait cycle (%)")
        ax.set_ylabel(f"{label}, change from heel strike (deg)")
        ax.set_title(f"{label} during stance")
        ax.legend(fontsize=7)
    ax = axes[1, 0]
    ax.plot(pct, np.asarray(loads.force_n)[:, 1], color="k", label="compression (N)")
    ax.set_xlabel("gait cycle (%)")
    ax.set_ylabel("compressive force (N)")
    ax.set_title("constructed walking load (condyle.paper.walking)")
    ax2 = axes[1, 1]
    ax2.plot(pct, loads.adduction_moment_nm, color="k", label="adduction moment")
    ax2.plot(
        pct, loads.internal_rotation_moment_nm, "--", color="0.5", label="rotation moment"
    )
    ax2.set_xlabel("gait cycle (%)")
    ax2.set_ylabel("moment (N m)")
    ax2.legend(fontsize=7)
    return fig
