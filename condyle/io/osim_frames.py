"""condyle's femoral and tibial frames in a host OpenSim model's bodies: from the host's
bones, or from a subject's bones registered onto them (:mod:`condyle.io.osim_host`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from condyle.geometry.frames import RigidTransform
from condyle.io.osim_joint import HostError

__all__ = ["HostFrames", "frames_from_bones", "frames_from_subject", "guess_frames"]

# OpenSim's generic bones are faceted (132-456 vertices per bone): a subject's real bone
# registers onto them with 1.3-3.6 mm RMS, 5-11 mm at the 95th percentile (the
# template-on-subject limits of condyle.anatomy.register are 2 and 4.5 mm)
HOST_MAX_RMS_MM = 4.0
HOST_MAX_P95_MM = 12.0


@dataclass(frozen=True)
class HostFrames:
    """condyle's femoral and tibial frames in the host's femur and tibia bodies:
    transforms from condyle-frame coordinates into body coordinates (mm), the scale of
    the solved translations, and how they were found."""

    femur: RigidTransform
    tibia: RigidTransform
    how: str
    scale: float = 1.0
    details: dict = field(default_factory=dict)


def frames_from_bones(femur_mesh, tibia_mesh, side: str) -> HostFrames:
    """condyle's frames extracted from the host's own bone meshes (in body
    coordinates, mm); :class:`HostError` when the bones are too coarse."""
    from condyle.anatomy import AnatomyError, extract_knee

    try:
        g = extract_knee(femur_mesh, tibia_mesh, side=side)
    except (AnatomyError, ValueError) as exc:
        raise HostError(f"the host's bones cannot be extracted ({exc})") from None
    return HostFrames(
        femur=RigidTransform.from_matrix(g.femur_frame).inverse(),
        tibia=RigidTransform.from_matrix(g.tibia_frame).inverse(),
        how="extracted from the host's bone meshes",
    )


def _surface(mesh) -> np.ndarray:
    from condyle.anatomy.lenhart import _surface_sample

    if mesh.faces is None:
        return mesh.vertices_mm
    return _surface_sample(mesh.vertices_mm, mesh.faces, min_points=30000)


def frames_from_subject(
    subject_femur,
    subject_tibia,
    host_femur,
    host_tibia,
    side: str,
    femur_guess: RigidTransform,
    tibia_guess: RigidTransform,
) -> HostFrames:
    """condyle's frames carried onto the host's bones by registering the subject's
    bones (meshes or point clouds, in their own coordinates) onto them. ``*_guess``:
    rough frames in the host bodies to start from (the host's knee centre, axes of the
    body), see :func:`guess_frames`."""
    from condyle.anatomy import AnatomyError, extract_knee
    from condyle.anatomy.register import register_points

    try:
        g = extract_knee(subject_femur, subject_tibia)
        if g.side != side:  # the other leg: the subject's mirror image
            subject_femur, subject_tibia = (
                _mirrored(subject_femur),
                _mirrored(subject_tibia),
            )
            g = extract_knee(subject_femur, subject_tibia, side=side)
    except (AnatomyError, ValueError) as exc:
        raise HostError(f"the subject's bones cannot be extracted ({exc})") from None
    out, regs = {}, {}
    for bone, sub, host, frame, guess, keep in (
        ("femur", subject_femur, host_femur, g.femur_frame, femur_guess, (-70.0, 50.0)),
        ("tibia", subject_tibia, host_tibia, g.tibia_frame, tibia_guess, (-50.0, 20.0)),
    ):
        ff = RigidTransform.from_matrix(frame)
        src = ff.apply(sub.vertices_mm)  # subject points in condyle's frame
        src = src[(src[:, 1] > keep[0]) & (src[:, 1] < keep[1])]
        src = src[:: max(1, len(src) // 2000)]
        dst_all = _surface(host)
        local = guess.inverse().apply(dst_all)  # the host bone about the guessed frame
        near = (local[:, 1] > 1.5 * keep[0]) & (local[:, 1] < 1.5 * keep[1])
        dst = dst_all[near]
        # start: condyle's frame at the guess (axes of the guess), at the ratio of
        # the two bones' mediolateral extents; a rigid stage, then a similarity one
        pre = guess.rotation
        s0 = float(np.ptp(local[near][:, 2]) / max(np.ptp(src[:, 2]), 1e-9))
        rigid = register_points(
            src @ pre.T,
            dst,
            initial_scale=s0,
            initial_translation_mm=guess.translation,
            name=f"subject {bone} onto the host's",
            scale_free=False,
            max_iter=100,
            require_convergence=False,
        )
        reg = register_points(
            src @ pre.T,
            dst,
            initial_scale=s0,
            initial_translation_mm=rigid.translation_mm,
            rotation=rigid.rotation,
            name=f"subject {bone} onto the host's",
        )
        if not (reg.rms_mm <= HOST_MAX_RMS_MM and reg.p95_mm <= HOST_MAX_P95_MM):
            raise HostError(
                f"the subject's {bone} registers onto the host's with {reg.rms_mm:.2f} mm "
                f"RMS, {reg.p95_mm:.2f} mm at the 95th percentile (limits "
                f"{HOST_MAX_RMS_MM:g} and {HOST_MAX_P95_MM:g} mm): the bones do not "
                "match (another bone, or a side or unit mismatch?)"
            )
        rot = _on_shaft(reg.rotation @ pre, host, bone)
        out[bone] = RigidTransform(rot, reg.translation_mm)
        regs[bone] = reg.summary()
    scale = 0.5 * (regs["femur"]["scale"] + regs["tibia"]["scale"])
    return HostFrames(
        femur=out["femur"],
        tibia=out["tibia"],
        how="the subject's bones registered onto the host's",
        scale=scale,
        details={"registration": regs},
    )


def _shaft_axis(mesh, bone: str) -> np.ndarray | None:
    """The host bone's shaft direction (towards proximal, body coordinates): the line
    through the centroids of 10 mm slabs 60-250 mm from the knee end (OpenSim bodies
    are y up); None when the bone is shorter than that."""
    v = mesh.vertices_mm
    y = v[:, 1]
    if bone == "femur":
        lo, hi = y.min() + 60.0, min(y.min() + 250.0, y.max() - 20.0)
    else:
        lo, hi = max(y.max() - 250.0, y.min() + 20.0), y.max() - 60.0
    if hi - lo < 60.0:
        return None
    cents = []
    for h in np.arange(lo, hi, 10.0):
        s = v[(y >= h) & (y < h + 10.0)]
        if len(s) >= 3:
            cents.append(s.mean(axis=0))
    if len(cents) < 4:
        return None
    c = np.array(cents)
    d = np.linalg.svd(c - c.mean(axis=0), full_matrices=False)[2][0]
    return d if d[1] > 0 else -d


def _on_shaft(rot: np.ndarray, mesh, bone: str) -> np.ndarray:
    """A registered frame's axes with y put on the host bone's shaft (:func:`_shaft_axis`)
    and z made orthogonal to it: the distal femur and proximal tibia alone leave the
    registration free to turn about the flexion axis (the condyles are nearly round
    about it), by 14-22 degrees on OpenSim's generic bones."""
    y = _shaft_axis(mesh, bone)
    if y is None:
        return rot
    z = rot[:, 2] - (rot[:, 2] @ y) * y
    z /= np.linalg.norm(z)
    return np.column_stack([np.cross(y, z), y, z])


