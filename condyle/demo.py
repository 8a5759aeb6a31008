"""A demonstration: sagittal condyle profiles of a shipped femur and their ellipses.

Sections the shipped MRI right knee (``meshes/mskt_kneeA_R_femur_bone.ply``, already in
its anatomical frame) at the medial and lateral sagittal planes recorded in
``meshes/PROVENANCE.md``, takes the articular profile arcs and fits ellipses. The full
pipeline with automatic frames and planes is ``condyle extract``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from condyle._paths import find_shipped

DEMO_MESH = "meshes/mskt_kneeA_R_femur_bone.ply"
DEMO_PLANES = {"medial": -28.79, "lateral": 29.81}  # mm, meshes/PROVENANCE.md


def run_demo(out_dir: Path, mesh: Path | None = None) -> dict:
    """Fit both condyle profiles, write ``demo.png`` and ``demo.json`` into out_dir."""
    import trimesh

    from condyle.anatomy.profiles import sagittal_profile
    from condyle.fitting import fit_ellipse
    from condyle.plots import paper_style, plot_ellipse_fit, use_agg_if_headless

    path = find_shipped(mesh or DEMO_MESH)
    m = trimesh.load(path, force="mesh")
    results = {}
    summary = []
    for name, z in DEMO_PLANES.items():
        prof = sagittal_profile(np.asarray(m.vertices), np.asarray(m.faces), z)
        fit = fit_ellipse(prof.points_mm)
        results[name] = {
            "plane_z_mm": z,
            "fit": fit.to_dict(),
            "circle_radius_mm": prof.radius_mm,
        }
        se = fit.stderr
        summary.append(
            f"{name:8s} z={z:7.2f} mm: a={fit.a:.2f}+-{se[2]:.2f} b={fit.b:.2f}+-{se[3]:.2f}"
            f" mm, theta={np.degrees(fit.theta):.1f} deg, rms={fit.rms:.3f} mm, "
            f"{fit.n_points} points over {fit.arc_span_deg:.0f} deg"
        )
        results[name]["_profile"] = prof
        results[name]["_fit"] = fit
    out_dir.mkdir(parents=True, exist_ok=True)
    use_agg_if_headless()
    import matplotlib.pyplot as plt

    with paper_style():
        fig, axes = plt.subplots(2, 2, figsize=(10, 8), layout="constrained")
        for col, name in enumerate(DEMO_PLANES):
            prof = results[name].pop("_profile")
            fit = results[name].pop("_fit")
            ax = axes[0, col]
            ax.plot(
                prof.contour_mm[:, 0],
                prof.contour_mm[:, 1],
                "-",
                lw=0.6,
                color="0.75",
                label="section",
            )
            plot_ellipse_fit(
                prof.points_mm,
                fit,
                ax=ax,
                ax_residuals=axes[1, col],
                title=f"{name} condyle, z = {prof.plane_z_mm:.2f} mm",
            )
            ax.set_xlabel("x anterior (mm)")
            ax.set_ylabel("y proximal (mm)")
        fig.suptitle(f"{path.name}: sagittal condyle profiles and ellipse fits")
        fig_path = out_dir / "demo.png"
        fig.savefig(fig_path)
        plt.close(fig)
    import json

    json_path = out_dir / "demo.json"
    json_path.write_text(json.dumps({"mesh": str(path), **results}, indent=2))
    return {"figure": fig_path, "json": json_path, "summary": summary}
