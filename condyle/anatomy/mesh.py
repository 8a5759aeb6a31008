"""Loading bone meshes (STL, PLY, OBJ) with unit detection; the only place meshes are read.

Units are detected from the bone's size: the second-largest principal extent of a distal
femur or a proximal tibia is its width (about 60-100 mm for an adult knee, whether the
mesh is a short segment or the whole bone). A width in [35, 160] is taken as mm, in
[3.5, 16] as cm and in [0.035, 0.16] as m; the last two are converted to mm with a
warning. Anything else is refused as ambiguous: pass ``units=`` explicitly.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from condyle._typing import FloatArray

__all__ = ["BoneMesh", "UnitsWarning", "detect_units", "load_mesh", "mesh_from_arrays"]

log = logging.getLogger(__name__)

SUPPORTED = (".stl", ".ply", ".obj", ".vtp")
UNIT_SCALE = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4}
_WIDTH_MM = (35.0, 160.0)


class UnitsWarning(UserWarning):
    """A mesh was converted to millimetres."""


@dataclass(frozen=True, slots=True, kw_only=True)
class BoneMesh:
    """A triangle mesh in millimetres.

    Attributes
    ----------
    vertices_mm : (n, 3) ndarray
    faces : (m, 3) int ndarray
    source : str
        File it came from (or a label).
    units : str
        Units of the source ("mm", "cm", "m", "in").
    scale_to_mm : float
        Factor applied to the source coordinates.
    """

    vertices_mm: FloatArray
    faces: np.ndarray
    source: str = ""
    units: str = "mm"
    scale_to_mm: float = 1.0
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def n_faces(self) -> int:
        """Number of triangles."""
        return int(self.faces.shape[0])

    def trimesh(self):
        """A trimesh.Trimesh view (cached)."""
        if "tm" not in self._cache:
            import trimesh

            self._cache["tm"] = trimesh.Trimesh(
                vertices=self.vertices_mm, faces=self.faces, process=False
            )
        return self._cache["tm"]

    def transformed(self, rotation: FloatArray, translation: FloatArray) -> BoneMesh:
        """A copy with vertices ``R v + t``."""
        v = self.vertices_mm @ np.asarray(rotation).T + np.asarray(translation)
        return BoneMesh(
            vertices_mm=v,
            faces=self.faces,
            source=self.source,
            units=self.units,
            scale_to_mm=self.scale_to_mm,
        )


def _second_extent(vertices: FloatArray) -> float:
    c = vertices - vertices.mean(axis=0)
    _, _, vt = np.linalg.svd(c[:: max(1, len(c) // 5000)], full_matrices=False)
    proj = c @ vt.T
    ext = np.sort(proj.max(axis=0) - proj.min(axis=0))
    return float(ext[1])


def detect_units(vertices: FloatArray) -> str:
    """Units of a knee-bone mesh from its width (see the module docstring).

    Raises ``ValueError`` when the width fits none of mm, cm or m.
    """
    w = _second_extent(np.asarray(vertices, dtype=float))
    for units in ("mm", "cm", "m"):
        lo, hi = (v / UNIT_SCALE[units] for v in _WIDTH_MM)
        if lo <= w <= hi:
            return units
    raise ValueError(
        f"cannot tell the mesh units: its width (second principal extent) is {w:.4g}, "
        f"which is neither a knee bone in mm ({_WIDTH_MM[0]:g}-{_WIDTH_MM[1]:g}), cm nor m;"
        " pass units='mm', 'cm', 'm' or 'in'"
    )


def mesh_from_arrays(
    vertices, faces, *, units: str = "auto", source: str = ""
) -> BoneMesh:
    """Validate arrays and build a :class:`BoneMesh` (converting to mm)."""
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] == 0:
        raise ValueError(f"{source or 'mesh'}: vertices must be (n, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] == 0:
        raise ValueError(f"{source or 'mesh'}: the mesh has no triangles")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{source or 'mesh'}: vertices contain NaN or inf")
    if f.min() < 0 or f.max() >= v.shape[0]:
        raise ValueError(f"{source or 'mesh'}: face indices out of range")
    if units == "auto":
        units = detect_units(v)
        if units != "mm":
            warnings.warn(
                f"{source or 'mesh'}: looks like {units} (width "
                f"{_second_extent(v):.4g} {units}); converted to mm",
                UnitsWarning,
                stacklevel=3,
            )
    elif units not in UNIT_SCALE:
        raise ValueError(
            f"units must be 'auto' or one of {sorted(UNIT_SCALE)}, got {units!r}"
        )
    scale = UNIT_SCALE[units]
    return BoneMesh(
        vertices_mm=v * scale,
        faces=f.astype(np.int64),
        source=source,
        units=units,
        scale_to_mm=scale,
    )


def load_mesh(path: str | Path, *, units: str = "auto") -> BoneMesh:
    """Read an STL, PLY, OBJ or VTP (OpenSim) bone mesh and return it in millimetres.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        For an unsupported extension, an unreadable or empty file, or ambiguous units.
    """
    import trimesh

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"mesh file not found: {p}")
    if p.suffix.lower() not in SUPPORTED:
        raise ValueError(
            f"{p}: unsupported mesh format {p.suffix!r} "
            f"(supported: {', '.join(SUPPORTED)})"
        )
    if p.suffix.lower() == ".vtp":  # OpenSim's geometry files (condyle.io.vtp)
        from condyle.io.vtp import read_vtp

        v, f = read_vtp(p)
        return mesh_from_arrays(v, f, units=units, source=str(p))
    try:
        m = trimesh.load(p, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types on corrupt files
        raise ValueError(
            f"{p}: cannot read the mesh ({type(exc).__name__}: {exc})"
        ) from None
    if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0:
        raise ValueError(f"{p}: the mesh is empty (no triangles)")
    return mesh_from_arrays(
        np.asarray(m.vertices), np.asarray(m.faces), units=units, source=str(p)
    )
