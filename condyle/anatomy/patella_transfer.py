"""The Lenhart patella on another knee: :func:`transfer_patella`.

The patella has no bone of the subject's to be fitted to (a knee scan for condyle is a
femur and a tibia), so the source's patella is carried over by the same two similarity
registrations that carry its ligaments (:mod:`condyle.anatomy.register`;
:func:`condyle.anatomy.lenhart.transfer_ligaments`). Each choice:

* **The patella moves and scales with the femur.** Its starting pose is mapped by the
  femoral registration (rotation composed, origin mapped); everything fixed in the
  patella (bundle ends, quadriceps insertions, the articular height field, its window)
  is scaled by the femoral scale, so the patella keeps its shape in its own frame.
* **Bundle ends on the other bones** follow their bone's registration: the patellar
  tendon's tibial ends the tibia's, the patellofemoral ligaments' femoral ends the
  femur's.
* **Slack lengths** keep each bundle's strain at the starting pose (knee at zero
  flexion, the tibia at the subject's reference translation): the source's strain at
  its own starting pose, as the ligaments keep their zero-pose strains.
* **Quadriceps lines**: femoral points and wrap cylinders (centre mapped, axes rotated,
  radius scaled) by the femoral registration; shares unchanged.
* **The femoral surface** the patella touches is the subject's own: its femur's
  surface samples plus the cartilage thickness, as for the source
  (:func:`condyle.anatomy.lenhart_patella.femoral_points`).

A mirrored registration (a left knee) is refused: condyle carries a left knee's
patella as the mirror of a right one (``condyle.testing.mirrored_ligament_model``), so
register the right-knee mirror image of the subject instead.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.spatial.transform import Rotation

from condyle.model.patella import Patella, PatellarBundle

__all__ = ["transfer_patella"]


def _tuple(v) -> tuple[float, ...]:
    return tuple(float(x) for x in np.asarray(v, float).reshape(-1))


def _start(pat: Patella):
    r = Rotation.from_rotvec(np.radians(pat.initial_rotation_deg)).as_matrix()
    return r, np.asarray(pat.initial_translation_mm, float)


def _bundle_length(b: PatellarBundle, r, t, tibia_offset_mm) -> float:
    p = r @ np.asarray(b.patella_mm) + t
    o = np.asarray(b.other_mm, float)
    if b.other_body == "tibia":
        o = o + np.asarray(tibia_offset_mm, float)
    return float(np.linalg.norm(p - o))


def transfer_patella(
    patella: Patella,
    femur,
    tibia,
    femoral_points_mm,
    *,
    reference_translation_mm=(0.0, 0.0, 0.0),
    source_reference_translation_mm=(0.0, 0.0, 0.0),
    name: str | None = None,
) -> Patella:
    """``patella`` (a right knee's, in its source's frames) carried onto a subject by
    the femoral and tibial registrations ``femur`` and ``tibia``
    (:class:`condyle.anatomy.register.Registration`), touching the subject's femoral
    surface samples ``femoral_points_mm`` (rows of x, y, z, area; femoral frame). The
    reference translations are the tibial origins in the femoral frames at the two
    knees' reference poses (module docstring)."""
    if femur.mirrored or tibia.mirrored:
        raise ValueError(
            "transfer_patella: a mirrored registration (a left knee); register the "
            "right-knee mirror image of the subject and mirror the model after"
        )
    s = float(femur.scale)
    rf = np.asarray(femur.rotation, float)
    r0, t0 = _start(patella)
    r1 = rf @ r0
    t1 = femur.apply(t0)[0]
    bundles = []
    for b in patella.bundles:
        reg = tibia if b.other_body == "tibia" else femur
        new = replace(
            b,
            patella_mm=_tuple(s * np.asarray(b.patella_mm)),
            other_mm=_tuple(reg.apply(b.other_mm)[0]),
        )
        strain = (
            _bundle_length(b, r0, t0, source_reference_translation_mm) / b.slack_length_mm
        )
        length = _bundle_length(new, r1, t1, reference_translation_mm)
        bundles.append(replace(new, slack_length_mm=length / strain))
    quads = []
    for q in patella.quadriceps:
        wrap = {}
        if q.wrap_centre_mm is not None:
            w = np.asarray(q.wrap_axes, float).reshape(3, 3)
            wrap = {
                "wrap_centre_mm": _tuple(femur.apply(q.wrap_centre_mm)[0]),
                "wrap_axes": _tuple(rf @ w),
                "wrap_radius_mm": s * float(q.wrap_radius_mm),
            }
        quads.append(
            replace(
                q,
                patella_mm=_tuple(s * np.asarray(q.patella_mm)),
                femur_mm=_tuple(femur.apply(q.femur_mm)[0]),
                **wrap,
            )
        )
    pts = np.asarray(femoral_points_mm, float)
    return replace(
        patella,
        bundles=tuple(bundles),
        quadriceps=tuple(quads),
        surface_coefficients=_tuple(s * np.asarray(patella.surface_coefficients)),
        surface_origin_mm=_tuple(s * np.asarray(patella.surface_origin_mm)),
        surface_scale_mm=s * patella.surface_scale_mm,
        window_centre_mm=_tuple(s * np.asarray(patella.window_centre_mm)),
        window_semi_axes_mm=_tuple(s * np.asarray(patella.window_semi_axes_mm)),
        femoral_points_mm=tuple(map(tuple, pts.tolist())),
        initial_rotation_deg=_tuple(np.degrees(Rotation.from_matrix(r1).as_rotvec())),
        initial_translation_mm=_tuple(t1),
        surface_rms_mm=s * patella.surface_rms_mm,
        name=name or f"{patella.name}, transferred (scale {s:.3f})",
    )
