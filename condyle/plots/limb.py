"""Figures of the limb models: paper 000's angles and velocities, paper 002's knee force
and stress, and the knee driven by a limb motion."""

from __future__ import annotations

import numpy as np


def plot_starting_motion(df, tables=None, *, title: str | None = None):
    """Hip and knee angle and angular velocity against time (2 x 2), with the paper's
    Tables 5-8 overlaid as markers."""
    import matplotlib.pyplot as plt

    from condyle.limb.starting import PAPER000_TABLES, TABLE_NAMES

    tables = PAPER000_TABLES if tables is None else tables
    fig = plt.figure(figsize=(10, 7), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    for ax, key, lab in (
        (axes[0, 0], "hip_angle_rad", "hip flexion (rad)"),
        (axes[0, 1], "hip_velocity_rad_s", "hip angular velocity (rad/s)"),
        (axes[1, 0], "knee_angle_rad", "knee flexion (rad)"),
        (axes[1, 1], "knee_velocity_rad_s", "knee angular velocity (rad/s)"),
    ):
        ax.plot(df["time_s"], df[key], "-", color="#c0392b", lw=1.6, label="simulation")
        if tables is not False:
            ax.plot(
                tables["time_s"],
                tables[key],
                "o",
                color="0.2",
                ms=5,
                label=f"paper 000, {TABLE_NAMES[key]}",
            )
        ax.set_ylabel(lab)
        ax.legend(fontsize=7)
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    return fig


def plot_squat(curve, comparison=None, *, title: str | None = None):
    """Tibiofemoral force and contact stress against squat angle, with paper 002's
    Table 1 overlaid (its stress column and force / area, which differ at 60 and 90 deg)."""
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(10, 4.2), layout="constrained")
    ax0, ax1 = fig.subplots(1, 2)
    order = np.argsort(curve["squat_angle_deg"].to_numpy())
    a = curve["squat_angle_deg"].to_numpy()[order]
    ax0.plot(
        a,
        curve["tibiofemoral_force_n"].to_numpy()[order],
        "-",
        color="#c0392b",
        label="this model, tibiofemoral",
    )
    ax0.plot(
        a,
        curve["patellar_tendon_force_n"].to_numpy()[order],
        "--",
        color="#c0392b",
        lw=1,
        label="this model, patellar tendon",
    )
    ax1.plot(
        a,
        curve["contact_stress_mpa"].to_numpy()[order],
        "-",
        color="#c0392b",
        label="this model, force / area",
    )
    if comparison is not None:
        c = comparison
        ax0.plot(
            c["squat_angle_deg"],
            c["paper_force_n"],
            "o",
            color="0.2",
            label="paper 002, Table 1 force",
        )
        ax1.plot(
            c["squat_angle_deg"],
            c["paper_stress_mpa"],
            "o",
            color="0.2",
            label="paper 002, Table 1 stress",
        )
        ax1.plot(
            c["squat_angle_deg"],
            c["force_over_area_mpa"],
            "s",
            mfc="none",
            color="0.2",
            label="paper 002, its force / its area",
        )
    ax0.set_xlabel("squat angle = knee flexion (deg)")
    ax0.set_ylabel("force per knee (N)")
    ax1.set_xlabel("squat angle = knee flexion (deg)")
    ax1.set_ylabel("contact stress (MPa)")
    for ax in (ax0, ax1):
        ax.legend(fontsize=7)
    if title:
        fig.suptitle(title)
    return fig


def plot_knee_drive(df, *, title: str | None = None):
    """The driven knee against time: flexion and load (top), secondary rotations
    (middle), contact forces (bottom)."""
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(8, 9), layout="constrained")
    ax0, ax1, ax2 = fig.subplots(3, 1, sharex=True)
    t = df["time_s"]
    ax0.plot(t, df["flexion_deg"], "-", color="0.2", label="knee flexion (deg)")
    ax0b = ax0.twinx()
    ax0b.plot(t, df["load_n"], "-", color="#1f4e79", label="knee load (N)")
    if df["load_clamped"].any():
        ax0b.plot(
            t[df["load_clamped"]],
            df["load_n"][df["load_clamped"]],
            ".",
            color="#1f4e79",
            label="limb force below the minimum (clamped)",
        )
    ax0.set_ylabel("flexion (deg)")
    ax0b.set_ylabel("compressive load (N)")
    ax0.legend(loc="upper left", fontsize=7)
    ax0b.legend(loc="upper right", fontsize=7)
    ax1.plot(t, df["internal_rotation_deg"], "-", label="internal rotation (+)")
    ax1.plot(t, df["adduction_deg"], "-", label="adduction (+)")
    ax1.set_ylabel("angle (deg)")
    ax1.legend(fontsize=7)
    for h in (
        "medial_anterior",
        "medial_posterior",
        "lateral_anterior",
        "lateral_posterior",
    ):
        ax2.plot(t, df[f"force_{h}_n"], "-", label=h.replace("_", " "))
    ax2.set_ylabel("contact force (N)")
    ax2.set_xlabel("time (s)")
    ax2.legend(fontsize=7, ncols=2)
    if title:
        fig.suptitle(title)
    return fig
