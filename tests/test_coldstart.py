"""First use: interpreted twins give the compiled answers and never mix with compiled
code; the cold-start policy; no command leaves a process behind.

The subprocess tests run what a new user runs first: a fresh kernel cache (an empty
``NUMBA_CACHE_DIR``), ``CONDYLE_KERNELS`` unset, and for the main job one core
(``taskset -c 0``, where it exists) with its background compiles delayed and killed
by the test hook of :mod:`condyle._warmup`.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from condyle import _coldstart, _numba
from condyle._numba import interpreted, kernels
from condyle._paths import repo_root
from condyle.model import load_model

ROOT = repo_root()


def _arc(seed, n=80, span=2.4, noise=0.1):
    rng = np.random.default_rng(seed)
    t = np.linspace(0.2, 0.2 + span, n)
    pts = np.column_stack([26 * np.cos(t) + 1.0, 21 * np.sin(t) - 2.0])
    return pts + rng.normal(0, noise, pts.shape)


@pytest.mark.parametrize("kw", [{}, {"loss": "soft_l1"}, {"method": "direct"}])
def test_interpreted_fits_equal_compiled(kw):
    from condyle.fitting import _kernels as K
    from condyle.fitting import fit_ellipse

    with interpreted("fitting"):  # the twin's plain functions; the module untouched
        assert not hasattr(kernels(K).fit_batch, "py_func")
        assert hasattr(K.fit_batch, "py_func") and hasattr(K.fit_one, "py_func")
    assert kernels(K) is K
    for seed in range(4):
        pts = _arc(seed)
        pts[::17] += 3.0  # a few outliers: the automatic robust switch runs too
        a = fit_ellipse(pts, **kw)
        with interpreted("fitting"):
            b = fit_ellipse(pts, **kw)
        assert a.status == b.status
        np.testing.assert_allclose(b.params, a.params, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(b.stderr, a.stderr, rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("name", ["knee_a.toml", "lenhart2015.toml"])
def test_interpreted_solves_equal_compiled(name):
    from condyle.solver import _kernels, _sliding, solve

    m = load_model(ROOT / "studies" / "models" / name)
    flex = np.arange(0.0, 61.0, 5.0)
    a = solve(m, flex)
    fam = "sliding" if m.contact == "ligament" else "solver"
    mod = _sliding if fam == "sliding" else _kernels
    with interpreted(fam):
        assert not hasattr(kernels(mod).solve_batch, "py_func")
        b = solve(m, flex)
    np.testing.assert_array_equal(a.status, b.status)
    # the ligament knee's ellipsoid wraps stop their inner iterations at a tolerance,
    # so last-bit differences between compiled and interpreted arithmetic can change
    # an iteration count: 5e-8 deg on this path; the paper mode has no inner solve
    tol = 1e-6 if fam == "sliding" else 1e-9
    np.testing.assert_allclose(b.internal_rotation_deg, a.internal_rotation_deg, atol=tol)
    np.testing.assert_allclose(b.translation_mm, a.translation_mm, atol=tol)
    np.testing.assert_allclose(
        b.stiffness_min_n_per_mm, a.stiffness_min_n_per_mm, rtol=1e-6
    )


def test_twins_see_only_twins_and_modules_stay_compiled():
    from condyle.fitting import _kernels as F
    from condyle.geometry import _ellipse_kernels as E
    from condyle.solver import _kernels as K
    from condyle.solver import _sliding as S

    with interpreted(("solver", "sliding", "fitting")):
        tS, tK = kernels(S), kernels(K)
        assert tS is not S and tK is not K
        assert tS._kernels is tK  # a twin's kernel imports are twins
        assert kernels(F).foot_points_batch is kernels(E).foot_points_batch
        for twin in (tS, tK, kernels(F), kernels(E)):
            assert not any(hasattr(v, "py_func") for v in vars(twin).values())
        # the compiled modules are what they were: every kernel a dispatcher
        for mod in (S, K, F, E):
            assert hasattr(
                mod.__dict__[
                    "solve_batch"
                    if mod in (S, K)
                    else ("fit_batch" if mod is F else "rotate_into")
                ],
                "py_func",
            )
        assert hasattr(K._rz_apply, "py_func") and hasattr(S.rotations, "py_func")
    assert kernels(S) is S and kernels(K) is K


def test_interpreted_is_per_context():
    from condyle.solver import _kernels as K

    seen = {}
    with interpreted("solver"):
        t = threading.Thread(target=lambda: seen.update(other=kernels(K)))
        t.start()
        t.join()
        seen["here"] = kernels(K)
        with interpreted("fitting"):  # nested blocks add families
            assert _numba.mode("solver") == _numba.mode("fitting") == "interpreted"
        assert _numba.mode("fitting") == "compiled"
    assert seen["other"] is K and seen["here"] is not K
    with pytest.raises(ValueError, match="unknown kernel family 'solvr'"):
        with interpreted("solvr"):
            pass


def test_policy(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CONDYLE_KERNELS", "auto")
    assert not _numba.kernels_ready("fitting")
    # small work on a cold cache: interpreted, and no process started
    assert _coldstart.first_use("fit", "fitting", small=True) == ("fitting",)
    assert _coldstart.children() == {}
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "interpreted" in err and "condyle warmup" in err
    # large work: compiled here, with one line saying so
    assert _coldstart.first_use("study run", "solver", small=False) == ()
    assert "compiling the paper-mode knee solver kernels" in capsys.readouterr().err
    # once the warm-up marked the family, nothing is said and nothing is interpreted
    _numba.mark_ready("fitting")
    assert _numba.kernels_ready("fitting")
    assert _coldstart.first_use("fit", "fitting", small=True) == ()
    assert capsys.readouterr().err == ""
    monkeypatch.setenv("CONDYLE_KERNELS", "compiled")
    assert _coldstart.first_use("solve", "sliding", small=True) == ()
    monkeypatch.setenv("CONDYLE_KERNELS", "interpreted")
    assert _coldstart.first_use("solve", "fitting", small=False) == ("fitting",)
    monkeypatch.setenv("CONDYLE_KERNELS", "fast")
    with pytest.raises(ValueError, match="CONDYLE_KERNELS must be"):
        _coldstart.first_use("solve", "solver", small=True)


def test_a_live_compile_elsewhere_is_not_duplicated(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    lock = _numba.lock_path("solver")
    lock.write_text(str(os.getppid()))  # a live process that is not this one
    assert _coldstart.compiling_elsewhere("solver")
    assert _coldstart.start_compiles(["solver"]) == ["solver"]
    assert _coldstart.children() == {}
    lock.write_text("999999999")  # a dead pid: the lock is stale
    assert not _coldstart.compiling_elsewhere("solver")


# --------------------------------------------------------- whole processes, cold
def _cold_env(cache: Path, tag: str, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("CONDYLE_")}
    env.update(NUMBA_CACHE_DIR=str(cache), CONDYLE_TEST_TAG=tag, **extra)
    return env


def _tagged(tag: str) -> list[int]:
    """Live processes whose environment holds ``CONDYLE_TEST_TAG=tag``."""
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            env = (d / "environ").read_bytes()
            stat = (d / "stat").read_text()
        except OSError:
            continue
        if f"CONDYLE_TEST_TAG={tag}".encode() in env.split(b"\0"):
            if stat.rpartition(")")[2].split()[0] != "Z":  # not a zombie
                found.append(int(d.name))
    return found


needs_proc = pytest.mark.skipif(
    not Path("/proc/self/environ").exists(), reason="needs /proc (Linux)"
)


@needs_proc
def test_reproduction_of_issue_23_on_a_fresh_cache(tmp_path):
    """The ligament knee solved with the paper-mode family interpreted, on a cache that
    holds no kernel: its kernels compile in-process and see only compiled code."""
    code = (
        "import numpy as np, condyle\n"
        "from condyle._numba import interpreted\n"
        "m = condyle.load_model('studies/models/lenhart2015.toml')\n"
        "with interpreted('solver'):\n"
        "    k = condyle.solve(m, np.arange(0, 31, 10.0))\n"
        "print(repr(k.internal_rotation_deg.tolist()), k.status.tolist())\n"
    )
    p = subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        env=_cold_env(tmp_path / "cache", "repro"),
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    ir, status = p.stdout.strip().split("] ")
    m = load_model(ROOT / "studies" / "models" / "lenhart2015.toml")
    from condyle.solver import solve

    ref = solve(m, np.arange(0, 31, 10.0))
    np.testing.assert_allclose(eval(ir + "]"), ref.internal_rotation_deg, atol=1e-9)
    assert eval(status) == ref.status.tolist()


@needs_proc
def test_small_command_starts_no_process(tmp_path):
    pts = tmp_path / "p.csv"
    xy = _arc(3, n=60)
    np.savetxt(pts, xy, delimiter=",", header="x_mm,y_mm", comments="")
    tag = uuid.uuid4().hex
    p = subprocess.run(
        [sys.executable, "-m", "condyle.cli", "fit", str(pts)],
        cwd=tmp_path,
        env=_cold_env(tmp_path / "cache", tag),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    assert "interpreted" in p.stderr and "condyle warmup" in p.stderr
    assert _tagged(tag) == []
    assert not list((tmp_path / "cache").glob("*.ready"))  # nothing compiled


@needs_proc
def test_killed_command_takes_its_compile_with_it(tmp_path):
    """A command killed (SIGKILL, as a cancelled cluster job) while its child compiles:
    the child ends too."""
    tag = uuid.uuid4().hex
    code = (
        "import time, sys\n"
        "from condyle import _coldstart\n"
        "print(_coldstart.start_compiles(['solver']), flush=True)\n"
        "time.sleep(600)\n"
    )
    parent = subprocess.Popen(
        [sys.executable, "-c", code],
        cwd=ROOT,
        env=_cold_env(tmp_path / "cache", tag),
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert parent.stdout.readline().strip() == "['solver']"
        t0 = time.monotonic()
        while len(_tagged(tag)) < 2 and time.monotonic() - t0 < 30:
            time.sleep(0.1)
        assert len(_tagged(tag)) == 2  # the command and its compile
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        t0 = time.monotonic()
        while _tagged(tag) and time.monotonic() - t0 < 10:
            time.sleep(0.1)
        assert _tagged(tag) == []
    finally:
        parent.kill()
        parent.wait()
        parent.stdout.close()


def _numba_ready(cache: Path, family: str) -> bool:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    code = f"from condyle._numba import kernels_ready; print(kernels_ready({family!r}))"
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return out.stdout.strip() == "True"
