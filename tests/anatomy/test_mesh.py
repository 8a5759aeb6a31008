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


def test_median_edge_of_a_box():
    box = trimesh.creation.box(extents=(10.0, 20.0, 40.0))
    m = mesh_from_arrays(box.vertices * 3.0, box.faces, units="mm")
    # 12 sides (30, 60, 120 mm, four each) and 6 face diagonals: the median is a side
    # of 60 mm or a diagonal; the sorted 18 lengths put 60 mm at the middle
    e = np.sort(
        np.linalg.norm(
            np.diff(box.vertices[box.edges_unique] * 3.0, axis=1)[:, 0], axis=1
        )
    )
    assert m.median_edge_mm() == pytest.approx(float(np.median(e)))
    assert 30.0 <= m.median_edge_mm() <= 120.0


def test_refined_mesh_is_the_same_surface():
    from condyle.anatomy.mesh import COARSE_EDGE_MM, FINE_EDGE_MM

    m = load_mesh(ROOT / "meshes/myosim_r_femur.ply")
    assert m.median_edge_mm() > COARSE_EDGE_MM  # OpenSim's generic femur: 10 mm
    r = m.refined(FINE_EDGE_MM)
    tm_old, tm_new = m.trimesh(), r.trimesh()
    # every new vertex on an old facet (the face each new face came from), the area
    # and the volume kept
    from trimesh.remesh import subdivide_to_size

    v, f, parent = subdivide_to_size(
        m.vertices_mm, m.faces, max_edge=FINE_EDGE_MM, return_index=True
    )
    assert np.array_equal(v, r.vertices_mm) and np.array_equal(f, r.faces)
    tri = np.repeat(m.vertices_mm[m.faces[parent]], 3, axis=0)
    pts = v[f].reshape(-1, 3)
    on = trimesh.triangles.closest_point(tri, pts)
    assert np.abs(on - pts).max() < 1e-9
    assert tm_new.area == pytest.approx(tm_old.area, rel=1e-12)
    assert tm_new.volume == pytest.approx(tm_old.volume, rel=1e-9)
    assert (
        np.linalg.norm(
            np.diff(r.vertices_mm[tm_new.edges_unique], axis=1)[:, 0], axis=1
        ).max()
        <= FINE_EDGE_MM + 1e-9
    )
    assert r.summary()["refined_from"] == {
        "vertices": 456,
        "faces": 908,
        "median_edge_mm": 10.34,
        "max_edge_mm": FINE_EDGE_MM,
    }
    # the record survives a change of frame
    assert r.transformed(np.eye(3), np.ones(3)).refined_from == r.refined_from
    with pytest.raises(ValueError, match="max_edge_mm must be > 0"):
        m.refined(0.0)
