"""Test helpers: synthetic data with known answers, and hypothesis strategies.

Importing this module needs only numpy; the ``*_strategy`` functions import hypothesis
when called (it is a test-only dependency).
"""

from __future__ import annotations

import numpy as np

from condyle._typing import FloatArray
from condyle.geometry.ellipse import Ellipse
from condyle.model.model import DEFAULT_LOAD_N

__all__ = [
    "ellipse_strategy",
    "ligament_potential_differences",
    "mirrored_ligament_model",
    "mirrored_paper_model",
    "noisy_arc",
    "sphere_ligament_knee",
]


def noisy_arc(
    ellipse: Ellipse,
    *,
    span_deg: float,
    n: int = 200,
    sigma: float = 0.0,
    start_deg: float = 0.0,
    outlier_fraction: float = 0.0,
    outlier_mm: tuple[float, float] = (1.0, 5.0),
    rng: np.random.Generator | None = None,
) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """Points on an arc of ``ellipse`` with Gaussian noise and optional outliers.

    The arc covers eccentric anomalies ``start_deg .. start_deg + span_deg``; outliers
    are pushed along the normal by a uniform amount in ``outlier_mm`` (either side).

    Returns
    -------
    points : (n, 2) ndarray
    t : (n,) ndarray
        Eccentric anomalies of the noise-free points (radians).
    is_outlier : (n,) bool ndarray
    """
    rng = np.random.default_rng(0) if rng is None else rng
    t = np.radians(start_deg) + np.sort(rng.uniform(0.0, np.radians(span_deg), n))
    p = ellipse.points(t)
    if sigma > 0.0:
        p = p + rng.normal(scale=sigma, size=p.shape)
    is_out = np.zeros(n, dtype=bool)
    m = round(outlier_fraction * n)
    if m:
        k = rng.choice(n, m, replace=False)
        is_out[k] = True
        push = rng.uniform(*outlier_mm, m) * rng.choice([-1.0, 1.0], m)
        p[k] += ellipse.normals(t[k]) * push[:, None]
    return p, t, is_out


def ellipse_strategy(
    *,
    a_range: tuple[float, float] = (5.0, 60.0),
    aspect_range: tuple[float, float] = (0.3, 1.0),
    centre_range: float = 100.0,
):
    """Hypothesis strategy for ellipses in a physiological size range (mm)."""
    from hypothesis import strategies as st

    @st.composite
    def build(draw):
        a = draw(st.floats(*a_range))
        b = a * draw(st.floats(*aspect_range))
        xc = draw(st.floats(-centre_range, centre_range))
        yc = draw(st.floats(-centre_range, centre_range))
        theta = draw(st.floats(0.0, np.pi, exclude_max=True))
        return Ellipse(xc=xc, yc=yc, a=a, b=b, theta=theta)

    return build()


def _ellipsoid_mesh(centre, a, b, c, theta, subdivisions=5):
    """Closed triangle mesh of an ellipsoid: sagittal semi-axes a (along theta in the
    x-y plane) and b, mediolateral semi-axis c (along z)."""
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = np.asarray(s.vertices) * np.array([a, b, c])
    ct, st = np.cos(theta), np.sin(theta)
    rot = np.array([[ct, -st, 0.0], [st, ct, 0.0], [0.0, 0.0, 1.0]])
    return v @ rot.T + np.asarray(centre, dtype=float), np.asarray(s.faces)


