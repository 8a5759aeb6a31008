"""Joint loads that change from frame to frame: :class:`LoadTable` and its CSV file.

A load table gives every frame of a flexion path its own :class:`JointLoad`, in the
same frame and with the same meaning as the model's load (see
:mod:`condyle.model.model`): a force on the tibia in the tibial frame of the flexed
reference pose, its point of application, and the generalised moments conjugate to
the adduction and internal-rotation angles. The solvers continue the equilibrium
through the load changes: between two frames the load changes first, at the earlier
frame's flexion, then the flexion moves (``condyle.solver._kernels.load_substeps``).

The file is a CSV whose ``#`` lines may carry notes, and must name its frame with one
line ``# frame: tibia``. The columns, units in their names (degrees and N m at the
user's boundary, as everywhere in condyle)::

    force_x_n, force_y_n, force_z_n        force on the tibia (N): anterior, proximal
                                           (compression), right
    point_x_mm, point_y_mm, point_z_mm     its point (mm, tibial frame); optional, 0
    adduction_moment_nm                    varus moment (N m); optional, 0
    internal_rotation_moment_nm            internal-rotation moment (N m); optional, 0
    flexion_deg                            optional: the frame's flexion
    gait_cycle_pct | stance_pct | time_s   optional: the frame's time

A left knee's table is written in its own frame (z to the right, so lateral); the
solver mirrors it as it mirrors the model.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from condyle._typing import FloatArray
from condyle.model.model import JointLoad

__all__ = [
    "FORCE_COLUMNS",
    "MOMENT_COLUMNS",
    "POINT_COLUMNS",
    "TIME_COLUMNS",
    "LoadTable",
    "LoadTableError",
    "as_load_table",
    "read_load_table",
]

FORCE_COLUMNS = ("force_x_n", "force_y_n", "force_z_n")
POINT_COLUMNS = ("point_x_mm", "point_y_mm", "point_z_mm")
MOMENT_COLUMNS = ("adduction_moment_nm", "internal_rotation_moment_nm")
TIME_COLUMNS = ("gait_cycle_pct", "stance_pct", "time_s")
FRAMES = ("tibia",)
# column names a user may write with the wrong unit: the message names the right one
_WRONG_UNITS = {
    "adduction_moment_nmm": "adduction_moment_nm (N m)",
    "internal_rotation_moment_nmm": "internal_rotation_moment_nm (N m)",
    "force_x_kn": "force_x_n (N)",
    "force_y_kn": "force_y_n (N)",
    "force_z_kn": "force_z_n (N)",
    "force_y_bw": "force_y_n (N; multiply by the body weight)",
    "point_x_m": "point_x_mm (mm)",
    "point_y_m": "point_y_mm (mm)",
    "point_z_m": "point_z_mm (mm)",
}
MAX_COMPRESSION_N = 20000.0  # about 25 body weights: beyond it the units are wrong


class LoadTableError(ValueError):
    """A malformed load table (the message names the file, the column or the row)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class LoadTable:
    """Per-frame joint loads (one row per frame of the flexion path).

    Attributes
    ----------
    force_n : (n, 3) array
        Force on the tibia, tibial frame (N).
    point_mm : (n, 3) array
        Its point of application, tibial frame (mm).
    adduction_moment_nm, internal_rotation_moment_nm : (n,) arrays
        Generalised moments (N m).
    flexion_deg : (n,) array or None
        The frames' flexion, when the table carries it.
    time : (n,) array or None, time_column : str or None
        The frames' time and the name of its column.
    source : str
        Where the table came from (a file, or a note).
    """

    force_n: FloatArray
    point_mm: FloatArray
    adduction_moment_nm: FloatArray
    internal_rotation_moment_nm: FloatArray
    flexion_deg: FloatArray | None = None
    time: FloatArray | None = None
    time_column: str | None = None
    source: str = ""

    def __post_init__(self) -> None:
        n = _rows(self.force_n, "force_n", 3)
        _rows(self.point_mm, "point_mm", 3, n)
        for name in ("adduction_moment_nm", "internal_rotation_moment_nm"):
            _rows(getattr(self, name), name, None, n)
        for name in ("flexion_deg", "time"):
            v = getattr(self, name)
            if v is not None:
                _rows(v, name, None, n)
        if n == 0:
            raise LoadTableError("a load table needs at least one frame")

    def __len__(self) -> int:
        return int(np.asarray(self.force_n).shape[0])

    @classmethod
    def constant(cls, load: JointLoad, n_frames: int) -> LoadTable:
        """``n_frames`` frames of the one load ``load``."""
        if n_frames < 1:
            raise LoadTableError("a load table needs at least one frame")
        return cls.from_loads([load] * n_frames, source="constant")

    @classmethod
    def from_loads(cls, loads: Sequence[JointLoad], source: str = "") -> LoadTable:
        """A table from one :class:`JointLoad` per frame."""
        loads = list(loads)
        if not loads:
            raise LoadTableError("a load table needs at least one frame")
        bad = [i for i, x in enumerate(loads) if not isinstance(x, JointLoad)]
        if bad:
            raise TypeError(f"frame {bad[0]}: a load table is built from JointLoads")
        return cls(
            force_n=np.array([x.force_n for x in loads], float),
            point_mm=np.array([x.point_mm for x in loads], float),
            adduction_moment_nm=np.array([x.adduction_moment_nmm for x in loads]) / 1e3,
            internal_rotation_moment_nm=np.array(
                [x.internal_rotation_moment_nmm for x in loads]
            )
            / 1e3,
            source=source,
        )

    def load(self, i: int) -> JointLoad:
        """Frame ``i``'s load as a :class:`JointLoad`."""
        return JointLoad(
            force_n=tuple(float(v) for v in self.force_n[i]),
            point_mm=tuple(float(v) for v in self.point_mm[i]),
            adduction_moment_nmm=float(self.adduction_moment_nm[i]) * 1e3,
            internal_rotation_moment_nmm=float(self.internal_rotation_moment_nm[i]) * 1e3,
        )

    def packed(self, zs: float) -> FloatArray:
        """(n, 8) rows as the kernels read the load (moments in N mm), z mirrored by
        ``zs`` (-1 for a left knee): the values ``solver._pack.load_rows`` packs."""
        f = np.asarray(self.force_n, float)
        a = np.asarray(self.point_mm, float)
        out = np.empty((len(self), 8))
        out[:, 0] = f[:, 0]
        out[:, 1] = f[:, 1]
        out[:, 2] = zs * f[:, 2]
        out[:, 3] = a[:, 0]
        out[:, 4] = a[:, 1]
        out[:, 5] = zs * a[:, 2]
        out[:, 6] = [float(v) * 1e3 for v in self.adduction_moment_nm]
        out[:, 7] = [float(v) * 1e3 for v in self.internal_rotation_moment_nm]
        return out

    def to_dataframe(self):
        """The table as a DataFrame with the file's column names."""
        import pandas as pd

        cols = {}
        if self.time is not None:
            cols[self.time_column or "time"] = np.asarray(self.time, float)
        if self.flexion_deg is not None:
            cols["flexion_deg"] = np.asarray(self.flexion_deg, float)
        for j, c in enumerate(FORCE_COLUMNS):
            cols[c] = np.asarray(self.force_n, float)[:, j]
        for j, c in enumerate(POINT_COLUMNS):
            cols[c] = np.asarray(self.point_mm, float)[:, j]
        cols[MOMENT_COLUMNS[0]] = np.asarray(self.adduction_moment_nm, float)
        cols[MOMENT_COLUMNS[1]] = np.asarray(self.internal_rotation_moment_nm, float)
        return pd.DataFrame(cols)

    def write(self, path: str | Path, notes: Sequence[str] = ()) -> Path:
        """Write the table as a load-table CSV (``notes`` become ``#`` lines)."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        head = [f"# {n}" for n in notes] + ["# frame: tibia"]
        body = self.to_dataframe().to_csv(index=False, float_format="%.6g")
        p.write_text("\n".join(head) + "\n" + body, encoding="utf-8")
        return p


def _rows(v, name: str, width: int | None, n: int | None = None) -> int:
    a = np.asarray(v, dtype=float)
    shape_ok = a.ndim == 2 and a.shape[1] == width if width else a.ndim == 1
    if not shape_ok:
        want = f"(n, {width})" if width else "(n,)"
        raise LoadTableError(f"LoadTable.{name}: expected shape {want}, got {a.shape}")
    if n is not None and a.shape[0] != n:
        raise LoadTableError(f"LoadTable.{name}: {a.shape[0]} rows, but force_n has {n}")
    if not np.all(np.isfinite(a)):
        i = int(np.argwhere(~np.isfinite(a))[0][0])
        raise LoadTableError(f"LoadTable.{name}: NaN or inf in frame {i}")
    return int(a.shape[0])


def _frame_line(lines: list[str], p: Path) -> None:
    frames = []
    for ln in lines:
        s = ln.strip()
        if s.startswith("#") and ":" in s:
            key, _, val = s[1:].partition(":")
            if key.strip().lower() == "frame":
                frames.append(val.strip().lower())
    if not frames:
        raise LoadTableError(
            f"{p}: name the loads' frame with a line '# frame: tibia' (the forces and "
            "points are in the tibial frame of the flexed reference pose)"
        )
    if frames[0] not in FRAMES:
        raise LoadTableError(
            f"{p}: frame {frames[0]!r} is not supported: give the loads in the tibial "
            "frame ('# frame: tibia')"
        )


def read_load_table(path: str | Path) -> LoadTable:
    """Read a load-table CSV (see the module docstring); :class:`LoadTableError`
    naming the file and the problem when it is malformed."""
    import pandas as pd

    from condyle.io import read_text

    p = Path(path)
    if not p.is_file():
        raise LoadTableError(f"load table not found: {p}")
    text = read_text(p, "load table", malformed=LoadTableError)
    lines = text.splitlines()
    _frame_line(lines, p)
    body = "\n".join(ln for ln in lines if not ln.lstrip().startswith("#"))
    try:
        import io

        df = pd.read_csv(io.StringIO(body))
    except Exception as exc:
        raise LoadTableError(f"{p}: cannot read the CSV ({exc})") from None
    df.columns = [str(c).strip() for c in df.columns]
    _check_columns(df, p)

    def col(c: str, default: float | None = 0.0):
        if c not in df.columns:
            return None if default is None else np.full(len(df), default)
        v = pd.to_numeric(df[c], errors="coerce").to_numpy(float)
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise LoadTableError(
                f"{p}: column {c!r}, data row {bad[0] + 1}: not a finite number "
                f"({df[c].iloc[bad[0]]!r})"
            )
        return v

    force = np.column_stack([col(c) for c in FORCE_COLUMNS])
    big = np.flatnonzero(np.abs(force).max(axis=1) > MAX_COMPRESSION_N)
    if big.size:
        raise LoadTableError(
            f"{p}: data row {big[0] + 1}: a force of {np.abs(force[big[0]]).max():.4g} "
            f"N exceeds {MAX_COMPRESSION_N:g} N: are the forces in N?"
        )
    times = [c for c in TIME_COLUMNS if c in df.columns]
    if len(times) > 1:
        raise LoadTableError(f"{p}: give one time column, not {times}")
    t = col(times[0], None) if times else None
    if t is not None and np.any(np.diff(t) <= 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise LoadTableError(
            f"{p}: {times[0]} must increase (data rows {i + 1} and {i + 2})"
        )
    flex = col("flexion_deg", None)
    if flex is not None and np.any(np.abs(flex) > 170.0):
        raise LoadTableError(f"{p}: flexion_deg must be within -170..170 degrees")
    return LoadTable(
        force_n=force,
        point_mm=np.column_stack([col(c) for c in POINT_COLUMNS]),
        adduction_moment_nm=col(MOMENT_COLUMNS[0]),
        internal_rotation_moment_nm=col(MOMENT_COLUMNS[1]),
        flexion_deg=flex,
        time=t,
        time_column=times[0] if times else None,
        source=str(p),
    )


def _check_columns(df, p: Path) -> None:
    """The table's columns: none in a wrong unit, the forces there, nothing unknown,
    and at least one row."""
    wrong = [c for c in df.columns if c in _WRONG_UNITS]
    if wrong:
        raise LoadTableError(
            f"{p}: column {wrong[0]!r} has the wrong unit: write it as "
            f"{_WRONG_UNITS[wrong[0]]}"
        )
    missing = [c for c in FORCE_COLUMNS if c not in df.columns]
    if missing:
        raise LoadTableError(
            f"{p}: missing column(s) {missing}; a load table needs {list(FORCE_COLUMNS)}"
        )
    known = {*FORCE_COLUMNS, *POINT_COLUMNS, *MOMENT_COLUMNS, *TIME_COLUMNS}
    unknown = [c for c in df.columns if c not in known and c != "flexion_deg"]
    if unknown:
        raise LoadTableError(
            f"{p}: unknown column(s) {unknown}; the columns are "
            f"{[*FORCE_COLUMNS, *POINT_COLUMNS, *MOMENT_COLUMNS, 'flexion_deg']} and one "
            f"time column of {list(TIME_COLUMNS)}"
        )
    if len(df) == 0:
        raise LoadTableError(f"{p}: no rows")


def as_load_table(loads, n_frames: int) -> LoadTable:
    """``loads`` (a LoadTable, a path, or a sequence of JointLoads) as a table of
    ``n_frames`` rows; ``ValueError`` when the lengths differ."""
    if isinstance(loads, (str, Path)):
        loads = read_load_table(loads)
    elif not isinstance(loads, LoadTable):
        loads = LoadTable.from_loads(loads)
    if len(loads) != n_frames:
        raise LoadTableError(
            f"the load table has {len(loads)} frames but the flexion path has "
            f"{n_frames}: give one load per frame"
        )
    return loads
