"""Model dataclasses: validation, flat names, TOML/JSON round trips, from geometry."""

import dataclasses
import math

import numpy as np
import pytest

from condyle._paths import repo_root
from condyle.model import (
    Condyle,
    ContactPoint,
    KneeModel,
    Ligament,
    load_model,
    model_from_geometry,
    save_model,
)
from condyle.testing import symmetric_model

ROOT = repo_root()


def test_flat_dict_round_trip():
    m = symmetric_model()
    lig = Ligament(name="LCL", femur_mm=(0.0, 10.0, 40.0), tibia_mm=(-15.0, -30.0, 38.0))
    m = m.replace(ligaments=(lig,))
    flat = m.to_flat_dict()
    assert (
        flat["lateral.a_mm"] == 26.0
        and "horns.medial_anterior.stiffness_y_n_per_mm" in flat
    )
    assert flat["ligaments.LCL.stiffness_n"] == 5000.0
    assert KneeModel.from_flat_dict(flat) == m
    m2 = m.with_params(**{"lateral.a_mm": 28.5, "medial.theta_deg": -3.0})
    assert (
        m2.lateral.a_mm == 28.5 and m2.medial.theta_deg == -3.0 and m2.medial.a_mm == 26.0
    )
    with pytest.raises(ValueError, match=r"unknown model parameter 'lateral\.d_mm'"):
        m.with_params(**{"lateral.d_mm": 1.0})


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_file_round_trip(tmp_path, suffix):
    m = symmetric_model(rigid=True)  # inf stiffness must survive TOML and JSON
    m = m.replace(
        ligaments=(
            Ligament(
                name="ACL", femur_mm=(-5, 10, 5), tibia_mm=(8, -2, -3), isometric=True
            ),
        )
    )
    p = save_model(m, tmp_path / f"knee{suffix}")
    back = load_model(p)
    assert back == m
    assert math.isinf(back.horns["medial_anterior"].stiffness_x_n_per_mm)


def test_validation_messages():
    with pytest.raises(ValueError, match=r"Condyle.a_mm must be > 0"):
        Condyle(a_mm=0.0, b_mm=20, xc_mm=0, yc_mm=0, theta_deg=0, z_mm=-20)
    with pytest.raises(ValueError, match=r"ContactPoint.x_mm must be finite"):
        ContactPoint(x_mm=np.nan, y_mm=0, z_mm=0)
    with pytest.raises(ValueError, match="stiffness_y_n_per_mm must be > 0"):
        ContactPoint(x_mm=0, y_mm=0, z_mm=0, stiffness_y_n_per_mm=-1)
    m = symmetric_model()
    with pytest.raises(ValueError, match="needs exactly"):
        m.replace(horns={k: v for k, v in list(m.horns.items())[:3]})
    with pytest.raises(ValueError, match="medial condyle must be at -z"):
        m.replace(medial=m.lateral, lateral=m.medial)
    with pytest.raises(ValueError, match="side must be"):
        m.replace(side="middle")


def test_malformed_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("side = 'right'\n[medial\n")
    with pytest.raises(ValueError, match="not valid TOML"):
        load_model(bad)
    save_model(symmetric_model(), bad)
    text = bad.read_text().replace("[lateral]", "[lateral]\nd_mm = 3.0")
    bad.write_text(text)
    with pytest.raises(ValueError, match=r"\[lateral\]: unknown key 'd_mm'"):
        load_model(bad)
    bad.write_text(
        bad.read_text().replace("d_mm = 3.0\n", "").replace('side = "right"\n', "")
    )
    with pytest.raises(ValueError, match="missing key 'side'"):
        load_model(bad)
    with pytest.raises(FileNotFoundError):
        load_model(tmp_path / "none.toml")
    (tmp_path / "m.yaml").write_text("x")
    with pytest.raises(ValueError, match=r"\.toml or \.json"):
        load_model(tmp_path / "m.yaml")


