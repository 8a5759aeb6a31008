"""Parameter studies: designs, resumable runs, executors, failures, bad study files."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pandas as pd
import pytest

from condyle._paths import repo_root
from condyle.study import (
    StudyError,
    load_results,
    load_study,
    make_design,
    plot_study,
    run_study,
    study_status,
)

ROOT = repo_root()

MODEL = str(ROOT / "studies/models/knee_a.toml")


def write_study(tmp_path, body, name="s"):
    path = tmp_path / f"{name}.toml"
    path.write_text(textwrap.dedent(body).replace("MODEL", MODEL))
    return path


OAT = """
name = "oat"
seed = 3
[model]
file = "MODEL"
[flexion]
range_deg = [0, 30, 10]
[design]
kind = "oat"
[parameters]
"lateral.a_mm" = { levels = [25.0, 26.0] }
"medial.theta_deg" = { delta = 2.0, levels = 3 }
"""


def test_oat_design_is_the_hand_written_list(tmp_path):
    spec = load_study(write_study(tmp_path, OAT))
    d = make_design(spec)
    a0 = spec.base_model.lateral.a_mm
    t0 = spec.base_model.medial.theta_deg
    expected = [
        (a0, t0),
        (25.0, t0),
        (26.0, t0),
        (a0, t0 - 2.0),
        (a0, t0),
        (a0, t0 + 2.0),
    ]
    assert d.names == ("lateral.a_mm", "medial.theta_deg")
    assert np.allclose(d.values, expected)
    assert d.varied == (
        "",
        "lateral.a_mm",
        "lateral.a_mm",
        "medial.theta_deg",
        "medial.theta_deg",
        "medial.theta_deg",
    )
    assert list(d.level) == [-1, 0, 1, 0, 1, 2]
    # seeds come from the study seed, one per case, reproducibly
    assert np.array_equal(d.seeds, make_design(spec).seeds) and len(set(d.seeds)) == 6


def test_grid_lhs_sobol_designs(tmp_path):
    body = OAT.replace('kind = "oat"', 'kind = "grid"')
    assert make_design(load_study(write_study(tmp_path, body))).n_cases == 6
    body = OAT.replace('kind = "oat"', 'kind = "lhs"\nn = 20')
    d = make_design(load_study(write_study(tmp_path, body)))
    assert d.n_cases == 20
    assert d.values[:, 0].min() >= 25.0 and d.values[:, 0].max() <= 26.0
    body = OAT.replace('kind = "oat"', 'kind = "sobol"\nn = 16')
    assert make_design(load_study(write_study(tmp_path, body))).n_cases == 16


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


def test_flexion_from_csv_and_opensim(tmp_path):
    csv = tmp_path / "gait.csv"
    pd.DataFrame({"time": [0.0, 0.1, 0.2], "knee_flex": [2.0, 10.0, 15.0]}).to_csv(
        csv, index=False
    )
    body = OAT.replace(
        "range_deg = [0, 30, 10]",
        f'file = "{csv}"\ncolumn = "knee_flex"\ntime_column = "time"',
    )
    spec = load_study(write_study(tmp_path, body))
    assert list(spec.flexion_deg) == [2.0, 10.0, 15.0] and list(spec.time_s) == [
        0,
        0.1,
        0.2,
    ]
    mot = tmp_path / "walk.mot"
    mot.write_text(
        "Coordinates\nversion=1\nnRows=3\nnColumns=2\ninDegrees=no\nendheader\n"
        "time\tknee_angle_r\n0.0\t0.0\n0.1\t0.2\n0.2\t0.4\n"
    )
    body = OAT.replace(
        "range_deg = [0, 30, 10]", f'file = "{mot}"\ncolumn = "knee_angle_r"'
    )
    spec = load_study(write_study(tmp_path, body))
    assert spec.flexion_deg == pytest.approx(np.degrees([0.0, 0.2, 0.4]))


@pytest.mark.parametrize(
    "change,match",
    [
        (('kind = "oat"', 'kind = "oatt"'), r"\[design\] kind: unknown design 'oatt'"),
        (
            ('"lateral.a_mm"', '"lateral.d_mm"'),
            r"\[parameters\] 'lateral.d_mm': not a numeric",
        ),
        (
            ("range_deg = [0, 30, 10]", "range_deg = [0, 30]"),
            r"range_deg: expected \[start",
        ),
        (("seed = 3", "seed = -1"), "seed: must be an integer >= 0"),
        (
            ('file = "MODEL"', 'file = "nope.toml"'),
            r"\[model\] file: model file not found",
        ),
        (("[flexion]", "[flexionn]"), r"unknown key 'flexionn' \(did you mean 'flexion'"),
        (
            ('"lateral.a_mm" = { levels = [25.0, 26.0] }', '"lateral.a_mm" = 3'),
            "expected a table",
        ),
        (('kind = "oat"', 'kind = "lhs"'), r"\[design\] n: design 'lhs' needs n"),
    ],
)
def test_malformed_study_files(tmp_path, change, match):
    body = OAT.replace(*change)
    with pytest.raises(StudyError, match=match):
        load_study(write_study(tmp_path, body))


def test_malformed_toml_and_missing_file(tmp_path):
    with pytest.raises(StudyError, match="study file not found"):
        load_study(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [\n")
    with pytest.raises(StudyError, match="not valid TOML"):
        load_study(bad)


def test_morris_sensitivity_and_figures(tmp_path):
    pytest.importorskip("SALib")
    body = OAT.replace('kind = "oat"', 'kind = "morris"\nn = 3\nlevels = 4').replace(
        '"lateral.a_mm" = { levels = [25.0, 26.0] }',
        '"lateral.a_mm" = { range = [25.0, 27.0] }',
    )
    spec = load_study(write_study(tmp_path, body))
    out = tmp_path / "m"
    run_study(spec, output=out, workers=1)
    written = plot_study(out)
    sens = pd.read_csv(written["sensitivity_csv"][0])
    assert set(sens["index"]) == {"mu_star", "sigma"}
    assert set(sens["parameter"]) == {"lateral.a_mm", "medial.theta_deg"}
    assert written["sensitivity"][0].stat().st_size > 20_000
