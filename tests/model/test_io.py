"""Model files and the model built from extracted geometry: every field, every error."""

import dataclasses
import math

import numpy as np
import pytest

from condyle.model import (
    HORN_NAMES,
    JointLoad,
    Ligament,
    MLRestraint,
    load_model,
    model_from_dict,
    model_from_geometry,
    model_to_dict,
    save_model,
)
from condyle.model.io import to_toml
from condyle.testing import symmetric_model


def _with_c(geometry, medial_c):
    conds = dict(geometry.condyles)
    conds["medial"] = dataclasses.replace(conds["medial"], c_mm=medial_c)
    return dataclasses.replace(geometry, condyles=conds)


def test_model_from_geometry_maps_every_field(knee_a_geometry):
    g = knee_a_geometry
    m = model_from_geometry(g)
    assert m.side == g.side and m.name == "knee"
    for n in ("medial", "lateral"):
        c, mc = g.condyles[n], getattr(m, n)
        assert (mc.a_mm, mc.b_mm, mc.xc_mm, mc.yc_mm, mc.theta_deg, mc.z_mm, mc.c_mm) == (
            c.a_mm,
            c.b_mm,
            c.xc_mm,
            c.yc_mm,
            c.theta_deg,
            c.plane_z_mm,
            c.c_mm,
        )
    for h in HORN_NAMES:
        p = m.horns[h]
        assert (p.x_mm, p.y_mm, p.z_mm) == tuple(g.horns_mm[h])
        assert p.stiffness == (1000.0, 1000.0, 1000.0)
    # the tibial origin starts under the femoral origin, where the horns meet the
    # distal-most points of the two condyle ellipses
    ys = [
        c.yc_mm
        - math.hypot(
            c.a_mm * math.sin(math.radians(c.theta_deg)),
            c.b_mm * math.cos(math.radians(c.theta_deg)),
        )
        for c in (m.medial, m.lateral)
    ]
    hy = np.mean([g.horns_mm[h][1] for h in HORN_NAMES])
    assert m.reference_translation_mm == pytest.approx((0.0, np.mean(ys) - hy, 0.0))
    assert m.ml_restraint == MLRestraint(neutral_mm=0.0)
    assert m.load == JointLoad()


def test_model_from_geometry_options(knee_a_geometry):
    g = knee_a_geometry
    scalar = model_from_geometry(g, meniscus_stiffness_n_per_mm=250.0)
    assert all(p.stiffness == (250.0,) * 3 for p in scalar.horns.values())
    per_axis = model_from_geometry(g, meniscus_stiffness_n_per_mm=(100.0, 200.0, 300.0))
    assert all(p.stiffness == (100.0, 200.0, 300.0) for p in per_axis.horns.values())
    jc = model_from_geometry(g, joint_consistent=True)
    t = tuple(np.asarray(g.tibia_in_femur, float)[:3, 3])
    assert jc.reference_translation_mm == pytest.approx(t)
    assert jc.ml_restraint.neutral_mm == pytest.approx(t[2])
    load, mlr = JointLoad.compressive(1400.0), MLRestraint(stiffness_n_per_mm=50.0)
    custom = model_from_geometry(g, load=load, ml_restraint=mlr, name="k")
    assert custom.load == load and custom.ml_restraint == mlr and custom.name == "k"


@pytest.mark.parametrize(
    ("c", "expected"),
    [(math.nan, 20.0), (0.0, 20.0), (-3.0, 20.0), (0.5, 0.5), (31.0, 31.0)],
)
def test_model_from_geometry_mediolateral_semi_axis(knee_a_geometry, c, expected):
    m = model_from_geometry(_with_c(knee_a_geometry, c))
    assert m.medial.c_mm == expected


def test_load_model_formats(tmp_path, knee_a_geometry):
    m = symmetric_model(rigid=True)
    for suffix in (".toml", ".json"):
        path = save_model(m, tmp_path / f"m{suffix}")
        assert load_model(path) == m
    # a TOML file may wrap the model in a [model] table
    wrapped = tmp_path / "w.toml"
    body = to_toml(model_to_dict(m))
    wrapped.write_text("[model]\n" + body.replace("\n[", "\n[model."))
    assert load_model(wrapped) == m
    # a knee-geometry JSON is converted
    gpath = knee_a_geometry.to_json(tmp_path / "g.json")
    assert load_model(gpath) == model_from_geometry(knee_a_geometry)
    with pytest.raises(FileNotFoundError, match="model file not found"):
        load_model(tmp_path / "none.toml")
    (tmp_path / "m.yaml").write_text("side: right\n")
    with pytest.raises(ValueError, match=r"m\.yaml: model files are \.toml or \.json"):
        load_model(tmp_path / "m.yaml")
    with pytest.raises(ValueError, match=r"model files are \.toml or \.json"):
        save_model(m, tmp_path / "m.yaml")


