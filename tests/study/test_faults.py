"""Studies under faults: a corrupt part, two runs on one folder, a full disk, a Dask
worker killed mid-study, and no process left behind."""

from __future__ import annotations

import errno
import os
import shutil
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from condyle.study import StudyError, load_results, load_study, run_study, study_status
from condyle.study.store import folder_lock

from ._study_files import OAT, write_study

LHS = """
name = "faults"
seed = 9
[model]
file = "MODEL"
[flexion]
range_deg = [0, 60, 2]
[design]
kind = "lhs"
n = NCASES
[parameters]
"lateral.a_mm" = { delta = 1.0 }
"medial.yc_mm" = { delta = 1.0 }
[run]
batch_size = BATCH
"""


def _lhs(tmp_path, n=40, batch=2, name="s"):
    body = LHS.replace("NCASES", str(n)).replace("BATCH", str(batch))
    return write_study(tmp_path, body, name)


def test_corrupt_part_is_found_by_checksum_and_recomputed(tmp_path, capsys):
    from condyle.cli import main

    spec = load_study(write_study(tmp_path, OAT + "\n[run]\nbatch_size = 2\n"))
    out = tmp_path / "r"
    run_study(spec, output=out, workers=1)
    ref = load_results(out)
    part = out / "parts" / "part-000000.parquet"
    data = bytearray(part.read_bytes())
    data[:100] = np.random.default_rng(0).integers(0, 256, 100, dtype=np.uint8).tobytes()
    part.write_bytes(bytes(data))
    st = study_status(out)
    assert st["corrupt_parts"] == ["part-000000.parquet"] and st["remaining"] == 2
    assert main(["study", "status", str(out)]) == 0
    assert "fail their checksum" in capsys.readouterr().out
    with pytest.raises(StudyError, match=r"part-000000\.parquet\): corrupt, not read"):
        load_results(out)
    res = run_study(spec, output=out, workers=1)
    assert res.batches_run == 1
    pd.testing.assert_frame_equal(load_results(out), ref)
    assert study_status(out)["corrupt_parts"] == []


def test_a_second_run_on_the_same_folder_is_refused(tmp_path):
    spec = load_study(write_study(tmp_path, OAT))
    out = tmp_path / "r"
    with folder_lock(out):  # another run holds the folder
        with pytest.raises(StudyError, match=r"being written by another run \(pid \d+\)"):
            run_study(spec, output=out, workers=1)
    run_study(spec, output=out, workers=1)  # free again


def test_two_processes_started_together(tmp_path):
    """Two `condyle study run`s one second apart on one folder: the second is refused
    while the first writes, which completes; the table is the one of a clean run."""
    study = _lhs(tmp_path, n=500, batch=1)
    out = tmp_path / "r"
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
    a = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline and not (out / "parts").is_dir():
        time.sleep(0.05)
    time.sleep(1.0)
    assert a.poll() is None, "the first run ended before the second started"
    b = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    _, a_err = a.communicate(timeout=600)
    assert a.returncode == 0, a_err
    assert b.returncode == 1 and "being written by another run" in b.stderr
    clean = tmp_path / "clean"
    run_study(load_study(study), output=clean, workers=1)
    df = load_results(out)
    assert len(df) == 500 * 31 and not df.duplicated(["case_id", "flexion_deg"]).any()
    pd.testing.assert_frame_equal(df, load_results(clean))


