"""condyle fit."""

from __future__ import annotations

import json

import numpy as np
import pytest

from condyle.cli import main
from condyle.geometry import Ellipse
from condyle.testing import noisy_arc


@pytest.fixture
def points_csv(tmp_path):
    p, _, _ = noisy_arc(
        Ellipse(xc=1.0, yc=2.0, a=25.0, b=21.0, theta=0.3), span_deg=140, sigma=0.1, n=120
    )
    path = tmp_path / "profile.csv"
    np.savetxt(path, p, delimiter=",", header="x_mm,y_mm", comments="")
    return path


def test_fit_writes_json_and_plot(points_csv, tmp_path, capsys):
    out_json = tmp_path / "fit.json"
    out_png = tmp_path / "fit.png"
    rc = main(["fit", str(points_csv), "--json", str(out_json), "--plot", str(out_png)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "a     =" in text and "+-" in text
    data = json.loads(out_json.read_text())
    assert data["success"] and data["a"] == pytest.approx(25.0, abs=0.5)
    assert out_png.stat().st_size > 10_000


def test_fit_headerless_3d_and_methods(tmp_path, capsys):
    p, _, _ = noisy_arc(
        Ellipse(xc=0.0, yc=0.0, a=20.0, b=15.0, theta=0.0), span_deg=180, sigma=0.05, n=80
    )
    path = tmp_path / "p3.csv"
    np.savetxt(path, np.c_[p, np.full(len(p), 4.0)], delimiter=",")
    assert main(["fit", str(path), "--method", "direct"]) == 0
    assert "plane" in capsys.readouterr().out


def test_fit_errors(tmp_path, capsys):
    assert main(["fit", str(tmp_path / "missing.csv")]) == 1
    assert "points file not found" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y\n1,2\n3,oops\n4,5\n6,7\n8,9\n")
    assert main(["fit", str(bad)]) == 1
    assert "non-numeric" in capsys.readouterr().err
    few = tmp_path / "few.csv"
    few.write_text("x,y\n1,2\n3,4\n")
    assert main(["fit", str(few)]) == 1
    assert "at least 5 points" in capsys.readouterr().err
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    assert main(["fit", str(empty)]) == 1
    assert "empty" in capsys.readouterr().err


def test_fit_strict_failure_exit_code(tmp_path):
    line = tmp_path / "line.csv"
    np.savetxt(
        line,
        np.c_[np.arange(10.0), np.arange(10.0)],
        delimiter=",",
        header="x,y",
        comments="",
    )
    assert main(["fit", str(line)]) == 0
    assert main(["fit", str(line), "--strict"]) == 3  # documented: --strict failure


def test_cli_strict_refuses_a_capped_fit(tmp_path, capsys):
    from condyle.cli import main

    s = np.linspace(-2, 2, 60)
    csv = tmp_path / "parabola.csv"
    csv.write_text("x,y\n" + "\n".join(f"{10 * v},{10 * v * v}" for v in s))
    assert main(["fit", str(csv)]) == 0
    assert "capped" in capsys.readouterr().out
    assert main(["fit", str(csv), "--strict"]) == 3