def test_from_geometry_and_geometry_json(tmp_path):
    from condyle.anatomy import extract_knee

    g = extract_knee(
        str(ROOT / "meshes/mskt_kneeA_R_femur_bone.ply"),
        str(ROOT / "meshes/mskt_kneeA_R_tibia_bone.ply"),
    )
    m = model_from_geometry(g)
    assert m.side == "right"
    assert m.lateral.a_mm == pytest.approx(g.condyles["lateral"].a_mm)
    assert m.horns["medial_anterior"].x_mm == pytest.approx(
        g.horns_mm["medial_anterior"][0]
    )
    jc = model_from_geometry(g, joint_consistent=True, meniscus_stiffness_n_per_mm=np.inf)
    assert jc.reference_translation_mm == pytest.approx(
        np.asarray(g.tibia_in_femur)[:3, 3]
    )
    assert jc.horns["lateral_posterior"].rigid
    path = g.to_json(tmp_path / "knee.json")
    assert load_model(path) == m


def test_with_params_names_the_nearest_parameter():
    m = symmetric_model()
    with pytest.raises(
        ValueError, match=r"'lateral.a_mn' \(did you mean 'lateral.a_mm'\?\)"
    ):
        m.with_params(**{"lateral.a_mn": 27.0})
    with pytest.raises(
        ValueError, match=r"did you mean 'horns.medial_anterior.stiffness_x"
    ):
        m.with_params(**{"horns.medial_anterior.stiffnes_x_n_per_mm": 5.0})
    with pytest.raises(
        ValueError, match=r"unknown model parameter 'ligaments.ACL.stiffness_n'"
    ):
        m.with_params(**{"ligaments.ACL.stiffness_n": 5.0})
    # a change goes through the validation of the part it changes
    with pytest.raises(ValueError, match="a_mm must be > 0"):
        m.with_params(**{"lateral.a_mm": -1.0})
    m2 = m.with_params(**{"lateral.a_mm": 27.0, "horns.lateral_anterior.x_mm": 15.0})
    assert m2.lateral.a_mm == 27.0 and m2.horns["lateral_anterior"].x_mm == 15.0
    assert (
        m2.medial == m.medial
        and m2.horns["medial_anterior"] == m.horns["medial_anterior"]
    )


def test_parameter_names_are_the_flat_numeric_names():
    from condyle.model.model import parameter_names

    flat = symmetric_model().to_flat_dict()
    numeric = {k for k, v in flat.items() if isinstance(v, float) and "." in k}
    assert set(parameter_names()) == numeric


def test_with_params_on_every_part():
    lig = Ligament(name="ACL", femur_mm=(0.0, 5.0, 0.0), tibia_mm=(5.0, -20.0, 0.0))
    m = symmetric_model().replace(ligaments=(lig,))
    m2 = m.with_params(
        **{
            "ligaments.ACL.stiffness_n": 1234.0,
            "horns.lateral_posterior.stiffness_z_n_per_mm": 77.0,
            "ml_restraint.neutral_mm": 0.5,
            "load.adduction_moment_nmm": 10.0,
            "medial.theta_deg": 7.0,
            "name": "renamed",
            "reference_translation_mm": [1.0, -30.0, 0.0],
        }
    )
    assert (
        m2.ligaments[0].stiffness_n == 1234.0 and m2.ligaments[0].femur_mm == lig.femur_mm
    )
    assert m2.horns["lateral_posterior"].stiffness_z_n_per_mm == 77.0
    assert m2.horns["lateral_posterior"].stiffness_x_n_per_mm == 1000.0
    assert (
        m2.ml_restraint.neutral_mm == 0.5 and m2.ml_restraint.stiffness_n_per_mm == 50.0
    )
    assert m2.load.adduction_moment_nmm == 10.0 and m2.load.force_n == m.load.force_n
    assert m2.medial.theta_deg == 7.0 and m2.lateral == m.lateral
    assert m2.name == "renamed" and m2.reference_translation_mm == (1.0, -30.0, 0.0)
    # the same as going through the flat dictionary
    flat = m.to_flat_dict()
    flat["ligaments.ACL.stiffness_n"] = 1234.0
    assert m.with_params(
        **{"ligaments.ACL.stiffness_n": 1234.0}
    ) == KneeModel.from_flat_dict(flat)
    for bad in (
        "horns.medial_anterior.bogus",
        "horns.nohorn.x_mm",
        "ligaments.ACL.name",
        "ligaments.PCL.stiffness_n",
        "load.nothing",
        "bogus",
        "a.b.c.d",
    ):
        with pytest.raises(ValueError, match=f"unknown model parameter '{bad}'"):
            m.with_params(**{bad: 1.0})
    assert m.with_params() == m


