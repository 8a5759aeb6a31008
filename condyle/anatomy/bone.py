"""A bone from a file, whichever form it comes in: a triangle mesh or a point cloud."""

from __future__ import annotations

from pathlib import Path

from condyle.anatomy.mesh import SUPPORTED, BoneMesh, load_mesh
from condyle.anatomy.point_files import POINT_FORMATS, read_points
from condyle.anatomy.points import BonePoints
from condyle.io import names_file

__all__ = ["BoneSurface", "load_bone"]

#: The two forms of a bone surface; both offer the operations the pipeline uses.
BoneSurface = (BoneMesh, BonePoints)


@names_file
def load_bone(path: str | Path, *, units: str = "auto") -> BoneMesh | BonePoints:
    """A bone surface from a file: a triangle mesh (STL, PLY, OBJ, VTP:
    :class:`~condyle.anatomy.mesh.BoneMesh`) or a point cloud (vertex-only PLY, XYZ,
    TXT, PTS, CSV: :class:`~condyle.anatomy.points.BonePoints`, cleaned and with
    normals).

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        An unsupported format, an unreadable file, ambiguous units, or points that
        cannot be a bone surface (:class:`~condyle.anatomy.points.PointCloudError`).
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"bone file not found: {p}")
    suffix = p.suffix.lower()
    if suffix in POINT_FORMATS and suffix != ".ply":
        return read_points(p, units=units)
    if suffix not in SUPPORTED:
        raise ValueError(
            f"{p}: unsupported format {p.suffix!r} (meshes: {', '.join(SUPPORTED)}; "
            f"point clouds: {', '.join(POINT_FORMATS)})"
        )
    try:
        return load_mesh(p, units=units)
    except ValueError as exc:
        if suffix == ".ply" and "no triangles" in str(exc):
            return read_points(p, units=units)
        raise
