"""Mesh loading: formats, unit detection, error paths."""

import warnings

import numpy as np
import pytest
import trimesh

from condyle._paths import repo_root
from condyle.anatomy import UnitsWarning, load_mesh, mesh_from_arrays
from condyle.anatomy.mesh import detect_units

ROOT = repo_root()

FEMUR = str(ROOT / "meshes/mskt_kneeA_R_femur_bone.ply")


@pytest.fixture(scope="module")
def femur_tm():
    return trimesh.load(FEMUR, process=False)


@pytest.mark.parametrize("ext", ["stl", "ply", "obj"])
def test_formats_round_trip(tmp_path, femur_tm, ext):
    path = tmp_path / f"femur.{ext}"
    femur_tm.export(path)
    m = load_mesh(path)
    assert m.units == "mm" and m.n_faces == len(femur_tm.faces)
    assert np.allclose(
        np.sort(m.vertices_mm, axis=0)[[0, -1]],
        np.sort(femur_tm.vertices, axis=0)[[0, -1]],
        atol=1e-3,
    )


@pytest.mark.parametrize("scale,units", [(1.0, "mm"), (0.1, "cm"), (1e-3, "m")])
def test_units_detected_and_converted(femur_tm, scale, units):
    v = np.asarray(femur_tm.vertices) * scale
    assert detect_units(v) == units
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        m = mesh_from_arrays(v, femur_tm.faces)
    assert m.units == units
    assert np.allclose(m.vertices_mm, femur_tm.vertices, atol=1e-6)
    assert any(issubclass(w.category, UnitsWarning) for w in rec) == (units != "mm")


def test_ambiguous_units_refused(femur_tm):
    with pytest.raises(ValueError, match="cannot tell the mesh units"):
        mesh_from_arrays(np.asarray(femur_tm.vertices) * 0.02, femur_tm.faces)
    m = mesh_from_arrays(np.asarray(femur_tm.vertices) * 0.02, femur_tm.faces, units="cm")
    assert m.scale_to_mm == 10.0
    with pytest.raises(ValueError, match="units must be"):
        mesh_from_arrays(femur_tm.vertices, femur_tm.faces, units="furlong")


def test_error_paths(tmp_path):
    with pytest.raises(FileNotFoundError, match="mesh file not found"):
        load_mesh(tmp_path / "nope.stl")
    bad = tmp_path / "bad.stl"
    bad.write_bytes(b"\x00\x01garbage" * 10)
    with pytest.raises(ValueError, match=r"bad\.stl"):
        load_mesh(bad)
    other = tmp_path / "femur.xyz"
    other.write_text("1 2 3\n")
    with pytest.raises(ValueError, match="unsupported mesh format"):
        load_mesh(other)
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing\n")
    with pytest.raises(ValueError, match="empty"):
        load_mesh(empty)
    with pytest.raises(ValueError, match="no triangles"):
        mesh_from_arrays(np.zeros((3, 3)), np.zeros((0, 3), dtype=int))
    with pytest.raises(ValueError, match="NaN"):
        mesh_from_arrays(np.full((3, 3), np.nan), [[0, 1, 2]], units="mm")
    with pytest.raises(ValueError, match="out of range"):
        mesh_from_arrays(np.eye(3), [[0, 1, 5]], units="mm")
