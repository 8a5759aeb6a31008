"""Figures of solved kinematics: rotations and translations against flexion."""

from __future__ import annotations

import numpy as np


def plot_kinematics(kin, *, title: str | None = None, fig=None):
    """Internal rotation and adduction vs flexion (left), translations (right).

    Unstable equilibria are drawn with hollow markers; failed frames are gaps.
    Returns the figure.
    """
    import matplotlib.pyplot as plt

    if fig is None:
        fig = plt.figure(figsize=(11, 4.2), layout="constrained")
    ax0, ax1 = fig.subplots(1, 2)
    f = kin.flexion_deg
    uns = kin.converged & ~kin.stable
    ax0.plot(f, kin.internal_rotation_deg, "-", label="internal rotation (+) / external")
    ax0.plot(f, kin.adduction_deg, "-", label="adduction (varus +) / abduction")
    if uns.any():
        ax0.plot(
            f[uns],
            kin.internal_rotation_deg[uns],
            "o",
            mfc="none",
            ms=4,
            color="#c0392b",
            label="unstable equilibrium",
        )
        ax0.plot(f[uns], kin.adduction_deg[uns], "o", mfc="none", ms=4, color="#c0392b")
    ax0.set_xlabel("knee flexion (deg)")
    ax0.set_ylabel("angle (deg)")
    ax0.set_title("secondary rotations (Grood & Suntay)")
    ax0.legend()
    for i, name in enumerate(("tx (anterior)", "ty (proximal)", "tz (right)")):
        ax1.plot(
            f,
            kin.translation_mm[:, i] - np.nanmean(kin.translation_mm[:, i]),
            "-",
            label=f"{name}, minus its mean",
        )
    ax1.set_xlabel("knee flexion (deg)")
    ax1.set_ylabel("translation of the tibial origin (mm)")
    ax1.set_title("translations (femoral frame)")
    ax1.legend()
    if title:
        fig.suptitle(title)
    return fig
