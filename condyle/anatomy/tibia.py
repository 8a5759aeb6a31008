"""The four tibial contact points: the anterior and posterior horns of the menisci.

From meniscus meshes
    Each meniscus (in the tibia mesh's coordinates, as segmented together) is brought into
    the tibial frame and cut by the sagittal plane through its compartment's centre. The
    section splits into an anterior and a posterior part about the compartment centre;
    the horn point of each part is its highest point (the crest of the meniscal wedge,
    where the femoral condyle rests on it). This is the construction of the horn points
    that ship with the meshes (``meshes/horn_points.csv``, "peak").

Without menisci: a rule
    The horns sit on the compartment's sagittal line at fixed fractions of the
    compartment's anteroposterior half-extents, at a fixed height above the plateau
    surface below them. The fractions and heights were measured here, with the
    construction above, on the one knee that ships with real menisci (mskt set B,
    ``meshes/PROVENANCE.md``; the numbers are in :data:`HORN_RULE`). They are one
    knee's values, not a population mean; published root positions
    (``meniscus_root_positions_literature.csv``) describe the bony attachments near the
    eminence, not the crest where the condyle sits, so they cannot replace them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from condyle._typing import FloatArray
from condyle.anatomy.frames import AnatomyError, TibiaFrame, surface_height
from condyle.model.model import HORN_NAMES

__all__ = ["HORN_RULE", "HornPoints", "horns_from_menisci", "horns_from_rule"]

HORNS = HORN_NAMES  # the model's horn order, defined once in condyle.model.model

#: Horn positions relative to the compartment: fraction of the anterior (posterior)
#: half-extent of the compartment along x, and height above the plateau under the horn
#: (mm). Measured on mskt set B with :func:`horns_from_menisci` (see
#: ``tests/anatomy/test_tibia.py::test_rule_reproduces_set_b``).
HORN_RULE: dict[str, tuple[float, float]] = {
    "medial_anterior": (0.974, 4.53),
    "medial_posterior": (0.642, 7.66),
    "lateral_anterior": (0.581, 5.17),
    "lateral_posterior": (0.852, 9.95),
}


@dataclass(frozen=True, slots=True, kw_only=True)
class HornPoints:
    """Horn points in the tibial frame (mm) and how they were obtained."""

    points_mm: dict[str, FloatArray]
    method: str

    def as_array(self) -> FloatArray:
        """(4, 3) array in the order medial anterior, medial posterior, lateral
        anterior, lateral posterior."""
        return np.array([self.points_mm[k] for k in HORNS])


def _surface_height(frame: TibiaFrame, x: float, z: float, radius: float = 3.0) -> float:
    return surface_height(
        frame.plateau_points_mm, x, z, radius, from_points=frame.from_points
    )


def horns_from_menisci(
    frame: TibiaFrame, medial, lateral, mesh_to_tibia=None
) -> HornPoints:
    """Horn points from meniscus meshes (see the module docstring).

    ``mesh_to_tibia`` maps the meniscus meshes into the tibial frame; by default the
    tibia's own ``frame.transform`` (the menisci share the tibia mesh's coordinates).
    """
    tf = frame.transform if mesh_to_tibia is None else mesh_to_tibia
    out: dict[str, FloatArray] = {}
    for name, men in (("medial", medial), ("lateral", lateral)):
        c = frame.compartment_centres_mm[name]
        local = men.transformed(tf.rotation, tf.translation)
        contours = local.plane_contours(float(c[2]), spacing_mm=0.25)
        if not contours:
            raise AnatomyError(
                f"the {name} meniscus does not reach the sagittal plane of its "
                f"compartment (z = {c[2]:.1f} mm in the tibial frame): wrong side, or not "
                "in the tibia's coordinates"
            )
        pts = np.concatenate(contours)
        for part, sel in (
            ("anterior", pts[:, 0] > c[0]),
            ("posterior", pts[:, 0] < c[0]),
        ):
            if sel.sum() < 3:
                raise AnatomyError(
                    f"the {name} meniscus has no {part} horn in the plane "
                    f"z = {c[2]:.1f} mm"
                )
            q = pts[sel]
            k = int(np.argmax(q[:, 1]))
            top = q[k]
            if local.layer_mm is not None:  # points: the mean of the top layer
                top = q[q[:, 1] >= q[k, 1] - local.layer_mm].mean(axis=0)
            out[f"{name}_{part}"] = np.array([top[0], top[1], c[2]])
    return HornPoints(points_mm=out, method="menisci")


def horns_from_rule(frame: TibiaFrame) -> HornPoints:
    """Horn points by :data:`HORN_RULE` (see the module docstring)."""
    out: dict[str, FloatArray] = {}
    for name in ("medial", "lateral"):
        c = frame.compartment_centres_mm[name]
        x_lo, x_hi = frame.compartment_extent_x_mm[name]
        for part in ("anterior", "posterior"):
            frac, height = HORN_RULE[f"{name}_{part}"]
            half = (x_hi - c[0]) if part == "anterior" else (c[0] - x_lo)
            x = c[0] + (frac * half if part == "anterior" else -frac * half)
            y = _surface_height(frame, x, float(c[2])) + height
            out[f"{name}_{part}"] = np.array([x, y, c[2]])
    return HornPoints(points_mm=out, method="rule (mskt set B fractions)")


def rule_constants(
    frame: TibiaFrame, horns: HornPoints
) -> dict[str, tuple[float, float]]:
    """The (fraction, height) of each horn relative to its compartment (for the rule)."""
    out = {}
    for key, p in horns.points_mm.items():
        name, part = key.split("_")
        c = frame.compartment_centres_mm[name]
        x_lo, x_hi = frame.compartment_extent_x_mm[name]
        half = (x_hi - c[0]) if part == "anterior" else (c[0] - x_lo)
        frac = abs(p[0] - c[0]) / half
        height = p[1] - _surface_height(frame, float(p[0]), float(c[2]))
        out[key] = (round(float(frac), 3), round(float(height), 2))
    return out
