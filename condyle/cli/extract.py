"""``condyle extract``: :func:`condyle.anatomy.extract_knee` on bone meshes."""

from __future__ import annotations

import argparse

from condyle.cli._common import inputs, kernels


def add_parsers(sub, parent) -> None:
    p = sub.add_parser(
        "extract",
        parents=[parent],
        help="condyle ellipses and horn points from bone meshes or point clouds",
    )
    p.add_argument(
        "femur",
        help="distal femur: a mesh (STL, PLY, OBJ, VTP) or a point cloud (PLY without "
        "faces, XYZ, TXT, PTS, CSV with columns x, y, z [, nx, ny, nz])",
    )
    p.add_argument("tibia", help="proximal tibia: a mesh or a point cloud")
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
    p.add_argument(
        "--frames",
        default="detect",
        choices=["detect", "given"],
        help="'given': the meshes are already in the knee's femoral and tibial frames "
        "(e.g. an OpenSim JAM knee); needs --side",
    )
    p.add_argument(
        "--ligaments",
        choices=["lenhart2015"],
        help="also fit the plateaus and transfer the Lenhart 2015 ligaments by "
        "registration (for contact = 'ligament' models)",
    )
    p.add_argument("--out", required=True, help="knee geometry JSON to write")
    p.add_argument("--plot", metavar="OUT.png", help="figure of sections and plateau")
    p.set_defaults(func=extract)


def _print_record(record) -> None:
    print(f"{record.side} knee{' (side inferred)' if record.side_inferred else ''}")
    for bone, d in record.inputs.items():
        if d.get("kind") == "points":
            print(
                f"  {bone}: point cloud, {d['points_read']} points "
                f"({d['outliers_removed']} outliers removed), spacing "
                f"{d['spacing_mm']:.2f} mm, {d['density_per_mm2']:.2f} points/mm^2; "
                f"sections are {d['slab_mm']:.2f} mm slabs; normals: {d['normals']}"
            )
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
    for name, pl in record.plateaus.items():
        print(
            f"  {name:8s} plateau: curvature sagittal {pl['curvature_sagittal_per_mm']:+.4f}"
            f"/mm, frontal {pl['curvature_frontal_per_mm']:+.4f}/mm, fit RMS "
            f"{pl['rms_mm']:.2f} mm"
        )
    for bone in ("femur", "tibia"):
        r = record.registration.get(bone)
        if r:
            print(
                f"  {bone} registration ({record.registration['template']}): scale "
                f"{r['scale']:.3f}, residual {r['rms_mm']:.2f} mm RMS, "
                f"{r['p95_mm']:.2f} mm 95th percentile"
            )
    if record.ligaments:
        print(f"  {len(record.ligaments)} ligament bundles transferred")
    for note in record.notes:
        print(f"  note: {note}")


def extract(args: argparse.Namespace) -> int:
    from condyle.anatomy import AnatomyError, extract_knee

    planes = None
    if args.planes:
        planes = {"medial": args.planes[0], "lateral": args.planes[1]}
    with (
        inputs(FileNotFoundError, AnatomyError, ValueError),
        kernels("extract", "fitting", small=True),
    ):
        record, extras = extract_knee(
            args.femur,
            args.tibia,
            menisci=tuple(args.menisci) if args.menisci else None,
            side=args.side,
            plane_z_mm=planes,
            units=args.units,
            frames=args.frames,
            ligaments=args.ligaments,
            return_profiles=True,
        )
    _print_record(record)
    record.to_json(args.out)
    print(f"wrote {args.out}")
    if args.plot:
        from condyle.plots.anatomy import plot_knee_geometry
        from condyle.plots.output import figure_session, save_figure

        with figure_session():
            save_figure(plot_knee_geometry(record, extras), args.plot)
        print(f"wrote {args.plot}")
    return 0