def _mirrored(bone):
    """A bone's mirror image (z -> -z; a mesh's faces turned to keep them outward)."""
    m = np.array([1.0, 1.0, -1.0])
    if bone.faces is None:
        from condyle.anatomy import points_from_arrays

        return points_from_arrays(bone.vertices_mm * m, bone.normals * m, units="mm")
    from condyle.anatomy import mesh_from_arrays

    return mesh_from_arrays(bone.vertices_mm * m, bone.faces[:, ::-1], units="mm")


def guess_frames(femur, tibia) -> tuple[RigidTransform, RigidTransform]:
    """Rough condyle frames in the host's bodies, from their bone meshes (OpenSim
    bodies are x anterior, y up, z right): the body axes; the femoral origin 20 mm
    above the middle of the femur's distal 15 mm (about the flexion-facet centres),
    the tibial one 2 mm below the middle of the tibia's top 10 mm (the plateau)."""
    f = femur.vertices_mm
    lo = f[:, 1].min()
    d = f[f[:, 1] < lo + 15.0]
    t = tibia.vertices_mm
    hi = t[:, 1].max()
    u = t[t[:, 1] > hi - 10.0]
    return (
        RigidTransform(np.eye(3), np.array([d[:, 0].mean(), lo + 20.0, d[:, 2].mean()])),
        RigidTransform(np.eye(3), np.array([u[:, 0].mean(), hi - 2.0, u[:, 2].mean()])),
    )
