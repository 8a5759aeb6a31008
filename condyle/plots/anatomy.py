"""Figures of the extracted knee geometry: sagittal sections and the plateau."""

from __future__ import annotations

import numpy as np

from condyle.geometry import Ellipse


def plot_knee_geometry(record, extras: dict, *, fig=None):
    """Sagittal sections (profile points, ellipse, flexion-facet circle) of both condyles
    and the tibial plateau (top view) with the compartment centres and horn points.

    ``extras`` is the second value returned by ``extract_knee(..., return_profiles=True)``.
    Returns the figure.
    """
    import matplotlib.pyplot as plt

    if fig is None:
        fig = plt.figure(figsize=(14, 4.8), layout="constrained")
    axes = fig.subplots(1, 3)
    for ax, name in zip(axes[:2], ("medial", "lateral"), strict=True):
        prof = extras["profiles"][name]
        c = record.condyles[name]
        ax.plot(
            prof.contour_mm[:, 0],
            prof.contour_mm[:, 1],
            "-",
            lw=0.6,
            color="0.7",
            label="section",
        )
        ax.plot(
            prof.points_mm[:, 0],
            prof.points_mm[:, 1],
            ".",
            ms=2.5,
            color="0.3",
            label=f"profile ({c.n_points} points)",
        )
        e = Ellipse(
            xc=c.xc_mm, yc=c.yc_mm, a=c.a_mm, b=c.b_mm, theta=np.radians(c.theta_deg)
        )
        pts = e.points(np.linspace(0, 2 * np.pi, 400))
        ax.plot(
            pts[:, 0],
            pts[:, 1],
            "-",
            color="#1f4e79",
            label=f"ellipse a={c.a_mm:.1f}+-{c.se_a_mm:.1f}, b={c.b_mm:.1f}+-"
            f"{c.se_b_mm:.1f} mm, theta={c.theta_deg:.0f} deg",
        )
        t = np.linspace(0, 2 * np.pi, 200)
        cx, cy = c.posterior_centre_mm
        ax.plot(
            cx + c.posterior_radius_mm * np.cos(t),
            cy + c.posterior_radius_mm * np.sin(t),
            "--",
            lw=0.8,
            color="#c0392b",
            label=f"flexion-facet circle r={c.posterior_radius_mm:.1f} mm",
        )
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x anterior (mm)")
        ax.set_ylabel("y proximal (mm)")
        ax.set_title(
            f"{name} condyle, sagittal plane z = {c.plane_z_mm:.1f} mm "
            f"(rms {c.rms_mm:.3f} mm)"
        )
        ax.legend(loc="upper right", fontsize=7)
    ax = axes[2]
    tf = extras["tibia_frame"]
    p = tf.plateau_points_mm
    ax.plot(p[:, 2], p[:, 0], ",", color="0.6")
    for name, marker in (("medial", "s"), ("lateral", "D")):
        cc = record.plateau_centres_mm[name]
        ax.plot(cc[2], cc[0], marker, color="k", ms=6, label=f"{name} compartment centre")
    for key, h in record.horns_mm.items():
        ax.plot(h[2], h[0], "o", ms=8, label=key.replace("_", " ") + " horn")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("z (mm, + right)")
    ax.set_ylabel("x anterior (mm)")
    ax.set_title(f"tibial plateau ({record.side} knee), horns: {record.horn_method}")
    ax.legend(loc="upper right", fontsize=7)
    return fig
