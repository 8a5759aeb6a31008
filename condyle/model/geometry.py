"""The knee geometry record: what extraction finds in two bones (the condyle fits,
the horn points, the frames, plateaus and transferred ligaments), written and read as
JSON (``condyle.KneeGeometry/1``).

:func:`condyle.anatomy.extract_knee` fills it in; the model builders
(:func:`condyle.model.model_from_geometry`) read it. It lives with the model, below
both, so that neither has to reach into the other's module.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from condyle.io import names_file
from condyle.model.model import HORN_NAMES as HORNS

__all__ = ["FORMAT", "CondyleGeometry", "KneeGeometry", "load_knee_geometry"]

FORMAT = "condyle.KneeGeometry/1"


@dataclass(frozen=True, slots=True, kw_only=True)
class CondyleGeometry:
    """One condyle's fitted geometry (femoral frame)."""

    a_mm: float
    b_mm: float
    xc_mm: float
    yc_mm: float
    theta_deg: float
    plane_z_mm: float
    c_mm: float
    frontal_radius_mm: float
    posterior_radius_mm: float
    rms_mm: float
    se_a_mm: float
    se_b_mm: float
    se_xc_mm: float
    se_yc_mm: float
    se_theta_deg: float
    cov: list[list[float]]
    short_arc: bool
    arc_span_deg: float
    n_points: int
    profile_arc_deg: tuple[float, float]
    circle_centre_mm: tuple[float, float]
    circle_radius_mm: float
    posterior_centre_mm: tuple[float, float]


@dataclass(frozen=True, slots=True, kw_only=True)
class KneeGeometry:
    """Everything the knee model needs from the meshes.

    Frames are 4x4 matrices mapping mesh coordinates (mm) into the femoral and tibial
    anatomical frames. ``tibia_in_femur`` is the pose of the tibial frame in the femoral
    frame in the meshes' common coordinates: meaningful only when both meshes come from
    one scan (``joint_consistent``), otherwise a starting guess at best.
    """

    side: str
    condyles: dict[str, CondyleGeometry]
    horns_mm: dict[str, tuple[float, float, float]]
    horn_method: str
    plateau_centres_mm: dict[str, tuple[float, float, float]]
    femur_frame: list[list[float]]
    tibia_frame: list[list[float]]
    tibia_in_femur: list[list[float]]
    sources: dict[str, str] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    side_inferred: bool = False
    notes: list[str] = field(default_factory=list)
    plateaus: dict[str, dict] = field(default_factory=dict)
    plateau_surface: str = ""
    ligaments: list[dict] = field(default_factory=list)
    registration: dict = field(default_factory=dict)
    inputs: dict = field(default_factory=dict)
    format: str = FORMAT

    def to_dict(self) -> dict:
        """Plain-data form (JSON-ready)."""
        return asdict(self)

    def to_json(self, path: str | Path) -> Path:
        """Write the record as JSON (atomically) and return the path."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_suffix(p.suffix + ".tmp")
        tmp.write_text(json.dumps(self.to_dict(), indent=2, allow_nan=False))
        tmp.replace(p)
        return p

    @classmethod
    def from_dict(cls, d: dict) -> KneeGeometry:
        """Inverse of :meth:`to_dict` (validates the format and required keys)."""
        if not isinstance(d, dict):
            raise ValueError(f"not a condyle knee geometry (a JSON {type(d).__name__})")
        if d.get("format") != FORMAT:
            raise ValueError(
                f"not a condyle knee geometry (format {d.get('format')!r}, "
                f"expected {FORMAT!r})"
            )
        try:
            condyles = {}
            for k in ("medial", "lateral"):
                c = dict(d["condyles"][k])
                c["profile_arc_deg"] = tuple(c["profile_arc_deg"])
                c["circle_centre_mm"] = tuple(c["circle_centre_mm"])
                c["posterior_centre_mm"] = tuple(c["posterior_centre_mm"])
                condyles[k] = CondyleGeometry(**c)
            horns = {k: tuple(float(v) for v in d["horns_mm"][k]) for k in HORNS}
            return cls(
                side=d["side"],
                condyles=condyles,
                horns_mm=horns,
                horn_method=d["horn_method"],
                plateau_centres_mm={
                    k: tuple(v) for k, v in d["plateau_centres_mm"].items()
                },
                femur_frame=d["femur_frame"],
                tibia_frame=d["tibia_frame"],
                tibia_in_femur=d["tibia_in_femur"],
                sources=d.get("sources", {}),
                units=d.get("units", {}),
                side_inferred=d.get("side_inferred", False),
                notes=d.get("notes", []),
                plateaus=d.get("plateaus", {}),
                plateau_surface=d.get("plateau_surface", ""),
                ligaments=d.get("ligaments", []),
                registration=d.get("registration", {}),
                inputs=d.get("inputs", {}),
            )
        except (KeyError, TypeError, AttributeError, IndexError) as exc:
            raise ValueError(
                f"knee geometry is missing or has a malformed field: {exc}"
            ) from None


@names_file
def load_knee_geometry(path: str | Path) -> KneeGeometry:
    """Read a :class:`KneeGeometry` JSON file (clear errors for missing/malformed)."""
    from condyle.io import read_json

    return KneeGeometry.from_dict(read_json(path, "knee geometry file"))
