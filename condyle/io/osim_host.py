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
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from condyle.geometry.frames import RigidTransform, rot_x, rot_y, rot_z

__all__ = [
    "HostFrames",
    "HostJoint",
    "frames_from_bones",
    "frames_from_subject",
    "read_host_joint",
    "zxy_angles",
]

MAX_SHIFT_MM = 5.0
# OpenSim's generic bones are faceted (132-456 vertices per bone): a subject's real bone
# registers onto them with 1.3-3.6 mm RMS, 5-11 mm at the 95th percentile (the
# template-on-subject limits of condyle.anatomy.register are 2 and 4.5 mm)
HOST_MAX_RMS_MM = 4.0
HOST_MAX_P95_MM = 12.0


class HostError(ValueError):
    """A host model, joint or frame this module cannot use (the message says why)."""


def _floats(text: str | None, n: int | None = None) -> np.ndarray:
    v = np.array([float(x) for x in (text or "").split()], float)
    if n is not None and v.size != n:
        raise HostError(f"expected {n} numbers, got {text!r}")
    return v


def orientation_xyz(angles_rad) -> np.ndarray:
    """OpenSim's frame orientation: body-fixed x-y-z rotations (radians)."""
    a = np.asarray(angles_rad, float)
    return rot_x(a[0]) @ rot_y(a[1]) @ rot_z(a[2])


def zxy_angles(r: np.ndarray) -> tuple[float, float, float]:
    """(a, b, c) with ``r = Rz(a) Rx(b) Ry(c)`` (b in (-90, 90) degrees)."""
    b = math.asin(max(-1.0, min(1.0, r[2, 1])))
    a = math.atan2(-r[0, 1], r[1, 1])
    c = math.atan2(-r[2, 0], r[2, 2])
    return a, b, c


def pose(translation_mm, rotation_xyz_deg) -> RigidTransform:
    """A frame given as x y z (mm) and a body-fixed x-y-z rotation (degrees): the
    transform from that frame's coordinates into its body's."""
    return RigidTransform(
        orientation_xyz(np.radians(rotation_xyz_deg)), np.asarray(translation_mm, float)
    )


# ------------------------------------------------------------------ functions
def _eval_function(el: ET.Element | None, x: float) -> float:
    """Value of an OpenSim Function element (the ``function`` child of a TransformAxis,
    or the function element itself) at ``x``."""
    if el is None:
        return 0.0
    if el.tag == "function" or el.tag == "TransformAxis":
        kids = [
            k
            for k in el
            if isinstance(k.tag, str) and k.tag not in ("coordinates", "axis")
        ]
        return _eval_function(kids[0] if kids else None, x)
    tag = el.tag
    if tag == "Constant":
        return float(el.findtext("value") or 0.0)
    if tag == "LinearFunction":
        a, b = _floats(el.findtext("coefficients"), 2)
        return float(a * x + b)
    if tag == "PolynomialFunction":
        c = _floats(el.findtext("coefficients"))
        return float(np.polyval(c, x))
    if tag in ("SimmSpline", "NaturalCubicSpline", "GCVSpline"):
        from scipy.interpolate import CubicSpline

        xs, ys = _floats(el.findtext("x")), _floats(el.findtext("y"))
        if len(xs) < 2:
            return float(ys[0]) if len(ys) else 0.0
        if len(xs) == 2:
            return float(np.interp(x, xs, ys))
        return float(CubicSpline(xs, ys, bc_type="natural", extrapolate=True)(x))
    if tag == "PiecewiseLinearFunction":
        return float(np.interp(x, _floats(el.findtext("x")), _floats(el.findtext("y"))))
    if tag == "MultiplierFunction":
        scale = float(el.findtext("scale") or 1.0)
        inner = el.find("function")
        if inner is None:
            inner = next(
                (k for k in el if isinstance(k.tag, str) and k.tag != "scale"), None
            )
        return scale * _eval_function(inner, x)
    raise HostError(f"OpenSim function {tag!r} is not supported in a knee transform")


