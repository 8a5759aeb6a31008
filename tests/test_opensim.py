"""OpenSim interop: exported joints read back by OpenSim, storage files, .vtp meshes."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd
import pytest

from condyle._paths import repo_root
from condyle.geometry.frames import jcs_rotation
from condyle.io.opensim import (
    OpenSimError,
    export_osim,
    kinematics_table,
    read_flexion_column,
    read_storage,
    write_storage,
)
from condyle.io.vtp import VtpError, read_vtp, write_vtp
from condyle.model import load_model
from condyle.solver import solve

ROOT = repo_root()


@pytest.fixture(scope="module")
def lenhart_kin():
    m = load_model(ROOT / "studies" / "models" / "lenhart2015.toml")
    flex = np.arange(0.0, 121.0, 2.0)
    fine = np.arange(1.0, 120.0, 2.0)  # midway between the knots
    return m, solve(m, flex), solve(m, fine)


def _pose(osim, model, state, coord, parent, child, value_rad):
    coord.setValue(state, value_rad, True)
    model.realizePosition(state)

    def mat(t):
        r = np.array([[t.R().get(i, j) for j in range(3)] for i in range(3)])
        return r, np.array([t.p().get(i) for i in range(3)])

    rp, pp = mat(parent.getTransformInGround(state))
    rc, pc = mat(child.getTransformInGround(state))
    return rp.T @ rc, 1000.0 * rp.T @ (pc - pp)


def _angle_deg(r1, r2):
    c = np.clip((np.trace(r1.T @ r2) - 1.0) / 2.0, -1.0, 1.0)
    return math.degrees(math.acos(c))


def _check(kin, side, get_pose, flexion_sign=1.0):
    worst_a = worst_t = 0.0
    for i in range(len(kin.flexion_deg)):
        r, t = get_pose(math.radians(kin.flexion_deg[i]) / flexion_sign)
        rc = jcs_rotation(
            math.radians(kin.flexion_deg[i]),
            math.radians(kin.adduction_deg[i]),
            math.radians(kin.internal_rotation_deg[i]),
            side,
        )
        worst_a = max(worst_a, _angle_deg(rc, r))
        worst_t = max(worst_t, float(np.abs(t - kin.translation_mm[i]).max()))
    return worst_a, worst_t


def test_exported_joint_reproduces_the_solved_pose_in_opensim(lenhart_kin, tmp_path):
    osim = pytest.importorskip("opensim")
    _, kin, fine = lenhart_kin
    info = export_osim(kin, tmp_path / "knee.osim")
    assert info["range_deg"] == (0.0, 120.0) and info["frames"] == 61
    model = osim.Model(str(tmp_path / "knee.osim"))
    state = model.initSystem()
    coord = model.getCoordinateSet().get("knee_flexion")
    fem, tib = model.getBodySet().get("femur"), model.getBodySet().get("tibia")

    def get_pose(v):
        return _pose(osim, model, state, coord, fem, tib, v)

    # 20 of the solved frames across the range: exact
    idx = np.linspace(0, 60, 20).round().astype(int)
    sub = type("K", (), {})()
    for name in ("flexion_deg", "adduction_deg", "internal_rotation_deg"):
        setattr(sub, name, getattr(kin, name)[idx])
    sub.translation_mm = kin.translation_mm[idx]
    a, t = _check(sub, "right", get_pose)
    assert a < 0.01 and t < 0.01, (a, t)
    # between the knots (2 deg apart): the spline's error against the solver
    a, t = _check(fine, "right", get_pose)
    # measured: 0.0024 deg and 0.0021 mm on the shipped Lenhart knee
    assert a < 0.05 and t < 0.05, (a, t)
    # the range is the solved range (clamped)
    assert coord.getRangeMin() == pytest.approx(0.0)
    assert coord.getRangeMax() == pytest.approx(math.radians(120.0))


def _user_model(osim, path, knee_range_deg=(0.0, 140.0)):
    """A minimal model a user would start from: pelvis -> femur_r -> tibia_r -> calcn_r."""
    model = osim.Model()
    model.setName("user_model")
    bodies = {}
    for name in ("pelvis", "femur_r", "tibia_r", "calcn_r"):
        b = osim.Body(name, 1.0, osim.Vec3(0), osim.Inertia(0.01, 0.01, 0.01))
        model.addBody(b)
        bodies[name] = b
    hip = osim.PinJoint(
        "hip_r",
        model.getGround(),
        osim.Vec3(0, 0.9, 0),
        osim.Vec3(0),
        bodies["pelvis"],
        osim.Vec3(0),
        osim.Vec3(0),
    )
    thigh = osim.PinJoint(
        "thigh_r",
        bodies["pelvis"],
        osim.Vec3(0, -0.07, 0.08),
        osim.Vec3(0),
        bodies["femur_r"],
        osim.Vec3(0),
        osim.Vec3(0),
    )
    knee = osim.PinJoint(
        "knee_r",
        bodies["femur_r"],
        osim.Vec3(0, -0.4, 0),
        osim.Vec3(0),
        bodies["tibia_r"],
        osim.Vec3(0),
        osim.Vec3(0),
    )
    ankle = osim.PinJoint(
        "ankle_r",
        bodies["tibia_r"],
        osim.Vec3(0, -0.43, 0),
        osim.Vec3(0),
        bodies["calcn_r"],
        osim.Vec3(0),
        osim.Vec3(0),
    )
    for j in (hip, thigh, knee, ankle):
        model.addJoint(j)
    c = knee.updCoordinate()
    c.setName("knee_angle_r")
    c.setRangeMin(math.radians(knee_range_deg[0]))
    c.setRangeMax(math.radians(knee_range_deg[1]))
    model.finalizeConnections()
    model.printToXML(str(path))
    return path


def test_patched_into_a_user_model_other_joints_unchanged(lenhart_kin, tmp_path):
    osim = pytest.importorskip("opensim")
    _, kin, _ = lenhart_kin
    src = _user_model(osim, tmp_path / "user.osim")
    out = tmp_path / "patched.osim"
    info = export_osim(kin, out, into=src, joint="knee_r")
    assert info["coordinate"] == "knee_angle_r"
    assert any("wider than the solved one" in n for n in info["notes"])

    # every other joint is the same XML element as before
    def joints(p):
        js = ET.parse(p).getroot().find(".//JointSet/objects")
        return {el.get("name"): ET.tostring(el) for el in js}

    before, after = joints(src), joints(out)
    assert set(before) == set(after)
    for name in ("hip_r", "thigh_r", "ankle_r"):
        assert before[name] == after[name], name
    assert before["knee_r"] != after["knee_r"]
    model = osim.Model(str(out))
    state = model.initSystem()
    coord = model.getCoordinateSet().get("knee_angle_r")
    joint = model.getJointSet().get("knee_r")

    def get_pose(v):
        return _pose(
            osim, model, state, coord, joint.getParentFrame(), joint.getChildFrame(), v
        )

    a, t = _check(kin, "right", get_pose)
    assert a < 0.01 and t < 0.01, (a, t)


def test_left_knee_and_extension_positive_coordinate(lenhart_kin, tmp_path):
    """A left knee (mirror) with a coordinate positive in extension: the joint still
    gives the pose condyle solved (jcs_rotation(..., 'left'))."""
    osim = pytest.importorskip("opensim")
    _, kin, _ = lenhart_kin
    df = kin.to_dataframe()
    df["tz_mm"] = -df["tz_mm"]  # the left knee's mirror image
    info = export_osim(df, tmp_path / "left.osim", side="left", flexion_sign=-1.0)
    assert info["side"] == "left"
    model = osim.Model(str(tmp_path / "left.osim"))
    state = model.initSystem()
    coord = model.getCoordinateSet().get("knee_flexion")
    fem, tib = model.getBodySet().get("femur"), model.getBodySet().get("tibia")
    left = type("K", (), {})()
    left.flexion_deg = kin.flexion_deg
    left.adduction_deg = kin.adduction_deg
    left.internal_rotation_deg = kin.internal_rotation_deg
    left.translation_mm = kin.translation_mm * [1, 1, -1]
    a, t = _check(
        left,
        "left",
        lambda v: _pose(osim, model, state, coord, fem, tib, v),
        flexion_sign=-1.0,
    )
    assert a < 0.01 and t < 0.01, (a, t)


def test_mot_read_back_by_opensim(lenhart_kin, tmp_path):
    osim = pytest.importorskip("opensim")
    _, kin, _ = lenhart_kin
    table = kinematics_table(kin)
    p = write_storage(tmp_path / "kin.mot", table)
    ts = osim.TimeSeriesTable(str(p))
    assert list(ts.getColumnLabels()) == list(table.columns[1:])
    assert ts.getNumRows() == len(table)
    got = np.array(
        [
            [ts.getRowAtIndex(i)[j] for j in range(ts.getNumColumns())]
            for i in range(ts.getNumRows())
        ]
    )
    np.testing.assert_allclose(got, table.to_numpy()[:, 1:], rtol=1e-9, atol=1e-12)
    df, deg = read_storage(p)
    assert deg and np.allclose(df["knee_flexion"], kin.flexion_deg)
    np.testing.assert_allclose(
        read_flexion_column(p, "knee_flexion", sign=-1.0), -kin.flexion_deg
    )


def test_solve_reads_flexion_from_a_mot(tmp_path, capsys):
    from condyle.cli import main

    t = pd.DataFrame(
        {"time": [0.0, 0.1, 0.2, 0.3], "knee_angle_r": [-5.0, -20.0, -35.0, -50.0]}
    )
    mot = write_storage(tmp_path / "walk.mot", t)
    out = tmp_path / "k.csv"
    args = [
        "solve",
        str(ROOT / "studies/models/knee_a.toml"),
        "--flexion",
        str(mot),
        "--column",
        "knee_angle_r",
        "--flexion-sign",
        "-1",
        "--out",
        str(out),
        "--mot",
        str(tmp_path / "k.mot"),
    ]
    assert main(args) == 0
    assert np.allclose(pd.read_csv(out)["flexion_deg"], [5, 20, 35, 50])
    assert (tmp_path / "k.mot").is_file()
    assert main([*args[:4], "--out", str(out)]) == 1
    assert "name its flexion column with --column" in capsys.readouterr().err
    assert main([*args[:5], "nope", "--out", str(out)]) == 1
    assert "'nope' is not a column" in capsys.readouterr().err


def test_export_refuses_failed_frames_and_missing_joints(lenhart_kin, tmp_path, capsys):
    from condyle.cli import main

    _, kin, _ = lenhart_kin
    df = kin.to_dataframe()
    df.loc[5, "converged"] = False
    df.loc[5, "adduction_deg"] = np.nan
    with pytest.raises(
        OpenSimError, match=r"1 frames did not converge \(flexion 10 deg\)"
    ):
        export_osim(df, tmp_path / "x.osim")
    osim = pytest.importorskip("opensim")
    src = _user_model(osim, tmp_path / "user.osim")
    with pytest.raises(OpenSimError, match=r"no joint named 'knee_l' \(joints: \["):
        export_osim(kin, tmp_path / "y.osim", into=src, joint="knee_l")
    csv = tmp_path / "kin.csv"
    kin.to_dataframe().to_csv(csv, index=False)
    rc = main(
        [
            "export",
            "opensim",
            str(csv),
            "--out",
            str(tmp_path / "z.osim"),
            "--into",
            str(src),
            "--joint",
            "knee_l",
        ]
    )
    assert rc == 1 and "no joint named 'knee_l'" in capsys.readouterr().err
    assert (
        main(
            [
                "export",
                "opensim",
                str(csv),
                "--out",
                str(tmp_path / "z.osim"),
                "--mot",
                str(tmp_path / "z.mot"),
            ]
        )
        == 0
    )
    assert (tmp_path / "z.osim").is_file() and (tmp_path / "z.mot").is_file()


@pytest.mark.parametrize("encoding", ["zlib", "binary", "ascii"])
def test_vtp_bones_give_the_same_condyles_as_ply(tmp_path, encoding):
    from condyle.anatomy import extract_knee
    from condyle.anatomy.mesh import load_mesh

    fem = load_mesh(ROOT / "meshes/mskt_kneeA_R_femur_bone.ply")
    tib = load_mesh(ROOT / "meshes/mskt_kneeA_R_tibia_bone.ply")
    # OpenSim's geometry is in metres
    fv = write_vtp(
        tmp_path / "femur.vtp", fem.vertices_mm / 1000.0, fem.faces, encoding=encoding
    )
    tv = write_vtp(
        tmp_path / "tibia.vtp", tib.vertices_mm / 1000.0, tib.faces, encoding=encoding
    )
    a = extract_knee(
        ROOT / "meshes/mskt_kneeA_R_femur_bone.ply",
        ROOT / "meshes/mskt_kneeA_R_tibia_bone.ply",
    )
    from condyle.anatomy.mesh import UnitsWarning

    with pytest.warns(UnitsWarning, match="looks like m"):
        b = extract_knee(fv, tv)
    for k in ("medial", "lateral"):
        for f in ("a_mm", "b_mm", "xc_mm", "yc_mm", "theta_deg", "plane_z_mm"):
            assert getattr(b.condyles[k], f) == pytest.approx(
                getattr(a.condyles[k], f), abs=1e-3
            ), (k, f)


def test_vtp_as_opensim_writes_it_and_bad_encodings(tmp_path):
    # the layout of OpenSim's own geometry files: ascii arrays under a zlib compressor
    # attribute, quads among the polygons, point normals
    text = """<?xml version="1.0"?>
