"""The command line as a whole: help, exit codes, verbose logging."""

from __future__ import annotations

from condyle._paths import repo_root
from condyle.cli import main

ROOT = repo_root()


def test_no_command_prints_help(capsys):
    assert main([]) == 2  # a usage error
    out = capsys.readouterr().out
    assert "exit codes" in out and "3  --strict" in out


def test_exit_codes_usage_input_strict(tmp_path, capsys):
    # 2: a usage error (unknown option, unknown command)
    assert main(["fit", "x.csv", "--bogus"]) == 2
    assert main(["nocommand"]) == 2
    # 1: a failed input
    assert main(["fit", str(tmp_path / "missing.csv")]) == 1
    assert "points file not found" in capsys.readouterr().err
    # 3: --strict and a failed result (collinear points: no ellipse)
    line = tmp_path / "line.csv"
    line.write_text("x,y\n" + "\n".join(f"{i},{2 * i}" for i in range(10)))
    assert main(["fit", str(line)]) == 0
    assert main(["fit", str(line), "--strict"]) == 3


def test_verbose_after_the_command_logs_the_stages(tmp_path, caplog):
    import logging

    study = str(ROOT / "studies/examples/oat_small.toml")
    lg = logging.getLogger("condyle")
    try:
        with caplog.at_level(logging.DEBUG):  # let every record through to caplog
            args = ["study", "run", study, "--quiet", "--no-plot"]
            assert main([*args, "--out", str(tmp_path / "a")]) == 0
            assert "batch 0 done" not in caplog.text  # quiet by default
            assert main([*args, "--out", str(tmp_path / "b"), "-v"]) == 0
            assert "oat_small: batch 0 done" in caplog.text
            caplog.clear()
            assert main(["-v", *args, "--out", str(tmp_path / "c")]) == 0
            assert "oat_small: batch 0 done" in caplog.text
    finally:
        lg.setLevel(logging.NOTSET)
