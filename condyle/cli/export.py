"""``condyle export opensim``: a solved knee as an OpenSim joint (and its motion)."""

from __future__ import annotations

import argparse

from condyle.cli._common import CliError, inputs, kernels


def add_parsers(sub, parent) -> None:
    p = sub.add_parser("export", parents=[parent], help="files for other tools")
    esub = p.add_subparsers(dest="export_command", metavar="FORMAT", required=True)
    o = esub.add_parser(
        "opensim",
        parents=[parent],
        help="the solved knee as an OpenSim CustomJoint (.osim), optionally its .mot",
    )
    o.add_argument("source", help="kinematics CSV (condyle solve --out) or a model file")
    o.add_argument("--out", required=True, help=".osim file to write")
    o.add_argument(
        "--flexion", default="0:120:1", help="for a model file: the range to solve (deg)"
    )
    o.add_argument("--into", metavar="MODEL.osim", help="patch this model's knee joint")
    o.add_argument("--joint", help="the joint to replace in --into (e.g. knee_r)")
    o.add_argument(
        "--flexion-sign",
        type=float,
        default=1.0,
        choices=[1.0, -1.0],
        help="-1 when the coordinate's positive direction is extension",
    )
    o.add_argument("--side", choices=["right", "left"], help="default: from the source")
    o.add_argument("--mot", metavar="OUT.mot", help="also write the solved motion")
    o.set_defaults(func=export_opensim)


def export_opensim(args: argparse.Namespace) -> int:
    from pathlib import Path

    from condyle.io.opensim import (
        OpenSimError,
        export_osim,
        kinematics_table,
        write_storage,
    )

    src = Path(args.source)
    kin = None
    if src.suffix.lower() in (".toml", ".json"):
        from condyle.cli.solve import parse_flexion
        from condyle.model import load_model
        from condyle.solver import solve

        with inputs():
            model = load_model(src)
        fam = "sliding" if model.contact == "ligament" else "solver"
        with inputs(ValueError), kernels("export", fam, small=True):
            kin = solve(model, parse_flexion(args.flexion))
        source = kin
    elif src.suffix.lower() == ".csv":
        source = src
    else:
        raise CliError(f"{src}: give a kinematics CSV or a model file (.toml, .json)")
    with inputs(OpenSimError, FileNotFoundError):
        info = export_osim(
            source,
            args.out,
            side=args.side,
            into=args.into,
            joint=args.joint,
            flexion_sign=args.flexion_sign,
        )
    lo, hi = info["range_deg"]
    print(
        f"wrote {info['path']}: joint {info['joint']!r}, coordinate "
        f"{info['coordinate']!r}, {info['frames']} solved frames over {lo:g}..{hi:g} deg "
        f"({info['side']} knee)"
    )
    for note in info.get("notes", []):
        print(f"  note: {note}")
    if args.mot:
        import pandas as pd

        table = kinematics_table(kin if kin is not None else pd.read_csv(src))
        write_storage(args.mot, table)
        print(f"wrote {args.mot}")
    return 0