def test_full_disk_simulated_keeps_what_was_written_and_resumes(tmp_path, monkeypatch):
    import pyarrow.parquet as pq

    study = _lhs(tmp_path, n=20, batch=2)
    out = tmp_path / "r"
    real = pq.write_table
    calls = {"n": 0}

    def failing(table, where, *a, **k):
        calls["n"] += 1
        if calls["n"] > 4:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(table, where, *a, **k)

    monkeypatch.setattr(pq, "write_table", failing)
    with pytest.raises(
        StudyError, match=r"part-000004\.parquet: cannot write \(the disk is full\)"
    ):
        run_study(load_study(study), output=out, workers=1)
    parts = sorted((out / "parts").iterdir())
    assert [p.name for p in parts if p.suffix == ".parquet"] == [
        f"part-{k:06d}.parquet" for k in range(4)
    ]
    assert not [p for p in parts if ".tmp" in p.name]  # no half-written files
    monkeypatch.setattr(pq, "write_table", real)
    res = run_study(load_study(study), output=out, workers=1)
    assert res.batches_skipped == 4
    clean = tmp_path / "clean"
    run_study(load_study(study), output=clean, workers=1)
    pd.testing.assert_frame_equal(load_results(out), load_results(clean))


def _mount_tmpfs(path: Path, size_kb: int) -> bool:
    path.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size_kb}k", "tmpfs", str(path)],
        capture_output=True,
    )
    return r.returncode == 0


def test_full_disk_on_a_small_tmpfs(tmp_path):
    """A real full disk: a 600 kB tmpfs (where this machine lets the tests mount one),
    grown after the failure; the resume completes the table as a clean run has it."""
    mnt = tmp_path / "disk"
    if shutil.which("mount") is None or not _mount_tmpfs(mnt, 600):
        pytest.skip("cannot mount a tmpfs here")
    try:
        study = _lhs(tmp_path, n=80, batch=2)
        out = mnt / "r"
        with pytest.raises(StudyError, match=r"cannot write \(the disk is full\)"):
            run_study(load_study(study), output=out, workers=1)
        n_done = len(list((out / "parts").glob("part-*.parquet")))
        assert 0 < n_done < 40
        assert study_status(out)["corrupt_parts"] == []
        subprocess.run(["mount", "-o", "remount,size=20m", str(mnt)], check=True)
        res = run_study(load_study(study), output=out, workers=1)
        assert res.batches_skipped == n_done
        clean = tmp_path / "clean"
        run_study(load_study(study), output=clean, workers=1)
        pd.testing.assert_frame_equal(load_results(out), load_results(clean))
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


def test_dask_worker_killed_mid_study(tmp_path):
    """One of two Dask workers killed while the study runs: it completes, and its table
    equals a serial run's (no duplicates, same values)."""
    pytest.importorskip("dask.distributed")
    from dask.distributed import Client, LocalCluster

    study = _lhs(tmp_path, n=60, batch=2)
    spec = load_study(study)
    cluster = LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        host="127.0.0.1",
    )
    killed = {}
    try:
        with Client(cluster) as client:
            pids = list(client.run(os.getpid).values())

            def progress(done, total):
                if done >= 6 and not killed:
                    os.kill(pids[0], signal.SIGKILL)
                    killed["at"] = done

            res = run_study(
                spec,
                executor=client.get_executor(),
                output=tmp_path / "dask",
                progress=progress,
            )
    finally:
        cluster.close()
    assert killed and res.batches_run == 30
    serial = tmp_path / "serial"
    run_study(spec, output=serial, workers=1)
    df = load_results(res.folder)
    assert len(df) == 60 * 31 and not df.duplicated(["case_id", "flexion_deg"]).any()
    pd.testing.assert_frame_equal(df, load_results(serial))


def _tagged(tag: str) -> list[int]:
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                env = (d / "environ").read_bytes().split(b"\0")
                state = (d / "stat").read_text().rpartition(")")[2].split()[0]
            except (OSError, IndexError):
                continue
            if f"CONDYLE_TEST_TAG={tag}".encode() in env and state != "Z":
                found.append(int(d.name))
    return found


@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs /proc")
def test_study_with_a_process_pool_leaves_no_process(tmp_path):
    study = _lhs(tmp_path, n=8, batch=2)
    tag = uuid.uuid4().hex
    env = dict(os.environ, CONDYLE_TEST_TAG=tag)
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "condyle.cli",
            "study",
            "run",
            str(study),
            "--out",
            str(tmp_path / "r"),
            "--workers",
            "2",
            "--quiet",
            "--no-plot",
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    assert _tagged(tag) == []