def synthetic_femur(
    *,
    medial: tuple[float, float, float] = (26.0, 22.0, 0.10),
    lateral: tuple[float, float, float] = (25.0, 21.0, -0.05),
    c_mm: float = 12.0,
    half_spacing_mm: float = 22.0,
    side: str = "right",
):
    """A distal femur made of known ellipsoids, in its anatomical frame (mm).

    Medial and lateral condyles are ellipsoids with sagittal semi-axes ``(a, b)`` and
    rotation ``theta`` (rad) and mediolateral semi-axis ``c_mm``, centred on
    ``z = -/+ half_spacing_mm`` (right knee: medial at -z) with the same posterior
    extent and the medial condyle reaching 4 mm further distally. A trochlear ellipsoid
    joins them anteriorly and a capped cylindrical shaft rises above; the parts overlap
    (no boolean union is needed: sections and outlines see their union).

    Returns ``(BoneMesh, truth)`` where ``truth[name]`` holds the centre (x, y, z) and
    ``(a, b, theta, c)`` of each condyle.
    """
    import trimesh

    from condyle.anatomy.mesh import mesh_from_arrays

    parts = []
    truth = {}
    zsign = (
        {"medial": -1.0, "lateral": 1.0}
        if side == "right"
        else {"medial": 1.0, "lateral": -1.0}
    )
    for name, (a, b, th), drop in (("medial", medial, 4.0), ("lateral", lateral, 0.0)):
        # place the centre so that the posterior extent is x = -25 for both condyles and
        # the distal extent is y = -20 - drop
        ct, st = np.cos(th), np.sin(th)
        half_x = np.hypot(a * ct, b * st)  # extent of the rotated ellipse along x
        half_y = np.hypot(a * st, b * ct)
        centre = np.array(
            [-25.0 + half_x, -20.0 - drop + half_y, zsign[name] * half_spacing_mm]
        )
        v, f = _ellipsoid_mesh(centre, a, b, c_mm, th)
        parts.append((v, f))
        truth[name] = {"centre": centre, "a": a, "b": b, "theta": th, "c": c_mm}
    v, f = _ellipsoid_mesh([12.0, 2.0, 0.0], 14.0, 16.0, 30.0, 0.0)
    parts.append((v, f))
    shaft = trimesh.creation.cylinder(radius=14.0, height=80.0, sections=96)
    sv = np.asarray(shaft.vertices)[:, [0, 2, 1]] + np.array([5.0, 50.0, 0.0])
    sf = np.asarray(shaft.faces)[:, ::-1]
    parts.append((sv, sf))
    verts, faces, off = [], [], 0
    for v, f in parts:
        verts.append(v)
        faces.append(f + off)
        off += len(v)
    mesh = mesh_from_arrays(
        np.concatenate(verts), np.concatenate(faces), units="mm", source="synthetic femur"
    )
    return mesh, truth


def symmetric_model(
    *,
    rigid: bool = False,
    ml_stiffness: float = 50.0,
    load_n: float = DEFAULT_LOAD_N,
    side: str = "right",
    a_mm: float = 26.0,
    b_mm: float = 22.0,
    theta_deg: float = 5.0,
    spacing_mm: float = 22.0,
):
    """A mirror-symmetric toy knee: identical condyles and horns either side of z = 0.

    The exact answer is zero adduction, zero rotation and zero mediolateral shift at
    every flexion angle (by symmetry).
    """
    from condyle.model import Condyle, ContactPoint, JointLoad, KneeModel, MLRestraint

    k = np.inf if rigid else 1000.0
    sm = -1.0 if side == "right" else 1.0
    cond = {
        n: Condyle(
            a_mm=a_mm,
            b_mm=b_mm,
            xc_mm=3.0,
            yc_mm=-2.0,
            theta_deg=theta_deg,
            z_mm=s * spacing_mm,
            c_mm=20.0,
        )
        for n, s in (("medial", sm), ("lateral", -sm))
    }
    horns = {}
    for n, s in (("medial", sm), ("lateral", -sm)):
        horns[f"{n}_anterior"] = ContactPoint(
            x_mm=16.0,
            y_mm=-2.0,
            z_mm=s * spacing_mm,
            stiffness_x_n_per_mm=k,
            stiffness_y_n_per_mm=k,
            stiffness_z_n_per_mm=k,
        )
        horns[f"{n}_posterior"] = ContactPoint(
            x_mm=-14.0,
            y_mm=-2.0,
            z_mm=s * spacing_mm,
            stiffness_x_n_per_mm=k,
            stiffness_y_n_per_mm=k,
            stiffness_z_n_per_mm=k,
        )
    return KneeModel(
        side=side,
        medial=cond["medial"],
        lateral=cond["lateral"],
        horns=horns,
        ml_restraint=MLRestraint(stiffness_n_per_mm=ml_stiffness),
        load=JointLoad.compressive(load_n),
        reference_translation_mm=(0.0, -17.0, 0.0),
        name="symmetric toy",
    )


def mirrored_paper_model(model):
    """The left knee that is the mirror image (z -> -z) of the right paper-mode knee
    ``model``: condyles and horns mirrored, springs, restraint and load kept. Its
    anatomical answers are ``model``'s, its z translations negated."""
    from dataclasses import replace

    from condyle.model import KneeModel

    if model.side != "right" or model.contact != "paper" or model.ligaments:
        raise ValueError(
            "mirrored_paper_model takes a right paper-mode knee without ligaments"
        )
    return KneeModel(
        side="left",
        medial=replace(model.medial, z_mm=-model.medial.z_mm),
        lateral=replace(model.lateral, z_mm=-model.lateral.z_mm),
        horns={h: replace(p, z_mm=-p.z_mm) for h, p in model.horns.items()},
        ml_restraint=model.ml_restraint,
        load=model.load,
        reference_translation_mm=model.reference_translation_mm,
    )


