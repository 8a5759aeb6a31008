"""A study's results folder: the manifest, the Parquet part files, reading them back.

::

    manifest.json      study hash, resolved study, seed, code version, package versions,
                       git revision (and any resume by another code version, if allowed)
    study.toml         a copy of the study file
    parts/part-NNNNNN.parquet          one file per batch of cases, written atomically
    parts/part-NNNNNN.parquet.sha256   its checksum, written before it
    .lock              held (an advisory file lock) while a run writes the folder

A folder holding a different study is refused; one written by another code version
(package version or git revision) is refused too unless the resume is explicitly
allowed, and then recorded in the manifest. A part counts as done only when its
checksum matches: a corrupt part (a bad disk, a copy cut short) is never read as data;
a run recomputes it and ``study_status`` lists it. A second run on a folder that a run
is writing is refused. A write that fails (a full disk) stops the run with a message
naming the part; every part written before it is kept, and the next run resumes.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import math
import os
import shutil
import time
from pathlib import Path

from condyle._provenance import code_version, git_revision, versions
from condyle.study.designs import Design
from condyle.study.spec import StudyError, StudySpec

__all__ = [
    "folder_lock",
    "load_results",
    "part_ok",
    "part_path",
    "prepare_folder",
    "study_status",
    "write_part",
]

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
    try:
        tmp.write_text(json.dumps(manifest, indent=2, default=str))
        tmp.replace(man_path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise _write_error(man_path, exc) from None


def _write_error(path: Path, exc: OSError) -> StudyError:
    what = "the disk is full" if exc.errno in (errno.ENOSPC, errno.EDQUOT) else str(exc)
    return StudyError(
        f"{path}: cannot write ({what}); every part written before it is kept: free "
        "space (or fix the folder) and run the study again to resume"
    )


@contextlib.contextmanager
def folder_lock(out: Path):
    """Hold the folder's lock for a run: a second run on the same folder is refused
    (``StudyError``) while this one writes. An advisory ``flock``, released by the
    system when the process ends, however it ends."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / ".lock"
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        yield
        return
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            try:
                other = os.pread(fd, 64, 0).decode(errors="replace").strip()
            except OSError:
                other = "?"
            raise StudyError(
                f"{out} is being written by another run (pid {other or '?'}): wait for "
                "it to finish, or use another output folder"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        yield
    finally:
        os.close(fd)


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


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _sum_path(path: Path) -> Path:
    return path.with_name(path.name + ".sha256")


def write_part(df, path: Path) -> None:
    """Write a part atomically, its checksum first (module docstring)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df, preserve_index=False)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    sums = _sum_path(path)
    sums_tmp = sums.with_name(sums.name + f".tmp{os.getpid()}")
    try:
        pq.write_table(table, tmp)
        sums_tmp.write_text(_sha256(tmp) + "\n")
        os.replace(sums_tmp, sums)
        os.replace(tmp, path)  # atomic: a part file is complete or absent
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        sums_tmp.unlink(missing_ok=True)
        raise _write_error(path, exc) from None


def part_ok(path: Path) -> bool:
    """True when the part exists and its checksum matches."""
    sums = _sum_path(path)
    if not path.is_file() or not sums.is_file():
        return False
    try:
        return sums.read_text().strip() == _sha256(path)
    except OSError:
        return False


def corrupt_parts(folder: Path) -> list[Path]:
    """Parts present whose checksum is missing or does not match."""
    return [
        p for p in sorted((folder / "parts").glob("part-*.parquet")) if not part_ok(p)
    ]


def load_results(folder: str | Path, columns: list[str] | None = None):
    """All results of a study folder as one DataFrame (sorted by case and frame)."""
    import pandas as pd
    import pyarrow.parquet as pq

    parts = sorted((Path(folder) / "parts").glob("part-*.parquet"))
    if not parts:
        raise FileNotFoundError(f"{folder}: no results (no parts/part-*.parquet)")
    bad = [p.name for p in parts if not part_ok(p)]
    if bad:
        raise StudyError(
            f"{folder}: {len(bad)} part file(s) fail their checksum ({', '.join(bad[:5])}"
            f"{', ...' if len(bad) > 5 else ''}): corrupt, not read; run the study again "
            "to recompute them"
        )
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
    try:
        man = json.loads(man_path.read_text())
    except json.JSONDecodeError:
        raise StudyError(f"{man_path}: unreadable manifest") from None
    done = 0
    failed = 0
    frames_failed = 0
    corrupt = []
    for p in sorted((folder / "parts").glob("part-*.parquet")):
        if not part_ok(p):
            corrupt.append(p.name)
            continue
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
        "corrupt_parts": corrupt,
    }
