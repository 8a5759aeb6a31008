"""A solved knee patched into the OpenSim models people run, checked with OpenSim.

Knee A (paper mode and ligament mode, 0-120 deg in 2-deg steps) is patched into the
knees of gait2392 (``knee_r``, ``knee_l``), Rajagopal 2016 and RajagopalLaiUhlrich
2023 (``walker_knee_r``, ``walker_knee_l``), both legs in one call, with the host's
frames found by registering knee A's bones onto the host's
(:mod:`condyle.io.osim_host`, anchored at the host's neutral pose). For each patched
model, with the OpenSim API:

* it loads (``initSystem``);
* at 0, 30, 60 and 90 deg: the distance of the tibia body's origin in the femur
  body's frame from where the host's own joint puts it, and the same for condyle's
  tibial-frame origin (the middle of the plateau) carried on the host's tibia;
* at every solved frame: the pose of condyle's tibial frame in its femoral frame
  (both attached to the host's bodies) against condyle's solution (rotation angle
  in deg, translation in mm, scaled as exported);
* the rotations of the knee frames (``Rz(a) Rx(b) Ry(c)`` of the child frame in the
  parent, about condyle's femoral axes there) against the exported ones at the solved
  frames;
* a short motion (0-90 deg and back in 2 s, the host's coordinate) run through an
  ``AnalyzeTool`` with ``BodyKinematics``.

Needs ``opensim`` and a checkout of opensim-org/opensim-models (``--models DIR``; the
models and their ``Geometry`` are read from it). Last line: ``worst_frame_pose_deg=...
worst_frame_pose_mm=... tibia_origin_mm_at_90=...``.
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

import numpy as np

from condyle.geometry.frames import jcs_rotation
from condyle.io.opensim import export_osim
from condyle.io.osim_host import FrameSpec, patched_transforms, zxy_angles
from condyle.model import load_model
from condyle.solver import solve

ROOT = Path(__file__).resolve().parents[1]
SUBJECT = (
    ROOT / "meshes" / "mskt_kneeA_R_femur_bone.ply",
    ROOT / "meshes" / "mskt_kneeA_R_tibia_bone.ply",
)
HOSTS = (
    ("gait2392", "Models/Gait2392_Simbody/gait2392_thelen2003muscle.osim", "knee", -1.0),
    ("Rajagopal 2016", "Models/Rajagopal/Rajagopal2016.osim", "walker_knee", 1.0),
    (
        "RajagopalLaiUhlrich 2023",
        "Models/Rajagopal/RajagopalLaiUhlrich2023.osim",
        "walker_knee",
        1.0,
    ),
)


def _mat(t):
    r = np.array([[t.R().get(i, j) for j in range(3)] for i in range(3)])
    return r, np.array([t.p().get(i) for i in range(3)])


def _rel(frame_a, frame_b, state):
    ra, pa = _mat(frame_a.getTransformInGround(state))
    rb, pb = _mat(frame_b.getTransformInGround(state))
    return ra.T @ rb, 1000.0 * ra.T @ (pb - pa)


def _angle(r1, r2) -> float:
    c = np.clip((np.trace(r1.T @ r2) - 1.0) / 2.0, -1.0, 1.0)
    return math.degrees(math.acos(c))


def _attach(osim, model, body, frame, name):
    """An offset frame on ``body`` at condyle's frame (a RigidTransform, mm)."""
    r, t = frame.rotation, frame.translation / 1000.0
    rot = osim.Rotation(osim.Mat33(*r.ravel()))
    tf = osim.Transform(rot, osim.Vec3(*t))
    pof = osim.PhysicalOffsetFrame(name, model.getBodySet().get(body), tf)
    model.addComponent(pof)
    return pof


