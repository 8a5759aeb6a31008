"""The femur's own surface in the ligament knee's patch contact
(:mod:`condyle.anatomy.femoral_surface`, ``Cartilage.femoral_samples_mm``): a sphere's
mesh gives the foundation answer of the sphere, a left knee is the mirror image, the
samples survive the model file, bad samples and a mesh in the wrong frame are named,
and the Lenhart knee on its own femur stays near its condyle ellipsoids."""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
import pytest
import trimesh

from condyle._paths import repo_root
from condyle.anatomy.femoral_surface import femoral_surface_samples, with_femoral_surface
from condyle.anatomy.mesh import load_mesh, mesh_from_arrays
from condyle.anatomy.plateau import plateau_surfaces
from condyle.model import load_model, paper_model_from_ligament, save_model
from condyle.model.cartilage import Cartilage
from condyle.solver import solve
from condyle.testing import sphere_ligament_knee

R_MM = 25.0


def _spheres_mesh(zs: float = 1.0, shift_mm=(0.0, 0.0, 0.0)):
    """The two condyle spheres of :func:`sphere_ligament_knee` as one mesh (icosphere,
    faces about 0.9 mm across), in the knee's own frame (``zs`` its side's sign)."""
    ico = trimesh.creation.icosphere(subdivisions=5, radius=R_MM)
    verts, faces = [], []
    for i, z in enumerate((-20.0 * zs, 20.0 * zs)):
        verts.append(ico.vertices + np.array([0.0, 0.0, z]) + np.asarray(shift_mm))
        faces.append(ico.faces + i * len(ico.vertices))
    return mesh_from_arrays(np.vstack(verts), np.vstack(faces), units="mm")


@pytest.mark.parametrize("side", ["right", "left"])
def test_a_sphere_mesh_gives_the_foundation_answer(side):
    """Each sphere pressed into its flat plateau by ``d``: ``F = pi K R d^2``. On the
    mesh's samples (no cartilage offset) the compression is that depth to the
    polyhedron's accuracy (its face centres sit about 0.006 mm inside the sphere), as
    on the ellipsoid's own samples; a left knee (its mesh the mirror image) the same."""
    zs = 1.0 if side == "right" else -1.0
    base = sphere_ligament_knee(700.0, 50.0, side, patch_spacing_mm=0.5)
    m = with_femoral_surface(base, _spheres_mesh(zs), cartilage_mm=0.0, spacing_mm=0.5)
    med, lat = m.cartilage.femoral_samples_mm
    assert np.mean(np.asarray(med)[:, 2]) == pytest.approx(-20.0 * zs, abs=0.5)
    assert np.mean(np.asarray(lat)[:, 2]) == pytest.approx(20.0 * zs, abs=0.5)
    kin = solve(m, [0.0, 45.0, 90.0])
    ell = solve(base, [0.0, 45.0, 90.0])
    assert kin.converged.all() and kin.stable.all()
    k_found = m.cartilage.foundation_modulus_n_per_mm3
    depth = math.sqrt(350.0 / (math.pi * k_found * R_MM))
    np.testing.assert_allclose(kin.contact_forces_n, 350.0, rtol=1e-6)
    np.testing.assert_allclose(kin.compression_mm, depth, rtol=0.012)
    np.testing.assert_allclose(kin.compression_mm, ell.compression_mm, rtol=0.012)
    np.testing.assert_allclose(kin.internal_rotation_deg, 0.0, atol=0.1)
    np.testing.assert_allclose(kin.translation_mm[:, 2], 0.0, atol=0.05)


def test_the_cartilage_offset_lifts_the_femur_by_its_thickness():
    """Samples offset 1 mm along the normals: a sphere 1 mm larger, so the tibia sits
    1 mm lower, less the smaller depth that carries the same force on the larger
    sphere (``d = sqrt(F / (pi K R))``)."""
    base = sphere_ligament_knee(700.0, 50.0, patch_spacing_mm=0.5)
    mesh = _spheres_mesh()
    thin = solve(
        with_femoral_surface(base, mesh, cartilage_mm=0.0, spacing_mm=0.5), [0.0]
    )
    thick = solve(
        with_femoral_surface(base, mesh, cartilage_mm=1.0, spacing_mm=0.5), [0.0]
    )
    assert thin.converged.all() and thick.converged.all()
    dy = thick.translation_mm[0, 1] - thin.translation_mm[0, 1]
    k_found = base.cartilage.foundation_modulus_n_per_mm3
    depth = [math.sqrt(350.0 / (math.pi * k_found * r)) for r in (R_MM, R_MM + 1.0)]
    assert dy == pytest.approx(-1.0 + depth[0] - depth[1], abs=2e-3)