def test_toml_round_trip_keeps_infinities_and_ligaments(tmp_path):
    lig = Ligament(
        name="MCL",
        femur_mm=(0.0, 10.0, -30.0),
        tibia_mm=(0.0, -20.0, -30.0),
        stiffness_n=2750.0,
        reference_strain=0.04,
        linear_strain=0.05,
        isometric=True,
    )
    m = symmetric_model(rigid=True).replace(ligaments=(lig,), name="with ligament")
    text = to_toml(model_to_dict(m))
    assert "inf" in text and "MCL" in text
    back = load_model(save_model(m, tmp_path / "l.toml"))
    assert back == m and back.ligaments[0].isometric is True
    assert all(math.isinf(k) for k in back.horns["medial_anterior"].stiffness)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda d: d.pop("side"), r"src: missing key 'side'"),
        (lambda d: d.pop("horns"), r"src: missing key 'horns'"),
        (lambda d: d.update(extra=1), r"src: unknown key 'extra'"),
        (lambda d: d.update(horns=[1, 2]), r"src: \[horns\] must be a table"),
        (lambda d: d.update(lateral=3), r"src: \[lateral\] must be a table"),
        (lambda d: d["lateral"].update(a_mm="x"), r"src: \[lateral\]: .*a_mm"),
        (lambda d: d["medial"].pop("a_mm"), r"src: \[medial\]: .*a_mm"),
        (lambda d: d.update(side="up"), r"src: .*side must be 'right' or 'left'"),
        (lambda d: d["horns"].pop("medial_anterior"), r"src: .*needs exactly"),
        (lambda d: d.update(ligaments=[{"name": "X"}]), r"src: \[ligaments\[0\]\]"),
    ],
)
def test_model_from_dict_errors_name_the_key(edit, match):
    d = model_to_dict(symmetric_model())
    edit(d)
    with pytest.raises(ValueError, match=match):
        model_from_dict(d, source="src")
    with pytest.raises(ValueError, match="a model must be a table"):
        model_from_dict([1], source="src")


def test_model_from_dict_defaults():
    full = model_to_dict(symmetric_model())
    minimal = {k: full[k] for k in ("side", "medial", "lateral", "horns")}
    m = model_from_dict(minimal, source="src")
    assert m.name == "knee"
    assert m.ml_restraint == MLRestraint() and m.load == JointLoad()
    assert m.ligaments == () and m.reference_translation_mm == (0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("table", "where"),
    [
        (
            ("horns", "medial_anterior"),
            r"\[horns\.medial_anterior\]: unknown key 'bogus'",
        ),
        (("ml_restraint",), r"\[ml_restraint\]: unknown key 'bogus'"),
        (("load",), r"\[load\]: unknown key 'bogus'"),
        (("medial",), r"\[medial\]: unknown key 'bogus'"),
    ],
)
def test_model_from_dict_names_the_table(table, where):
    d = model_to_dict(symmetric_model())
    t = d
    for k in table:
        t = t.setdefault(k, {})
    t["bogus"] = 1.0
    with pytest.raises(ValueError, match=f"src: {where}"):
        model_from_dict(d, source="src")


def test_plateau_slopes_are_the_heights_derivatives():
    from condyle.model import Plateau

    pl = Plateau(
        x0_mm=1.0,
        z0_mm=-2.0,
        y0_mm=3.0,
        slope_sagittal=0.1,
        slope_frontal=-0.05,
        curvature_sagittal_per_mm=0.02,
        curvature_frontal_per_mm=0.04,
        curvature_twist_per_mm=-0.01,
    )
    x, z, h = 4.0, -7.0, 1e-6
    sx, sz = pl.slopes(x, z)
    assert sx == pytest.approx((pl.height(x + h, z) - pl.height(x - h, z)) / (2 * h))
    assert sz == pytest.approx((pl.height(x, z + h) - pl.height(x, z - h)) / (2 * h))
