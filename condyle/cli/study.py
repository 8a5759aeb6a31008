"""``condyle study run|status|plot``: :func:`condyle.study.run_study`,
:func:`~condyle.study.study_status` and :func:`~condyle.study.plot_study`."""

from __future__ import annotations

import argparse

from condyle.cli._common import CliError, inputs, kernels, strict_code

SMALL_STUDY_FRAMES = 2000  # interpreted: about 2 ms a frame


def add_parsers(sub, parent) -> None:
    ps = sub.add_parser(
        "study", parents=[parent], help="parameter studies: run, status, plot"
    )
    ssub = ps.add_subparsers(dest="study_command", metavar="STUDY_COMMAND", required=True)
    p = ssub.add_parser("run", parents=[parent], help="run (or resume) a study file")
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
    p.add_argument("--strict", action="store_true", help="exit 3 if any case failed")
    p.add_argument(
        "--allow-version-mismatch",
        action="store_true",
        help="resume a folder written by another condyle version (recorded)",
    )
    p.set_defaults(func=run_study)
    p = ssub.add_parser(
        "status", parents=[parent], help="done / failed / remaining cases of a folder"
    )
    p.add_argument("folder")
    p.set_defaults(func=study_status)
    p = ssub.add_parser("plot", parents=[parent], help="figures and tables of a folder")
    p.add_argument("folder")
    p.add_argument(
        "--meniscus-flexion",
        type=float,
        default=None,
        help="flexion (deg) of the meniscus diagram (default 11.459)",
    )
    p.set_defaults(func=plot_study)
    p = ssub.add_parser(
        "mot", parents=[parent], help="one case's solved curves as an OpenSim .mot"
    )
    p.add_argument("folder")
    p.add_argument("--case", type=int, required=True, help="the case_id")
    p.add_argument("--out", required=True, help=".mot or .sto file to write")
    p.set_defaults(func=case_mot)


def run_study(args: argparse.Namespace) -> int:
    from condyle.examples import resolve
    from condyle.study import StudyError, load_study, plot_study, run_study, study_status

    with inputs(StudyError, FileNotFoundError):
        spec = load_study(resolve(args.study, "study"), output=args.out)
    from condyle.study.designs import make_design

    fam = "sliding" if spec.base_model.contact == "ligament" else "solver"
    # a small study in this process runs interpreted on a fresh installation
    frames = make_design(spec).n_cases * len(spec.flexion_deg)
    small = frames <= SMALL_STUDY_FRAMES and not args.workers and not args.scheduler
    with inputs(StudyError), kernels("study run", fam, small=small):
        res = run_study(
            spec,
            progress=not args.quiet,
            workers=args.workers,
            scheduler=args.scheduler,
            allow_version_mismatch=args.allow_version_mismatch,
        )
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
    return strict_code(args.strict, st["failed"] > 0)


def study_status(args: argparse.Namespace) -> int:
    from condyle.study import StudyError, study_status

    with inputs(FileNotFoundError, StudyError):
        st = study_status(args.folder)
    print(
        f"{st['name']}: {st['done']} done, {st['failed']} failed (of the done), "
        f"{st['remaining']} remaining, of {st['n_cases']} cases"
    )
    if st["corrupt_parts"]:
        print(
            f"  {len(st['corrupt_parts'])} part file(s) fail their checksum and are "
            f"counted as remaining: {', '.join(st['corrupt_parts'][:8])}; run the study "
            "again to recompute them"
        )
    return 0


def plot_study(args: argparse.Namespace) -> int:
    from condyle.study import plot_study

    with inputs(FileNotFoundError):
        written = plot_study(args.folder, meniscus_flexion_deg=args.meniscus_flexion)
    for k, paths in written.items():
        print(f"  {k}: {', '.join(str(p) for p in paths)}")
    return 0


def case_mot(args: argparse.Namespace) -> int:
    from condyle.io.opensim import kinematics_table, write_storage
    from condyle.study import load_results

    with inputs(FileNotFoundError, ValueError):
        df = load_results(args.folder)
    d = df[df["case_id"] == args.case].sort_values("flexion_deg")
    if d.empty:
        raise CliError(
            f"{args.folder}: no case {args.case} (cases {int(df['case_id'].min())}.."
            f"{int(df['case_id'].max())})"
        )
    if not d["converged"].all():
        bad = d.loc[~d["converged"], "flexion_deg"].tolist()[:5]
        raise CliError(f"case {args.case}: frames at {bad} deg did not converge")
    table = kinematics_table(d, time_s=d["time_s"] if "time_s" in d else None)
    write_storage(args.out, table, name=f"case_{args.case}")
    print(f"wrote {args.out} ({len(table)} frames of case {args.case})")
    return 0
