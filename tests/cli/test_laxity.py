"""condyle laxity."""

from __future__ import annotations

from condyle._paths import repo_root
from condyle.cli import main


def test_laxity_command(tmp_path, capsys):
    out = tmp_path / "lax.csv"
    model = repo_root() / "studies" / "models" / "lenhart2015.toml"
    assert main(["laxity", str(model), "--flexion", "0,30", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "laxity at 2 angles" in text and "IE" in text and out.is_file()