# ------------------------------------------------------------------ the host joint
@dataclass(frozen=True)
class HostJoint:
    """A host model's knee joint: its element, coordinate and frames (mm).

    ``parent_in_body`` / ``child_in_body`` map the joint's parent and child frames'
    coordinates into the femur and tibia bodies' (identity when the sockets are the
    bodies themselves).
    """

    element: ET.Element
    name: str
    coordinate: str
    parent_body: str
    child_body: str
    parent_in_body: RigidTransform
    child_in_body: RigidTransform
    default_q: float
    range_q: tuple[float, float] | None
    geometry: dict = field(default_factory=dict)

    def transform(self, q: float) -> RigidTransform:
        """The host's own joint: the child frame in the parent frame at ``q`` (mm)."""
        if self.element.tag == "PinJoint":  # a rotation about the frames' common z
            return RigidTransform(rot_z(q), np.zeros(3))
        return spatial_transform(
            self.element.find("SpatialTransform"), self.coordinate, q
        )

    def tibia_in_femur(self, joint_transform: RigidTransform) -> RigidTransform:
        """The child body's frame in the parent body's, for a joint transform."""
        return self.parent_in_body @ joint_transform @ self.child_in_body.inverse()


def spatial_transform(st: ET.Element | None, coordinate: str, q: float) -> RigidTransform:
    """Evaluate a CustomJoint's SpatialTransform at coordinate value ``q``: rotations
    body-fixed in the order rotation1-3, translations along the parent frame's axes
    (metres in the file, mm here)."""
    if st is None:
        raise HostError("the joint has no SpatialTransform")
    axes = {ta.get("name"): ta for ta in st.findall("TransformAxis")}
    r = np.eye(3)
    t = np.zeros(3)
    for i in (1, 2, 3):
        ta = axes.get(f"rotation{i}")
        if ta is None:
            continue
        ax = _floats(ta.findtext("axis"), 3)
        ax = ax / np.linalg.norm(ax)
        ang = _axis_value(ta, coordinate, q)
        r = r @ _axis_angle(ax, ang)
    for i in (1, 2, 3):
        ta = axes.get(f"translation{i}")
        if ta is None:
            continue
        ax = _floats(ta.findtext("axis"), 3)
        t = t + 1000.0 * _axis_value(ta, coordinate, q) * ax / np.linalg.norm(ax)
    return RigidTransform(r, t)


def _axis_value(ta: ET.Element, coordinate: str, q: float) -> float:
    coords = (ta.findtext("coordinates") or "").split()
    if not coords:
        return _eval_function(ta, 0.0)
    if coords != [coordinate]:
        raise HostError(
            f"transform axis {ta.get('name')!r} depends on {coords}, not only on the "
            f"knee coordinate {coordinate!r}"
        )
    return _eval_function(ta, q)


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def _body_name(path: str) -> str:
    return path.rstrip("/").split("/")[-1]


def _frame(joint: ET.Element, socket: str, bodies: set[str]):
    """(body name, frame-in-body transform) of a joint socket: a body, or an offset
    frame owned by the joint (or by another component, found by name)."""
    name = _body_name(socket)
    if name in bodies:
        return name, RigidTransform.identity()
    for pof in joint.iter("PhysicalOffsetFrame"):
        if pof.get("name") == name:
            parent = _body_name(pof.findtext("socket_parent") or "")
            t = 1000.0 * _floats(pof.findtext("translation") or "0 0 0", 3)
            o = _floats(pof.findtext("orientation") or "0 0 0", 3)
            if parent not in bodies:
                raise HostError(
                    f"frame {name!r} is attached to {parent!r}, not to a body; nested "
                    "offset frames are not supported"
                )
            return parent, RigidTransform(orientation_xyz(o), t)
    raise HostError(
        f"socket {socket!r} is neither a body nor an offset frame of the joint"
    )


def read_host_joint(tree: ET.ElementTree, joint: str) -> HostJoint:
    """The named CustomJoint of a parsed .osim (:class:`HostJoint`)."""
    root = tree.getroot()
    bodies = {b.get("name"): b for b in root.iter("Body")}
    bodies["ground"] = (
        root.find(".//Ground")
        if root.find(".//Ground") is not None
        else ET.Element("Ground")
    )
    el = None
    joints = [
        j for j in root.iter() if isinstance(j.tag, str) and j.tag.endswith("Joint")
    ]
    for j in joints:
        if j.get("name") == joint:
            el = j
    if el is None:
        names = [j.get("name") for j in joints if j.get("name")]
        raise HostError(f"no joint named {joint!r} (joints: {names})")
    if el.tag not in ("CustomJoint", "PinJoint"):
        raise HostError(
            f"{joint!r} is a {el.tag}; a CustomJoint or a PinJoint (one coordinate) can "
            "be patched"
        )
    coords = el.findall("coordinates/Coordinate")
    if len(coords) != 1:
        raise HostError(
            f"{joint!r} has {len(coords)} coordinates; a knee patched with one solved "
            "flexion path needs exactly one"
        )
    c = coords[0]
    pf = el.findtext("socket_parent_frame") or el.findtext("socket_parent") or ""
    cf = el.findtext("socket_child_frame") or el.findtext("socket_child") or ""
    pb, p_in = _frame(el, pf, set(bodies))
    cb, c_in = _frame(el, cf, set(bodies))
    rng = c.findtext("range")
    geometry = {}
    for b in (pb, cb):
        files = [m.findtext("mesh_file") for m in bodies[b].iter("Mesh")]
        scales = [
            _floats(m.findtext("scale_factors") or "1 1 1", 3)
            for m in bodies[b].iter("Mesh")
        ]
        geometry[b] = list(zip([f for f in files if f], scales, strict=False))
    return HostJoint(
        element=el,
        name=joint,
        coordinate=c.get("name"),
        parent_body=pb,
        child_body=cb,
        parent_in_body=p_in,
        child_in_body=c_in,
        default_q=float(c.findtext("default_value") or 0.0),
        range_q=tuple(_floats(rng, 2)) if rng else None,
        geometry=geometry,
    )


