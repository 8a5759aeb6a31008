"""The femur's own articular surface for the ligament knee's patch contact:
:func:`femoral_surface_samples` and :func:`with_femoral_surface`.

The patch contact presses samples of each condyle's surface into its plateau
(:mod:`condyle.solver._sliding_contact`). By default they are samples of the fitted
condyle ellipsoid; here they come from the femur's mesh instead, so that both surfaces
of each compartment are the knee's own (the plateaus as their spline height fields,
:func:`condyle.anatomy.plateau.plateau_surfaces`). The choices:

* **The surface.** The mesh's faces offset along their outward normals by the femoral
  cartilage thickness (the shipped Lenhart femur is its subchondral surface, and its
  femoral cartilage is not available: 2 mm, as the source's condyles and patella use).
  Each face's centre and area is a sample; samples are merged per cube of side
  ``patch_spacing_mm`` (:func:`condyle.anatomy.mesh.bin_samples`), the spacing the
  ellipsoids' samples use.
* **Which faces.** Those whose outward normal can face the tibia somewhere in -30 to
  150 deg of flexion and tilts at most 50 deg out of the sagittal plane (the
  ellipsoids' rule: :func:`condyle.solver._pack_contact.faces_tibia`), on the condyle's
  side of the midline between the two condyles' centres and within its mediolateral
  semi-axis plus 3 mm of its centre.
* **Frames.** The mesh is in the model's femoral frame (``frames="given"`` meshes, as
  the Lenhart model's); the samples are stored in it, and the packer mirrors them for
  a left knee like the rest of the model.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np

from condyle._typing import FloatArray
from condyle.anatomy.mesh import bin_samples
from condyle.model.model import COMPARTMENTS, KneeModel
from condyle.solver._pack_contact import faces_tibia

__all__ = ["femoral_surface_samples", "with_femoral_surface"]

ML_MARGIN_MM = 3.0


def femoral_surface_samples(
    mesh, model: KneeModel, *, cartilage_mm: float = 2.0, spacing_mm: float = 1.0
) -> tuple[FloatArray, FloatArray]:
    """(medial, lateral) rows of (x, y, z, area) of the femur's articular surface
    (module docstring), from ``mesh`` in ``model``'s femoral frame."""
    if not (cartilage_mm >= 0.0 and math.isfinite(cartilage_mm)):
        raise ValueError(f"cartilage_mm must be finite and >= 0, got {cartilage_mm}")
    if not 0.25 <= spacing_mm <= 5.0:
        raise ValueError(f"spacing_mm must be 0.25-5 mm, got {spacing_mm}")
    c, a, n = mesh.samples()
    c = c + cartilage_mm * n
    facing = faces_tibia(n) & (a > 0.0)
    zm, zl = model.medial.z_mm, model.lateral.z_mm
    mid = 0.5 * (zm + zl)
    out = []
    for k in COMPARTMENTS:
        cd = getattr(model, k)
        own = (c[:, 2] - mid) * (cd.z_mm - mid) > 0.0
        near = np.abs(c[:, 2] - cd.z_mm) <= cd.c_mm + ML_MARGIN_MM
        keep = facing & own & near
        if not keep.any():
            raise ValueError(
                f"the femoral mesh has no face that faces the {k} plateau near the "
                f"{k} condyle (z {cd.z_mm:.1f} mm): is it in the model's femoral frame?"
            )
        out.append(bin_samples(c[keep], a[keep], spacing_mm))
    return out[0], out[1]


def with_femoral_surface(
    model: KneeModel, mesh, *, cartilage_mm: float = 2.0, spacing_mm: float = 1.0
) -> KneeModel:
    """``model`` with the patch contact on the femur's own surface
    (:func:`femoral_surface_samples`) at ``spacing_mm``."""
    if model.contact != "ligament":
        raise ValueError(
            f"model {model.name!r} has contact = {model.contact!r}: the femoral "
            "surface is the ligament knee's patch contact"
        )
    med, lat = femoral_surface_samples(
        mesh, model, cartilage_mm=cartilage_mm, spacing_mm=spacing_mm
    )
    cart = dc.replace(
        model.cartilage, patch_spacing_mm=spacing_mm, femoral_samples_mm=(med, lat)
    )
    return model.replace(cartilage=cart)
