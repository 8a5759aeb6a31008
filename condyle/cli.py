"""The ``condyle`` command: a thin argparse layer over the library.

Exit codes: 0 success, 1 usage or input error (the message names the problem),
2 the command ran but some results failed (with ``--strict``).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

import numpy as np

__all__ = ["main"]

log = logging.getLogger("condyle")


class CliError(Exception):
    """An input or usage problem reported as one line and exit code 1."""


def _write_json(path: Path, data: object) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, allow_nan=False))
    tmp.replace(path)


# ----------------------------------------------------------------------------- fit
def _cmd_fit(args: argparse.Namespace) -> int:
    from condyle.fitting import fit_ellipse
    from condyle.io import read_points_csv

    try:
        points = read_points_csv(args.points)
    except (FileNotFoundError, ValueError) as exc:
        raise CliError(str(exc)) from None
    try:
        fit = fit_ellipse(
            points, method=args.method, loss=args.loss, f_scale=args.f_scale
        )
    except ValueError as exc:
        raise CliError(f"{args.points}: {exc}") from None
    print(f"{args.points}: {points.shape[0]} points")
    print(fit.summary())
    if args.json:
        data = fit.to_dict()
        data["input"] = str(args.points)
        _write_json(Path(args.json), data)
        print(f"wrote {args.json}")
    if args.plot:
        _plot_fit(points, fit, Path(args.plot))
        print(f"wrote {args.plot}")
    return 0 if fit.success or not args.strict else 2


def _plot_fit(points, fit, path: Path) -> None:
    from condyle.plots import paper_style, plot_ellipse_fit, use_agg_if_headless

    use_agg_if_headless()
    import matplotlib.pyplot as plt

    with paper_style():
        fig, (ax0, ax1) = plt.subplots(
            1,
            2,
            figsize=(10, 4.2),
            layout="constrained",
            gridspec_kw={"width_ratios": [1.1, 1]},
        )
        plot_ellipse_fit(points, fit, ax=ax0, ax_residuals=ax1)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path)
        plt.close(fig)


# ------------------------------------------------------------------------- extract
def _cmd_extract(args: argparse.Namespace) -> int:
    from condyle.anatomy import AnatomyError, extract_knee

    planes = None
    if args.planes:
        planes = {"medial": args.planes[0], "lateral": args.planes[1]}
    try:
        record, extras = extract_knee(
            args.femur,
            args.tibia,
            menisci=tuple(args.menisci) if args.menisci else None,
            side=args.side,
            plane_z_mm=planes,
            units=args.units,
            return_profiles=True,
        )
    except (FileNotFoundError, AnatomyError, ValueError) as exc:
        raise CliError(str(exc)) from None
    print(f"{record.side} knee{' (side inferred)' if record.side_inferred else ''}")
    for name, c in record.condyles.items():
        print(
            f"  {name:8s} plane z={c.plane_z_mm:7.2f} mm: a={c.a_mm:.2f}+-{c.se_a_mm:.2f} "
            f"b={c.b_mm:.2f}+-{c.se_b_mm:.2f} xc={c.xc_mm:.2f} yc={c.yc_mm:.2f} mm "
            f"theta={c.theta_deg:.1f} deg rms={c.rms_mm:.3f} mm; flexion-facet r="
            f"{c.posterior_radius_mm:.2f} mm; c={c.c_mm:.1f} mm"
            + ("  [short arc]" if c.short_arc else "")
        )
    for key, h in record.horns_mm.items():
        print(f"  horn {key:18s} ({h[0]:7.2f}, {h[1]:7.2f}, {h[2]:7.2f}) mm")
    for note in record.notes:
        print(f"  note: {note}")
    record.to_json(args.out)
    print(f"wrote {args.out}")
    if args.plot:
        from condyle.plots import paper_style, use_agg_if_headless
        from condyle.plots.anatomy import plot_knee_geometry

        use_agg_if_headless()
        import matplotlib.pyplot as plt

        with paper_style():
            fig = plot_knee_geometry(record, extras)
            Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
            fig.savefig(args.plot)
            plt.close(fig)
        print(f"wrote {args.plot}")
    return 0


# --------------------------------------------------------------------------- solve
def parse_flexion(spec: str):
    """``start:stop:step`` (inclusive of stop) or a comma list, in degrees."""
    import numpy as np

    try:
        if ":" in spec:
            parts = [float(v) for v in spec.split(":")]
            if len(parts) != 3 or parts[2] == 0:
                raise ValueError
            start, stop, step = parts
            n = int(np.floor((stop - start) / step + 1e-9)) + 1
            if n < 1:
                raise ValueError
            return start + step * np.arange(n)
        return np.array([float(v) for v in spec.split(",")])
    except ValueError:
        raise CliError(
            f"--flexion {spec!r}: expected START:STOP:STEP or a comma "
            "list of angles in degrees"
        ) from None


def _cmd_solve(args: argparse.Namespace) -> int:
    from condyle.model import load_model
    from condyle.solver import solve

    try:
        model = load_model(args.model)
    except (FileNotFoundError, ValueError) as exc:
        raise CliError(str(exc)) from None
    flex = parse_flexion(args.flexion)
    try:
        kin = solve(model, flex)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    df = kin.to_dataframe()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(out, index=False)
    n_ok = int(kin.converged.sum())
    n_stable = int(kin.stable.sum())
    print(
        f"{model.name} ({model.side} knee): {len(flex)} frames, {n_ok} converged, "
        f"{n_stable} stable"
    )
    ok = kin.converged
    if ok.any():
        print(
            f"  internal rotation {np.nanmin(kin.internal_rotation_deg):.2f} .. "
            f"{np.nanmax(kin.internal_rotation_deg):.2f} deg, adduction "
            f"{np.nanmin(kin.adduction_deg):.2f} .. {np.nanmax(kin.adduction_deg):.2f} deg"
        )
    bad = [
        (f, m) for f, m, c in zip(flex, kin.messages, kin.converged, strict=True) if not c
    ]
    for f, m in bad[:5]:
        print(f"  {f:g} deg: {m}")
    if len(bad) > 5:
        print(f"  ... {len(bad) - 5} more failed frames")
    unstable = [
        f
        for f, c, st in zip(flex, kin.converged, kin.stable, strict=True)
        if c and not st
    ]
    if unstable:
        print(
            f"  warning: {len(unstable)} frames are unstable equilibria (saddles), from "
            f"{unstable[0]:g} deg: see the 'stable' column"
        )
    print(f"wrote {out}")
    if args.plot:
        from condyle.plots import paper_style, use_agg_if_headless
        from condyle.plots.kinematics import plot_kinematics

        use_agg_if_headless()
        import matplotlib.pyplot as plt

        with paper_style():
            fig = plot_kinematics(kin, title=f"{model.name} ({model.side} knee)")
            Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
            fig.savefig(args.plot)
            plt.close(fig)
        print(f"wrote {args.plot}")
    return 0 if (not args.strict or kin.converged.all()) else 2


# --------------------------------------------------------------------------- study
def _cmd_study_run(args: argparse.Namespace) -> int:
    from condyle.study import StudyError, load_study, plot_study, run_study, study_status

    try:
        spec = load_study(args.study, output=args.out)
    except StudyError as exc:
        raise CliError(str(exc)) from None
    try:
        res = run_study(
            spec, progress=not args.quiet, workers=args.workers, scheduler=args.scheduler
        )
    except StudyError as exc:
        raise CliError(str(exc)) from None
    st = study_status(res.folder)
    print(
        f"{spec.name}: {res.n_cases} cases x {len(spec.flexion_deg)} frames in "
        f"{res.seconds:.2f} s ({res.batches_run} batches run, {res.batches_skipped} "
        f"already done); {st['failed']} cases with failed frames or errors"
    )
    if not args.no_plot:
        written = plot_study(res.folder)
        print(f"figures and tables in {res.folder / 'figures'} ({len(written)} items)")
    print(f"results in {res.folder}")
    return 2 if (args.strict and st["failed"]) else 0


def _cmd_study_status(args: argparse.Namespace) -> int:
    from condyle.study import study_status

    try:
        st = study_status(args.folder)
    except FileNotFoundError as exc:
        raise CliError(str(exc)) from None
    print(
        f"{st['name']}: {st['done']} done, {st['failed']} failed (of the done), "
        f"{st['remaining']} remaining, of {st['n_cases']} cases"
    )
    return 0


def _cmd_study_plot(args: argparse.Namespace) -> int:
    from condyle.study import plot_study

    try:
        written = plot_study(args.folder, meniscus_flexion_deg=args.meniscus_flexion)
    except FileNotFoundError as exc:
        raise CliError(str(exc)) from None
    for k, paths in written.items():
        print(f"  {k}: {', '.join(str(p) for p in paths)}")
    return 0


# ----------------------------------------------------------------------------- run
def _cmd_run(args: argparse.Namespace) -> int:
    from condyle.pipeline import PaperStudyError, run_paper_study
    from condyle.study import StudyError

    try:
        res = run_paper_study(args.study, output=args.out, progress=not args.quiet)
    except (PaperStudyError, StudyError, FileNotFoundError) as exc:
        raise CliError(str(exc)) from None
    st = res["summary"]["stance"]
    print(
        f"stance: rotation excursion model {st['ir_excursion_model_deg']:.2f} deg vs in "
        f"vivo {st['ir_excursion_invivo_deg']:.2f} deg; adduction {st['add_excursion_model_deg']:.2f}"
        f" vs {st['add_excursion_invivo_deg']:.2f} deg"
    )
    print(f"report: {res['report']}")
    return 0


# ----------------------------------------------------------------------- calibrate
def _cmd_calibrate(args: argparse.Namespace) -> int:
    import pandas as pd

    from condyle.calibration import calibrate
    from condyle.model import load_model
    from condyle.pipeline import PaperStudyError, load_gait

    try:
        model = load_model(args.model)
    except (FileNotFoundError, ValueError) as exc:
        raise CliError(str(exc)) from None
    if args.target == "gray2019":
        from condyle._paths import find_shipped

        try:
            gait = load_gait(
                find_shipped(
                    "studies/data/gray2019_biplane_tibiofemoral_gait_mean_sd.csv"
                )
            )
        except (FileNotFoundError, PaperStudyError) as exc:
            raise CliError(str(exc)) from None
        flex = gait["flexion_deg"].to_numpy()
        target = {
            "internal_rotation_deg": gait["internal_rotation_deg"].to_numpy(),
            "adduction_deg": gait["adduction_deg"].to_numpy(),
        }
    else:
        p = Path(args.target)
        if not p.is_file():
            raise CliError(f"target file not found: {p}")
        try:
            t = pd.read_csv(p, comment="#")
            flex = t["flexion_deg"].to_numpy(float)
            target = {
                c: t[c].to_numpy(float)
                for c in ("internal_rotation_deg", "adduction_deg")
                if c in t.columns
            }
        except (KeyError, ValueError) as exc:
            raise CliError(
                f"{p}: needs columns flexion_deg, internal_rotation_deg "
                f"[, adduction_deg] ({exc})"
            ) from None
    bounds = {}
    for item in args.parameters:
        try:
            name, rng = item.split("=")
            lo, hi = (float(v) for v in rng.split(":"))
        except ValueError:
            raise CliError(f"--parameters {item!r}: expected name=low:high") from None
        bounds[name] = (lo, hi)
    outputs = (
        ("internal_rotation_deg", "adduction_deg")
        if args.adduction
        else ("internal_rotation_deg",)
    )
    try:
        res = calibrate(model, flex, target, bounds, outputs=outputs)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    print(res.table().to_string(index=False))
    print(f"rms {res.rms_initial_deg:.3f} -> {res.rms_deg:.3f} deg ({res.message})")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    res.table().to_csv(out / "calibration.csv", index=False)
    from condyle.model import save_model

    save_model(res.fitted_model, out / "calibrated_model.toml")
    from condyle.plots import paper_style, use_agg_if_headless

    use_agg_if_headless()
    import matplotlib.pyplot as plt

    with paper_style():
        fig, axes = plt.subplots(
            1,
            len(outputs),
            figsize=(5.5 * len(outputs), 4.2),
            layout="constrained",
            squeeze=False,
        )
        for ax, o in zip(axes[0], outputs, strict=True):
            ax.plot(flex, res.target[o] - res.target[o].mean(), "k-", label="target")
            for lab, c in (
                ("before", res.model_initial[o]),
                ("after", res.model_fitted[o]),
            ):
                ax.plot(flex, c - np.nanmean(c), "-", label=lab)
            ax.set_xlabel("knee flexion (deg)")
            ax.set_ylabel(f"{o} minus mean")
            ax.legend()
        fig.savefig(out / "calibration.png")
        plt.close(fig)
    print(f"wrote {out}")
    return 0


# -------------------------------------------------------------------------- limb
def _save_fig(fig, path) -> None:
    import matplotlib.pyplot as plt

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def _cmd_limb_simulate(args: argparse.Namespace) -> int:
    import json

    from condyle.limb.starting import (
        PAPER000_TABLES,
        TABLE_NAMES,
        LimbStudyError,
        identify_hinges,
        load_starting_motion,
        simulate,
        table_consistency,
    )

    try:
        setup, ident = load_starting_motion(args.study)
        result = None
        if ident["parameters"] and not args.no_identify:
            result = identify_hinges(
                setup, ident["parameters"], velocity_weight_s=ident["velocity_weight_s"]
            )
            setup = result.setup
        df = simulate(setup)
    except LimbStudyError as exc:
        raise CliError(str(exc)) from None
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(out, index=False)
    at = simulate(setup, times_s=PAPER000_TABLES["time_s"])
    h = setup.hinges
    print(
        f"hinges: hip k = {h.hip_stiffness_nm_per_rad:.4g} N m/rad, c = "
        f"{h.hip_damping_nms_per_rad:.4g} N m s/rad; knee k = "
        f"{h.knee_stiffness_nm_per_rad:.4g}, c = {h.knee_damping_nms_per_rad:.4g}"
        + (" (identified)" if result else "")
    )
    report = {"hinges": {f: getattr(h, f) for f in h.__dataclass_fields__}, "tables": {}}
    for key, name in TABLE_NAMES.items():
        err = at[key].to_numpy() - PAPER000_TABLES[key]
        rms = float(np.sqrt(np.mean(err**2)))
        unit = "rad/s" if "velocity" in key else "rad"
        print(f"  {name}: RMS {rms:.4f} {unit}, max {np.max(np.abs(err)):.4f} {unit}")
        report["tables"][key] = {"rms": rms, "max_abs": float(np.max(np.abs(err)))}
    cons = table_consistency()
    for j in ("hip", "knee"):
        c = cons[j]
        print(
            f"  paper's {j} velocity table vs the derivative of its angle table: RMS "
            f"{c['rms_vs_finite_difference_rad_s']:.3f} rad/s (central differences), "
            f"scale {c['scale_printed_over_derivative']:.2f} (1 = rad/s)"
        )
        report[f"{j}_table_consistency"] = {
            k: v for k, v in c.items() if not isinstance(v, np.ndarray)
        }
    if result:
        report["identification"] = {
            "parameters": result.parameters,
            "stderr": result.stderr,
            "message": result.message,
            "n_simulations": result.n_simulations,
        }
    at.to_csv(out.with_name(out.stem + "_at_tables.csv"), index=False)
    out.with_name(out.stem + "_report.json").write_text(
        json.dumps(report, indent=2, default=float)
    )
    if args.plot:
        from condyle.plots import paper_style, use_agg_if_headless

        use_agg_if_headless()
        from condyle.plots.limb import plot_starting_motion

        with paper_style():
            _save_fig(plot_starting_motion(df, title=setup.name), args.plot)
    print(f"wrote {out}")
    return 0


def _cmd_limb_squat(args: argparse.Namespace) -> int:
    from condyle.limb.squat import (
        SquatSubject,
        load_squat,
        squat_inverse_dynamics,
        squat_motion,
        table1_comparison,
    )
    from condyle.limb.starting import LimbStudyError

    try:
        if args.study:
            name, subject, motion = load_squat(args.study)
        else:
            name, subject, motion = "squat", SquatSubject(), {}
        t, a, ad, add = squat_motion(**motion)
        curve = squat_inverse_dynamics(subject, t, a, ad, add)
        cmp_ = table1_comparison(subject)
    except (LimbStudyError, ValueError) as exc:
        raise CliError(str(exc)) from None
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    curve.to_csv(out, index=False)
    cmp_.to_csv(out.with_name(out.stem + "_table1.csv"), index=False)
    print(f"{name}: body mass {subject.body_mass_kg:g} kg, height {subject.height_m:g} m")
    print("Table 1 of paper 002, row by row:")
    for _, r in cmp_.iterrows():
        ok = (
            "consistent"
            if r["arithmetic_consistent"]
            else (
                f"INCONSISTENT: F/A = {r['force_over_area_mpa']:.2f} MPa; the stress needs "
                f"{r['force_implied_by_stress_n']:.1f} N or {r['area_implied_by_stress_mm2']:.1f} mm^2"
            )
        )
        print(
            f"  {r['squat_angle_deg']:4.0f} deg: paper {r['paper_force_n']:7.1f} N, "
            f"{r['paper_stress_mpa']:6.2f} MPa ({ok}); this model {r['model_force_n']:7.1f} N, "
            f"{r['model_stress_mpa']:6.2f} MPa"
        )
    if args.plot:
        from condyle.plots import paper_style, use_agg_if_headless

        use_agg_if_headless()
        from condyle.plots.limb import plot_squat

        with paper_style():
            _save_fig(plot_squat(curve, cmp_, title=name), args.plot)
    print(f"wrote {out}")
    return 0


def _cmd_limb_drive(args: argparse.Namespace) -> int:
    import pandas as pd

    from condyle.limb.drive import drive_from_limb
    from condyle.model import load_model

    p = Path(args.limb_csv)
    if not p.is_file():
        raise CliError(f"limb result not found: {p}")
    try:
        model = load_model(args.model)
        df = drive_from_limb(
            model,
            pd.read_csv(p),
            levels=args.levels,
            min_load_n=args.min_load,
            stiffening=args.stiffening,
        )
    except (FileNotFoundError, ValueError) as exc:
        raise CliError(str(exc)) from None
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(out, index=False)
    n_bad = int((~df["converged"]).sum())
    print(
        f"{len(df)} frames: flexion {df['flexion_deg'].min():.1f}-{df['flexion_deg'].max():.1f}"
        f" deg, load {df['load_n'].min():.0f}-{df['load_n'].max():.0f} N "
        f"({int(df['load_clamped'].sum())} frames clamped to the minimum); internal rotation "
        f"{np.nanmin(df['internal_rotation_deg']):.2f}..{np.nanmax(df['internal_rotation_deg']):.2f}"
        f" deg; {n_bad} frames failed"
    )
    if args.plot:
        from condyle.plots import paper_style, use_agg_if_headless

        use_agg_if_headless()
        from condyle.plots.limb import plot_knee_drive

        with paper_style():
            _save_fig(
                plot_knee_drive(df, title=f"{model.name} driven by {p.name}"), args.plot
            )
    print(f"wrote {out}")
    return 2 if (args.strict and n_bad) else 0


# ---------------------------------------------------------------------------- demo
def _cmd_demo(args: argparse.Namespace) -> int:
    from condyle.demo import run_demo

    try:
        out = run_demo(Path(args.out), mesh=Path(args.mesh) if args.mesh else None)
    except (FileNotFoundError, ValueError) as exc:
        raise CliError(str(exc)) from None
    for line in out["summary"]:
        print(line)
    print(f"wrote {out['figure']} and {out['json']}")
    return 0


# ---------------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    from condyle import __version__

    parser = argparse.ArgumentParser(
        prog="condyle",
        description="Knee condyle-contact kinematics: ellipse fits, knee solver, studies.",
    )
    parser.add_argument("--version", action="version", version=f"condyle {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("fit", help="fit an ellipse to profile points in a CSV file")
    p.add_argument("points", help="CSV with columns x,y or x,y,z (mm)")
    p.add_argument(
        "--method", default="geometric", choices=["geometric", "direct", "algebraic"]
    )
    p.add_argument(
        "--loss",
        default="linear",
        choices=["linear", "soft_l1", "huber"],
        help="robust loss for outliers (geometric method)",
    )
    p.add_argument(
        "--f-scale",
        type=float,
        default=None,
        help="residual scale of the robust loss, mm (default: estimated)",
    )
    p.add_argument("--json", metavar="OUT.json", help="write the fit as JSON")
    p.add_argument("--plot", metavar="OUT.png", help="plot points, fit and residuals")
    p.add_argument("--strict", action="store_true", help="exit 2 if the fit fails")
    p.set_defaults(func=_cmd_fit)

    p = sub.add_parser(
        "extract", help="condyle ellipses and horn points from bone meshes"
    )
    p.add_argument("femur", help="distal femur mesh (STL, PLY or OBJ)")
    p.add_argument("tibia", help="proximal tibia mesh")
    p.add_argument(
        "--menisci",
        nargs=2,
        metavar=("MEDIAL", "LATERAL"),
        help="meniscus meshes (in the tibia's coordinates)",
    )
    p.add_argument("--side", choices=["right", "left"], help="default: inferred")
    p.add_argument(
        "--planes",
        nargs=2,
        type=float,
        metavar=("MEDIAL_Z", "LATERAL_Z"),
        help="sagittal planes (femoral frame, mm) instead of the automatic ones",
    )
    p.add_argument("--units", default="auto", choices=["auto", "mm", "cm", "m", "in"])
    p.add_argument("--out", required=True, help="knee geometry JSON to write")
    p.add_argument("--plot", metavar="OUT.png", help="figure of sections and plateau")
    p.set_defaults(func=_cmd_extract)

    p = sub.add_parser(
        "solve", help="secondary motions of a knee model along a flexion path"
    )
    p.add_argument("model", help="model file (.toml or .json; a KneeGeometry JSON works)")
    p.add_argument("--flexion", default="0:120:1", help="START:STOP:STEP or a,b,c (deg)")
    p.add_argument(
        "--out", required=True, help="CSV of the kinematics (one row per frame)"
    )
    p.add_argument(
        "--plot", metavar="OUT.png", help="rotations and translations vs flexion"
    )
    p.add_argument("--strict", action="store_true", help="exit 2 if any frame fails")
    p.set_defaults(func=_cmd_solve)

    ps = sub.add_parser("study", help="parameter studies: run, status, plot")
    ssub = ps.add_subparsers(dest="study_command", metavar="STUDY_COMMAND", required=True)
    p = ssub.add_parser("run", help="run (or resume) a study file")
    p.add_argument("study", help="study TOML file")
    p.add_argument("--out", default=None, help="results folder (default: the study's)")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local processes (default: all cores; 1 runs in this process)",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        help="Dask scheduler address tcp://host:port, or 'local' for a LocalCluster",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-plot", action="store_true", help="skip the figures")
    p.add_argument("--strict", action="store_true", help="exit 2 if any case failed")
    p.set_defaults(func=_cmd_study_run)
    p = ssub.add_parser("status", help="done / failed / remaining cases of a folder")
    p.add_argument("folder")
    p.set_defaults(func=_cmd_study_status)
    p = ssub.add_parser("plot", help="figures and tables of a study folder")
    p.add_argument("folder")
    p.add_argument(
        "--meniscus-flexion",
        type=float,
        default=None,
        help="flexion (deg) of the meniscus diagram (default 11.459)",
    )
    p.set_defaults(func=_cmd_study_plot)

    p = sub.add_parser("run", help="the paper's study end to end (writes report.md)")
    p.add_argument("study", help="paper study file, e.g. studies/paper.toml")
    p.add_argument("--out", default=None, help="results folder (default results/<name>)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("calibrate", help="fit condyle parameters to a rotation curve")
    p.add_argument("model", help="model file (.toml/.json)")
    p.add_argument(
        "--target",
        default="gray2019",
        help="'gray2019' (in-vivo mean) or a CSV with flexion_deg, "
        "internal_rotation_deg[, adduction_deg]",
    )
    p.add_argument(
        "--parameters",
        nargs="+",
        required=True,
        metavar="NAME=LO:HI",
        help="parameters and bounds, e.g. lateral.xc_mm=0:4",
    )
    p.add_argument("--adduction", action="store_true", help="fit adduction too")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=_cmd_calibrate)

    pl = sub.add_parser("limb", help="planar limb dynamics (papers 000 and 002)")
    lsub = pl.add_subparsers(dest="limb_command", metavar="LIMB_COMMAND", required=True)
    p = lsub.add_parser("simulate", help="paper 000's starting motion (forward dynamics)")
    p.add_argument("study", help="e.g. studies/starting_motion.toml")
    p.add_argument("--out", required=True, help="output CSV")
    p.add_argument("--plot", metavar="OUT.png", help="angles and velocities vs time")
    p.add_argument(
        "--no-identify",
        action="store_true",
        help="use the file's hinge constants as given",
    )
    p.set_defaults(func=_cmd_limb_simulate)
    p = lsub.add_parser("squat", help="paper 002's squat: inverse dynamics and stress")
    p.add_argument("study", nargs="?", default=None, help="e.g. studies/squat.toml")
    p.add_argument("--out", required=True, help="output CSV")
    p.add_argument("--plot", metavar="OUT.png", help="force and stress vs squat angle")
    p.set_defaults(func=_cmd_limb_squat)
    p = lsub.add_parser("drive", help="drive a knee model with a limb result")
    p.add_argument("limb_csv", help="output of 'limb simulate' or 'limb squat'")
    p.add_argument("--model", required=True, help="knee model file (.toml/.json)")
    p.add_argument("--out", required=True, help="output CSV")
    p.add_argument("--plot", metavar="OUT.png")
    p.add_argument("--levels", type=int, default=12, help="load levels (default 12)")
    p.add_argument("--min-load", type=float, default=50.0, help="minimum load, N")
    p.add_argument(
        "--stiffening",
        choices=("proportional", "none"),
        default="proportional",
        help="scale the knee's springs with the load (default) or not",
    )
    p.add_argument("--strict", action="store_true", help="exit 2 if any frame fails")
    p.set_defaults(func=_cmd_limb_drive)

    p = sub.add_parser("demo", help="fit the condyle profiles of a shipped femur mesh")
    p.add_argument("--out", default="results/demo", help="output folder")
    p.add_argument("--mesh", default=None, help="femur mesh (default: the shipped knee)")
    p.set_defaults(func=_cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``condyle`` console command."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if not getattr(args, "func", None):
        parser.print_help()
        return 1
    try:
        return int(args.func(args))
    except CliError as exc:
        print(f"condyle {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except ImportError as exc:  # an optional extra that is not installed
        print(f"condyle {args.command}: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
