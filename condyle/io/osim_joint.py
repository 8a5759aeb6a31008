"""Reading a host OpenSim model's knee joint: its CustomJoint's spatial transform as a
function of the knee coordinate (OpenSim's constant, linear, polynomial, spline and
multiplier functions), and its frames in the femur and tibia bodies
(:mod:`condyle.io.osim_host` patches it)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

from condyle.geometry.frames import RigidTransform, rot_x, rot_y, rot_z

__all__ = [
    "HostError",
    "HostJoint",
    "orientation_xyz",
    "read_host_joint",
    "spatial_transform",
    "zxy_angles",
]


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
