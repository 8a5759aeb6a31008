"""Patching a solved knee into a host model whose knee frames are not condyle's: small
host models built here, with frames offset and rotated by known transforms."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from condyle._paths import repo_root
from condyle.geometry.frames import RigidTransform, jcs_from_rotation, jcs_rotation
from condyle.io.opensim import OpenSimError, export_osim
from condyle.io.osim_host import (
    FrameSpec,
    orientation_xyz,
    read_host_joint,
    spatial_transform,
)
from condyle.model import load_model
from condyle.solver import solve

ROOT = repo_root()
# condyle's frames in the host's bodies (mm, body-fixed x-y-z degrees), and the host's
# joint frames in its bodies: all different, as in a user's model
FEMUR_FRAME = ((3.0, -402.0, -1.5), (2.0, -3.0, 4.0))
TIBIA_FRAME = ((-6.0, -21.0, 2.5), (-1.0, 5.0, -2.0))
PARENT_OFFSET = ((-8.0, -407.0, -2.7), (-94.0, 82.9, 90.0))
CHILD_OFFSET = ((-8.0, -3.5, -1.5), (-94.0, 82.9, 90.0))


def _host_xml(path, joints=("knee_r",), pin=False):
    """A host model: pelvis, femur and tibia bodies per leg, the knee a CustomJoint
    (rotation about the offset frames' x as in the Rajagopal knee, and a translation
    spline) or a PinJoint, between offset frames."""

    def pose_xml(parent, name, body, pose):
        t, r = pose
        return (
            f'<PhysicalOffsetFrame name="{name}"><socket_parent>/bodyset/{body}'
            f"</socket_parent><translation>{' '.join(str(v / 1000) for v in t)}"
            f"</translation><orientation>{' '.join(str(math.radians(v)) for v in r)}"
            "</orientation></PhysicalOffsetFrame>"
        )

    bodies, js = [], []
    for j in joints:
        s = j[-1]
        bodies += [
            f'<Body name="femur_{s}"><mass>9</mass><mass_center>0 0 0</mass_center>'
            "<inertia>0.1 0.1 0.1 0 0 0</inertia></Body>",
            f'<Body name="tibia_{s}"><mass>3</mass><mass_center>0 0 0</mass_center>'
            "<inertia>0.05 0.05 0.05 0 0 0</inertia></Body>",
        ]
        js.append(
            f'<WeldJoint name="hip_{s}"><socket_parent_frame>/ground</socket_parent_frame>'
            f"<socket_child_frame>/bodyset/femur_{s}</socket_child_frame></WeldJoint>"
        )
        frames = (
            "<frames>"
            + pose_xml(None, f"femur_{s}_offset", f"femur_{s}", PARENT_OFFSET)
            + pose_xml(None, f"tibia_{s}_offset", f"tibia_{s}", CHILD_OFFSET)
            + "</frames>"
        )
        coord = (
            f'<coordinates><Coordinate name="knee_angle_{s}"><default_value>0'
            "</default_value><range>0 2.0944</range><clamped>true</clamped>"
            "</Coordinate></coordinates>"
        )
        if pin:
            js.append(
                f'<PinJoint name="{j}"><socket_parent_frame>femur_{s}_offset'
                f"</socket_parent_frame><socket_child_frame>tibia_{s}_offset"
                f"</socket_child_frame>{coord}{frames}</PinJoint>"
            )
            continue
        axes = (
            '<TransformAxis name="rotation1"><coordinates>knee_angle_{s}</coordinates>'
            '<axis>1 0 0</axis><LinearFunction name="function"><coefficients>1 0'
            "</coefficients></LinearFunction></TransformAxis>"
            '<TransformAxis name="rotation2"><coordinates></coordinates><axis>0 0 1'
            '</axis><Constant name="function"><value>0</value></Constant></TransformAxis>'
            '<TransformAxis name="rotation3"><coordinates></coordinates><axis>0 1 0'
            '</axis><Constant name="function"><value>0</value></Constant></TransformAxis>'
            '<TransformAxis name="translation1"><coordinates>knee_angle_{s}'
            '</coordinates><axis>0 1 0</axis><SimmSpline name="function"><x>0 1 2.1</x>'
            "<y>0 0.0014 0.0016</y></SimmSpline></TransformAxis>"
            '<TransformAxis name="translation2"><coordinates></coordinates><axis>0 0 1'
            '</axis><Constant name="function"><value>0</value></Constant></TransformAxis>'
            '<TransformAxis name="translation3"><coordinates></coordinates><axis>1 0 0'
            '</axis><Constant name="function"><value>0</value></Constant></TransformAxis>'
        ).replace("{s}", s)
        js.append(
            f'<CustomJoint name="{j}"><socket_parent_frame>femur_{s}_offset'
            f"</socket_parent_frame><socket_child_frame>tibia_{s}_offset"
            f"</socket_child_frame>{coord}{frames}<SpatialTransform>{axes}"
            "</SpatialTransform></CustomJoint>"
        )
    text = (
        '<?xml version="1.0" encoding="UTF-8"?><OpenSimDocument Version="40000">'
        '<Model name="host"><Ground name="ground"/><BodySet name="bodyset"><objects>'
        + "".join(bodies)
        + '</objects></BodySet><JointSet name="jointset"><objects>'
        + "".join(js)
        + "</objects></JointSet></Model></OpenSimDocument>"
    )
    path.write_text(text)
    return path


def _pose(p):
    return RigidTransform(orientation_xyz(np.radians(p[1])), np.asarray(p[0], float))


@pytest.fixture(scope="module")
def kin():
    return solve(
        load_model(ROOT / "studies" / "models" / "knee_a.toml"), np.arange(0, 121, 5.0)
    )


def _condyle_pose_from(path, joint, flexion_sign=1.0):
    """condyle's pose read back from a patched file with our own evaluator: F^-1 (tibia
    body in femur body) T, at the solved frames' coordinate values."""
    hj = read_host_joint(ET.parse(path), joint)
    f, t = _pose(FEMUR_FRAME), _pose(TIBIA_FRAME)
    st = hj.element.find("SpatialTransform")

    def at(deg):
        q = math.radians(deg) / flexion_sign
        return (
            f.inverse() @ hj.tibia_in_femur(spatial_transform(st, hj.coordinate, q)) @ t
        )

    return at


