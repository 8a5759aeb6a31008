"""``condyle run`` (:func:`condyle.paper.run_paper_study`) and ``condyle calibrate``
(:func:`condyle.calibration.calibrate`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from condyle.cli._common import inputs, kernels


def add_parsers(sub, parent) -> None:
    p = sub.add_parser(
        "run", parents=[parent], help="the paper's study end to end (writes report.md)"
    )
    p.add_argument("study", help="paper study file, e.g. studies/paper.toml")
    p.add_argument("--out", default=None, help="results folder (default results/<name>)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=run_paper_study)

    p = sub.add_parser(
        "calibrate", parents=[parent], help="fit condyle parameters to a rotation curve"
    )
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
    p.set_defaults(func=calibrate)


def run_paper_study(args: argparse.Namespace) -> int:
    from condyle.examples import resolve
    from condyle.paper import run_paper_study

    with inputs():
        res = run_paper_study(
            resolve(args.study, "study"),
            output=args.out,
            progress=not args.quiet,
            cold_start="background",
        )
    st = res["summary"]["stance"]
    print(
        f"stance: rotation excursion model {st['ir_excursion_model_deg']:.2f} deg vs in "
        f"vivo {st['ir_excursion_invivo_deg']:.2f} deg; adduction "
        f"{st['add_excursion_model_deg']:.2f} vs {st['add_excursion_invivo_deg']:.2f} deg"
    )
    print(f"report: {res['report']}")
    return 0


def calibrate(args: argparse.Namespace) -> int:
    from condyle.calibration import calibrate, parse_bounds, read_target
    from condyle.examples import resolve
    from condyle.model import load_model, save_model
    from condyle.plots.output import figure_session, save_figure
    from condyle.plots.paper import plot_calibration

    with inputs():
        model = load_model(resolve(args.model, "model"))
        flex, target = read_target(args.target)
        bounds = parse_bounds(args.parameters)
    outputs = ("internal_rotation_deg",) + (("adduction_deg",) if args.adduction else ())
    fam = "sliding" if model.contact == "ligament" else "solver"
    with inputs(ValueError), kernels("calibrate", fam, small=False):
        res = calibrate(model, flex, target, bounds, outputs=outputs)
    print(res.table().to_string(index=False))
    print(f"rms {res.rms_initial_deg:.3f} -> {res.rms_deg:.3f} deg ({res.message})")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    res.table().to_csv(out / "calibration.csv", index=False)
    save_model(res.fitted_model, out / "calibrated_model.toml")
    with figure_session():
        fig = plot_calibration(
            flex,
            res.target,
            res.model_initial,
            res.model_fitted,
            outputs,
            outputs=outputs,
            target_label="target",
        )
        save_figure(fig, out / "calibration.png")
    print(f"wrote {out}")
    return 0
