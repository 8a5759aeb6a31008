"""A solved knee patched into a user's OpenSim model: the host's knee frames matched.

An OpenSim knee joint moves its child frame ``C`` (on the tibia body) in its parent
frame ``P`` (on the femur body). condyle solves the pose ``X_FT(theta)`` of its tibial
frame ``T`` in its femoral frame ``F`` (anatomical frames: x anterior, y proximal, z
right). In a user's model the joint's frames are not condyle's: in gait2392 the femur's
origin is the hip, so the knee's translations carry the femur's length; in Rajagopal
2016 the joint frames are rotated to put x on the flexion axis. So the patched joint is

    X_PC(theta) = X_PF  X_FT(theta)  X_TC

where ``X_PF`` places condyle's femoral frame in the host's parent frame and ``X_TC``
the host's child frame in condyle's tibial frame. Where those come from
(:class:`HostFrames`), in this order:

* **explicit**: the femoral and tibial frames in the host's femur and tibia bodies
  (``--femur-frame``, ``--tibia-frame``: x y z in mm, then a body-fixed x-y-z rotation
  in degrees, as OpenSim writes orientations);
* **subject**: the subject's bone meshes (the ones the solved knee was extracted from)
  registered onto the host's bones (:func:`condyle.anatomy.register.register_points`:
  trimmed ICP, rigid then similarity, started from the ends of the host's bones),
  which carries condyle's frames onto the host's bones; the frames' long axes are then
  put on the host bones' shafts (the knee ends alone leave a registration free to turn
  about the flexion axis); the solved translations are scaled by the mean of the two
  registrations' scales (the host's bones are not the subject's);
* **bones**: the host's own bone meshes (its ``Geometry`` ``.vtp`` files) extracted
  with condyle's pipeline, where they are fine enough (OpenSim's generic bones of
  132-456 vertices are not: then a registration or explicit frames are needed);
* **aligned**: the host's joint frames are condyle's (the OpenSim JAM knees).

The rotation of ``X_PC`` is written as ``Rz(a) Rx(b) Ry(c)`` (body-fixed; condyle's own
layout) about condyle's femoral axes expressed in the parent frame (so that ``a``
carries the flexion, whichever axis the host's frames put it on), its translation along
the parent frame's axes, all as ``SimmSpline`` functions of the host's knee coordinate through the solved
frames (exact there). The host's coordinate (name, range, clamping, locking), joint
name, sockets and offset frames are kept; every other element of the file is left as
parsed. A patch that moves the tibia more than ``max_shift_mm`` from where the host's
own joint puts it at the host's neutral pose is refused unless forced (with aligned
frames on a model whose frames are not condyle's, that is centimetres).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from condyle.geometry.frames import RigidTransform
from condyle.io.osim_frames import (
    HostFrames,
    frames_from_bones,
    frames_from_subject,
    guess_frames,
)
from condyle.io.osim_joint import (
    HostError,
    HostJoint,
    orientation_xyz,
    pose,
    read_host_joint,
    spatial_transform,
    zxy_angles,
)

__all__ = [
    "FrameSpec",
    "HostError",
    "HostFrames",
    "HostJoint",
    "frames_from_bones",
    "frames_from_subject",
    "orientation_xyz",
    "patch_joint",
    "read_host_joint",
    "spatial_transform",
    "zxy_angles",
]

MAX_SHIFT_MM = 5.0


# ------------------------------------------------------------------ the patch
def patched_transforms(
    hj: HostJoint, frames: HostFrames, side: str, flex_deg, curves
) -> tuple[np.ndarray, dict, np.ndarray]:
    """The new joint at the solved frames: ``X_PC`` of the module docstring as
    (a, b, c) with ``R_PC = B Rz(a) Rx(b) Ry(c) B^T`` and its translation (radians,
    metres), and the basis ``B``: condyle's femoral axes in the parent frame, so that
    ``a`` carries the flexion and ``b``, ``c`` stay small (a host's frames may put its
    flexion axis anywhere: Rajagopal's on x, where fixed z-x-y axes would lock at 90
    degrees)."""
    from condyle.geometry.frames import jcs_rotation

    pf = hj.parent_in_body.inverse() @ frames.femur  # F in P
    ct = frames.tibia.inverse() @ hj.child_in_body  # C in T
    basis = pf.rotation
    vals = {k: [] for k in ("a", "b", "c", "tx", "ty", "tz")}
    for i, fl in enumerate(flex_deg):
        r = jcs_rotation(
            math.radians(fl),
            math.radians(curves["adduction_deg"][i]),
            math.radians(curves["internal_rotation_deg"][i]),
            side,
        )
        t = frames.scale * np.array(
            [curves["tx_mm"][i], curves["ty_mm"][i], curves["tz_mm"][i]]
        )
        x = pf @ RigidTransform(r, t) @ ct
        a, b, c = zxy_angles(basis.T @ x.rotation @ basis)
        for k, v in zip(("a", "b", "c"), (a, b, c), strict=True):
            vals[k].append(v)
        for k, v in zip(("tx", "ty", "tz"), x.translation / 1000.0, strict=True):
            vals[k].append(v)
    out = {k: np.asarray(v) for k, v in vals.items()}
    for k in ("a", "b", "c"):
        out[k] = np.unwrap(out[k])
    return np.radians(np.asarray(flex_deg, float)), out, basis


def solved_pose(side: str, flex_deg, curves, at_deg: float, scale: float = 1.0):
    """condyle's pose ``X_FT`` at flexion ``at_deg`` (natural cubic splines through the
    solved frames, as the exported joint; translations times ``scale``)."""
    from scipy.interpolate import CubicSpline

    from condyle.geometry.frames import jcs_rotation

    def at(k):
        return float(CubicSpline(flex_deg, curves[k], bc_type="natural")(at_deg))

    r = jcs_rotation(
        math.radians(at_deg),
        math.radians(at("adduction_deg")),
        math.radians(at("internal_rotation_deg")),
        side,
    )
    return RigidTransform(r, scale * np.array([at("tx_mm"), at("ty_mm"), at("tz_mm")]))


def anchor_at_neutral(
    hj: HostJoint, frames: HostFrames, side: str, flex_deg, curves, flexion_sign: float
) -> tuple[HostFrames, dict]:
    """Frames whose femoral frame is moved so that condyle's pose at the host's neutral
    coordinate value puts the tibia exactly where the host's own joint does: the host's
    neutral posture, and condyle's motion from it. Returns the frames and the move
    (how far the host's neutral posture is from condyle's at that flexion)."""
    q0 = float(np.clip(hj.default_q, *(hj.range_q or (-np.inf, np.inf))))
    th0 = math.degrees(q0 * flexion_sign)
    if not flex_deg[0] - 1e-9 <= th0 <= flex_deg[-1] + 1e-9:
        raise HostError(
            f"the host's neutral {hj.coordinate} = {q0:g} is {th0:g} deg of flexion, "
            f"outside the solved {flex_deg[0]:g}..{flex_deg[-1]:g} deg: solve a range "
            "that holds it, or pass anchor='absolute'"
        )
    x0 = solved_pose(side, flex_deg, curves, th0, frames.scale)
    host = hj.tibia_in_femur(hj.transform(q0))  # tibia body in femur body
    femur = host @ frames.tibia @ x0.inverse()  # F' so that F' X_FT(th0) T^-1 = host
    move = frames.femur.inverse() @ femur
    c = np.clip((np.trace(move.rotation) - 1.0) / 2.0, -1.0, 1.0)
    info = {
        "translation_mm": float(np.linalg.norm(move.translation)),
        "rotation_deg": math.degrees(math.acos(c)),
        "flexion_deg": math.degrees(zxy_angles(move.rotation)[0]),
    }
    out = HostFrames(
        femur=femur,
        tibia=frames.tibia,
        how=frames.how + ", anchored at the host's neutral pose",
        scale=frames.scale,
        details={**frames.details, "anchor": info},
    )
    return out, info


def shift_report(hj: HostJoint, new_transform: ET.Element, qs) -> dict[float, float]:
    """Distance (mm) between the tibia body's origin in the femur body under the
    host's own joint and under the patched SpatialTransform, at coordinate values
    ``qs``."""
    out = {}
    for q in qs:
        old = hj.tibia_in_femur(hj.transform(q)).translation
        new = hj.tibia_in_femur(
            spatial_transform(new_transform, hj.coordinate, q)
        ).translation
        out[float(q)] = float(np.linalg.norm(new - old))
    return out


def load_host_bones(model_path: Path, hj: HostJoint, geometry_dirs=()):
    """The host's femur and tibia meshes (the first mesh of each body, scaled, mm),
    searched next to the model, in its ``Geometry`` folder and in ``geometry_dirs``."""
    from condyle.anatomy import load_mesh, mesh_from_arrays

    out = []
    for body in (hj.parent_body, hj.child_body):
        items = hj.geometry.get(body) or []
        if not items:
            raise HostError(f"body {body!r} names no mesh geometry")
        fname, scale = items[0]
        cands = [model_path.parent / fname, model_path.parent / "Geometry" / fname]
        cands += [Path(d) / fname for d in geometry_dirs]
        found = next((c for c in cands if c.is_file()), None)
        if found is None:
            raise HostError(
                f"the geometry {fname!r} of body {body!r} is not found (looked in "
                f"{', '.join(str(c.parent) for c in cands)})"
            )
        m = load_mesh(found, units="m")
        out.append(
            mesh_from_arrays(
                m.vertices_mm * scale, m.faces, units="mm", source=str(found)
            )
        )
    return out[0], out[1]


# ------------------------------------------------------------------ XML
def sub(parent, tag, text=None, **attrs):
    """A child element (with text)."""
    e = ET.SubElement(parent, tag, attrs)
    if text is not None:
        e.text = text
    return e


def vec(v) -> str:
    """Numbers as OpenSim writes them (12 significant digits)."""
    return " ".join(f"{x:.12g}" for x in v)


def spline(parent, x, y) -> None:
    """A ``SimmSpline`` function through (x, y)."""
    s = sub(sub(parent, "function"), "SimmSpline")
    sub(s, "x", vec(x))
    sub(s, "y", vec(y))


def linear(parent, slope) -> None:
    """A ``LinearFunction`` (slope, 0)."""
    lf = sub(sub(parent, "function"), "LinearFunction")
    sub(lf, "coefficients", f"{slope:.12g} 0")


def new_spatial_transform(
    coord: str, q, vals: dict, basis: np.ndarray | None = None
) -> ET.Element:
    """The patched joint's SpatialTransform: rotations about the basis's z, x and y
    (:func:`patched_transforms`; the parent frame's by default), then translations
    along the parent frame's x, y, z, each a spline of the coordinate through the
    knots."""
    b = np.eye(3) if basis is None else np.asarray(basis, float)
    st = ET.Element("SpatialTransform")
    order = np.argsort(q)
    qs = np.asarray(q)[order]
    for name, key, axis in (
        ("rotation1", "a", b[:, 2]),
        ("rotation2", "b", b[:, 0]),
        ("rotation3", "c", b[:, 1]),
        ("translation1", "tx", (1, 0, 0)),
        ("translation2", "ty", (0, 1, 0)),
        ("translation3", "tz", (0, 0, 1)),
    ):
        ta = sub(st, "TransformAxis", name=name)
        sub(ta, "coordinates", coord)
        sub(ta, "axis", vec(axis))
        spline(ta, qs, vals[key][order])
    return st


@dataclass(frozen=True)
class FrameSpec:
    """How to place condyle's frames in a host (module docstring): ``explicit``
    ((femur pose, tibia pose) as :func:`pose` arguments), ``subject`` (the subject's
    femur and tibia: paths or bones), ``geometry_dirs`` to look for the host's bone
    meshes in, ``aligned`` to accept the host's joint frames as condyle's.
    ``anchor``: ``"neutral"`` moves the femoral frame so that the host's neutral pose
    is kept exactly and condyle's motion is applied from it
    (:func:`anchor_at_neutral`), ``"absolute"`` uses the frames as found; ``"auto"``
    anchors frames found by registration or from the host's bones (their absolute
    placement is as uncertain as the generic bones are coarse: several millimetres),
    not given or aligned ones."""

    explicit: tuple | None = None
    subject: tuple | None = None
    geometry_dirs: tuple = ()
    aligned: bool = False
    anchor: str = "auto"
    max_shift_mm: float = MAX_SHIFT_MM
    force: bool = False


def resolve_frames(
    spec: FrameSpec, model_path: Path, hj: HostJoint, side: str
) -> tuple[HostFrames, list[str]]:
    """The host frames by the first rule of the module docstring that applies, and
    notes on the rules that did not."""
    notes: list[str] = []
    if spec.explicit is not None:
        (ft, fr), (tt, tr) = spec.explicit
        return HostFrames(pose(ft, fr), pose(tt, tr), "given (explicit frames)"), notes
    if spec.aligned:
        return (
            HostFrames(hj.parent_in_body, hj.child_in_body, "the host's joint frames"),
            notes,
        )
    bones = None
    try:
        bones = load_host_bones(model_path, hj, spec.geometry_dirs)
    except (HostError, ValueError, FileNotFoundError) as exc:
        notes.append(f"host bones: {exc}")
    if spec.subject is not None:
        from condyle.anatomy.bone import BoneSurface, load_bone

        if bones is None:
            raise HostError(
                "registering the subject's bones needs the host's bone meshes: "
                + "; ".join(notes)
            )
        sf, st = (b if isinstance(b, BoneSurface) else load_bone(b) for b in spec.subject)
        gf, gt = guess_frames(bones[0], bones[1])
        return frames_from_subject(sf, st, bones[0], bones[1], side, gf, gt), notes
    if bones is not None:
        try:
            return frames_from_bones(bones[0], bones[1], side), notes
        except HostError as exc:
            notes.append(str(exc))
    return (
        HostFrames(hj.parent_in_body, hj.child_in_body, "the host's joint frames"),
        notes,
    )


def patch_joint(
    tree: ET.ElementTree,
    model_path: Path,
    joint: str,
    side: str,
    flex_deg,
    curves: dict,
    flexion_sign: float,
    spec: FrameSpec,
) -> dict:
    """Replace the SpatialTransform of ``joint`` in ``tree`` by the solved knee's in
    the host's frames; returns a summary (frames used, shifts at the host's neutral
    pose and at 0/30/60/90 deg, notes). Refuses a shift over ``spec.max_shift_mm`` at
    the neutral pose unless ``spec.force``."""
    hj = read_host_joint(tree, joint)
    frames, notes = resolve_frames(spec, model_path, hj, side)
    if spec.anchor not in ("auto", "neutral", "absolute"):
        raise HostError(
            f"anchor must be 'auto', 'neutral' or 'absolute', got {spec.anchor!r}"
        )
    anchor = None
    found = frames.how.startswith(("the subject", "extracted"))
    if spec.anchor == "neutral" or (spec.anchor == "auto" and found):
        frames, anchor = anchor_at_neutral(
            hj, frames, side, flex_deg, curves, flexion_sign
        )
    x, vals, basis = patched_transforms(hj, frames, side, flex_deg, curves)
    q = x / flexion_sign
    st_new = new_spatial_transform(hj.coordinate, q, vals, basis)
    element = hj.element
    if element.tag == "PinJoint":  # becomes a CustomJoint with the same parts
        element = _as_custom_joint(tree, element)
    old = element.find("SpatialTransform")
    q0 = float(np.clip(hj.default_q, *(hj.range_q or (-np.inf, np.inf))))
    neutral = shift_report(hj, st_new, [q0])[q0]
    checks = shift_report(hj, st_new, np.radians([0.0, 30.0, 60.0, 90.0]) / flexion_sign)
    if neutral > spec.max_shift_mm and not spec.force:
        raise HostError(
            f"{joint}: the patched knee puts the tibia {neutral:.1f} mm from where the "
            f"model's own joint does at its neutral pose ({hj.coordinate} = {q0:g}), "
            f"more than {spec.max_shift_mm:g} mm; frames: {frames.how}"
            + (f" ({'; '.join(notes)})" if notes else "")
            + ". Give the subject's bones (--subject FEMUR TIBIA) or the frames "
            "(--femur-frame, --tibia-frame), or --force"
        )
    depth = _depth(tree.getroot(), element) + 1
    ET.indent(st_new, space="\t", level=depth)
    if old is not None:
        st_new.tail = old.tail
        idx = list(element).index(old)
        element.remove(old)
        element.insert(idx, st_new)
    else:
        st_new.tail = element[-1].tail if len(element) else None
        element.append(st_new)
    lo, hi = float(np.min(q)), float(np.max(q))
    if hj.range_q is not None and (
        hj.range_q[0] < lo - 1e-9 or hj.range_q[1] > hi + 1e-9
    ):
        notes.append(
            f"the model's {hj.coordinate} range ({hj.range_q[0]:g}..{hj.range_q[1]:g} "
            f"rad) is wider than the solved one ({lo:g}..{hi:g} rad): kept, and the "
            "splines extrapolate beyond the solved frames"
        )
    return {
        "joint": joint,
        "coordinate": hj.coordinate,
        "side": side,
        "frames": frames.how,
        "translation_scale": frames.scale,
        "neutral_shift_mm": neutral,
        "shift_mm_at_deg": {
            round(math.degrees(k * flexion_sign)): v for k, v in checks.items()
        },
        "registration": frames.details.get("registration"),
        "anchor": anchor,
        "notes": notes,
        "host": hj,
        "host_frames": frames,
    }


def _as_custom_joint(tree: ET.ElementTree, pin: ET.Element) -> ET.Element:
    """Replace a PinJoint by a CustomJoint of the same name, sockets, coordinate and
    frames (its SpatialTransform is added by the caller)."""
    parent = next(p for p in tree.getroot().iter() if pin in list(p))
    cj = ET.Element("CustomJoint", pin.attrib)
    cj.text, cj.tail = pin.text, pin.tail
    for child in list(pin):
        cj.append(child)
    idx = list(parent).index(pin)
    parent.remove(pin)
    parent.insert(idx, cj)
    return cj


def _depth(root, target) -> int:
    """Depth of ``target`` below ``root`` (0 for the root)."""
    stack = [(root, 0)]
    while stack:
        el, d = stack.pop()
        if el is target:
            return d
        stack.extend((c, d + 1) for c in el)
    return 0