def test_from_flat_dict_errors_and_defaults():
    m = symmetric_model()
    flat = m.to_flat_dict()
    assert KneeModel.from_flat_dict(flat) == m
    no_side = dict(flat)
    no_side.pop("side")
    with pytest.raises(ValueError, match="flat model parameters need 'side'"):
        KneeModel.from_flat_dict(no_side)
    no_name = dict(flat)
    no_name.pop("name")
    assert KneeModel.from_flat_dict(no_name).name == "knee"
    for key in ("medial.a_mm.x", "horns.medial_anterior", "ligaments.X", "nothing"):
        with pytest.raises(ValueError, match=f"unknown model parameter '{key}'"):
            KneeModel.from_flat_dict({**flat, key: 1.0})
    with pytest.raises(ValueError, match="bad model parameter"):
        KneeModel.from_flat_dict({**flat, "medial.bogus": 1.0})


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"medial": "x"}, r"KneeModel.medial must be a Condyle"),
        ({"lateral": 3}, r"KneeModel.lateral must be a Condyle"),
        ({"ligaments": ("x",)}, "must hold Ligament objects"),
        ({"reference_translation_mm": (1.0, 2.0)}, "reference_translation_mm must be 3"),
        ({"reference_translation_mm": (1.0, 2.0, math.nan)}, "3 finite numbers"),
    ],
)
def test_knee_model_validation(kw, match):
    m = symmetric_model()
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(m, **kw)


def test_knee_model_side_and_ligament_checks():
    m = symmetric_model()
    horns = dict(m.horns)
    horns["bogus"] = horns["medial_anterior"]
    with pytest.raises(ValueError, match=r"unknown \['bogus'\]"):
        dataclasses.replace(m, horns=horns)
    horns = dict(m.horns)
    horns["medial_anterior"] = "x"
    with pytest.raises(
        ValueError, match=r"horns\['medial_anterior'\] must be a ContactPoint"
    ):
        dataclasses.replace(m, horns=horns)
    lig = Ligament(name="A", femur_mm=(0, 0, 0), tibia_mm=(0, -1, 0))
    with pytest.raises(ValueError, match="duplicate names"):
        m.replace(ligaments=(lig, lig))
    horns = dict(m.horns)
    p = horns["lateral_anterior"]
    horns["lateral_anterior"] = dataclasses.replace(p, z_mm=-abs(p.z_mm))
    with pytest.raises(
        ValueError, match=r"horns\['lateral_anterior'\].z_mm = .* wrong side"
    ):
        dataclasses.replace(m, horns=horns)
    left = symmetric_model(side="left")
    assert left.medial.z_mm > 0 > left.lateral.z_mm
    for kw, match in (
        ({"name": ""}, "Ligament.name must be a non-empty string"),
        ({"reference_strain": -1.0}, "reference_strain must be > -1"),
        ({"linear_strain": 0.0}, "linear_strain must be > 0"),
        ({"stiffness_n": -5.0}, "stiffness_n must be > 0"),
        ({"femur_mm": (0.0, 1.0)}, "femur_mm must be 3"),
    ):
        with pytest.raises(ValueError, match=match):
            dataclasses.replace(lig, **kw)
    assert dataclasses.replace(lig, reference_strain=-0.5).reference_strain == -0.5
    assert dataclasses.replace(lig, isometric=1).isometric is True
