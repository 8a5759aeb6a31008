"""A study's results folder: the manifest, the Parquet part files, reading them back.

::

    manifest.json      study hash, resolved study, seed, code version, package versions,
                       git revision (and any resume by another code version, if allowed)
    study.toml         a copy of the study file
    parts/part-NNNNNN.parquet   one file per batch of cases, written atomically

A folder holding a different study is refused; one written by another code version
(package version or git revision) is refused too unless the resume is explicitly
allowed, and then recorded in the manifest.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from pathlib import Path

from condyle._provenance import code_version, git_revision, versions
from condyle.study.designs import Design
from condyle.study.spec import StudyError, StudySpec

__all__ = ["load_results", "part_path", "prepare_folder", "study_status", "write_part"]

FORMAT = "condyle.study/1"


def _check_version(old: dict, man_path: Path, allow: bool) -> None:
    """Refuse to resume a folder written by another code version (unless ``allow``, in
    which case the resume is recorded in the manifest)."""
    now = code_version()
    was = old.get("code_version")
    if was == now:
        return
    if not allow:
        raise StudyError(
            f"{man_path.parent} was written by condyle {was or 'of an unknown version'}, "
            f"this is {now}: resuming would mix results of two code versions. Use "
            "another output folder, or allow it explicitly (--allow-version-mismatch; "
            "recorded in the manifest)"
        )
    old.setdefault("resumed_by_other_versions", []).append(
        {"code_version": now, "at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    )
    _write_manifest(man_path, old)


def _write_manifest(man_path: Path, manifest: dict) -> None:
    tmp = man_path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(manifest, indent=2, default=str))
    tmp.replace(man_path)


def prepare_folder(
    spec: StudySpec,
    out: Path,
    design: Design,
    batch_size: int,
    allow_version_mismatch: bool = False,
) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    (out / "parts").mkdir(exist_ok=True)
    for stale in (out / "parts").glob("part-*.parquet.tmp*"):  # from a killed run
        stale.unlink(missing_ok=True)
    man_path = out / "manifest.json"
    h = spec.study_hash()
    if man_path.exists():
        try:
            old = json.loads(man_path.read_text())
        except json.JSONDecodeError:
            raise StudyError(
                f"{man_path}: unreadable manifest; move the folder away"
            ) from None
        if old.get("study_hash") != h:
            raise StudyError(
                f"{out} holds a different study ({old.get('name')!r}, hash "
                f"{str(old.get('study_hash'))[:12]}); refusing to mix results: choose "
                "another output folder"
            )
        _check_version(old, man_path, allow_version_mismatch)
        return old
    manifest = {
        "format": FORMAT,
        "name": spec.name,
        "study_hash": h,
        "seed": spec.seed,
        "n_cases": design.n_cases,
        "n_frames": len(spec.flexion_deg),
        "batch_size": batch_size,
        "n_batches": math.ceil(design.n_cases / batch_size),
        "parameters": list(design.names),
        "design": spec.design,
        "code_version": code_version(),
        "versions": versions(),
        "git": git_revision(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "report": spec.report,
        "study": spec.resolved(),
    }
    _write_manifest(man_path, manifest)
    if spec.source_file and Path(spec.source_file).is_file():
        shutil.copyfile(spec.source_file, out / "study.toml")
    return manifest


def part_path(out: Path, k: int) -> Path:
    return out / "parts" / f"part-{k:06d}.parquet"


def write_part(df, path: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df, preserve_index=False)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    pq.write_table(table, tmp)
    os.replace(tmp, path)  # atomic: a part file is complete or absent


def load_results(folder: str | Path, columns: list[str] | None = None):
    """All results of a study folder as one DataFrame (sorted by case and frame)."""
    import pandas as pd
    import pyarrow.parquet as pq

    parts = sorted((Path(folder) / "parts").glob("part-*.parquet"))
    if not parts:
        raise FileNotFoundError(f"{folder}: no results (no parts/part-*.parquet)")
    frames = [pq.read_table(p, columns=columns).to_pandas() for p in parts]
    df = pd.concat(frames, ignore_index=True)
    return df.sort_values(["case_id", "flexion_deg"], kind="stable", ignore_index=True)


def study_status(folder: str | Path) -> dict:
    """Done / failed / remaining cases of a study folder."""
    import pyarrow.parquet as pq

    folder = Path(folder)
    man_path = folder / "manifest.json"
    if not man_path.is_file():
        raise FileNotFoundError(f"{folder}: not a study folder (no manifest.json)")
    man = json.loads(man_path.read_text())
    done = 0
    failed = 0
    frames_failed = 0
    for p in sorted((folder / "parts").glob("part-*.parquet")):
        t = pq.read_table(p, columns=["case_id", "converged", "case_status"]).to_pandas()
        g = t.groupby("case_id")
        done += g.ngroups
        bad = g.apply(
            lambda x: (x["case_status"] != "ok").any() or not x["converged"].all(),
            include_groups=False,
        )
        failed += int(bad.sum())
        frames_failed += int((~t["converged"]).sum())
    return {
        "name": man["name"],
        "n_cases": man["n_cases"],
        "done": done,
        "failed": failed,
        "remaining": man["n_cases"] - done,
        "frames_failed": frames_failed,
        "n_batches": man["n_batches"],
    }
