"""condyle demo."""

from __future__ import annotations

import json

import pytest

from condyle.cli import main


def test_demo(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path / "demo")]) == 0
    out = capsys.readouterr().out
    assert "medial" in out and "lateral" in out
    data = json.loads((tmp_path / "demo" / "demo.json").read_text())
    # regression numbers of meshes/PROVENANCE.md for this exact file
    assert data["medial"]["fit"]["a"] == pytest.approx(25.49, abs=0.01)
    assert data["lateral"]["fit"]["b"] == pytest.approx(23.21, abs=0.01)
    assert (tmp_path / "demo" / "demo.png").stat().st_size > 20_000
