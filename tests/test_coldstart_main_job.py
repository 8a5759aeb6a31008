"""The main job's cold path on one core (the slowest test: a file of its own, so that
the test workers can share the cold-start tests out; helpers from
``tests/test_coldstart.py``)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import uuid

import numpy as np
import pytest

from tests.test_coldstart import _cold_env, _numba_ready, _tagged, needs_proc


@needs_proc
@pytest.mark.slow
def test_main_job_cold_on_one_core_with_its_compiles_killed_and_delayed(tmp_path):
    """The main job's cold path, as on a slow laptop: a reduced paper study (both
    contact modes and a cohort of one) on a fresh cache, one core, ``CONDYLE_KERNELS``
    unset; the ligament-knee compile is killed a few seconds in (the job compiles those
    kernels itself, while the paper-mode family still runs interpreted and its compile,
    delayed, still runs), and no process outlives the job."""
    from tests.paper._paper_study import write_study

    extra = '[ligament]\nload_n = 700.0\n[[cohort.knees]]\nname = "Lenhart"\ntemplate = true\n'
    study = write_study(tmp_path, extra=extra)
    tag = uuid.uuid4().hex
    cmd = [sys.executable, "-m", "condyle.cli", "run", str(study), "--out", "out"]
    if shutil.which("taskset"):
        cmd = ["taskset", "-c", "0", *cmd]
    hook = "sliding=die:3,solver=delay:20"
    p = subprocess.run(
        cmd,
        cwd=tmp_path,
        env=_cold_env(tmp_path / "cache", tag, CONDYLE_TEST_COMPILE_HOOK=hook),
        capture_output=True,
        text=True,
        timeout=1500,
    )
    assert p.returncode == 0, p.stderr[-4000:]
    assert (
        "compiling the paper-mode knee solver and ligament-knee solver kernels in "
        "the background" in p.stderr
    )
    assert _tagged(tag) == []
    out = tmp_path / "out"
    report = (out / "report.md").read_text()
    assert "ligament" in report.lower()
    # the job compiled the ligament-knee family itself; the other child finished
    assert _numba_ready(tmp_path / "cache", "solver")
    assert _numba_ready(tmp_path / "cache", "sliding") is False  # no marker: killed
    # the answers are the warm ones: the same study with every kernel compiled (the
    # cold run's fits ran interpreted, which differ from the compiled fits' fastmath
    # sums by ~1e-13 mm; the solves pass that on at their tolerance)
    import pandas as pd

    from condyle.paper import run_paper_study

    run_paper_study(study, output=tmp_path / "warm", progress=False)
    for name, tol in (
        ("stance_kinematics.csv", 1e-8),
        ("stance_kinematics_ligament.csv", 1e-5),
        ("oat_effects.csv", 1e-8),
        ("oat_effects_ligament.csv", 1e-6),
        ("cohort.csv", 1e-5),
        ("meniscus.csv", 1e-8),
    ):
        cold = pd.read_csv(out / name)
        warm = pd.read_csv(tmp_path / "warm" / name)
        num = cold.select_dtypes("number").columns
        pd.testing.assert_frame_equal(cold.drop(columns=num), warm.drop(columns=num))
        np.testing.assert_allclose(cold[num], warm[num], rtol=0, atol=tol, err_msg=name)
    assert (out / "stance_kinematics.csv").exists()
    kin = pd.read_csv(out / "stance_kinematics.csv")
    assert kin["status"].eq("ok").all()