def test_explicit_frames_reproduce_the_solved_pose(kin, tmp_path):
    host = _host_xml(tmp_path / "host.osim")
    spec = FrameSpec(explicit=(FEMUR_FRAME, TIBIA_FRAME), force=True)
    info = export_osim(kin, tmp_path / "p.osim", into=host, joint="knee_r", frames=spec)
    p = info["patches"][0]
    assert p["frames"] == "given (explicit frames)" and p["anchor"] is None
    at = _condyle_pose_from(tmp_path / "p.osim", "knee_r")
    for i, fl in enumerate(kin.flexion_deg):
        x = at(fl)
        f, a, r = np.degrees(jcs_from_rotation(x.rotation))
        assert f == pytest.approx(fl, abs=1e-9)
        assert a == pytest.approx(kin.adduction_deg[i], abs=1e-9)
        assert r == pytest.approx(kin.internal_rotation_deg[i], abs=1e-9)
        np.testing.assert_allclose(x.translation, kin.translation_mm[i], atol=1e-9)
    # the host's coordinate, range, sockets and offset frames are kept
    new = ET.parse(tmp_path / "p.osim").getroot().find(".//CustomJoint")
    old = ET.parse(host).getroot().find(".//CustomJoint")
    for tag in ("socket_parent_frame", "socket_child_frame", "coordinates", "frames"):
        assert ET.tostring(new.find(tag)) == ET.tostring(old.find(tag)), tag


def test_in_opensim_to_1e6(kin, tmp_path):
    """The same read back by OpenSim itself: condyle's frames attached to the host's
    bodies, their relative pose at every solved frame."""
    osim = pytest.importorskip("opensim")
    host = _host_xml(tmp_path / "host.osim")
    spec = FrameSpec(explicit=(FEMUR_FRAME, TIBIA_FRAME), force=True)
    export_osim(kin, tmp_path / "p.osim", into=host, joint="knee_r", frames=spec)
    model = osim.Model(str(tmp_path / "p.osim"))

    def attach(body, p):
        x = _pose(p)
        tf = osim.Transform(
            osim.Rotation(osim.Mat33(*x.rotation.ravel())),
            osim.Vec3(*(x.translation / 1000)),
        )
        f = osim.PhysicalOffsetFrame(f"c_{body}", model.getBodySet().get(body), tf)
        model.addComponent(f)
        return f

    ff, tf = attach("femur_r", FEMUR_FRAME), attach("tibia_r", TIBIA_FRAME)
    state = model.initSystem()
    coord = model.getCoordinateSet().get("knee_angle_r")

    def mat(t):
        return (
            np.array([[t.R().get(i, j) for j in range(3)] for i in range(3)]),
            np.array([t.p().get(i) for i in range(3)]),
        )

    for i, fl in enumerate(kin.flexion_deg):
        coord.setValue(state, math.radians(fl), False)
        model.realizePosition(state)
        ra, pa = mat(ff.getTransformInGround(state))
        rb, pb = mat(tf.getTransformInGround(state))
        r, t = ra.T @ rb, 1000 * ra.T @ (pb - pa)
        rc = jcs_rotation(
            math.radians(fl),
            math.radians(kin.adduction_deg[i]),
            math.radians(kin.internal_rotation_deg[i]),
        )
        ang = math.degrees(math.acos(np.clip((np.trace(rc.T @ r) - 1) / 2, -1, 1)))
        assert ang < 1e-5  # OpenSim's rotations to float precision (1e-6 deg resolution)
        np.testing.assert_allclose(t, kin.translation_mm[i], atol=1e-6)


