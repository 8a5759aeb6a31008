"""``condyle solve``: :func:`condyle.solver.solve` of a model along a flexion path."""

from __future__ import annotations

import argparse
from pathlib import Path

from condyle.cli._common import CliError, inputs, kernels, strict_code, write_csv


def add_parsers(sub, parent) -> None:
    p = sub.add_parser(
        "solve", parents=[parent], help="secondary motions along a flexion path"
    )
    p.add_argument("model", help="model file (.toml or .json; a KneeGeometry JSON works)")
    p.add_argument(
        "--flexion",
        default=None,
        help="START:STOP:STEP, a,b,c (deg), a CSV (its flexion_deg column, or "
        "--column), or an OpenSim .mot/.sto file (with --column); default 0:120:1, or "
        "the --loads file's flexion_deg column",
    )
    p.add_argument(
        "--loads",
        metavar="FILE.csv",
        help="a load table: one load per frame (tibial frame, N, mm, N m; see "
        "condyle.model.loads), in place of the model's load",
    )
    p.add_argument(
        "--column", help="the flexion column of a CSV or .mot/.sto --flexion file"
    )
    p.add_argument(
        "--flexion-sign",
        type=float,
        default=1.0,
        choices=[1.0, -1.0],
        help="-1 when the file's coordinate is positive in extension",
    )
    p.add_argument("--mot", metavar="OUT.mot", help="also write the kinematics as .mot")
    p.add_argument(
        "--out", required=True, help="CSV of the kinematics (one row per frame)"
    )
    p.add_argument("--plot", metavar="OUT.png", help="rotations and translations")
    p.add_argument("--strict", action="store_true", help="exit 3 if any frame fails")
    g = p.add_argument_group(
        "load (replaces the model's load when any is given; tibial frame, N and N mm)"
    )
    g.add_argument(
        "--compression-n", type=float, help="compressive force along the tibia"
    )
    g.add_argument("--drawer-n", type=float, help="anterior force on the tibia")
    g.add_argument("--varus-nmm", type=float, help="adduction (varus) moment")
    g.add_argument("--internal-nmm", type=float, help="internal-rotation moment")
    p.set_defaults(func=solve)
    lx = sub.add_parser(
        "laxity",
        parents=[parent],
        help="laxity envelope: rotation, varus-valgus and drawer under the clinical loads",
    )
    lx.add_argument("model", help="model file (.toml or .json)")
    lx.add_argument(
        "--flexion", default="0:120:15", help="START:STOP:STEP or a,b,c (deg)"
    )
    lx.add_argument("--ie-nm", type=float, default=3.0, help="+- rotation moment (N m)")
    lx.add_argument("--vv-nm", type=float, default=5.0, help="+- varus moment (N m)")
    lx.add_argument("--ap-n", type=float, default=100.0, help="+- drawer force (N)")
    lx.add_argument("--out", required=True, help="CSV of the envelope (a row per angle)")
    lx.add_argument("--strict", action="store_true", help="exit 3 if any path fails")
    lx.set_defaults(func=laxity)
    sq = sub.add_parser(
        "squat",
        parents=[parent],
        help="loaded squat: the quadriceps force that balances a body weight, per frame",
    )
    sq.add_argument("model", help="ligament model file with a patella (.toml or .json)")
    sq.add_argument("--flexion", default="0:120:2", help="START:STOP:STEP or a,b,c (deg)")
    sq.add_argument("--body-weight-n", type=float, default=700.0, help="body weight (N)")
    sq.add_argument("--legs", type=int, default=2, choices=[1, 2], help="legs loaded")
    sq.add_argument(
        "--hip-mm", type=_point, help="hip centre x,y,z in the femoral frame (mm)"
    )
    sq.add_argument(
        "--ankle-mm", type=_point, help="ankle centre x,y,z in the tibial frame (mm)"
    )
    sq.add_argument("--out", required=True, help="CSV of the squat (a row per frame)")
    sq.add_argument(
        "--strict", action="store_true", help="exit 3 if any frame is not balanced"
    )
    sq.set_defaults(func=squat)


def _point(text: str):
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        v = ()
    if len(v) != 3:
        raise argparse.ArgumentTypeError(f"expected x,y,z in mm, got {text!r}")
    return v


def _load_override(args, model):
    from condyle.model import JointLoad

    given = [
        args.compression_n,
        args.drawer_n,
        args.varus_nmm,
        args.internal_nmm,
    ]
    if all(v is None for v in given):
        return model
    c, d, v, r = (0.0 if x is None else float(x) for x in given)
    return model.replace(
        load=JointLoad(
            force_n=(d, c, 0.0),
            adduction_moment_nmm=v,
            internal_rotation_moment_nmm=r,
        )
    )


def _flexion_arg(args, table=None):
    """The --flexion argument: a range, a list, or a column of a CSV or .mot/.sto
    file; when it is not given, the load table's flexion column or 0:120:1."""

    spec = args.flexion
    if spec is None:
        if table is not None and table.flexion_deg is not None:
            return table.flexion_deg
        spec = "0:120:1"
    if Path(spec).suffix.lower() == ".csv":
        from condyle.study.inputs import StudyError, read_flexion_file

        with inputs(StudyError):
            flex, _ = read_flexion_file(
                Path(spec), args.column or "flexion_deg", None, "--flexion"
            )
        return flex
    if Path(spec).suffix.lower() in (".mot", ".sto"):
        from condyle.io.opensim import OpenSimError, read_flexion_column

        if not args.column:
            raise CliError(f"--flexion {spec}: name its flexion column with --column")
        with inputs(OpenSimError, FileNotFoundError):
            return read_flexion_column(spec, args.column, sign=args.flexion_sign)
    return parse_flexion(spec)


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


