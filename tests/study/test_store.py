"""The results folder on its own: parts and their checksums, the manifest, the lock and
the status, on synthetic parts (no solve)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from condyle.study import store
from condyle.study.designs import make_design
from condyle.study.spec import StudyError, load_study
from condyle.study.store import (
    corrupt_parts,
    folder_lock,
    load_results,
    part_ok,
    part_path,
    prepare_folder,
    study_status,
    write_part,
)

from ._study_files import OAT, write_study


def _part(case_ids, flexion_deg, converged=None, status=None) -> pd.DataFrame:
    n = len(case_ids)
    return pd.DataFrame(
        {
            "case_id": np.asarray(case_ids, dtype=np.int64),
            "flexion_deg": np.asarray(flexion_deg, dtype=float),
            "converged": np.ones(n, bool) if converged is None else np.asarray(converged),
            "case_status": ["ok"] * n if status is None else list(status),
            "ir_deg": np.arange(n, dtype=float) * 0.5,
        }
    )


def _folder(tmp_path, n_cases=3, n_batches=2):
    out = tmp_path / "run"
    (out / "parts").mkdir(parents=True)
    man = {"name": "synthetic", "n_cases": n_cases, "n_batches": n_batches}
    (out / "manifest.json").write_text(json.dumps(man))
    return out


def test_part_round_trip_and_checksum(tmp_path):
    out = _folder(tmp_path)
    p = part_path(out, 7)
    assert p.name == "part-000007.parquet"
    df = _part([0, 0, 1], [0.0, 10.0, 0.0])
    write_part(df, p)
    assert part_ok(p)
    assert p.with_name(p.name + ".sha256").read_text().strip() == store._sha256(p)
    assert not list((out / "parts").glob("*.tmp*"))  # written atomically, no leftovers
    pd.testing.assert_frame_equal(load_results(out), df)


def test_a_flipped_byte_or_a_missing_checksum_marks_the_part_corrupt(tmp_path):
    out = _folder(tmp_path)
    a, b = part_path(out, 0), part_path(out, 1)
    write_part(_part([0], [0.0]), a)
    write_part(_part([1], [0.0]), b)
    raw = bytearray(a.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    a.write_bytes(bytes(raw))
    b.with_name(b.name + ".sha256").unlink()
    assert not part_ok(a) and not part_ok(b)
    assert not part_ok(part_path(out, 2))  # absent
    assert corrupt_parts(out) == [a, b]
    with pytest.raises(StudyError, match=r"2 part file\(s\) fail their checksum"):
        load_results(out)


def test_results_are_sorted_by_case_and_frame_across_parts(tmp_path):
    out = _folder(tmp_path)
    write_part(_part([2, 2, 0], [10.0, 0.0, 10.0]), part_path(out, 0))
    write_part(_part([1, 0], [0.0, 0.0]), part_path(out, 1))
    df = load_results(out)
    assert list(zip(df["case_id"], df["flexion_deg"], strict=True)) == [
        (0, 0.0),
        (0, 10.0),
        (1, 0.0),
        (2, 0.0),
        (2, 10.0),
    ]
    sub = load_results(out, columns=["case_id", "flexion_deg"])
    assert list(sub.columns) == ["case_id", "flexion_deg"]
    with pytest.raises(FileNotFoundError, match="no results"):
        load_results(tmp_path / "empty")


def test_status_counts_done_failed_remaining_and_corrupt(tmp_path):
    out = _folder(tmp_path, n_cases=4, n_batches=3)
    # case 0 fine; case 1 has one frame that did not converge; case 2 failed outright
    write_part(
        _part([0, 0, 1, 1], [0, 10, 0, 10], converged=[True, True, True, False]),
        part_path(out, 0),
    )
    write_part(_part([2], [0], converged=[False], status=["failed"]), part_path(out, 1))
    write_part(_part([3], [0]), part_path(out, 2))
    part_path(out, 2).write_bytes(b"not parquet")  # its checksum no longer matches
    st = study_status(out)
    assert st == {
        "name": "synthetic",
        "n_cases": 4,
        "done": 3,
        "failed": 2,
        "remaining": 1,
        "frames_failed": 2,
        "n_batches": 3,
        "corrupt_parts": ["part-000002.parquet"],
    }


def test_status_of_something_that_is_not_a_study_folder(tmp_path):
    with pytest.raises(FileNotFoundError, match="not a study folder"):
        study_status(tmp_path)
    (tmp_path / "manifest.json").write_text("{ half")
    with pytest.raises(StudyError, match="unreadable manifest"):
        study_status(tmp_path)


def test_manifest_is_kept_and_another_study_or_version_is_refused(tmp_path, monkeypatch):
    spec = load_study(write_study(tmp_path, OAT))
    design = make_design(spec)
    out = tmp_path / "run"
    man = prepare_folder(spec, out, design, batch_size=2)
    assert man["n_cases"] == design.n_cases and man["n_batches"] == -(
        -design.n_cases // 2
    )
    assert (
        json.loads((out / "manifest.json").read_text())["study_hash"] == spec.study_hash()
    )
    assert (out / "study.toml").read_text() == (tmp_path / "s.toml").read_text()
    # resuming the same study returns the stored manifest, stale temporaries swept
    stale = out / "parts" / "part-000000.parquet.tmp123"
    stale.write_bytes(b"x")
    assert prepare_folder(spec, out, design, batch_size=2) == man
    assert not stale.exists()
    other = load_study(write_study(tmp_path, OAT.replace("seed = 3", "seed = 4"), "t"))
    with pytest.raises(StudyError, match="holds a different study"):
        prepare_folder(other, out, make_design(other), batch_size=2)
    monkeypatch.setattr(store, "code_version", lambda: "9.9.9")
    with pytest.raises(StudyError, match=r"this is 9\.9\.9: resuming would mix"):
        prepare_folder(spec, out, design, batch_size=2)
    prepare_folder(spec, out, design, batch_size=2, allow_version_mismatch=True)
    resumed = json.loads((out / "manifest.json").read_text())["resumed_by_other_versions"]
    assert [r["code_version"] for r in resumed] == ["9.9.9"]
    (out / "manifest.json").write_text("{ half")
    with pytest.raises(StudyError, match="unreadable manifest; move the folder away"):
        prepare_folder(spec, out, design, batch_size=2)


def test_the_lock_refuses_a_second_holder_and_names_the_first(tmp_path):
    out = tmp_path / "run"
    with folder_lock(out):
        with pytest.raises(StudyError, match=r"being written by another run \(pid \d+\)"):
            with folder_lock(out):
                pass  # pragma: no cover - never entered
    with folder_lock(out):  # released: taken again
        assert (out / ".lock").is_file()


def test_a_write_that_fails_names_the_part_and_leaves_nothing(tmp_path, monkeypatch):
    out = _folder(tmp_path)
    p = part_path(out, 0)

    def full(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(store.os, "replace", full)
    with pytest.raises(
        StudyError, match=r"part-000000\.parquet: cannot write \(the disk is full\)"
    ):
        write_part(_part([0], [0.0]), p)
    assert list((out / "parts").iterdir()) == []
