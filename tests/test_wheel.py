"""The wheel as people install it: built from this checkout, installed into a fresh
virtual environment, and run from an empty folder (nothing of the checkout in reach):
the demo, the Lenhart model, a solve of a built-in model and a small built-in study."""

from __future__ import annotations

import os
import subprocess
import sys
import time
import zipfile

import pytest

from condyle._paths import repo_root

ROOT = repo_root()
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    if not (ROOT / "pyproject.toml").is_file():
        pytest.skip("needs a checkout to build the wheel from")
    work = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            str(ROOT),
            "--no-deps",
            "-q",
            "-w",
            str(work / "dist"),
        ],
        check=True,
        capture_output=True,
        text=True,
        cwd=work,
    )
    wheel = next((work / "dist").glob("condyle-*.whl"))
    venv = work / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    # without PYTHONPATH: a checkout on it (its build's egg-info) would look installed
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    r = subprocess.run(
        [str(py), "-m", "pip", "install", "-q", str(wheel)],
        capture_output=True,
        text=True,
        env=env,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    return wheel, venv


def _run(venv, args, cwd, env=None):
    e = {
        k: v
        for k, v in os.environ.items()
        if not k.startswith(("CONDYLE_", "PYTHONPATH"))
    }
    e.update(env or {})
    t = time.perf_counter()
    p = subprocess.run(
        [str(venv / "bin" / "condyle"), *args],
        cwd=cwd,
        env=e,
        capture_output=True,
        text=True,
        timeout=900,
    )
    return p, time.perf_counter() - t


def test_wheel_carries_the_data_and_its_notices(installed, record_property):
    wheel, _ = installed
    record_property("wheel_bytes", wheel.stat().st_size)
    names = zipfile.ZipFile(wheel).namelist()
    for must in (
        "condyle/_shipped/meshes/mskt_kneeA_R_femur_bone.ply",
        "condyle/_shipped/meshes/PROVENANCE.md",
        "condyle/_shipped/meshes/LICENSES/MPL-2.0.txt",
        "condyle/_shipped/meshes/LICENSES/Apache-2.0.txt",
        "condyle/_shipped/studies/paper.toml",
        "condyle/_shipped/studies/models/lenhart2015.toml",
        "condyle/_shipped/studies/data/gray2019_biplane_tibiofemoral_gait_mean_sd.csv",
        "condyle/plots/knee3d.html",
        "condyle/plots/_vendor/three.module.min.js",
        "condyle/plots/_vendor/three.LICENSE",
        "condyle/plots/_vendor/PROVENANCE.md",
    ):
        assert must in names, must
    # the licence texts are also where packaging tools look for them
    licences = {n.rsplit("/", 1)[-1] for n in names if ".dist-info/licenses/" in n}
    assert {"LICENSE", "MPL-2.0.txt", "Apache-2.0.txt", "MIT-mskt.txt"} <= licences
    assert "three.LICENSE" in licences
    assert wheel.stat().st_size < 8 * 2**20  # small: a few MB


def test_commands_from_an_empty_folder(installed, tmp_path, record_property):
    _, venv = installed
    cwd = tmp_path / "empty"
    cwd.mkdir()
    cache = {"NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    times = {}
    for name, args in (
        ("demo", ["demo", "--out", "d"]),
        ("model lenhart2015", ["model", "lenhart2015", "--out", "l.toml"]),
        ("solve knee_a", ["solve", "knee_a", "--flexion", "0:60:10", "--out", "k.csv"]),
        (
            "solve lenhart2015",
            ["solve", "l.toml", "--flexion", "0:60:20", "--out", "l.csv"],
        ),
        ("study run oat_small", ["study", "run", "oat_small", "--out", "s", "--no-plot"]),
        ("examples copy", ["examples", "copy", "oat_small", "--to", "mine.toml"]),
    ):
        p, dt = _run(venv, args, cwd, cache)
        assert p.returncode == 0, f"{name}: {p.stderr[-2000:]}"
        times[name] = dt
    assert (cwd / "d").is_dir() and (cwd / "k.csv").is_file()
    assert (cwd / "s" / "manifest.json").is_file()
    # the copied study runs from where it was put
    p, _ = _run(
        venv, ["study", "run", "mine.toml", "--out", "s2", "--no-plot"], cwd, cache
    )
    assert p.returncode == 0, p.stderr[-2000:]
    # the 3-D view finds its embedded three.js in the installed package
    q = subprocess.run(
        [
            str(venv / "bin" / "python"),
            "-c",
            "from condyle.plots.knee3d import _vendored;"
            "print(len(_vendored('_vendor/three.module.min.js')))",
        ],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert q.returncode == 0 and int(q.stdout) > 600_000, q.stderr[-2000:]
    record_property("seconds", {k: round(v, 2) for k, v in times.items()})
    assert times["demo"] < 60.0  # small work: interpreted, no minute-long compile
