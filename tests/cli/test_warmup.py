"""condyle warmup."""

from __future__ import annotations

from condyle import _numba


def test_warmup_command_when_everything_is_ready(tmp_path, monkeypatch, capsys):
    from condyle.cli import main

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    for f in _numba.FAMILIES:
        _numba.mark_ready(f)
    assert main(["warmup"]) == 0
    assert "all kernels are compiled" in capsys.readouterr().out