def check_patch(osim, path, original, patch, kin, sign, side):
    hj, hf = patch["host"], patch["host_frames"]
    m0 = osim.Model(str(original))
    s0 = m0.initSystem()
    model = osim.Model(str(path))
    fem = _attach(osim, model, hj.parent_body, hf.femur, f"condyle_F_{hj.name}")
    tib = _attach(osim, model, hj.child_body, hf.tibia, f"condyle_T_{hj.name}")
    state = model.initSystem()
    coord = model.getCoordinateSet().get(hj.coordinate)
    c0 = m0.getCoordinateSet().get(hj.coordinate)
    joint = model.getJointSet().get(hj.name)
    fb, tb = model.getBodySet().get(hj.parent_body), model.getBodySet().get(hj.child_body)
    f0, t0 = m0.getBodySet().get(hj.parent_body), m0.getBodySet().get(hj.child_body)
    out = {"origin": {}, "plateau": {}}
    for deg in (0.0, 30.0, 60.0, 90.0):
        q = math.radians(deg) / sign
        coord.setValue(state, q, False)
        c0.setValue(s0, q, False)
        model.realizePosition(state)
        m0.realizePosition(s0)
        _, p_new = _rel(fb, tb, state)
        r_old, p_old = _rel(f0, t0, s0)
        out["origin"][deg] = float(np.linalg.norm(p_new - p_old))
        plate_new = _rel(fb, tib, state)[1]
        plate_old = p_old + r_old @ hf.tibia.translation
        out["plateau"][deg] = float(np.linalg.norm(plate_new - plate_old))
    worst_a = worst_t = worst_sec = 0.0
    mz = np.array([1.0, 1.0, -1.0 if side != kin.side else 1.0])
    curves = {
        "adduction_deg": kin.adduction_deg,
        "internal_rotation_deg": kin.internal_rotation_deg,
        **{
            k: kin.translation_mm[:, i] * mz[i]
            for i, k in enumerate(("tx_mm", "ty_mm", "tz_mm"))
        },
    }
    _, vals, basis = patched_transforms(hj, hf, side, kin.flexion_deg, curves)
    for i, fl in enumerate(kin.flexion_deg):
        coord.setValue(state, math.radians(fl) / sign, False)
        model.realizePosition(state)
        r, t = _rel(fem, tib, state)
        rc = jcs_rotation(
            math.radians(fl),
            math.radians(kin.adduction_deg[i]),
            math.radians(kin.internal_rotation_deg[i]),
            side,
        )
        worst_a = max(worst_a, _angle(rc, r))
        tc = hf.scale * kin.translation_mm[i] * mz
        worst_t = max(worst_t, float(np.abs(t - tc).max()))
        rj, _ = _rel(joint.getParentFrame(), joint.getChildFrame(), state)
        read = np.array(zxy_angles(basis.T @ rj @ basis))
        exported = np.array([vals["a"][i], vals["b"][i], vals["c"][i]])
        d = (read - exported + np.pi) % (2 * np.pi) - np.pi
        worst_sec = max(worst_sec, float(np.degrees(np.abs(d).max())))
    out["pose_deg"], out["pose_mm"], out["secondary_deg"] = worst_a, worst_t, worst_sec
    return out


