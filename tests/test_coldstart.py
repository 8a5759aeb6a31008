"""First use: interpreted kernels give the compiled answers; the cold-start policy."""

from __future__ import annotations

import numpy as np
import pytest

from condyle import _numba
from condyle._paths import repo_root
from condyle.model import load_model


def _arc(seed, n=80, span=2.4, noise=0.1):
    rng = np.random.default_rng(seed)
    t = np.linspace(0.2, 0.2 + span, n)
    pts = np.column_stack([26 * np.cos(t) + 1.0, 21 * np.sin(t) - 2.0])
    return pts + rng.normal(0, noise, pts.shape)


@pytest.mark.parametrize("kw", [{}, {"loss": "soft_l1"}, {"method": "direct"}])
def test_interpreted_fits_equal_compiled(kw):
    from condyle.fitting import _kernels as K
    from condyle.fitting import fit_ellipse

    with _numba.interpreted("fitting"):  # the dispatchers are swapped for Python
        assert not hasattr(K.fit_batch, "py_func") and not hasattr(K.fit_one, "py_func")
    assert hasattr(K.fit_batch, "py_func")
    for seed in range(4):
        pts = _arc(seed)
        pts[::17] += 3.0  # a few outliers: the automatic robust switch runs too
        a = fit_ellipse(pts, **kw)
        with _numba.interpreted("fitting"):
            b = fit_ellipse(pts, **kw)
        assert a.status == b.status
        np.testing.assert_allclose(b.params, a.params, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(b.stderr, a.stderr, rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("name", ["knee_a.toml", "lenhart2015.toml"])
def test_interpreted_solves_equal_compiled(name):
    from condyle.solver import solve

    m = load_model(repo_root() / "studies" / "models" / name)
    flex = np.arange(0.0, 61.0, 5.0)
    a = solve(m, flex)
    fam = "sliding" if m.contact == "ligament" else "solver"
    from condyle.solver import _kernels, _sliding

    mod = _sliding if fam == "sliding" else _kernels
    with _numba.interpreted(fam):
        assert not hasattr(mod.solve_batch, "py_func")
        b = solve(m, flex)
    assert hasattr(mod.solve_batch, "py_func")
    np.testing.assert_array_equal(a.status, b.status)
    np.testing.assert_allclose(
        b.internal_rotation_deg, a.internal_rotation_deg, atol=1e-9
    )
    np.testing.assert_allclose(b.translation_mm, a.translation_mm, atol=1e-9)
    np.testing.assert_allclose(
        b.stiffness_min_n_per_mm, a.stiffness_min_n_per_mm, rtol=1e-6
    )


def test_modes_and_readiness(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CONDYLE_KERNELS", "auto")
    assert not _numba.kernels_ready("fitting")
    started = []
    monkeypatch.setattr(
        _numba, "start_background", lambda fams: started.extend(fams) or fams
    )
    # small work on a cold cache: interpreted now, compiled in the background
    assert _numba.first_use("fit", "fitting", small=True) == ("fitting",)
    assert started == ["fitting"]
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "compile in the background" in err
    # large work: compiled here, with one line saying so
    assert _numba.first_use("study run", "solver", small=False) == ()
    assert "compiling the paper-mode knee solver kernels" in capsys.readouterr().err
    # once the warm-up marked the family, nothing is said and nothing is interpreted
    _numba.mark_ready("fitting")
    assert _numba.kernels_ready("fitting")
    assert _numba.first_use("fit", "fitting", small=True) == ()
    assert capsys.readouterr().err == ""
    with _numba.interpreted("solver"):
        assert (
            _numba.mode("solver") == "interpreted"
            and _numba.mode("fitting") == "compiled"
        )
    assert _numba.mode("solver") == "compiled"
    monkeypatch.setenv("CONDYLE_KERNELS", "compiled")
    assert _numba.first_use("solve", "sliding", small=True) == ()


def test_a_live_compile_elsewhere_is_not_duplicated(tmp_path, monkeypatch):
    import os

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    lock = _numba.lock_path("solver")
    lock.write_text(str(os.getppid()))  # a live process that is not this one
    assert _numba.compiling_elsewhere("solver")
    assert _numba.start_background(["solver"]) == ["solver"]
    assert "solver" not in _numba._BACKGROUND
    lock.write_text("999999999")  # a dead pid: the lock is stale
    assert not _numba.compiling_elsewhere("solver")


def test_warmup_command_when_everything_is_ready(tmp_path, monkeypatch, capsys):
    from condyle.cli import main

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    for f in _numba.FAMILIES:
        _numba.mark_ready(f)
    assert main(["warmup"]) == 0
    assert "all kernels are compiled" in capsys.readouterr().out
