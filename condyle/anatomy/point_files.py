"""Reading a bone's point cloud from a file: vertex-only PLY, XYZ/TXT/PTS and CSV
(:func:`read_points`); the points are then cleaned and described by
:func:`condyle.anatomy.points.points_from_arrays`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from condyle.anatomy.points import (
    POINT_FORMATS,
    BonePoints,
    PointCloudError,
    points_from_arrays,
)
from condyle.io import names_file

__all__ = ["POINT_FORMATS", "read_points"]


def _read_ply(path: Path):
    import trimesh

    try:
        with np.errstate(all="ignore"):  # values are checked by points_from_arrays
            obj = trimesh.load(path, process=False)
    except Exception as exc:  # trimesh raises many types on corrupt files
        raise PointCloudError(
            f"{path}: cannot read ({type(exc).__name__}: {exc})"
        ) from None
    v = np.asarray(getattr(obj, "vertices", np.empty((0, 3))), float)
    raw = (obj.metadata or {}).get("_ply_raw", {}).get("vertex", {}).get("data", {})
    nrm = None
    if isinstance(raw, dict) and all(k in raw for k in ("nx", "ny", "nz")):
        nrm = np.column_stack([np.asarray(raw[k], float) for k in ("nx", "ny", "nz")])
        if nrm.shape != v.shape:
            nrm = None
    return v, nrm, "auto"


def _read_table(path: Path):
    """XYZ/TXT/PTS: 3 or 6 numeric columns (x y z [nx ny nz]), blank, comma or
    semicolon separated, ``#`` comments; CSV: a header naming x, y, z (unit suffixes
    as for ``condyle fit``: ``x_mm``, ``x (cm)``...) and optionally nx, ny, nz."""
    import pandas as pd

    from condyle.io import _axis_unit

    if path.suffix.lower() == ".csv":
        try:
            df = pd.read_csv(path, comment="#", skipinitialspace=True)
        except pd.errors.EmptyDataError:
            raise PointCloudError(f"{path}: the file is empty") from None
        except (pd.errors.ParserError, UnicodeDecodeError) as exc:
            raise PointCloudError(f"{path}: not a readable CSV file ({exc})") from None
        names = {str(c).strip().lower(): c for c in df.columns}
        cols, units = [], set()
        for axis in ("x", "y", "z"):
            found = None
            for key, col in names.items():
                try:
                    u = _axis_unit(key, axis)
                except ValueError as exc:
                    raise PointCloudError(f"{path}: {exc}") from None
                if u is not None:
                    found = col
                    if key != axis:
                        units.add(u)
                    break
            if found is None:
                raise PointCloudError(
                    f"{path}: a point-cloud CSV needs columns x, y, z (optionally with "
                    f"a unit, x_mm); found {list(df.columns)}"
                )
            cols.append(found)
        if len(units) > 1:
            raise PointCloudError(
                f"{path}: the coordinate columns mix units {sorted(units)}"
            )
        ncols = [names.get(k) for k in ("nx", "ny", "nz")]
        try:
            v = df[cols].to_numpy(dtype=float)
            nrm = df[ncols].to_numpy(dtype=float) if None not in ncols else None
        except (TypeError, ValueError):
            raise PointCloudError(
                f"{path}: non-numeric values in the coordinates"
            ) from None
        return v, nrm, (units.pop() if units else "auto")
    try:
        text = path.read_text(errors="strict")
    except UnicodeDecodeError:
        raise PointCloudError(f"{path}: not a text file of coordinates") from None
    rows = []
    for ln, line in enumerate(text.splitlines(), 1):
        s = line.split("#", 1)[0].replace(",", " ").replace(";", " ").split()
        if not s:
            continue
        try:
            rows.append([float(x) for x in s])
        except ValueError:
            if not rows:  # a header line
                continue
            raise PointCloudError(
                f"{path}:{ln}: not numbers: {line.strip()[:60]!r}"
            ) from None
    if not rows:
        raise PointCloudError(f"{path}: no coordinates")
    width = {len(r) for r in rows}
    if len(width) != 1 or width.pop() not in (3, 6):
        raise PointCloudError(
            f"{path}: every line needs 3 (x y z) or 6 (x y z nx ny nz) numbers; "
            f"found lines of {sorted({len(r) for r in rows})}"
        )
    a = np.asarray(rows, float)
    return a[:, :3], (a[:, 3:] if a.shape[1] == 6 else None), "auto"


@names_file
def read_points(path: str | Path, *, units: str = "auto") -> BonePoints:
    """Read a bone's point cloud: vertex-only PLY (trimesh; ``nx ny nz`` properties
    are its normals), XYZ/TXT/PTS or CSV (:func:`_read_table`), and clean it
    (:func:`points_from_arrays`). Units named in a CSV header are used (and checked
    against the bone's width); otherwise ``units`` (``"auto"``: detected)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"point cloud not found: {p}")
    suffix = p.suffix.lower()
    if suffix not in POINT_FORMATS:
        raise PointCloudError(
            f"{p}: unsupported point-cloud format {p.suffix!r} (supported: "
            f"{', '.join(POINT_FORMATS)})"
        )
    v, nrm, file_units = _read_ply(p) if suffix == ".ply" else _read_table(p)
    if len(v) == 0:
        raise PointCloudError(f"{p}: no points")
    if file_units != "auto":
        if units not in ("auto", file_units):
            raise PointCloudError(
                f"{p}: the header says {file_units}, but units={units!r} was given"
            )
        units = f"check:{file_units}"
    return points_from_arrays(v, nrm, units=units, source=str(p))
