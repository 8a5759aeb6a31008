"""The Lenhart patella carried onto another knee (:mod:`condyle.anatomy.patella_transfer`):
the identity gives the source back, a similarity keeps the patella's shape, its
starting strains and its surface, a mirrored registration is refused, and on knee A
the transfer uses the ligaments' own registrations and holds in flexion and a squat."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from condyle._paths import repo_root
from condyle.anatomy.lenhart_patella import build_lenhart_patella
from condyle.anatomy.patella_transfer import _bundle_length, _start, transfer_patella
from condyle.anatomy.register import Registration
from condyle.model import load_model

ROOT = repo_root()


def _reg(scale=1.0, rotvec_deg=(0.0, 0.0, 0.0), t=(0.0, 0.0, 0.0), mirrored=False):
    return Registration(
        rotation=Rotation.from_rotvec(np.radians(rotvec_deg)).as_matrix(),
        translation_mm=np.asarray(t, float),
        scale=scale,
        rms_mm=0.0,
        p95_mm=0.0,
        n_points=1,
        iterations=1,
        mirrored=mirrored,
    )


@pytest.fixture(scope="module")
def source():
    return build_lenhart_patella()


def _surface(pat, y, z):
    u = (y - pat.surface_origin_mm[0]) / pat.surface_scale_mm
    v = (z - pat.surface_origin_mm[1]) / pat.surface_scale_mm
    terms = [u**i * v**j for i in range(5) for j in range(5 - i)]
    return sum(c * t for c, t in zip(pat.surface_coefficients, terms, strict=True))


def test_identity_gives_the_source_back(source):
    same = transfer_patella(source, _reg(), _reg(), source.femoral_points_mm)
    for a, b in zip(same.bundles, source.bundles, strict=True):
        assert (a.name, a.patella_mm, a.other_mm) == (b.name, b.patella_mm, b.other_mm)
        assert a.slack_length_mm == pytest.approx(b.slack_length_mm, rel=1e-12)
    assert same.quadriceps == source.quadriceps
    np.testing.assert_allclose(same.surface_coefficients, source.surface_coefficients)
    np.testing.assert_allclose(same.initial_translation_mm, source.initial_translation_mm)
    np.testing.assert_allclose(same.initial_rotation_deg, 0.0, atol=1e-12)


def test_a_similarity_keeps_shape_strains_and_surface(source):
    s, rv, t = 1.12, (3.0, -5.0, 8.0), (2.0, -30.0, 1.5)
    fem = _reg(s, rv, t)
    tib = _reg(1.08, (1.0, 2.0, -1.0), (0.5, -2.0, 0.3))
    ref = (0.0, -25.0, 0.0)
    new = transfer_patella(
        source, fem, tib, source.femoral_points_mm, reference_translation_mm=ref
    )
    r0, t0 = _start(source)
    r1, t1 = _start(new)
    np.testing.assert_allclose(r1, fem.rotation @ r0, atol=1e-12)
    np.testing.assert_allclose(t1, s * fem.rotation @ t0 + np.asarray(t), atol=1e-9)
    for a, b in zip(source.bundles, new.bundles, strict=True):
        e_src = _bundle_length(a, r0, t0, (0.0, 0.0, 0.0)) / a.slack_length_mm
        e_new = _bundle_length(b, r1, t1, ref) / b.slack_length_mm
        assert e_new == pytest.approx(e_src, rel=1e-12)
        np.testing.assert_allclose(b.patella_mm, s * np.asarray(a.patella_mm))
        reg = tib if a.other_body == "tibia" else fem
        np.testing.assert_allclose(b.other_mm, reg.apply(a.other_mm)[0])
    # the articular surface scales with the patella: (P(y, z), y, z) * s lies on it
    y = np.linspace(-8.0, 8.0, 5) + source.window_centre_mm[0]
    z = np.linspace(-6.0, 6.0, 5) + source.window_centre_mm[1]
    np.testing.assert_allclose(
        _surface(new, s * y, s * z), s * _surface(source, y, z), rtol=1e-12, atol=1e-9
    )
    for a, b in zip(source.quadriceps, new.quadriceps, strict=True):
        np.testing.assert_allclose(b.femur_mm, fem.apply(a.femur_mm)[0])
        assert b.wrap_radius_mm == pytest.approx(s * a.wrap_radius_mm)
        w = np.asarray(b.wrap_axes).reshape(3, 3)
        np.testing.assert_allclose(
            w, fem.rotation @ np.asarray(a.wrap_axes).reshape(3, 3)
        )
        assert b.share == a.share


def test_a_mirrored_registration_is_refused(source):
    with pytest.raises(ValueError, match="mirrored registration"):
        transfer_patella(source, _reg(mirrored=True), _reg(), source.femoral_points_mm)


def test_knee_a_patella_on_the_ligaments_own_registrations():
    from condyle.anatomy.lenhart import read_lenhart_ligaments
    from condyle.anatomy.lenhart_model import subject_patella
    from condyle.solver import solve, solve_squat

    model = load_model(ROOT / "studies" / "models" / "knee_a_ligament.toml")
    pat, regs = subject_patella(
        ROOT / "meshes" / "mskt_kneeA_R_femur_bone.ply",
        ROOT / "meshes" / "mskt_kneeA_R_tibia_bone.ply",
        model,
    )
    src = {lg.name: lg for lg in read_lenhart_ligaments()}
    for lg in model.ligaments:
        if lg.name in src:
            np.testing.assert_allclose(
                regs["femur"].apply(src[lg.name].femur_mm)[0], lg.femur_mm, atol=1e-9
            )
            np.testing.assert_allclose(
                regs["tibia"].apply(src[lg.name].tibia_mm)[0], lg.tibia_mm, atol=1e-9
            )
    assert pat.surface_scale_mm == pytest.approx(
        regs["femur"].scale * build_lenhart_patella().surface_scale_mm
    )
    knee = model.replace(patella=pat)
    kin = solve(knee, [0.0, 30.0, 60.0, 90.0, 120.0])
    assert kin.converged.all()
    pf = kin.to_dataframe()["patella_flexion_deg"].to_numpy()
    assert np.all(np.diff(pf) > 0)  # the patella flexes with the knee
    assert 0.5 < pf[3] / 90.0 < 1.0  # and lags it (about 0.7 in knees)
    squat = solve_squat(knee, [0.0, 30.0, 60.0, 90.0])
    assert squat.balanced.all()
    assert math.isfinite(squat.quadriceps_force_n[-1])