# ------------------------------------------------------------------ host frames
@dataclass(frozen=True)
class HostFrames:
    """condyle's femoral and tibial frames in the host's femur and tibia bodies:
    transforms from condyle-frame coordinates into body coordinates (mm), the scale of
    the solved translations, and how they were found."""

    femur: RigidTransform
    tibia: RigidTransform
    how: str
    scale: float = 1.0
    details: dict = field(default_factory=dict)


def frames_from_bones(femur_mesh, tibia_mesh, side: str) -> HostFrames:
    """condyle's frames extracted from the host's own bone meshes (in body
    coordinates, mm); :class:`HostError` when the bones are too coarse."""
    from condyle.anatomy import AnatomyError, extract_knee

    try:
        g = extract_knee(femur_mesh, tibia_mesh, side=side)
    except (AnatomyError, ValueError) as exc:
        raise HostError(f"the host's bones cannot be extracted ({exc})") from None
    return HostFrames(
        femur=RigidTransform.from_matrix(g.femur_frame).inverse(),
        tibia=RigidTransform.from_matrix(g.tibia_frame).inverse(),
        how="extracted from the host's bone meshes",
    )


def _surface(mesh) -> np.ndarray:
    from condyle.anatomy.lenhart import _surface_sample

    if mesh.faces is None:
        return mesh.vertices_mm
    return _surface_sample(mesh.vertices_mm, mesh.faces, min_points=30000)


