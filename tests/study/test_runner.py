"""Running studies: tidy Parquet parts, resume, failures recorded, executors."""

import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from condyle.study import (
    StudyError,
    load_results,
    load_study,
    run_study,
    study_status,
)

from ._study_files import OAT, write_study


def test_run_writes_tidy_table_and_resumes(tmp_path):
    spec = load_study(write_study(tmp_path, OAT))
    out = tmp_path / "res"
    r1 = run_study(spec, output=out, workers=1)
    assert r1.batches_run == r1.n_batches and r1.batches_skipped == 0
    df = load_results(out)
    assert len(df) == 6 * 4
    for col in (
        "case_id",
        "param_lateral.a_mm",
        "param_medial.theta_deg",
        "flexion_deg",
        "internal_rotation_deg",
        "adduction_deg",
        "tx_mm",
        "status",
        "case_status",
        "force_medial_anterior_n",
        "delta_lateral_posterior_x_mm",
    ):
        assert col in df.columns
    assert (df["case_status"] == "ok").all() and df["converged"].all()
    # resume: nothing to do, nothing duplicated
    r2 = run_study(spec, output=out, workers=1)
    assert r2.batches_run == 0 and r2.batches_skipped == r1.n_batches
    pd.testing.assert_frame_equal(load_results(out), df)
    st = study_status(out)
    assert (st["done"], st["failed"], st["remaining"]) == (6, 0, 0)
    # a different study into the same folder is refused
    other = load_study(write_study(tmp_path, OAT.replace("seed = 3", "seed = 4"), "o"))
    with pytest.raises(StudyError, match="different study"):
        run_study(other, output=out, workers=1)


def test_failing_case_is_recorded_and_the_rest_finish(tmp_path):
    body = OAT.replace(
        '"lateral.a_mm" = { levels = [25.0, 26.0] }',
        '"lateral.a_mm" = { levels = [-5.0, 26.0] }',
    )
    spec = load_study(write_study(tmp_path, body))
    out = tmp_path / "res"
    run_study(spec, output=out, workers=1)
    df = load_results(out)
    bad = df[df["param_lateral.a_mm"] == -5.0]
    assert (bad["case_status"] == "error").all() and (bad["status"] == "error").all()
    assert bad["error"].str.contains("a_mm must be > 0").all()
    assert bad["internal_rotation_deg"].isna().all()
    good = df[df["param_lateral.a_mm"] != -5.0]
    assert good["converged"].all()
    assert study_status(out)["failed"] == 1


def test_process_pool_and_dask_give_the_same_table(tmp_path):
    pytest.importorskip("dask.distributed")
    from dask.distributed import Client, LocalCluster

    body = OAT + "\n[run]\nbatch_size = 2\n"
    spec = load_study(write_study(tmp_path, body))
    serial = tmp_path / "serial"
    run_study(spec, output=serial, workers=1)
    pool = tmp_path / "pool"
    run_study(spec, output=pool, workers=2)
    cluster = LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        host="127.0.0.1",
    )
    try:
        with Client(cluster) as client:
            res = run_study(
                spec, executor=client.get_executor(), output=tmp_path / "dask"
            )
    finally:
        cluster.close()
    a = load_results(serial)
    pd.testing.assert_frame_equal(load_results(pool), a)
    pd.testing.assert_frame_equal(load_results(res.folder), a)


def test_sigkill_halfway_then_resume_gives_the_uninterrupted_table(tmp_path):
    body = """
    name = "kill"
    seed = 5
    [model]
    file = "MODEL"
    [flexion]
    range_deg = [0, 60, 2]
    [design]
    kind = "lhs"
    n = 300
    [parameters]
    "lateral.a_mm" = { delta = 1.0 }
    "medial.yc_mm" = { delta = 1.0 }
    [run]
    batch_size = 1
    """
    study = write_study(tmp_path, body)
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "condyle.cli",
        "study",
        "run",
        str(study),
        "--out",
        str(out),
        "--workers",
        "1",
        "--quiet",
        "--no-plot",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    parts = out / "parts"
    deadline = time.time() + 120
    while time.time() < deadline:
        if parts.is_dir() and len(list(parts.glob("part-*.parquet"))) >= 30:
            break
        if proc.poll() is not None:
            break
        time.sleep(0.005)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    n_parts = len(list(parts.glob("part-*.parquet")))
    assert 0 < n_parts < 300, n_parts  # killed halfway
    res = run_study(load_study(study), output=out, workers=1)
    assert res.batches_skipped == n_parts
    full = tmp_path / "full"
    run_study(load_study(study), output=full, workers=1)
    pd.testing.assert_frame_equal(load_results(out), load_results(full))


def test_resume_by_another_code_version_is_refused_unless_allowed(tmp_path, capsys):
    import json

    from condyle._provenance import code_version
    from condyle.cli import main

    path = write_study(tmp_path, OAT)
    spec = load_study(path)
    out = tmp_path / "r"
    run_study(spec, output=out, workers=1)
    man_path = out / "manifest.json"
    man = json.loads(man_path.read_text())
    assert man["code_version"] == code_version()
    first = load_results(out)
    # pretend an older version wrote it, and that one batch is still to do
    man["code_version"] = "0.0.1+old"
    man_path.write_text(json.dumps(man))
    parts = sorted((out / "parts").glob("part-*.parquet"))
    parts[-1].unlink()
    with pytest.raises(StudyError, match=r"written by condyle 0\.0\.1\+old"):
        run_study(spec, output=out, workers=1)
    assert not parts[-1].exists()  # nothing was mixed in
    rc = main(["study", "run", str(path), "--out", str(out), "--quiet", "--no-plot"])
    assert rc == 1 and "--allow-version-mismatch" in capsys.readouterr().err
    rc = main(
        [
            "study",
            "run",
            str(path),
            "--out",
            str(out),
            "--quiet",
            "--no-plot",
            "--allow-version-mismatch",
        ]
    )
    assert rc == 0
    man = json.loads(man_path.read_text())
    assert man["resumed_by_other_versions"][0]["code_version"] == code_version()
    pd.testing.assert_frame_equal(load_results(out), first)


def test_progress_bar_writes_no_carriage_returns_into_a_log(tmp_path, capfd):
    spec = load_study(write_study(tmp_path, OAT))
    run_study(spec, output=tmp_path / "p", workers=1, progress=True)
    err = capfd.readouterr().err
    assert "\r" not in err  # stderr is not a terminal here: no bar at all
