"""``condyle model``: build shipped models reproducibly."""

from __future__ import annotations

import argparse

from condyle.cli._common import CliError, inputs, kernels


def add_parsers(sub, parent) -> None:
    p = sub.add_parser("model", parents=[parent], help="build a shipped knee model")
    msub = p.add_subparsers(dest="model_command", metavar="MODEL", required=True)
    _lenhart_parser(msub, parent)
    g = msub.add_parser(
        "from-geometry",
        parents=[parent],
        help="a model from a knee geometry JSON (condyle extract), in either mode",
    )
    g.add_argument("geometry", help="knee geometry JSON written by condyle extract")
    g.add_argument("--contact", choices=["paper", "ligament"], default="paper")
    g.add_argument("--name", help="model name")
    g.add_argument("--out", required=True, help="model file to write (.toml or .json)")
    g.set_defaults(func=from_geometry)


def _lenhart_parser(msub, parent) -> None:
    b = msub.add_parser(
        "lenhart2015",
        parents=[parent],
        help="the ligament knee of the OpenSim JAM Lenhart 2015 model (meshes/)",
    )
    b.add_argument("--out", required=True, help="model file to write (.toml or .json)")
    b.add_argument("--meshes", help="folder with the jam_lenhart2015_R_*.ply meshes")
    b.add_argument(
        "--paths",
        choices=["wrap", "via", "straight"],
        default="wrap",
        help="wrapped bundles over the source's wrap obstacles (default), the earlier "
        "via-point stand-ins, or straight lines (fastest)",
    )
    b.add_argument("--no-itb", action="store_true", help="leave out the ITB")
    b.add_argument(
        "--hip-flexion-deg",
        type=float,
        default=0.0,
        help="the hip angle the ITB's pelvic point is held at (default 0)",
    )
    b.add_argument(
        "--femoral-cartilage-mm",
        type=float,
        default=2.0,
        help="femoral cartilage added to the subchondral condyles (default 2.0)",
    )
    b.add_argument(
        "--patella",
        action="store_true",
        help="add the source's patella: its tendon, patellofemoral ligaments, "
        "quadriceps lines and patellofemoral contact",
    )
    b.add_argument(
        "--menisci",
        action="store_true",
        help="add load-bearing menisci (wedges from a real knee's menisci whose "
        "horns slide on the plateaus, condyle.anatomy.menisci); the source has none",
    )
    b.add_argument(
        "--fixed-menisci",
        action="store_true",
        help="menisci fixed to the tibia instead (implies --menisci)",
    )
    b.add_argument(
        "--meniscus-roots-n-per-mm",
        type=float,
        help="each horn's stiffness on the plateau, N/mm (implies --menisci; default "
        "condyle.model.wedges.DEFAULT_ROOT_STIFFNESS_N_PER_MM, fitted to Vedi 1999)",
    )
    b.add_argument(
        "--quadriceps-n",
        type=float,
        help="the quadriceps force that holds the patella, N (default: the passive "
        "tone condyle.model.patella.DEFAULT_QUADRICEPS_FORCE_N)",
    )
    b.add_argument(
        "--patch-mm",
        type=float,
        default=0.0,
        help="the patch contact at this sample spacing, mm (0.25-5; default 0: the "
        "point contact)",
    )
    b.add_argument(
        "--own-surfaces",
        action="store_true",
        help="the patch contact on the knee's own surfaces: the tibial cartilage as "
        "spline height fields and the femur's mesh plus its cartilage (1 mm samples "
        "unless --patch-mm)",
    )
    b.set_defaults(func=lenhart2015)


def from_geometry(args: argparse.Namespace) -> int:
    from condyle.anatomy import load_knee_geometry
    from condyle.model import model_from_geometry, save_model

    with inputs(), kernels("model", "fitting", small=True):
        geo = load_knee_geometry(args.geometry)
        m = model_from_geometry(geo, contact=args.contact, name=args.name)
    save_model(m, args.out)
    print(f"{m.side} knee, contact = {m.contact!r}; wrote {args.out}")
    return 0


def lenhart2015(args: argparse.Namespace) -> int:
    from condyle.anatomy.lenhart_model import build_lenhart_model
    from condyle.model import save_model
    from condyle.model.patella import DEFAULT_QUADRICEPS_FORCE_N
    from condyle.model.wedges import DEFAULT_ROOT_STIFFNESS_N_PER_MM

    quad = DEFAULT_QUADRICEPS_FORCE_N if args.quadriceps_n is None else args.quadriceps_n
    roots = args.meniscus_roots_n_per_mm
    if roots is None:
        roots = DEFAULT_ROOT_STIFFNESS_N_PER_MM
    elif args.fixed_menisci:
        raise CliError(
            "--meniscus-roots-n-per-mm is for mobile menisci, not --fixed-menisci"
        )

    with inputs(), kernels("model", "fitting", small=True):
        m = build_lenhart_model(
            args.meshes,
            wrap={"wrap": True, "via": "via", "straight": False}[args.paths],
            itb=not args.no_itb,
            hip_flexion_deg=args.hip_flexion_deg,
            femoral_cartilage_mm=args.femoral_cartilage_mm,
            patella=args.patella,
            quadriceps_force_n=quad,
            menisci=(
                args.menisci
                or args.fixed_menisci
                or args.meniscus_roots_n_per_mm is not None
            ),
            mobile_menisci=not args.fixed_menisci,
            meniscus_root_stiffness_n_per_mm=roots,
            patch_spacing_mm=args.patch_mm,
            own_surfaces=args.own_surfaces,
        )
    save_model(m, args.out)
    for k, pl in m.plateaus.items():
        spline = (
            f"; spline surface RMS {pl.surface_rms_mm:.3f} mm" if pl.has_surface else ""
        )
        print(
            f"{k} plateau: sagittal curvature {pl.curvature_sagittal_per_mm:+.4f}/mm, "
            f"frontal {pl.curvature_frontal_per_mm:+.4f}/mm, fit RMS {pl.rms_mm:.2f} mm"
            + spline
        )
    if m.cartilage.patch_spacing_mm > 0:
        own = m.cartilage.has_femoral_surface
        femur = (
            "the femur's own surface ("
            + " + ".join(str(len(s)) for s in m.cartilage.femoral_samples_mm)
            + " samples)"
            if own
            else "the condyle ellipsoids"
        )
        print(f"patch contact: {m.cartilage.patch_spacing_mm:g} mm samples of {femur}")
    if m.patella is not None:
        print(
            f"patella: {len(m.patella.bundles)} bundles, {len(m.patella.quadriceps)} "
            f"quadriceps lines at {m.patella.quadriceps_force_n:g} N, "
            f"{len(m.patella.femoral_points_mm)} femoral surface points, surface fit "
            f"RMS {m.patella.surface_rms_mm:.2f} mm"
        )
    for k, w in m.wedges.items():
        roots = (
            f", mobile on roots of {w.root_stiffness_n_per_mm:g} N/mm"
            if w.mobile
            else ", fixed"
        )
        print(
            f"{k} meniscus: {len(w.points)} surface points, E {w.modulus_mpa:g} MPa"
            + roots
        )
    print(f"{len(m.ligaments)} ligament bundles; wrote {args.out}")
    return 0