def frames_from_subject(
    subject_femur,
    subject_tibia,
    host_femur,
    host_tibia,
    side: str,
    femur_guess: RigidTransform,
    tibia_guess: RigidTransform,
) -> HostFrames:
    """condyle's frames carried onto the host's bones by registering the subject's
    bones (meshes or point clouds, in their own coordinates) onto them. ``*_guess``:
    rough frames in the host bodies to start from (the host's knee centre, axes of the
    body), see :func:`guess_frames`."""
    from condyle.anatomy import AnatomyError, extract_knee
    from condyle.anatomy.register import register_points

    try:
        g = extract_knee(subject_femur, subject_tibia)
        if g.side != side:  # the other leg: the subject's mirror image
            subject_femur, subject_tibia = (
                _mirrored(subject_femur),
                _mirrored(subject_tibia),
            )
            g = extract_knee(subject_femur, subject_tibia, side=side)
    except (AnatomyError, ValueError) as exc:
        raise HostError(f"the subject's bones cannot be extracted ({exc})") from None
    out, regs = {}, {}
    for bone, sub, host, frame, guess, keep in (
        ("femur", subject_femur, host_femur, g.femur_frame, femur_guess, (-70.0, 50.0)),
        ("tibia", subject_tibia, host_tibia, g.tibia_frame, tibia_guess, (-50.0, 20.0)),
    ):
        ff = RigidTransform.from_matrix(frame)
        src = ff.apply(sub.vertices_mm)  # subject points in condyle's frame
        src = src[(src[:, 1] > keep[0]) & (src[:, 1] < keep[1])]
        src = src[:: max(1, len(src) // 2000)]
        dst_all = _surface(host)
        local = guess.inverse().apply(dst_all)  # the host bone about the guessed frame
        near = (local[:, 1] > 1.5 * keep[0]) & (local[:, 1] < 1.5 * keep[1])
        dst = dst_all[near]
        # start: condyle's frame at the guess (axes of the guess), at the ratio of
        # the two bones' mediolateral extents; a rigid stage, then a similarity one
        pre = guess.rotation
        s0 = float(np.ptp(local[near][:, 2]) / max(np.ptp(src[:, 2]), 1e-9))
        rigid = register_points(
            src @ pre.T,
            dst,
            initial_scale=s0,
            initial_translation_mm=guess.translation,
            name=f"subject {bone} onto the host's",
            scale_free=False,
            max_iter=100,
            require_convergence=False,
        )
        reg = register_points(
            src @ pre.T,
            dst,
            initial_scale=s0,
            initial_translation_mm=rigid.translation_mm,
            rotation=rigid.rotation,
            name=f"subject {bone} onto the host's",
        )
        if not (reg.rms_mm <= HOST_MAX_RMS_MM and reg.p95_mm <= HOST_MAX_P95_MM):
            raise HostError(
                f"the subject's {bone} registers onto the host's with {reg.rms_mm:.2f} mm "
                f"RMS, {reg.p95_mm:.2f} mm at the 95th percentile (limits "
                f"{HOST_MAX_RMS_MM:g} and {HOST_MAX_P95_MM:g} mm): the bones do not "
                "match (another bone, or a side or unit mismatch?)"
            )
        rot = _on_shaft(reg.rotation @ pre, host, bone)
        out[bone] = RigidTransform(rot, reg.translation_mm)
        regs[bone] = reg.summary()
    scale = 0.5 * (regs["femur"]["scale"] + regs["tibia"]["scale"])
    return HostFrames(
        femur=out["femur"],
        tibia=out["tibia"],
        how="the subject's bones registered onto the host's",
        scale=scale,
        details={"registration": regs},
    )


def _shaft_axis(mesh, bone: str) -> np.ndarray | None:
    """The host bone's shaft direction (towards proximal, body coordinates): the line
    through the centroids of 10 mm slabs 60-250 mm from the knee end (OpenSim bodies
    are y up); None when the bone is shorter than that."""
    v = mesh.vertices_mm
    y = v[:, 1]
    if bone == "femur":
        lo, hi = y.min() + 60.0, min(y.min() + 250.0, y.max() - 20.0)
    else:
        lo, hi = max(y.max() - 250.0, y.min() + 20.0), y.max() - 60.0
    if hi - lo < 60.0:
        return None
    cents = []
    for h in np.arange(lo, hi, 10.0):
        s = v[(y >= h) & (y < h + 10.0)]
        if len(s) >= 3:
            cents.append(s.mean(axis=0))
    if len(cents) < 4:
        return None
    c = np.array(cents)
    d = np.linalg.svd(c - c.mean(axis=0), full_matrices=False)[2][0]
    return d if d[1] > 0 else -d


def _on_shaft(rot: np.ndarray, mesh, bone: str) -> np.ndarray:
    """A registered frame's axes with y put on the host bone's shaft (:func:`_shaft_axis`)
    and z made orthogonal to it: the distal femur and proximal tibia alone leave the
    registration free to turn about the flexion axis (the condyles are nearly round
    about it), by 14-22 degrees on OpenSim's generic bones."""
    y = _shaft_axis(mesh, bone)
    if y is None:
        return rot
    z = rot[:, 2] - (rot[:, 2] @ y) * y
    z /= np.linalg.norm(z)
    return np.column_stack([np.cross(y, z), y, z])


def _mirrored(bone):
    """A bone's mirror image (z -> -z; a mesh's faces turned to keep them outward)."""
    m = np.array([1.0, 1.0, -1.0])
    if bone.faces is None:
        from condyle.anatomy import points_from_arrays

        return points_from_arrays(bone.vertices_mm * m, bone.normals * m, units="mm")
    from condyle.anatomy import mesh_from_arrays

    return mesh_from_arrays(bone.vertices_mm * m, bone.faces[:, ::-1], units="mm")


def guess_frames(femur, tibia) -> tuple[RigidTransform, RigidTransform]:
    """Rough condyle frames in the host's bodies, from their bone meshes (OpenSim
    bodies are x anterior, y up, z right): the body axes; the femoral origin 20 mm
    above the middle of the femur's distal 15 mm (about the flexion-facet centres),
    the tibial one 2 mm below the middle of the tibia's top 10 mm (the plateau)."""
    f = femur.vertices_mm
    lo = f[:, 1].min()
    d = f[f[:, 1] < lo + 15.0]
    t = tibia.vertices_mm
    hi = t[:, 1].max()
    u = t[t[:, 1] > hi - 10.0]
    return (
        RigidTransform(np.eye(3), np.array([d[:, 0].mean(), lo + 20.0, d[:, 2].mean()])),
        RigidTransform(np.eye(3), np.array([u[:, 0].mean(), hi - 2.0, u[:, 2].mean()])),
    )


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