def test_round_trip_of_the_hosts_own_motion(tmp_path):
    """The host's own joint read in condyle's frames and patched back reproduces the
    host (every shift 0 at the knots)."""
    host = _host_xml(tmp_path / "host.osim")
    hj = read_host_joint(ET.parse(host), "knee_r")
    f, t = _pose(FEMUR_FRAME), _pose(TIBIA_FRAME)
    flex = np.arange(0.0, 121.0, 10.0)
    rows = []
    for fl in flex:
        x = f.inverse() @ hj.tibia_in_femur(hj.transform(math.radians(fl))) @ t
        fx, a, r = np.degrees(jcs_from_rotation(x.rotation))
        rows.append((fx, a, r, *x.translation))
    rows = np.array(rows)
    df = {
        "flexion_deg": rows[:, 0],
        "adduction_deg": rows[:, 1],
        "internal_rotation_deg": rows[:, 2],
        "tx_mm": rows[:, 3],
        "ty_mm": rows[:, 4],
        "tz_mm": rows[:, 5],
    }
    import pandas as pd

    spec = FrameSpec(explicit=(FEMUR_FRAME, TIBIA_FRAME))
    info = export_osim(
        pd.DataFrame(df), tmp_path / "p.osim", into=host, joint="knee_r", frames=spec
    )
    assert info["patches"][0]["frames"] == "given (explicit frames)"
    # the patched coordinate is condyle's flexion (the angle between condyle's frames,
    # which are turned from the host's): the host's pose at q = flex[i] comes back at
    # q = rows[i, 0]
    new = read_host_joint(ET.parse(tmp_path / "p.osim"), "knee_r")
    for i in range(len(flex)):
        q = math.radians(rows[i, 0])
        a = new.tibia_in_femur(new.transform(q))
        b = hj.tibia_in_femur(hj.transform(math.radians(flex[i])))
        np.testing.assert_allclose(a.translation, b.translation, atol=1e-9)
        np.testing.assert_allclose(a.rotation, b.rotation, atol=1e-10)


def test_misplaced_frames_are_refused_and_both_legs_patched(kin, tmp_path):
    host = _host_xml(tmp_path / "host.osim", joints=("knee_r", "knee_l"))
    # taking the host's joint frames as condyle's puts the tibia centimetres off
    with pytest.raises(
        OpenSimError, match=r"knee_r: the patched knee puts the tibia .* mm"
    ):
        export_osim(
            kin,
            tmp_path / "p.osim",
            into=host,
            joint="knee_r",
            frames=FrameSpec(aligned=True),
        )
    assert not (tmp_path / "p.osim").exists()
    info = export_osim(
        kin,
        tmp_path / "p.osim",
        into=host,
        joint=["knee_r", "knee_l"],
        frames=FrameSpec(aligned=True, force=True),
    )
    sides = [p["side"] for p in info["patches"]]
    assert sides == ["right", "left"]
    # the left leg got the mirror image: its adduction and rotation angles are the
    # right's (condyle's left-knee convention), its mediolateral translation negated
    r = read_host_joint(ET.parse(tmp_path / "p.osim"), "knee_r")
    left = read_host_joint(ET.parse(tmp_path / "p.osim"), "knee_l")
    for fl in (0.0, 40.0, 90.0):
        q = math.radians(fl)
        xr = (
            r.parent_in_body.inverse()
            @ r.tibia_in_femur(r.transform(q))
            @ r.child_in_body
        )
        xl = (
            left.parent_in_body.inverse()
            @ left.tibia_in_femur(left.transform(q))
            @ left.child_in_body
        )
        fr_, ar, rr = jcs_from_rotation(xr.rotation, "right")
        fl_, al, rl = jcs_from_rotation(xl.rotation, "left")
        assert (fr_, ar, rr) == pytest.approx((fl_, al, rl), abs=1e-9)
        np.testing.assert_allclose(xl.translation, xr.translation * [1, 1, -1], atol=1e-9)


