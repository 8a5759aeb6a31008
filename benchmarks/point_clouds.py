"""Point clouds in: every shipped knee sampled as clouds, extracted, compared with its
mesh extraction.

Clouds are made from each shipped knee's meshes, seeded, and written to files (PLY;
the base case also as CSV), then extracted through ``extract_knee`` from the files
like a user's. Conditions:

* ``base``: half the mesh vertices, 0.2 mm Gaussian noise (PLY and CSV), over seeds;
* ``noise 0.5``: the same with 0.5 mm noise;
* ``uneven 10x``: points sampled from the surface at the density of half the
  vertices, ten times denser on the lateral half of the femur and tibia;
* ``hole``: the base cloud without a 6 mm radius patch of the medial posterior
  condyle (centred on the profile's point at 90 deg);
* ``outliers 2%``: the base cloud plus 2% points 1-10 mm off the surface (random
  directions from random surface points);
* ``articular only``: femur points within 40 mm of its distal end, tibia points within
  15 mm of its top: detected frames must be refused with the reason; with the clouds
  placed in the mesh-detected frames, ``frames="given"`` extracts them.

Measures against the mesh extraction of the same knee
(:func:`condyle.anatomy.compare.compare_knees`): the largest distance between the two
ellipses along the articular arc, over both condyles, in each extraction's own femoral
frame (what a model uses) and in a common frame (the shape alone); the sagittal-plane
shift; the horn points' shift (own tibial frames); the plateau surface RMS (ligament
extraction only); the time per knee (reading, cleaning and extraction of both clouds). Then severity sweeps on
knee A (noise, density, hole radius, outlier share): the worst level that passes
(own-frame arc <= 0.3 mm, plane <= 1 mm) and the first refused. Last: knee A as a
ligament knee from clouds (base condition) against the one from meshes, passive,
internal rotation at every 10 deg.

Last line: ``base_arc_own_mm=... base_arc_common_mm=... base_plane_mm=... ligament_ir_max_deg=...``.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from condyle.anatomy import extract_knee, load_mesh
from condyle.anatomy.compare import compare_knees
from condyle.geometry import Ellipse
from condyle.geometry.frames import RigidTransform

ROOT = Path(__file__).resolve().parents[1]
MESHES = ROOT / "meshes"
KNEES = {
    "knee A": ("mskt_kneeA_R_femur_bone.ply", "mskt_kneeA_R_tibia_bone.ply", {}),
    "GIAS mean": (
        "gias_LLP26mean_L_distal_femur.ply",
        "gias_LLP26mean_L_proximal_tibia.ply",
        {},
    ),
    "Lenhart 2015": (
        "jam_lenhart2015_R_femur_subchondral.ply",
        "jam_lenhart2015_R_tibia_bone.ply",
        {"frames": "given", "side": "right"},
    ),
    "myo-sim": ("myosim_r_femur.ply", "myosim_r_tibia.ply", {}),
}


# ------------------------------------------------------------------ clouds
def _vertices(m, frac, noise, rng):
    v = m.vertices_mm
    idx = np.sort(rng.choice(len(v), max(1, int(frac * len(v))), replace=False))
    return v[idx] + rng.normal(0.0, noise, (len(idx), 3))


def _surface(m, n, rng):
    import trimesh

    tm = trimesh.Trimesh(m.vertices_mm, m.faces, process=False)
    pts, _ = trimesh.sample.sample_surface(tm, int(n), seed=int(rng.integers(2**31)))
    return np.asarray(pts)


def _lateral_side(bone_local_z, side):
    return bone_local_z > 0 if side == "right" else bone_local_z < 0


def _write_ply(path: Path, p: np.ndarray) -> None:
    with path.open("w") as f:
        f.write(
            "ply\nformat ascii 1.0\n"
            f"element vertex {len(p)}\nproperty float x\nproperty float y\n"
            "property float z\nend_header\n"
        )
        np.savetxt(f, p, fmt="%.5f")


def _write_csv(path: Path, p: np.ndarray) -> None:
    np.savetxt(path, p, delimiter=",", header="x_mm,y_mm,z_mm", comments="", fmt="%.5f")


# ------------------------------------------------------------------ runs
class Knee:
    """A shipped knee: its meshes, their extraction (the reference) and frames."""

    def __init__(self, name: str, ligaments: bool = False) -> None:
        f, t, self.kw = KNEES[name]
        self.name = name
        self.fm, self.tm = load_mesh(MESHES / f), load_mesh(MESHES / t)
        self.lig = {"ligaments": "lenhart2015"} if ligaments else {}
        self.error = None
        try:
            self.geo = extract_knee(self.fm, self.tm, **self.kw, **self.lig)
        except ValueError as exc:
            self.geo, self.error = None, str(exc)

    def frames(self):
        return (
            RigidTransform.from_matrix(self.geo.femur_frame),
            RigidTransform.from_matrix(self.geo.tibia_frame),
        )


def extract_files(femur: Path, tibia: Path, **kw):
    t = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        g = extract_knee(femur, tibia, **kw)
    return g, time.perf_counter() - t


def condition_clouds(knee: Knee, cond: str, rng, level=None):
    """(femur points, tibia points, extraction keywords) of one condition."""
    fm, tm = knee.fm, knee.tm
    kw = dict(knee.kw)
    if cond in ("base", "noise", "fraction"):
        noise = level if cond == "noise" else 0.2
        frac = level if cond == "fraction" else 0.5
        return _vertices(fm, frac, noise, rng), _vertices(tm, frac, noise, rng), kw
    if cond == "uneven":
        out = []
        for m, frame in zip((fm, tm), knee.frames(), strict=True):
            n0 = 0.5 * len(m.vertices_mm)
            dense = _surface(m, 10 * n0, rng)
            lat = _lateral_side(frame.apply(dense)[:, 2], knee.geo.side)
            base = _surface(m, n0, rng)
            keep = ~_lateral_side(frame.apply(base)[:, 2], knee.geo.side)
            p = np.concatenate([base[keep], dense[lat]])
            out.append(p + rng.normal(0.0, 0.2, p.shape))
        return out[0], out[1], kw
    if cond in ("hole", "outliers"):
        f = _vertices(fm, 0.5, 0.2, rng)
        t = _vertices(tm, 0.5, 0.2, rng)
        if cond == "hole":
            c = knee.geo.condyles["medial"]
            e = Ellipse(
                xc=c.xc_mm,
                yc=c.yc_mm,
                a=c.a_mm,
                b=c.b_mm,
                theta=math.radians(c.theta_deg),
            )
            cen = np.asarray(c.circle_centre_mm)
            # the profile point at 90 deg (posterior): on the ray from the centre
            tt = np.linspace(0, 2 * math.pi, 3600)
            p2 = e.points(tt)
            d = p2 - cen
            k = int(np.argmin(np.abs(np.degrees(np.arctan2(-d[:, 0], -d[:, 1])) - 90)))
            centre = knee.frames()[0].inverse().apply(np.r_[p2[k], c.plane_z_mm])
            f = f[np.linalg.norm(f - centre, axis=1) > (level or 6.0)]
        else:
            share = level or 0.02
            for i, p in enumerate((f, t)):
                n = int(share * len(p))
                src = p[rng.integers(0, len(p), n)]
                d = rng.normal(size=(n, 3))
                d /= np.linalg.norm(d, axis=1, keepdims=True)
                extra = src + d * rng.uniform(1.0, 10.0, (n, 1))
                if i == 0:
                    f = np.concatenate([p, extra])
                else:
                    t = np.concatenate([p, extra])
        return f, t, kw
    if cond == "articular":
        ff, tf = knee.frames()
        f = _vertices(fm, 0.5, 0.2, rng)
        t = _vertices(tm, 0.5, 0.2, rng)
        fl, tl = ff.apply(f), tf.apply(t)
        return (
            f[fl[:, 1] < fl[:, 1].min() + 40.0],
            t[tl[:, 1] > tl[:, 1].max() - 15.0],
            kw,
        )
    raise ValueError(cond)


def run_case(knee: Knee, cond: str, work: Path, seed: int, level=None, fmt="ply"):
    rng = np.random.default_rng(seed)
    f, t, kw = condition_clouds(knee, cond, rng, level)
    write = _write_ply if fmt == "ply" else _write_csv
    pf, pt = work / f"femur.{fmt}", work / f"tibia.{fmt}"
    write(pf, f)
    write(pt, t)
    try:
        g, dt = extract_files(pf, pt, **kw, **knee.lig)
    except (ValueError, FileNotFoundError) as exc:
        return {"refused": str(exc).replace(str(work) + "/", "")}
    return {
        **compare_knees(knee.geo, g),
        "s": dt,
        "slab_mm": g.inputs["femur"]["slab_mm"],
    }


def _fmt(r: dict) -> str:
    if "refused" in r:
        return "refused: " + r["refused"][:100]
    return (
        f"arc own {r['arc_own_mm']:.3f}  common {r['arc_common_mm']:.3f}  plane "
        f"{r['plane_mm']:.3f}  horns {r['horn_mm']:.3f}  plateau "
        f"{r['plateau_rms_mm']:.3f} mm  slab {r['slab_mm']:.2f} mm  {r['s']:.2f} s"
    )


def articular_given(knee: Knee, work: Path, seed: int) -> dict:
    """The articular-only clouds, placed in the mesh-detected frames, extracted with
    ``frames="given"``; compared in those frames."""
    rng = np.random.default_rng(seed)
    f, t, _ = condition_clouds(knee, "articular", rng)
    ff, tf = knee.frames()
    pf, pt = work / "femur_given.ply", work / "tibia_given.ply"
    _write_ply(pf, ff.apply(f))
    _write_ply(pt, tf.apply(t))
    try:
        g, dt = extract_files(pf, pt, frames="given", side=knee.geo.side)
    except ValueError as exc:
        return {"refused": str(exc)}
    # the given frames are the mesh-detected ones: compare in them
    ref = extract_knee(
        knee.fm.transformed(ff.rotation, ff.translation),
        knee.tm.transformed(tf.rotation, tf.translation),
        frames="given",
        side=knee.geo.side,
    )
    return {**compare_knees(ref, g), "s": dt, "slab_mm": g.inputs["femur"]["slab_mm"]}


def sweep(knee: Knee, work: Path, seeds: int) -> list[str]:
    """Severity sweeps: the worst passing level and the first refused."""
    lines = []
    axes = {
        "noise": ("noise SD (mm)", [0.2, 0.3, 0.5, 0.7, 1.0, 1.5]),
        "fraction": ("share of the vertices", [1.0, 0.5, 0.35, 0.25, 0.125]),
        "hole": ("hole radius (mm)", [4.0, 6.0, 8.0, 10.0, 15.0]),
        "outliers": ("outlier share", [0.02, 0.05, 0.1, 0.2, 0.3]),
    }
    for cond, (label, levels) in axes.items():
        worst_pass, first_refused = None, None
        for lv in levels:
            rs = [run_case(knee, cond, work, s, lv) for s in range(seeds)]
            refused = [r for r in rs if "refused" in r]
            ok = [r for r in rs if "refused" not in r]
            med = (
                {
                    k: float(np.median([r[k] for r in ok]))
                    for k in ("arc_own_mm", "plane_mm")
                }
                if ok
                else {}
            )
            passes = (
                ok and not refused and med["arc_own_mm"] <= 0.3 and med["plane_mm"] <= 1
            )
            note = (
                f"{len(refused)}/{seeds} refused"
                + (f" ({refused[0]['refused'][:90]})" if refused else "")
                + (
                    f"; median arc own {med['arc_own_mm']:.3f} mm, plane "
                    f"{med['plane_mm']:.3f} mm"
                    if ok
                    else ""
                )
            )
            lines.append(
                f"  {label:22s} {lv:7.4g}: {'pass' if passes else 'FAIL'}  {note}"
            )
            if passes:
                worst_pass = lv
            if refused and first_refused is None:
                first_refused = lv
        lines.append(
            f"  -> {cond}: worst level that passes {worst_pass}, first refused "
            f"{first_refused}"
        )
    return lines


def ligament_comparison(work: Path, seed: int, quiet: bool = False) -> float:
    """Knee A as a ligament knee from clouds (base condition) and from meshes: the
    largest internal-rotation difference at 0, 10, ..., 120 deg (passive)."""
    from condyle.model import model_from_geometry
    from condyle.solver import solve

    knee = Knee("knee A", ligaments=True)
    rng = np.random.default_rng(seed)
    f, t, _ = condition_clouds(knee, "base", rng)
    pf, pt = work / "femur_lig.ply", work / "tibia_lig.ply"
    _write_ply(pf, f)
    _write_ply(pt, t)
    gc, dt = extract_files(pf, pt, ligaments="lenhart2015")
    flex = np.arange(0.0, 121.0, 10.0)
    km = solve(model_from_geometry(knee.geo, contact="ligament"), flex)
    kc = solve(model_from_geometry(gc, contact="ligament"), flex)
    d = kc.internal_rotation_deg - km.internal_rotation_deg
    if quiet:
        return float(np.abs(d).max())
    print(f"knee A ligament knee from clouds (extraction with registration {dt:.1f} s):")
    print("  flexion  IR mesh  IR cloud   diff (deg)   adduction diff")
    for i, fl in enumerate(flex):
        print(
            f"  {fl:7.0f} {km.internal_rotation_deg[i]:8.2f} {kc.internal_rotation_deg[i]:9.2f} "
            f"{d[i]:+9.2f}   {kc.adduction_deg[i] - km.adduction_deg[i]:+9.2f}"
        )
    r = compare_knees(knee.geo, gc)
    print(
        f"  plateau surface RMS {r['plateau_rms_mm']:.3f} mm; {_fmt({**r, 's': dt, 'slab_mm': gc.inputs['femur']['slab_mm']})}"
    )
    reg_m, reg_c = knee.geo.registration, gc.registration
    for b in ("femur", "tibia"):
        print(
            f"  {b} registration: mesh {reg_m[b]['rms_mm']:.2f} mm RMS (scale "
            f"{reg_m[b]['scale']:.3f}), cloud {reg_c[b]['rms_mm']:.2f} mm (scale "
            f"{reg_c[b]['scale']:.3f})"
        )
    return float(np.abs(d).max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5, help="seeds per condition")
    ap.add_argument("--quick", action="store_true", help="no sweeps, no ligament knee")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="condyle-clouds-"))
    base_rows = []
    for name in KNEES:
        knee = Knee(name)
        print(f"\n{name}:")
        if knee.geo is None:
            print(f"  no mesh reference (the mesh extraction fails: {knee.error})")
            r = run_case(knee, "base", work, 0)
            print(f"  base cloud: {_fmt(r) if 'refused' in r else 'extracted'}")
            continue
        rs = [run_case(knee, "base", work, s) for s in range(args.seeds)]
        rc = run_case(knee, "base", work, 0, fmt="csv")
        ok = [r for r in rs if "refused" not in r]
        for key in ("arc_own_mm", "arc_common_mm", "plane_mm", "horn_mm"):
            vals = [r[key] for r in ok]
            print(
                f"  base ({len(ok)}/{len(rs)} extracted) {key:14s} median "
                f"{np.median(vals):.3f}  worst {np.max(vals):.3f}"
            )
        print(f"  base, time per knee: median {np.median([r['s'] for r in ok]):.2f} s")
        print(f"  base as CSV (seed 0): {_fmt(rc)}")
        if name != "Lenhart 2015":
            base_rows += ok
        for cond, label in (
            ("noise", "noise 0.5"),
            ("uneven", "uneven 10x"),
            ("hole", "hole (6 mm)"),
            ("outliers", "outliers 2%"),
            ("articular", "articular only"),
        ):
            if name == "Lenhart 2015" and cond == "articular":
                continue  # its femur is the articular surface already (frames given)
            if cond == "uneven" and name == "Lenhart 2015":
                pass
            r = run_case(knee, cond, work, 0, 0.5 if cond == "noise" else None)
            print(f"  {label:15s} {_fmt(r)}")
            if cond == "articular" and name != "Lenhart 2015":
                print(f"  {'  frames given':15s} {_fmt(articular_given(knee, work, 0))}")
    lig = math.nan
    if not args.quick:
        print("\nseverity sweeps, knee A (median over seeds):")
        for line in sweep(Knee("knee A"), work, max(3, args.seeds // 2)):
            print(line)
        print()
        lig = ligament_comparison(work, 0)
        others = [ligament_comparison(work, s, quiet=True) for s in (1, 2)]
        print(
            "  largest IR difference, seeds 0, 1, 2: "
            + ", ".join(f"{v:.2f}" for v in (lig, *others))
            + " deg"
        )
        lig = max(lig, *others)
    own = float(np.median([r["arc_own_mm"] for r in base_rows]))
    common = float(np.median([r["arc_common_mm"] for r in base_rows]))
    plane = float(np.max([r["plane_mm"] for r in base_rows]))
    print(
        f"base_arc_own_mm={own:.3f} base_arc_common_mm={common:.3f} "
        f"base_plane_mm={plane:.3f} ligament_ir_max_deg={lig:.2f}"
    )


if __name__ == "__main__":
    main()