def run_motion(osim, path, coord_names, sign, work):
    """A 2-s flexion there and back through an AnalyzeTool with BodyKinematics."""
    t = np.linspace(0.0, 2.0, 41)
    flex = 90.0 * np.sin(np.pi * t / 2.0)
    lines = [
        "motion",
        "version=1",
        f"nRows={len(t)}",
        f"nColumns={1 + len(coord_names)}",
        "inDegrees=yes",
        "endheader",
        "\t".join(["time", *coord_names]),
    ]
    lines += [
        "\t".join([f"{a:.6f}"] + [f"{b / sign:.6f}"] * len(coord_names))
        for a, b in zip(t, flex, strict=True)
    ]
    work.mkdir(parents=True, exist_ok=True)
    mot = work / "motion.mot"
    mot.write_text("\n".join(lines) + "\n")
    model = osim.Model(str(path))
    bk = osim.BodyKinematics()
    bk.setModel(model)
    model.addAnalysis(bk)
    state = model.initSystem()
    tool = osim.AnalyzeTool()
    tool.setModel(model)
    tool.setName("condyle_motion")
    tool.setCoordinatesFileName(str(mot))
    tool.setInitialTime(0.0)
    tool.setFinalTime(2.0)
    tool.setResultsDir(str(work / "analyze"))
    tool.loadStatesFromFile(state)
    ok = tool.run()
    files = sorted((work / "analyze").glob("*BodyKinematics_pos*"))
    return bool(ok) and bool(files)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", required=True, help="an opensim-models checkout")
    args = ap.parse_args()
    import opensim as osim

    root = Path(args.models)
    work = Path(tempfile.mkdtemp(prefix="condyle-hosts-"))
    flex = np.arange(0.0, 121.0, 2.0)
    worst = {"deg": 0.0, "mm": 0.0, "origin90": 0.0}
    for label, model_file in (
        ("knee A, paper mode", "knee_a.toml"),
        ("knee A, ligament mode", "knee_a_ligament.toml"),
    ):
        kin = solve(load_model(ROOT / "studies" / "models" / model_file), flex)
        print(f"\n{label}:")
        for host, rel, jbase, sign in HOSTS:
            src = root / rel
            joints = [f"{jbase}_r", f"{jbase}_l"]
            out = work / f"{host.replace(' ', '_')}_{model_file}.osim"
            spec = FrameSpec(subject=SUBJECT, geometry_dirs=(root / "Geometry",))
            info = export_osim(
                kin, out, into=src, joint=joints, flexion_sign=sign, frames=spec
            )
            osim.Model(str(out)).initSystem()  # loads
            for p in info["patches"]:
                side = p["side"]
                r = check_patch(osim, out, src, p, kin, sign, side)
                a = p["anchor"] or {}
                reg = p["registration"] or {}
                print(
                    f"  {host:25s} {p['joint']:14s} loads; frames {p['frames']}; "
                    f"registration RMS femur {reg.get('femur', {}).get('rms_mm', math.nan):.2f}"
                    f" tibia {reg.get('tibia', {}).get('rms_mm', math.nan):.2f} mm, scale "
                    f"{p['translation_scale']:.3f}; anchor moved F by "
                    f"{a.get('translation_mm', 0):.1f} mm, {a.get('flexion_deg', 0):+.1f} deg"
                )
                print(
                    "      tibia origin off the host's (mm) at 0/30/60/90: "
                    + " / ".join(f"{r['origin'][d]:.1f}" for d in (0.0, 30.0, 60.0, 90.0))
                    + "; plateau centre: "
                    + " / ".join(
                        f"{r['plateau'][d]:.1f}" for d in (0.0, 30.0, 60.0, 90.0)
                    )
                    + f"; condyle pose at the solved frames: {r['pose_deg']:.2e} deg, "
                    f"{r['pose_mm']:.2e} mm; knee-frame rotations vs exported "
                    f"{r['secondary_deg']:.2e} deg"
                )
                worst["deg"] = max(worst["deg"], r["pose_deg"])
                worst["mm"] = max(worst["mm"], r["pose_mm"])
                worst["origin90"] = max(worst["origin90"], r["origin"][90.0])
            coords = [p["coordinate"] for p in info["patches"]]
            ran = run_motion(osim, out, coords, sign, work / host.replace(" ", "_"))
            print(
                f"  {host:25s} both legs: AnalyzeTool/BodyKinematics on a 2-s motion: "
                f"{'ran' if ran else 'FAILED'}"
            )
    print(
        f"worst_frame_pose_deg={worst['deg']:.2e} worst_frame_pose_mm={worst['mm']:.2e} "
        f"tibia_origin_mm_at_90={worst['origin90']:.1f}"
    )


if __name__ == "__main__":
    main()