def test_pin_joint_host_and_cli(kin, tmp_path, capsys):
    from condyle.cli import main

    host = _host_xml(tmp_path / "pin.osim", pin=True)
    csv = tmp_path / "k.csv"
    kin.to_dataframe().to_csv(csv, index=False)
    f, t = FEMUR_FRAME, TIBIA_FRAME
    rc = main(
        [
            "export",
            "opensim",
            str(csv),
            "--into",
            str(host),
            "--joint",
            "knee_r",
            "--femur-frame",
            *map(str, (*f[0], *f[1])),
            "--tibia-frame",
            *map(str, (*t[0], *t[1])),
            "--force",
            "--out",
            str(tmp_path / "p.osim"),
        ]
    )
    out = capsys.readouterr().out
    assert rc == 0 and "frames given (explicit frames)" in out
    el = ET.parse(tmp_path / "p.osim").getroot().find(".//*[@name='knee_r']")
    assert el.tag == "CustomJoint" and el.find("frames") is not None
    at = _condyle_pose_from(tmp_path / "p.osim", "knee_r")
    np.testing.assert_allclose(at(45.0).translation, kin.translation_mm[9], atol=1e-9)
    rc = main(
        [
            "export",
            "opensim",
            str(csv),
            "--into",
            str(host),
            "--joint",
            "knee_r",
            "--joint",
            "knee_l",
            "--femur-frame",
            "0",
            "0",
            "0",
            "0",
            "0",
            "0",
            "--tibia-frame",
            "0",
            "0",
            "0",
            "0",
            "0",
            "0",
            "--out",
            str(tmp_path / "q.osim"),
        ]
    )
    assert rc == 1 and "give one --joint" in capsys.readouterr().err


def test_frames_from_the_hosts_bones(kin, tmp_path):
    """The host's bones are knee A's meshes placed in its bodies at known poses (as
    .vtp files next to the model): the frames found are those poses' images of knee
    A's own frames, and the patched knee gives condyle's pose in them."""
    from condyle.anatomy import extract_knee, load_mesh
    from condyle.io.vtp import write_vtp

    fm = load_mesh(ROOT / "meshes" / "mskt_kneeA_R_femur_bone.ply")
    tm = load_mesh(ROOT / "meshes" / "mskt_kneeA_R_tibia_bone.ply")
    g = extract_knee(fm, tm)
    # knee A's frames placed at FEMUR_FRAME / TIBIA_FRAME in the host's bodies: the
    # meshes in body coordinates are pose(frame) . knee A frame . mesh
    placed = {}
    for name, mesh, frame, pose_ in (
        ("femur", fm, g.femur_frame, FEMUR_FRAME),
        ("tibia", tm, g.tibia_frame, TIBIA_FRAME),
    ):
        to_body = _pose(pose_) @ RigidTransform.from_matrix(frame)
        write_vtp(
            tmp_path / f"{name}_r.vtp",
            to_body.apply(mesh.vertices_mm) / 1000.0,
            mesh.faces,
        )
        placed[name] = _pose(pose_)
    host = _host_xml(tmp_path / "host.osim")
    text = host.read_text()
    for name in ("femur", "tibia"):
        text = text.replace(
            f'<Body name="{name}_r"><mass>',
            f'<Body name="{name}_r"><attached_geometry><Mesh name="m"><mesh_file>'
            f"{name}_r.vtp</mesh_file></Mesh></attached_geometry><mass>",
        )
    host.write_text(text)
    info = export_osim(
        kin,
        tmp_path / "p.osim",
        into=host,
        joint="knee_r",
        frames=FrameSpec(anchor="absolute", force=True),
    )
    p = info["patches"][0]
    assert p["frames"] == "extracted from the host's bone meshes"
    for bone in ("femur", "tibia"):
        got = p["host_frames"].femur if bone == "femur" else p["host_frames"].tibia
        np.testing.assert_allclose(got.translation, placed[bone].translation, atol=1e-3)
        np.testing.assert_allclose(got.rotation, placed[bone].rotation, atol=1e-5)
