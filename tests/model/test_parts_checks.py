"""Small checks of the model parts that the mutation run found untested: a wrapped
bundle's fields, the default load point, the transferred bundles' wraps and the
ligament knee's cartilage, a one-frame load table, the patellar bundle's default toe
and a geometry record's defaults."""

from __future__ import annotations

import numpy as np
import pytest

from condyle.model import JointLoad, Ligament
from condyle.model.from_geometry import _wrap_of
from condyle.model.loads import LoadTable
from condyle.model.patella import PatellarBundle

AXES = (0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)  # a rotation about z


def _wrapped(**kw):
    base = {
        "name": "MCLs1",
        "femur_mm": (0.0, 0.0, -35.0),
        "tibia_mm": (0.0, -50.0, -30.0),
        "wrap_kind": "cylinder",
        "wrap_body": "tibia",
        "wrap_centre_mm": (1.0, -30.0, -20.0),
        "wrap_axes": AXES,
        "wrap_radii_mm": (0.5,),
    }
    return Ligament(**{**base, **kw})


def test_a_wrapped_bundle_keeps_its_axes_and_takes_thin_obstacles():
    lg = _wrapped()
    assert lg.wrap_axes == AXES  # given axes are kept, not replaced by the identity
    assert lg.wrap_radii_mm == (0.5,)  # a radius under 1 mm is a radius
    assert _wrapped(wrap_axes=None).wrap_axes == tuple(np.eye(3).reshape(-1))


@pytest.mark.parametrize(
    "change, message",
    [
        ({"wrap_centre_mm": None}, "needs wrap_centre_mm"),
        ({"wrap_axes": (1.0, 0.0)}, "9 finite numbers"),
        ({"wrap_radii_mm": (0.0,)}, "positive wrap_radii_mm"),
        ({"wrap_kind": "ellipsoid", "wrap_radii_mm": (3.0,)}, "needs 3 positive"),
    ],
)
def test_bad_wraps_are_named(change, message):
    with pytest.raises(ValueError, match=message):
        _wrapped(**change)


def test_transferred_wrap_fields():
    d = {
        "wrap_kind": "ellipsoid",
        "wrap_body": "tibia",
        "wrap_centre_mm": [1.0, 2.0, 3.0],
        "wrap_axes": list(AXES),
        "wrap_radii_mm": [30.0, 18.0, 12.0],
    }
    assert _wrap_of(d) == {
        "wrap_kind": "ellipsoid",
        "wrap_body": "tibia",
        "wrap_centre_mm": (1.0, 2.0, 3.0),
        "wrap_axes": AXES,
        "wrap_radii_mm": (30.0, 18.0, 12.0),
    }
    assert _wrap_of({"wrap_kind": None}) == {} and _wrap_of({}) == {}


def test_default_load_acts_at_the_origin():
    assert JointLoad(force_n=(0.0, 700.0, 0.0)).point_mm == (0.0, 0.0, 0.0)
    assert JointLoad.compressive(700.0).point_mm == (0.0, 0.0, 0.0)


def test_a_one_frame_load_table():
    t = LoadTable.constant(JointLoad.compressive(20.0), 1)
    assert len(t) == 1
    with pytest.raises(ValueError, match="at least one frame"):
        LoadTable.constant(JointLoad.compressive(20.0), 0)


def test_patellar_bundle_default_toe_is_blankevoorts():
    # half the Blankevoort transition strain 0.06 (the source's class default)
    b = PatellarBundle(name="PT1", patella_mm=(0, -20, 0), other_mm=(5, -40, 0))
    assert b.linear_strain == 0.03


def test_geometry_record_defaults(knee_a_geometry):
    import dataclasses

    from condyle.model.geometry import KneeGeometry

    d = knee_a_geometry.to_dict()
    d.pop("side_inferred", None)
    assert KneeGeometry.from_dict(d).side_inferred is False
    kw = {
        f.name: getattr(knee_a_geometry, f.name)
        for f in dataclasses.fields(KneeGeometry)
        if f.name != "side_inferred"
    }
    assert KneeGeometry(**kw).side_inferred is False


def test_ligament_knee_cartilage_is_both_layers():
    from condyle._paths import repo_root
    from condyle.anatomy import extract_knee
    from condyle.model import model_from_geometry

    d = repo_root() / "meshes"
    geo = extract_knee(
        d / "mskt_kneeA_R_femur_bone.ply",
        d / "mskt_kneeA_R_tibia_bone.ply",
        ligaments="lenhart2015",
    )
    m = model_from_geometry(
        geo, contact="ligament", femoral_cartilage_mm=1.5, tibial_cartilage_mm=2.5
    )
    assert m.cartilage.thickness_mm == 4.0


def test_a_horn_on_the_midline_is_on_the_wrong_side():
    from dataclasses import replace

    from condyle.testing import symmetric_model

    m = symmetric_model()
    horns = dict(m.horns)
    horns["medial_anterior"] = replace(horns["medial_anterior"], z_mm=0.0)
    with pytest.raises(ValueError, match="wrong side"):
        m.replace(horns=horns)


def test_a_short_nested_parameter_name_is_refused():
    from condyle.anatomy.lenhart_model import build_lenhart_model

    m = build_lenhart_model(wrap=False, itb=False)
    with pytest.raises(ValueError, match=r"ligament_groups\.MCLs"):
        m.with_params(**{"ligament_groups.MCLs": 1.0})
