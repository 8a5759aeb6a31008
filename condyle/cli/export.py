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
    o.add_argument(
        "--joint",
        action="append",
        help="a joint to patch in --into (e.g. knee_r); repeat for both legs "
        "(a leg of the other side gets the solved knee's mirror image)",
    )
    o.add_argument(
        "--subject",
        nargs=2,
        metavar=("FEMUR", "TIBIA"),
        help="the solved knee's bones (meshes or point clouds): registered onto the "
        "host's bones to place condyle's frames in the host",
    )
    o.add_argument(
        "--geometry",
        action="append",
        default=[],
        metavar="DIR",
        help="where the host model's bone meshes are (besides its folder and Geometry/)",
    )
    o.add_argument(
        "--femur-frame",
        nargs=6,
        type=float,
        metavar=("X", "Y", "Z", "RX", "RY", "RZ"),
        help="condyle's femoral frame in the host's femur body: mm, then a body-fixed "
        "x-y-z rotation in degrees (with --tibia-frame; one joint)",
    )
    o.add_argument(
        "--tibia-frame",
        nargs=6,
        type=float,
        metavar=("X", "Y", "Z", "RX", "RY", "RZ"),
        help="condyle's tibial frame in the host's tibia body (as --femur-frame)",
    )
    o.add_argument(
        "--aligned",
        action="store_true",
        help="the host's knee joint frames are condyle's (e.g. the OpenSim JAM knees)",
    )
    o.add_argument(
        "--anchor",
        choices=["auto", "neutral", "absolute"],
        default="auto",
        help="neutral: keep the host's neutral pose exactly and apply condyle's motion "
        "from it (auto: for registered or extracted frames)",
    )
    o.add_argument(
        "--max-shift-mm",
        type=float,
        default=5.0,
        help="refuse a patch that moves the tibia more than this from the host's own "
        "knee at its neutral pose (default 5)",
    )
    o.add_argument("--force", action="store_true", help="write it even then")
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


def _frame_spec(args: argparse.Namespace):
    from condyle.io.osim_host import FrameSpec

    explicit = None
    if (args.femur_frame is None) != (args.tibia_frame is None):
        raise CliError("give --femur-frame and --tibia-frame together")
    if args.femur_frame is not None:
        if args.joint and len(args.joint) > 1:
            raise CliError(
                "--femur-frame/--tibia-frame place one joint's frames: give one --joint"
            )
        f, t = args.femur_frame, args.tibia_frame
        explicit = ((f[:3], f[3:]), (t[:3], t[3:]))
    return FrameSpec(
        explicit=explicit,
        subject=tuple(args.subject) if args.subject else None,
        geometry_dirs=tuple(args.geometry),
        aligned=args.aligned,
        anchor=args.anchor,
        max_shift_mm=args.max_shift_mm,
        force=args.force,
    )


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
    if not src.exists() and src.suffix.lower() not in (".csv",):
        from condyle.examples import resolve

        with inputs(FileNotFoundError):
            src = resolve(args.source, "model")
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
    spec = _frame_spec(args)
    with inputs(OpenSimError, FileNotFoundError):
        info = export_osim(
            source,
            args.out,
            side=args.side,
            into=args.into,
            joint=args.joint,
            flexion_sign=args.flexion_sign,
            frames=spec,
        )
    lo, hi = info["range_deg"]
    print(
        f"wrote {info['path']}: joint {info['joint']!r}, coordinate "
        f"{info['coordinate']!r}, {info['frames']} solved frames over {lo:g}..{hi:g} deg "
        f"({info['side']} knee)"
    )
    for pt in info.get("patches", []):
        at = ", ".join(f"{d:g} deg {v:.1f}" for d, v in pt["shift_mm_at_deg"].items())
        print(
            f"  {pt['joint']} ({pt['side']}): frames {pt['frames']}; the tibia is "
            f"{pt['neutral_shift_mm']:.2f} mm from the host's own knee at its neutral "
            f"pose ({at} mm)"
        )
        if pt["anchor"]:
            a = pt["anchor"]
            print(
                f"    anchor: condyle's femoral frame moved {a['translation_mm']:.1f} mm "
                f"and {a['rotation_deg']:.1f} deg ({a['flexion_deg']:+.1f} deg of "
                "flexion) to keep the host's neutral pose"
            )
        for bone, r in (pt["registration"] or {}).items():
            print(
                f"    {bone} registration: {r['rms_mm']:.2f} mm RMS, scale {r['scale']:.3f}"
            )
    for note in info.get("notes", []):
        print(f"  note: {note}")
    if args.mot:
        import pandas as pd

        table = kinematics_table(kin if kin is not None else pd.read_csv(src))
        write_storage(args.mot, table)
        print(f"wrote {args.mot}")
    return 0
