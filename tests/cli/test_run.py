"""condyle run."""

from __future__ import annotations

from condyle.cli import main


def test_cli_run_reports_errors(tmp_path, capsys):
    rc = main(["run", str(tmp_path / "absent.toml")])
    assert rc == 1  # a failed input (2 is a usage error, 3 a --strict failure)
    assert "study file not found" in capsys.readouterr().err
