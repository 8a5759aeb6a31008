"""The small readers of condyle.io: points CSV (units), TOML and JSON errors."""

import logging

import numpy as np
import pytest

from condyle.io import read_json, read_points_csv, read_toml


@pytest.mark.parametrize(
    ("header", "scale"),
    [
        ("x,y", 1.0),
        ("x_mm,y_mm", 1.0),
        ("x_cm,y_cm", 10.0),
        ("x_m,y_m", 1000.0),
        ("X (mm),Y (mm)", 1.0),
        ("x_in,y_in", 25.4),
    ],
)
def test_points_in_any_length_unit_come_back_in_mm(tmp_path, header, scale, caplog):
    p = tmp_path / "pts.csv"
    p.write_text(f"{header}\n1.5,2.0\n-0.5,3.25\n")
    with caplog.at_level(logging.WARNING, logger="condyle.io"):
        pts = read_points_csv(p)
    assert pts == pytest.approx(np.array([[1.5, 2.0], [-0.5, 3.25]]) * scale)
    # a conversion is said, never silent
    assert ("converted to mm" in caplog.text) == (scale != 1.0)


def test_unknown_or_mixed_units_are_refused(tmp_path):
    p = tmp_path / "pts.csv"
    p.write_text("x_ft,y_ft\n1,2\n")
    with pytest.raises(ValueError, match="unknown length unit 'ft'"):
        read_points_csv(p)
    p.write_text("x_m,y_mm\n1,2\n")
    with pytest.raises(ValueError, match=r"mix units \['m', 'mm'\]"):
        read_points_csv(p)


def test_headerless_and_3d_points(tmp_path):
    p = tmp_path / "pts.csv"
    p.write_text("# a comment\n1,2,3\n4,5,6\n")
    assert read_points_csv(p).tolist() == [[1, 2, 3], [4, 5, 6]]
    p.write_text("x,y,z,label\n1,2,3,a\n")
    assert read_points_csv(p).tolist() == [[1, 2, 3]]


def test_bad_points_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="points file not found"):
        read_points_csv(tmp_path / "none.csv")
    p = tmp_path / "e.csv"
    p.write_text("")
    with pytest.raises(ValueError, match="empty"):
        read_points_csv(p)
    p.write_text("x,y\n1,a\n")
    with pytest.raises(ValueError, match="non-numeric"):
        read_points_csv(p)


def test_toml_and_json_errors_name_the_file(tmp_path):
    class Bad(ValueError):
        pass

    with pytest.raises(Bad, match="model file not found"):
        read_toml(tmp_path / "m.toml", "model file", missing=Bad)
    p = tmp_path / "m.toml"
    p.write_text("a = [\n")
    with pytest.raises(Bad, match=r"m\.toml: not valid TOML"):
        read_toml(p, "model file", malformed=Bad)
    q = tmp_path / "g.json"
    q.write_text("{")
    with pytest.raises(ValueError, match=r"g\.json: not valid JSON"):
        read_json(q, "geometry")
    q.write_text('{"a": 1}')
    assert read_json(q, "geometry") == {"a": 1}
