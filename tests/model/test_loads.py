"""The load-table file and dataclass: what it reads, and the errors that name the
problem (condyle.model.loads)."""

from __future__ import annotations

import numpy as np
import pytest

from condyle.model import JointLoad
from condyle.model.loads import (
    LoadTable,
    LoadTableError,
    as_load_table,
    read_load_table,
)

GOOD = """# walking, 2 frames
# frame: tibia
gait_cycle_pct,flexion_deg,force_x_n,force_y_n,force_z_n,adduction_moment_nm
0,2,10,700,0,1.5
10,12,-20,1500,5,-2
"""


def _write(tmp_path, text, name="loads.csv"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_reads_columns_units_and_defaults(tmp_path):
    t = read_load_table(_write(tmp_path, GOOD))
    assert len(t) == 2
    np.testing.assert_array_equal(t.force_n, [[10, 700, 0], [-20, 1500, 5]])
    np.testing.assert_array_equal(t.point_mm, np.zeros((2, 3)))  # optional: 0
    np.testing.assert_array_equal(t.adduction_moment_nm, [1.5, -2.0])
    np.testing.assert_array_equal(t.internal_rotation_moment_nm, [0.0, 0.0])
    np.testing.assert_array_equal(t.flexion_deg, [2.0, 12.0])
    assert t.time_column == "gait_cycle_pct"
    # N m at the boundary, N mm inside
    assert t.load(1).adduction_moment_nmm == -2000.0
    assert t.load(1).force_n == (-20.0, 1500.0, 5.0)


def test_packed_rows_mirror_z_for_a_left_knee(tmp_path):
    t = read_load_table(_write(tmp_path, GOOD))
    right, left = t.packed(1.0), t.packed(-1.0)
    assert right.shape == (2, 8)
    np.testing.assert_array_equal(right[1], [-20, 1500, 5, 0, 0, 0, -2000, 0])
    np.testing.assert_array_equal(left[:, 2], -right[:, 2])
    np.testing.assert_array_equal(
        left[:, [0, 1, 3, 4, 6, 7]], right[:, [0, 1, 3, 4, 6, 7]]
    )


def test_write_and_read_back(tmp_path):
    t = read_load_table(_write(tmp_path, GOOD))
    p = t.write(tmp_path / "out" / "again.csv", notes=["written by the test"])
    u = read_load_table(p)
    np.testing.assert_allclose(u.force_n, t.force_n)
    np.testing.assert_allclose(u.adduction_moment_nm, t.adduction_moment_nm)
    np.testing.assert_allclose(u.time, t.time)


def test_from_loads_and_constant():
    ld = JointLoad(force_n=(1.0, 800.0, 2.0), internal_rotation_moment_nmm=2500.0)
    t = LoadTable.constant(ld, 3)
    assert len(t) == 3
    assert t.load(2) == ld
    assert len(as_load_table([ld, ld], 2)) == 2
    with pytest.raises(LoadTableError, match="3 frames but the flexion path has 4"):
        as_load_table(t, 4)
    with pytest.raises(TypeError, match="JointLoads"):
        LoadTable.from_loads([ld, (0, 700, 0)])
    with pytest.raises(LoadTableError, match="at least one frame"):
        LoadTable.constant(ld, 0)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (GOOD.replace("# frame: tibia\n", ""), "# frame: tibia"),
        (GOOD.replace("frame: tibia", "frame: femur"), "'femur' is not supported"),
        (GOOD.replace("force_y_n", "force_y_kn"), "force_y_kn.*wrong unit.*force_y_n"),
        (
            GOOD.replace("adduction_moment_nm", "adduction_moment_nmm"),
            "wrong unit.*adduction_moment_nm \\(N m\\)",
        ),
        (GOOD.replace("force_z_n", "fz"), "missing column.*force_z_n"),
        (GOOD.replace(",adduction_moment_nm", ",adduction_moment_nm,extra"), "unknown"),
        (GOOD.replace("1500", "nan"), "'force_y_n', data row 2: not a finite number"),
        (GOOD.replace("1500", "abc"), "'force_y_n', data row 2"),
        (GOOD.replace("1500", "1500000"), "exceeds.*are the forces in N"),
        (GOOD.replace("\n10,12", "\n0,12"), "gait_cycle_pct must increase"),
        (GOOD.replace("\n10,12", "\n10,212"), "flexion_deg must be within"),
        ("# frame: tibia\nforce_x_n,force_y_n,force_z_n\n", "no rows"),
    ],
)
def test_malformed_files_name_the_problem(tmp_path, text, match):
    with pytest.raises(LoadTableError, match=match):
        read_load_table(_write(tmp_path, text))


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(LoadTableError, match="load table not found"):
        read_load_table(tmp_path / "nope.csv")
    p = tmp_path / "bin.csv"
    p.write_bytes(b"\0\1\2")
    with pytest.raises(LoadTableError, match="not a text file"):
        read_load_table(p)


def test_dataclass_checks_shapes_and_nan():
    ok = {
        "force_n": np.zeros((2, 3)),
        "point_mm": np.zeros((2, 3)),
        "adduction_moment_nm": np.zeros(2),
        "internal_rotation_moment_nm": np.zeros(2),
    }
    LoadTable(**ok)
    with pytest.raises(LoadTableError, match="point_mm: 1 rows, but force_n has 2"):
        LoadTable(**{**ok, "point_mm": np.zeros((1, 3))})
    with pytest.raises(LoadTableError, match="force_n: expected shape"):
        LoadTable(**{**ok, "force_n": np.zeros((2, 2))})
    bad = np.zeros(2)
    bad[1] = np.nan
    with pytest.raises(
        LoadTableError, match="adduction_moment_nm: NaN or inf in frame 1"
    ):
        LoadTable(**{**ok, "adduction_moment_nm": bad})
