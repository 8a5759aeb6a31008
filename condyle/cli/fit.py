"""``condyle fit``: :func:`condyle.fitting.fit_ellipse` on the points of a CSV file."""

from __future__ import annotations

import argparse
from pathlib import Path

from condyle.cli._common import inputs, kernels, strict_code, write_json


def add_parsers(sub, parent) -> None:
    p = sub.add_parser(
        "fit", parents=[parent], help="fit an ellipse to profile points in a CSV file"
    )
    p.add_argument("points", help="CSV with columns x,y or x,y,z (mm, cm or m)")
    p.add_argument(
        "--method", default="geometric", choices=["geometric", "direct", "algebraic"]
    )
    p.add_argument(
        "--loss",
        default="auto",
        choices=["auto", "linear", "soft_l1", "huber"],
        help="loss (geometric method): auto = least squares, robust when the residuals "
        "show outliers (default)",
    )
    p.add_argument(
        "--f-scale",
        type=float,
        default=None,
        help="residual scale of the robust loss, mm (default: estimated)",
    )
    p.add_argument("--json", metavar="OUT.json", help="write the fit as JSON")
    p.add_argument("--plot", metavar="OUT.png", help="plot points, fit and residuals")
    p.add_argument(
        "--size-bound",
        type=float,
        default=10.0,
        help="where no finite least-squares ellipse exists: semi-axes at most this "
        "times the points' extent (flagged capped)",
    )
    p.add_argument(
        "--strict", action="store_true", help="exit 3 if the fit fails or is capped"
    )
    p.set_defaults(func=fit)


def fit(args: argparse.Namespace) -> int:
    from condyle.fitting import fit_ellipse
    from condyle.io import read_points_csv

    with inputs():
        points = read_points_csv(args.points)
    with (
        inputs(ValueError, prefix=f"{args.points}: "),
        kernels("fit", "fitting", small=True),
    ):
        result = fit_ellipse(
            points,
            method=args.method,
            loss=args.loss,
            f_scale=args.f_scale,
            size_bound=args.size_bound,
            strict=args.strict,
        )
    print(f"{args.points}: {points.shape[0]} points")
    print(result.summary())
    if args.json:
        data = result.to_dict()
        data["input"] = str(args.points)
        write_json(Path(args.json), data)
        print(f"wrote {args.json}")
    if args.plot:
        from condyle.plots.fits import plot_fit_figure
        from condyle.plots.output import figure_session, save_figure

        with figure_session():
            save_figure(plot_fit_figure(points, result), args.plot)
        print(f"wrote {args.plot}")
    return strict_code(args.strict, not result.success)