<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian" compressor="vtkZLibDataCompressor">
<PolyData><Piece NumberOfPoints="5" NumberOfPolys="2">
<PointData Normals="Normals"><DataArray type="Float32" Name="Normals" NumberOfComponents="3" format="ascii">
0 0 1 0 0 1 0 0 1 0 0 1 0 0 1</DataArray></PointData>
<Points><DataArray type="Float32" NumberOfComponents="3" format="ascii">
0 0 0 1 0 0 1 1 0 0 1 0 2 0 0</DataArray></Points>
<Polys><DataArray type="Int32" Name="connectivity" format="ascii">0 1 2 3 1 4 2</DataArray>
<DataArray type="Int32" Name="offsets" format="ascii">4 7</DataArray></Polys>
</Piece></PolyData></VTKFile>
"""
    p = tmp_path / "osim.vtp"
    p.write_text(text)
    v, f = read_vtp(p)
    assert v.shape == (5, 3)
    assert f.tolist() == [[0, 1, 2], [0, 2, 3], [1, 4, 2]]
    bad = tmp_path / "appended.vtp"
    bad.write_text(text.replace('format="ascii">\n0 0 0', 'format="appended">\n0 0 0'))
    with pytest.raises(VtpError, match=r"unsupported \.vtp encoding 'appended'"):
        read_vtp(bad)
    lz = tmp_path / "lz4.vtp"
    lz.write_text(text.replace("vtkZLibDataCompressor", "vtkLZ4DataCompressor"))
    with pytest.raises(
        VtpError, match=r"unsupported \.vtp compressor 'vtkLZ4DataCompressor'"
    ):
        read_vtp(lz)


def test_limb_drive_reads_a_mot(tmp_path, capsys):
    from condyle.cli import main

    t = np.linspace(0.0, 0.5, 11)
    mot = write_storage(
        tmp_path / "gait.mot",
        pd.DataFrame({"time": t, "knee_angle_r": -60.0 * t, "knee_load": 600 + 200 * t}),
    )
    out = tmp_path / "drive.csv"
    base = [
        "limb",
        "drive",
        str(mot),
        "--model",
        str(ROOT / "studies/models/knee_a.toml"),
        "--out",
        str(out),
        "--column",
        "knee_angle_r",
        "--flexion-sign",
        "-1",
    ]
    assert main([*base, "--force-column", "knee_load"]) == 0
    df = pd.read_csv(out)
    assert np.allclose(df["flexion_deg"], 60.0 * t)
    assert main(base) == 1
    assert "--force-column or --load-n" in capsys.readouterr().err
    assert main([*base, "--load-n", "700"]) == 0


def test_study_case_as_mot(tmp_path, capsys):
    from condyle.cli import main

    out = tmp_path / "study"
    study = ROOT / "studies/examples/oat_small.toml"
    assert (
        main(["study", "run", str(study), "--out", str(out), "--no-plot", "--quiet"]) == 0
    )
    mot = tmp_path / "case3.mot"
    assert main(["study", "mot", str(out), "--case", "3", "--out", str(mot)]) == 0
    df, deg = read_storage(mot)
    from condyle.study import load_results

    res = load_results(out)
    want = res[res["case_id"] == 3].sort_values("flexion_deg")
    assert deg and np.allclose(df["knee_rotation"], want["internal_rotation_deg"])
    assert main(["study", "mot", str(out), "--case", "999", "--out", str(mot)]) == 1
    assert "no case 999" in capsys.readouterr().err
