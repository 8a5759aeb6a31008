"""Loading bone meshes (STL, PLY, OBJ) with unit detection; the only place meshes are read.

Units are detected from the bone's size: the second-largest principal extent of a distal
femur or a proximal tibia is its width (about 60-100 mm for an adult knee, whether the
mesh is a short segment or the whole bone). A width in [35, 160] is taken as mm, in
[3.5, 16] as cm and in [0.035, 0.16] as m; the last two are converted to mm with a
warning. Anything else is refused as ambiguous: pass ``units=`` explicitly.
"""

from __future__ import annotations

import logging
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from condyle._typing import FloatArray
from condyle.io import names_file

__all__ = [
    "COARSE_EDGE_MM",
    "FINE_EDGE_MM",
    "BoneMesh",
    "UnitsWarning",
    "bin_samples",
    "detect_units",
    "load_mesh",
    "mesh_from_arrays",
]

log = logging.getLogger(__name__)

SUPPORTED = (".stl", ".ply", ".obj", ".vtp")
UNIT_SCALE = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4}
_WIDTH_MM = (35.0, 160.0)
# A mesh whose median edge is longer than COARSE_EDGE_MM (the shipped segmentations:
# 0.7-1.6 mm; OpenSim's generic gait2392/Rajagopal femur: 10 mm) is too sparse for
# the extraction's point rules (the notch split wants 20 points per posterior
# condyle); :func:`condyle.anatomy.extract_knee` refines it to FINE_EDGE_MM first.
COARSE_EDGE_MM = 4.0
FINE_EDGE_MM = 2.0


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
    refined_from: dict | None = None  # set by :meth:`refined`: the mesh as read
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
            refined_from=self.refined_from,
        )

    def median_edge_mm(self) -> float:
        """The median length of the mesh's edges (mm)."""
        e = np.sort(self.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        e = np.unique(e, axis=0)
        v = self.vertices_mm
        return float(np.median(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1)))

    def refined(self, max_edge_mm: float = FINE_EDGE_MM) -> BoneMesh:
        """The same surface with its triangles split until no edge is longer than
        ``max_edge_mm``: each new vertex lies on an old facet, so the shape is the
        mesh's own (flat facets and all), only sampled densely enough for the
        extraction's rules, which count and weigh points (see :data:`COARSE_EDGE_MM`)."""
        from trimesh.remesh import subdivide_to_size

        if not (math.isfinite(max_edge_mm) and max_edge_mm > 0):
            raise ValueError(f"max_edge_mm must be > 0, got {max_edge_mm}")
        v, f = subdivide_to_size(self.vertices_mm, self.faces, max_edge=max_edge_mm)
        return BoneMesh(
            vertices_mm=np.asarray(v, float),
            faces=np.asarray(f, np.int64),
            source=self.source,
            units=self.units,
            scale_to_mm=self.scale_to_mm,
            refined_from={
                **self.summary(),
                "median_edge_mm": round(self.median_edge_mm(), 2),
                "max_edge_mm": max_edge_mm,
            },
        )

    # ---- the operations the anatomy pipeline uses (BonePoints has the same) -------
    kind = "mesh"
    layer_mm = None  # profiles keep the outermost section point per bin

    def samples(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(face centroids, face areas, unit face normals), cached."""
        c = self._cache
        if "faces" not in c:
            tri = self.vertices_mm[self.faces]
            cen = tri.mean(axis=1)
            cr = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            area = 0.5 * np.linalg.norm(cr, axis=1)
            with np.errstate(invalid="ignore", divide="ignore"):
                nrm = cr / (2.0 * area[:, None])
            nrm[~np.isfinite(nrm)] = 0.0
            c["faces"] = (cen, area, nrm)
        return c["faces"]

    def vertex_weights(self) -> FloatArray:
        """Weights of the vertices in percentiles and means (all one)."""
        return np.ones(len(self.vertices_mm))

    def section_points(self, origin: FloatArray, normal: FloatArray) -> FloatArray:
        """Points (3-D) of the section with a plane, resampled every ~0.5 mm."""
        import trimesh

        lines = trimesh.intersections.mesh_plane(
            self.trimesh(), plane_normal=normal, plane_origin=origin
        )
        if len(lines) == 0:
            return np.empty((0, 3))
        lines = np.asarray(lines)
        ln = np.linalg.norm(lines[:, 1] - lines[:, 0], axis=1)
        n_sub = np.maximum(1, np.ceil(ln / 0.5).astype(int))
        pieces = [lines[:, 0]]
        for k in range(1, int(n_sub.max())):
            sel = n_sub > k
            f = (k / n_sub[sel])[:, None]
            pieces.append(lines[sel, 0] + f * (lines[sel, 1] - lines[sel, 0]))
        return np.concatenate(pieces)

    def section_centroids(
        self, origin: FloatArray, axis: FloatArray, heights: FloatArray
    ) -> list[FloatArray | None]:
        """Perimeter-weighted centroids of the sections at ``origin + h axis`` (3-D)."""
        import trimesh

        lines, to3d, _ = trimesh.intersections.mesh_multiplane(
            self.trimesh(), plane_origin=origin, plane_normal=axis, heights=heights
        )
        out: list[FloatArray | None] = []
        for seg, tf in zip(lines, to3d, strict=True):
            if len(seg) == 0:
                out.append(None)
                continue
            seg = np.asarray(seg)
            mid = 0.5 * (seg[:, 0] + seg[:, 1])
            ln = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)
            if ln.sum() <= 0:
                out.append(None)
                continue
            c2 = (mid * ln[:, None]).sum(0) / ln.sum()
            out.append(tf[:3, :3] @ np.r_[c2, 0.0] + tf[:3, 3])
        return out

    def plane_contours(self, z: float, spacing_mm: float = 0.25) -> list[FloatArray]:
        """Closed or open polylines (x, y) of the section with the plane ``z``, each
        resampled so that consecutive points are at most ``spacing_mm`` apart; an empty
        list when the plane misses the mesh."""
        import trimesh

        mesh = trimesh.Trimesh(vertices=self.vertices_mm, faces=self.faces, process=False)
        sec = mesh.section(plane_origin=[0.0, 0.0, z], plane_normal=[0.0, 0.0, 1.0])
        if sec is None:
            return []
        out = []
        # every entity, open or closed: an open mesh (a segment without a cap) gives
        # open section curves, which ``Path3D.discrete`` leaves out
        for ent in sec.entities:
            p = np.asarray(ent.discrete(sec.vertices), dtype=float)[:, :2]
            if p.shape[0] < 2:
                continue
            seg = np.diff(p, axis=0)
            lens = np.linalg.norm(seg, axis=1)
            n_sub = np.maximum(1, np.ceil(lens / spacing_mm).astype(int))
            pieces = [p[:1]]
            for k in range(seg.shape[0]):
                f = (np.arange(1, n_sub[k] + 1) / n_sub[k])[:, None]
                pieces.append(p[k] + f * seg[k])
            out.append(np.concatenate(pieces))
        return out

    def cut_end(self):
        """(centroid, outward normal, how) of the cut end of a segment, or None: the
        longest open boundary loop (at least ``CUT_MIN_LOOP_MM``), else the largest
        planar cap (at least ``CUT_MIN_CAP_MM2``)."""
        return _mesh_cut_end(self)

    def summary(self) -> dict:
        """What was read, for the extraction record (and, for a refined mesh, what
        it was refined from)."""
        out = {"vertices": len(self.vertices_mm), "faces": self.n_faces}
        if self.refined_from is not None:
            out["refined_from"] = dict(self.refined_from)
        return out


CUT_MIN_LOOP_MM = 60.0
CUT_MIN_CAP_MM2 = 300.0


def _unit(v: FloatArray) -> FloatArray:
    return v / float(np.linalg.norm(v))


def _mesh_cut_end(mesh: BoneMesh):
    tm = mesh.trimesh()
    centre = mesh.vertices_mm.mean(axis=0)
    # open boundary loops
    edges = np.sort(mesh.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    uniq, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = uniq[counts == 1]
    if len(boundary):
        import networkx as nx

        g = nx.Graph()
        g.add_edges_from(boundary.tolist())
        best = None
        for comp in nx.connected_components(g):
            idx = np.fromiter(comp, dtype=np.int64)
            sub = g.subgraph(comp)
            length = sum(
                float(np.linalg.norm(mesh.vertices_mm[a] - mesh.vertices_mm[b]))
                for a, b in sub.edges()
            )
            if best is None or length > best[0]:
                best = (length, idx)
        if best is not None and best[0] >= CUT_MIN_LOOP_MM:
            pts = mesh.vertices_mm[best[1]]
            cen = pts.mean(axis=0)
            _, _, vt = np.linalg.svd(pts - cen)
            n = vt[2]
            if n @ (cen - centre) < 0:
                n = -n
            return cen, _unit(n), "open boundary"
    # planar cap
    try:
        facets = tm.facets
        areas = tm.facets_area
    except Exception:  # pragma: no cover - trimesh internals
        facets, areas = [], []
    if len(areas):
        k = int(np.argmax(areas))
        if areas[k] >= CUT_MIN_CAP_MM2:
            cen_f, area_f, _ = mesh.samples()
            idx = facets[k]
            cen = (cen_f[idx] * area_f[idx, None]).sum(0) / area_f[idx].sum()
            n = np.asarray(tm.facets_normal[k], dtype=float)
            if n @ (cen - centre) < 0:
                n = -n
            return cen, _unit(n), "planar cap"
    return None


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


MAX_COORDINATE = 1e6  # in the file's units: a knee bone is within a metre of its origin


def check_extent(v: FloatArray, label: str) -> None:
    """Refuse coordinates no bone file holds (their squares overflow, units aside)."""
    m = float(np.abs(v).max()) if v.size else 0.0
    if m > MAX_COORDINATE:
        raise ValueError(
            f"{label}: coordinates reach {m:.3g}, beyond {MAX_COORDINATE:g} in any unit: "
            "not a bone surface"
        )


def resolve_units(vertices: FloatArray, units: str, label: str) -> str:
    """The units of a bone's coordinates: ``"auto"`` detects them (:func:`detect_units`;
    a conversion is warned about), ``"check:U"`` takes U (named in the file) after
    checking that the bone's width is plausible in U, and a unit name is taken as it is.
    """
    if units.startswith("check:"):
        named = units.partition(":")[2]
        w = _second_extent(vertices) * UNIT_SCALE[named]
        if not _WIDTH_MM[0] <= w <= _WIDTH_MM[1]:
            raise ValueError(
                f"{label}: the file says {named}, but then the bone is {w:.4g} mm wide "
                f"(a knee bone is {_WIDTH_MM[0]:g}-{_WIDTH_MM[1]:g} mm): wrong unit?"
            )
        return named
    if units == "auto":
        units = detect_units(vertices)
        if units != "mm":
            warnings.warn(
                f"{label}: looks like {units} (width "
                f"{_second_extent(vertices):.4g} {units}); converted to mm",
                UnitsWarning,
                stacklevel=4,
            )
        return units
    if units not in UNIT_SCALE:
        raise ValueError(
            f"units must be 'auto' or one of {sorted(UNIT_SCALE)}, got {units!r}"
        )
    return units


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
    check_extent(v, source or "mesh")
    if f.min() < 0 or f.max() >= v.shape[0]:
        raise ValueError(f"{source or 'mesh'}: face indices out of range")
    units = resolve_units(v, units, source or "mesh")
    scale = UNIT_SCALE[units]
    return BoneMesh(
        vertices_mm=v * scale,
        faces=f.astype(np.int64),
        source=source,
        units=units,
        scale_to_mm=scale,
    )


@names_file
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
        with np.errstate(all="ignore"):  # values are checked below
            m = trimesh.load(p, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types on corrupt files
        raise ValueError(
            f"{p}: cannot read the mesh ({type(exc).__name__}: {exc})"
        ) from None
    if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0:
        raise ValueError(
            f"{p}: the mesh is empty (no triangles); a point cloud is read by "
            "condyle.anatomy.load_bone (condyle extract reads either)"
        )
    return mesh_from_arrays(
        np.asarray(m.vertices), np.asarray(m.faces), units=units, source=str(p)
    )


def bin_samples(centres_mm, areas_mm2, cell_mm: float) -> FloatArray:
    """Surface samples (face centres and areas) merged per cube of side ``cell_mm``:
    rows of (x, y, z, area), each at its cube's area-weighted centre with the summed
    area (a mesh finer than the contact needs, thinned without losing area)."""
    c = np.asarray(centres_mm, float)
    a = np.asarray(areas_mm2, float)
    cell = np.floor(c / cell_mm).astype(np.int64)
    _, inv = np.unique(cell, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    area = np.bincount(inv, weights=a)
    xyz = np.stack([np.bincount(inv, weights=a * c[:, i]) / area for i in range(3)], 1)
    return np.column_stack([xyz, area])