def test_samples_survive_the_model_file_and_studies_keep_them(tmp_path):
    base = sphere_ligament_knee(700.0, 50.0, patch_spacing_mm=0.5)
    m = with_femoral_surface(base, _spheres_mesh(), cartilage_mm=0.0, spacing_mm=0.5)
    back = load_model(save_model(m, tmp_path / "m.toml"))
    assert back.cartilage.has_femoral_surface
    np.testing.assert_array_equal(
        np.asarray(back.cartilage.femoral_samples_mm[1]),
        np.asarray(m.cartilage.femoral_samples_mm[1]),
    )
    # the flat parameters carry the scalars only; a study's change keeps the surface
    assert "cartilage.femoral_samples_mm" not in m.to_flat_dict()
    varied = m.with_params(**{"cartilage.modulus_mpa": 6.0})
    assert varied.cartilage.femoral_samples_mm == m.cartilage.femoral_samples_mm
    with pytest.raises(ValueError, match="unknown model parameter"):
        m.with_params(**{"cartilage.femoral_samples_mm": 1.0})
    # a model without them writes no such key
    plain = tmp_path / "p.toml"
    save_model(base, plain)
    assert "femoral_samples_mm" not in plain.read_text()


def test_bad_samples_and_a_mesh_in_the_wrong_frame_are_named():
    rows = ((0.0, -25.0, -20.0, 1.0), (1.0, -25.0, -20.0, 1.0))
    with pytest.raises(ValueError, match="needs the patch contact"):
        Cartilage(femoral_samples_mm=(rows, rows))
    with pytest.raises(ValueError, match=r"\(medial rows, lateral rows\)"):
        Cartilage(patch_spacing_mm=1.0, femoral_samples_mm=(rows,))
    with pytest.raises(ValueError, match=r"lateral.*\(x, y, z, area\)"):
        Cartilage(patch_spacing_mm=1.0, femoral_samples_mm=(rows, ((1.0, 2.0),)))
    with pytest.raises(ValueError, match="NaN, or an area <= 0"):
        Cartilage(patch_spacing_mm=1.0, femoral_samples_mm=(((0, 0, 0, -1.0),), rows))
    base = sphere_ligament_knee(700.0, 50.0, patch_spacing_mm=0.5)
    far = _spheres_mesh(shift_mm=(0.0, 0.0, 300.0))
    with pytest.raises(ValueError, match=r"medial plateau.*femoral frame"):
        femoral_surface_samples(far, base)
    with pytest.raises(ValueError, match="spacing_mm must be"):
        femoral_surface_samples(_spheres_mesh(), base, spacing_mm=0.1)
    paper = paper_model_from_ligament(base)
    with pytest.raises(ValueError, match="patch contact"):
        with_femoral_surface(paper, _spheres_mesh())


def test_lenhart_on_its_own_femur_stays_near_its_ellipsoids():
    """The Lenhart knee on its spline plateaus, pressed by its subchondral femur + 2 mm
    instead of the condyle ellipsoids: every frame converges, passive and at 700 N,
    and the path stays within 3.5 deg of rotation and 1.5 mm of flexion-facet centre of
    the ellipsoids' (benchmarks/patch_contact.py prints the whole comparison)."""
    root = repo_root()
    m = load_model(root / "studies" / "models" / "lenhart2015.toml")
    tc = load_mesh(root / "meshes" / "jam_lenhart2015_R_tibia_cartilage.ply")
    fm = load_mesh(root / "meshes" / "jam_lenhart2015_R_femur_subchondral.ply")
    m = m.replace(
        plateaus=plateau_surfaces(tc.vertices_mm, tc.faces, m.plateaus, side="right")
    )
    ell = m.replace(cartilage=dc.replace(m.cartilage, patch_spacing_mm=1.0))
    own = with_femoral_surface(m, fm, cartilage_mm=2.0, spacing_mm=1.0)
    flex = np.arange(0.0, 121.0, 4.0)
    for load in (20.0, 700.0):
        ka = solve(ell.replace(load=dc.replace(ell.load, force_n=(0.0, load, 0.0))), flex)
        kb = solve(own.replace(load=dc.replace(own.load, force_n=(0.0, load, 0.0))), flex)
        assert ka.converged.all() and kb.converged.all()
        da, db = ka.to_dataframe(), kb.to_dataframe()
        ir = np.abs(da["internal_rotation_deg"] - db["internal_rotation_deg"]).max()
        assert ir <= 3.5
        for c in ("medial", "lateral"):
            assert np.abs(da[f"ffc_{c}_x_mm"] - db[f"ffc_{c}_x_mm"]).max() <= 1.5


def test_a_study_of_the_condyle_shape_on_the_own_femur_is_refused(tmp_path):
    """With the femur's own surface the ellipsoid no longer touches: a study that
    varies its shape would vary nothing of the contact, so the study file is refused
    with the reason; the contact's other numbers stay study handles."""
    from condyle.study import StudyError, load_study

    base = sphere_ligament_knee(700.0, 50.0, patch_spacing_mm=0.5)
    m = with_femoral_surface(base, _spheres_mesh(), cartilage_mm=0.0, spacing_mm=0.5)
    path = save_model(m, tmp_path / "own.toml")
    body = (
        f'name = "own"\n[model]\nfile = "{path}"\n[flexion]\nrange_deg = [0, 30, 10]\n'
        '[design]\nkind = "oat"\n[parameters]\n'
    )
    study = tmp_path / "s.toml"
    study.write_text(body + '"lateral.a_mm" = { levels = [25.0, 26.0] }\n')
    with pytest.raises(StudyError, match=r"'lateral.a_mm'.*femur's own surface"):
        load_study(study)
    study.write_text(body + '"cartilage.modulus_mpa" = { levels = [4.0, 6.0] }\n')
    assert load_study(study).parameters[0].name == "cartilage.modulus_mpa"