def off_fit_frames(kin, df=None) -> dict:
    """Per condyle, the flexion angles of converged ligament-mode frames whose contact
    point lies outside the plateau's fitted region (empty condyles left out); ``df``
    the table of ``kin`` when it is already made."""
    if kin.contact != "ligament":
        return {}
    df = kin.to_dataframe() if df is None else df
    out = {}
    for c in ("medial", "lateral"):
        off = df["flexion_deg"][df["converged"] & ~df[f"contact_{c}_on_fit"]]
        if len(off):
            out[c] = off.to_list()
    return out


def _print_summary(model, flex, kin, df=None) -> None:
    import numpy as np

    print(
        f"{model.name} ({model.side} knee): {len(flex)} frames, "
        f"{int(kin.converged.sum())} converged, {int(kin.stable.sum())} stable"
    )
    if kin.converged.any():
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
    for c, off in off_fit_frames(kin, df).items():
        print(
            f"  warning: the {c} contact leaves the region its plateau was fitted on "
            f"at {len(off)} frames ({off[0]:g}..{off[-1]:g} deg): the quadratic "
            f"plateau is extrapolated there; see 'contact_{c}_on_fit'"
        )


def solve(args: argparse.Namespace) -> int:
    from condyle.examples import resolve
    from condyle.model import load_model
    from condyle.solver import solve as solve_model

    with inputs():
        model = _load_override(args, load_model(resolve(args.model, "model")))
    table = None
    if args.loads:
        from condyle.model.loads import LoadTableError, read_load_table

        if any(
            v is not None
            for v in (
                args.compression_n,
                args.drawer_n,
                args.varus_nmm,
                args.internal_nmm,
            )
        ):
            raise CliError("--loads replaces the load: leave out --compression-n etc.")
        with inputs(LoadTableError):
            table = read_load_table(args.loads)
    flex = _flexion_arg(args, table)
    if table is not None and len(table) != len(flex):
        raise CliError(
            f"--loads {args.loads}: {len(table)} frames, but the flexion path has "
            f"{len(flex)}: give one load per frame"
        )
    fam = "sliding" if model.contact == "ligament" else "solver"
    with inputs(ValueError), kernels("solve", fam, small=True):
        kin = solve_model(model, flex, loads=table)
    df = kin.to_dataframe()
    out = write_csv(args.out, df)
    if args.mot:
        from condyle.io.opensim import kinematics_table, write_storage

        write_storage(args.mot, kinematics_table(kin))
        print(f"wrote {args.mot}")
    _print_summary(model, flex, kin, df)
    print(f"wrote {out}")
    if args.plot:
        from condyle.plots.kinematics import plot_kinematics
        from condyle.plots.output import figure_session, save_figure

        with figure_session():
            fig = plot_kinematics(kin, title=f"{model.name} ({model.side} knee)")
            save_figure(fig, args.plot)
        print(f"wrote {args.plot}")
    return strict_code(args.strict, not kin.converged.all())


def laxity(args: argparse.Namespace) -> int:
    from condyle.examples import resolve
    from condyle.model import load_model
    from condyle.solver import laxity_envelope

    with inputs():
        model = load_model(resolve(args.model, "model"))
    flex = parse_flexion(args.flexion)
    fam = "sliding" if model.contact == "ligament" else "solver"
    with inputs(ValueError), kernels("laxity", fam, small=True):
        env = laxity_envelope(
            model,
            flex,
            ie_moment_nm=args.ie_nm,
            vv_moment_nm=args.vv_nm,
            ap_force_n=args.ap_n,
        )
    out = write_csv(args.out, env)
    print(
        f"{model.name}: laxity at {len(flex)} angles "
        f"(+-{args.ie_nm:g} N m, +-{args.vv_nm:g} N m, +-{args.ap_n:g} N)"
    )
    for _, r in env.iterrows():
        print(
            f"  {r.flexion_deg:5.0f} deg: IE {r.ir_range_deg:5.1f} deg, VV "
            f"{r.adduction_range_deg:5.1f} deg, AP {r.drawer_range_mm:5.1f} mm"
            + ("" if r.converged else "  (a path failed here)")
        )
    print(f"wrote {out}")
    return strict_code(args.strict, not env["converged"].all())


def squat(args: argparse.Namespace) -> int:
    import warnings

    from condyle.examples import resolve
    from condyle.model import load_model
    from condyle.solver import squat as sq

    with inputs():
        model = load_model(resolve(args.model, "model"))
    flex = parse_flexion(args.flexion)
    points = {
        "hip_mm": args.hip_mm or sq.HIP_MM,
        "ankle_mm": args.ankle_mm or sq.ANKLE_MM,
    }
    with (
        inputs(ValueError),
        kernels("squat", "sliding", small=False),
        warnings.catch_warnings(record=True) as caught,
    ):
        warnings.simplefilter("always")
        res = sq.solve_squat(
            model, flex, body_weight_n=args.body_weight_n, legs=args.legs, **points
        )
    out = write_csv(args.out, res.to_dataframe())
    ok = res.balanced
    print(
        f"{model.name}: squat of {args.body_weight_n:g} N on {args.legs} leg(s), "
        f"{int(ok.sum())} of {len(flex)} frames balanced ({res.iterations} iterations)"
    )
    if ok.any():
        print(
            f"  quadriceps {res.quadriceps_force_n[ok].min():.0f} .. "
            f"{res.quadriceps_force_n[ok].max():.0f} N"
        )
    for w in caught:
        print(f"  warning: {w.message}")
    print(f"wrote {out}")
    return strict_code(args.strict, not ok.all())
