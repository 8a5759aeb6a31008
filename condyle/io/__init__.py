"""Small readers shared by the command line and the study runner."""

from __future__ import annotations

import contextlib
import json
import logging
import tomllib
from pathlib import Path

from condyle._typing import FloatArray

__all__ = [
    "names_file",
    "naming",
    "read_json",
    "read_points_csv",
    "read_text",
    "read_toml",
]

log = logging.getLogger(__name__)


@contextlib.contextmanager
def naming(path: str | Path):
    """Inside the block, a ``ValueError`` whose message does not name the file gets
    the file's path in front (same type where it can be rebuilt so): every reader's
    error names the file it is about."""
    p = str(path)
    name = Path(path).name
    try:
        yield
    except ValueError as exc:
        msg = str(exc)
        if name in msg:
            raise
        try:
            new = type(exc)(f"{p}: {msg}")
        except Exception:  # an exception type that takes other arguments
            new = ValueError(f"{p}: {msg}")
        raise new from None


def names_file(func):
    r"""Decorator of a reader whose first argument is the file: its ``ValueError``\ s
    name the file (:func:`naming`)."""
    import functools

    @functools.wraps(func)
    def read(path, *args, **kwargs):
        with naming(path):
            return func(path, *args, **kwargs)

    return read


MAX_TEXT_BYTES = 64 * 2**20  # a study, model or table file; meshes are read elsewhere


def read_text(
    path: str | Path, what: str, *, malformed: type[Exception] = ValueError
) -> str:
    """A text file's content as UTF-8 (a byte-order mark is skipped); ``malformed``
    naming the file when it is binary, another encoding or implausibly large."""
    p = Path(path)
    size = p.stat().st_size
    if size > MAX_TEXT_BYTES:
        raise malformed(f"{p}: {size / 2**20:.0f} MB is too large for a {what}")
    data = p.read_bytes()
    if b"\0" in data:
        raise malformed(f"{p}: not a text file (binary data) for a {what}")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise malformed(
            f"{p}: not UTF-8 text ({exc.reason} at byte {exc.start}); save the {what} "
            "as UTF-8"
        ) from None


def read_toml(
    path: str | Path,
    what: str,
    *,
    missing: type[Exception] = FileNotFoundError,
    malformed: type[Exception] = ValueError,
) -> dict:
    """The table of a TOML file; ``missing("<what> not found: <path>")`` when there is no
    such file, ``malformed("<path>: not valid TOML (...)")`` when it does not parse."""
    p = Path(path)
    if not p.is_file():
        raise missing(f"{what} not found: {p}")
    text = read_text(p, what, malformed=malformed)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise malformed(f"{p}: not valid TOML ({exc})") from None


def read_json(
    path: str | Path,
    what: str,
    *,
    missing: type[Exception] = FileNotFoundError,
    malformed: type[Exception] = ValueError,
):
    """The content of a JSON file, with the errors of :func:`read_toml`."""
    p = Path(path)
    if not p.is_file():
        raise missing(f"{what} not found: {p}")
    text = read_text(p, what, malformed=malformed)
    try:
        return json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise malformed(f"{p}: not valid JSON ({exc})") from None


@names_file
def read_points_csv(path: str | Path) -> FloatArray:
    """Read profile points from a CSV file: columns ``x, y`` or ``x, y, z``.

    Columns are found by name (``x``, ``y``, ``z``, optionally with a unit suffix:
    ``x_mm``, ``x_cm``, ``x_m``, ``x_in`` or ``x (mm)``; case-insensitive). Coordinates in
    cm, m or inches are converted to mm (logged as a warning); an unknown unit suffix is
    refused. Without such a header the first two or three numeric columns are used, as
    millimetres. Lines starting with ``#`` are comments.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        If the file is empty, has fewer than two numeric columns, or non-numeric values.
    """
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"points file not found: {path}")
    try:
        df = pd.read_csv(path, comment="#", skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise ValueError(f"{path}: the file is empty") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a readable CSV file ({exc})") from None
    names = {str(c).strip().lower(): c for c in df.columns}
    units: set[str] = set()

    def find(axis: str):
        for key, col in names.items():
            unit = _axis_unit(key, axis)
            if unit is not None:
                units.add(unit)
                return col
        return None

    try:
        cols = [find("x"), find("y"), find("z")]
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    if cols[0] is None or cols[1] is None:
        units.clear()  # no x/y header: the columns are read as millimetres
    if cols[0] is not None and cols[1] is not None:
        use = [c for c in cols if c is not None]
        data = df[use]
    else:
        # no x/y header: is the header itself a data row?
        try:
            [float(c) for c in df.columns]
            df = pd.read_csv(path, comment="#", header=None, skipinitialspace=True)
        except ValueError:
            pass
        data = df.select_dtypes(include="number")
        if data.shape[1] < 2:
            raise ValueError(
                f"{path}: need numeric columns x, y (and optionally z); "
                f"found columns {list(df.columns)}"
            )
        data = data.iloc[:, : min(3, data.shape[1])]
    try:
        arr = data.to_numpy(dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"{path}: non-numeric values in the coordinate columns"
        ) from None
    if arr.shape[0] == 0:
        raise ValueError(f"{path}: no data rows")
    if len(units) > 1:
        raise ValueError(f"{path}: the coordinate columns mix units {sorted(units)}")
    unit = units.pop() if units else "mm"
    if unit != "mm":
        log.warning("%s: coordinates in %s, converted to mm", path, unit)
        arr = arr * LENGTH_UNITS_MM[unit]
    return arr


LENGTH_UNITS_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4}


def _axis_unit(column: str, axis: str) -> str | None:
    """The unit of a coordinate column named ``axis`` (``x``, ``x_mm``, ``x (cm)``...):
    ``"mm"`` without a suffix, ``None`` if the column is not that axis; an unknown unit
    raises ``ValueError``."""
    if column == axis:
        return "mm"
    for sep_open, sep_close in (("_", ""), (" (", ")"), ("[", "]"), (" [", "]")):
        if column.startswith(axis + sep_open) and column.endswith(sep_close):
            unit = column[len(axis) + len(sep_open) : len(column) - len(sep_close)]
            if unit in LENGTH_UNITS_MM:
                return unit
            raise ValueError(
                f"column {column!r}: unknown length unit {unit!r} (use one of "
                f"{', '.join(LENGTH_UNITS_MM)})"
            )
    return None
