"""A study file's inputs: its numbers, the flexion path (a range, a list, or a CSV
column) and the load table (:mod:`condyle.study.spec` reads the rest)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from condyle.config import ConfigError, check_keys, number
from condyle.model.loads import LoadTableError, read_load_table

__all__ = ["StudyError", "read_flexion_file"]


class StudyError(ConfigError):
    """A malformed study file (the message names the key and the problem)."""


def _err(src: str, key: str, msg: str) -> StudyError:
    return StudyError(f"{src}: {key}: {msg}")


MAX_FRAMES = 100_000


def _num(src, key, v) -> float:
    return number(v, src, key, error=StudyError)


def _pnum(src, key, v) -> float:
    """A parameter value: finite and within +-1e9 (the model's own bound)."""
    return number(v, src, key, low=-1e9, high=1e9, error=StudyError)


def read_flexion_file(path: Path, column: str, time_column: str | None, src: str):
    """Flexion (and time) from a CSV or an OpenSim .mot/.sto file."""
    import pandas as pd

    if not path.is_file():
        raise _err(src, "[flexion] file", f"file not found: {path}")
    in_degrees = True
    if path.suffix.lower() in (".mot", ".sto"):
        from condyle.io import read_text

        lines = read_text(path, "flexion file", malformed=StudyError).splitlines()
        try:
            end = next(
                i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader"
            )
        except StopIteration:
            raise _err(
                src,
                "[flexion] file",
                f"{path}: no 'endheader' line (not an OpenSim .mot/.sto file)",
            ) from None
        for ln in lines[:end]:
            if ln.strip().lower().startswith("indegrees"):
                in_degrees = ln.split("=")[-1].strip().lower() in ("yes", "true", "1")
        from io import StringIO

        df = pd.read_csv(StringIO("\n".join(lines[end + 1 :])), sep=r"\s+")
    else:
        try:
            df = pd.read_csv(path, comment="#")
        except Exception as exc:
            raise _err(src, "[flexion] file", f"{path}: cannot read ({exc})") from None
    if column not in df.columns:
        raise _err(
            src,
            "[flexion] column",
            f"{column!r} is not a column of {path} (columns: {list(df.columns)[:12]})",
        )
    flex = pd.to_numeric(df[column], errors="coerce").to_numpy(dtype=float)
    if not in_degrees:
        flex = np.degrees(flex)
    t = None
    if time_column is not None:
        if time_column not in df.columns:
            raise _err(
                src, "[flexion] time_column", f"{time_column!r} is not a column of {path}"
            )
        t = pd.to_numeric(df[time_column], errors="coerce").to_numpy(dtype=float)
    if not np.all(np.isfinite(flex)):
        raise _err(
            src,
            "[flexion] column",
            f"{column!r} in {path} has missing or non-numeric values",
        )
    return flex, t


def _flexion(d, src, base_dir: Path):
    if not isinstance(d, dict):
        raise _err(src, "[flexion]", "must be a table")
    allowed = {"range_deg", "values_deg", "file", "column", "time_column"}
    check_keys(d, allowed, f"{src}: [flexion]", error=StudyError)
    keys = {"range_deg", "values_deg", "file"} & set(d)
    if len(keys) != 1:
        raise _err(src, "[flexion]", "give exactly one of range_deg, values_deg or file")
    t = None
    if "range_deg" in d:
        r = d["range_deg"]
        if not isinstance(r, list) or len(r) != 3:
            raise _err(src, "[flexion] range_deg", "expected [start, stop, step]")
        a, b, s = (_num(src, "[flexion] range_deg", v) for v in r)
        if max(abs(a), abs(b)) > 170.0:
            raise _err(
                src, "[flexion] range_deg", "angles must be within -170..170 degrees"
            )
        if abs(s) < 1e-3 or (b - a) / s < 0:
            raise _err(
                src, "[flexion] range_deg", f"step {s} does not go from {a} to {b}"
            )
        n = math.floor((b - a) / s + 1e-9) + 1
        if n > MAX_FRAMES:
            raise _err(src, "[flexion] range_deg", f"{n} frames: at most {MAX_FRAMES}")
        flex = a + s * np.arange(n)
        source = {"range_deg": [a, b, s]}
    elif "values_deg" in d:
        v = d["values_deg"]
        if not isinstance(v, list) or not v:
            raise _err(src, "[flexion] values_deg", "expected a non-empty list of angles")
        flex = np.array([_num(src, "[flexion] values_deg", x) for x in v])
        source = {"values_deg": [float(x) for x in flex]}
    else:
        path = Path(d["file"])
        if not path.is_absolute() and not path.exists():
            path = base_dir / path
        column = d.get("column", "flexion_deg")
        flex, t = read_flexion_file(path, column, d.get("time_column"), src)
        source = {
            "file": str(d["file"]),
            "column": column,
            "time_column": d.get("time_column"),
        }
    if flex.size == 0:
        raise _err(src, "[flexion]", "no flexion angles")
    if np.any(np.abs(flex) > 170):
        raise _err(src, "[flexion]", "angles must be within -170..170 degrees")
    return flex.astype(float), t, source


def _loads(d, src, base_dir: Path, n_frames: int):
    """The [loads] table: a load-table file with one row per flexion frame."""
    if not isinstance(d, dict):
        raise _err(src, "[loads]", "must be a table")
    check_keys(d, {"file"}, f"{src}: [loads]", required=("file",), error=StudyError)
    if not isinstance(d["file"], str) or not d["file"]:
        raise _err(src, "[loads] file", "expected the path of a load-table CSV")
    path = Path(d["file"])
    if not path.is_absolute() and not path.exists():
        path = base_dir / path
    try:
        table = read_load_table(path)
    except LoadTableError as exc:
        raise _err(src, "[loads] file", str(exc)) from None
    if len(table) != n_frames:
        raise _err(
            src,
            "[loads] file",
            f"{path}: {len(table)} frames, but [flexion] gives {n_frames}: one load "
            "per frame",
        )
    return table, {"file": str(d["file"])}