def mirrored_ligament_model(model):
    """The left knee that is the mirror image (z -> -z) of the right ligament-mode knee
    ``model``: condyles, plateaus, bundles and their wrap obstacles, load, patella and
    meniscus wedges mirrored. It packs to the same kernel parameters, so its answers
    are ``model``'s with z translations negated."""
    from condyle.model import KneeModel

    if model.side != "right" or model.contact != "ligament":
        raise ValueError("mirrored_ligament_model takes a right ligament-mode knee")
    d = {
        k: v
        for k, v in model.to_flat_dict().items()
        if not k.startswith(("patella.", "wedges."))
    }
    flip = {}
    for k, v in d.items():
        if k.endswith(("z_mm", "z0_mm")) and isinstance(v, float):
            flip[k] = -v
        elif k.endswith(("slope_frontal", "curvature_twist_per_mm")):
            flip[k] = -v
        elif k.endswith("wrap_axes"):  # the obstacle's axes mirrored: Mz W
            flip[k] = [*v[:6], *(-x for x in v[6:])]
        elif k.endswith("wrap_radii_mm"):
            continue
        elif isinstance(v, list) and len(v) == 3 and k.endswith(("_mm", "force_n")):
            flip[k] = [v[0], v[1], -v[2]]
    left = KneeModel.from_flat_dict({**d, **flip, "side": "left"})
    return left.replace(
        patella=None if model.patella is None else model.patella.mirrored(),
        wedges={k: w.mirrored() for k, w in model.wedges.items()},
    )


def ligament_potential_differences(params, alpha, q, n_lig, uw=None, steps=None):
    """Central differences of the ligament knee's packed potential at pose ``q``
    (flexion ``alpha`` rad): (gradient from the energies, Hessian from the analytic
    gradients), each evaluation from a fresh work space and a copy of the inner states
    ``uw`` (zero by default); ``steps`` per coordinate (rotations 1e-6 rad,
    translations 1e-5 mm by default)."""
    from condyle.solver import _sliding as S

    steps = np.array([1e-6, 1e-6, 1e-5, 1e-5, 1e-5]) if steps is None else steps
    uw = np.zeros((S.UW_ROWS, 2)) if uw is None else uw
    gf = np.zeros(5)
    hf = np.zeros((5, 5))
    for j in range(5):
        qp, qm = q.copy(), q.copy()
        qp[j] += steps[j]
        qm[j] -= steps[j]
        gp, gm = np.zeros(5), np.zeros(5)
        h0 = np.zeros((5, 5))
        ep = S.evaluate(params, alpha, qp, uw.copy(), gp, h0, 1, S.make_ws(n_lig))
        em = S.evaluate(params, alpha, qm, uw.copy(), gm, h0, 1, S.make_ws(n_lig))
        gf[j] = (ep - em) / (2 * steps[j])
        hf[:, j] = (gp - gm) / (2 * steps[j])
    return gf, hf


def sphere_ligament_knee(
    load_n: float = 700.0,
    k_men: float = 50.0,
    side: str = "right",
    *,
    patch_spacing_mm: float = 0.0,
    plateau_fields=None,
):
    """A ligament knee with known answers: two spheres (R = 25 mm) centred on the
    femoral z axis, 20 mm either side, over flat plateaus that touch them at the
    reference pose; menisci (``k_men`` N/mm) anchored under the sphere centres.
    ``plateau_fields(z0_mm, y0_mm, zs)``: extra :class:`~condyle.model.Plateau`
    fields per compartment (``zs`` the side's sign)."""
    from condyle.model import Cartilage, Condyle, JointLoad, KneeModel, Meniscus, Plateau

    zs = 1.0 if side == "right" else -1.0
    r = 25.0
    at = (("medial", -20.0 * zs), ("lateral", 20.0 * zs))
    extra = plateau_fields or (lambda z0, y0, zs: {})
    return KneeModel(
        side=side,
        contact="ligament",
        **{
            k: Condyle(
                a_mm=r, b_mm=r, xc_mm=0.0, yc_mm=0.0, theta_deg=0.0, z_mm=z, c_mm=r
            )
            for k, z in at
        },
        plateaus={
            k: Plateau(x0_mm=0.0, z0_mm=z, y0_mm=-r, **extra(z, -r, zs)) for k, z in at
        },
        menisci={k: Meniscus(x_mm=0.0, z_mm=z, stiffness_n_per_mm=k_men) for k, z in at},
        cartilage=Cartilage(patch_spacing_mm=patch_spacing_mm),
        load=JointLoad.compressive(load_n),
    )
