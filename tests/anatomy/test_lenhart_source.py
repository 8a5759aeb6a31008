"""The Lenhart 2015 model's numbers against the shipped source table
(``studies/data/lenhart2015_ligaments.csv``, whose header transcribes the .osim): the
weld offsets, the wrap objects, and the three soft-tissue path choices; the via point
that stands in for a wrap lies on the object's surface."""

from __future__ import annotations

import re

import numpy as np
import pytest

from condyle._paths import repo_root
from condyle.anatomy import lenhart as L

HEADER = "".join(
    line
    for line in (repo_root() / L.LIGAMENT_CSV).read_text().splitlines(keepends=True)
    if line.startswith("#")
)


def _triple(text: str) -> tuple[float, ...]:
    return tuple(float(v) for v in text.split(","))


def test_weld_offsets_are_the_source_s():
    femur = re.search(r"femur_distal_r origin at \(([^)]*)\) mm in femur_r", HEADER)
    tibia = re.search(r"tibia_r origin at \(([^)]*)\) mm in tibia_proximal_r", HEADER)
    assert L.FEMUR_DISTAL_IN_FEMUR_MM == _triple(femur.group(1))
    assert L.TIBIA_IN_TIBIA_PROXIMAL_MM == _triple(tibia.group(1))


@pytest.mark.parametrize("name", sorted(L.WRAPS))
def test_wrap_objects_are_the_source_s(name):
    body, t, rot, kind, size = L.WRAPS[name]
    m = re.search(
        rf"{name} Wrap(\w+) on (\w+) t=\(([^)]*)\) r=\(([^)]*)\) (?:radius (\S+)|radii "
        r"\(([^)]*)\))",
        HEADER,
    )
    assert m is not None, name
    assert m.group(1).lower() == kind
    assert m.group(2) == f"{body}_proximal_r" if body == "tibia" else "femur_distal_r"
    assert t == _triple(m.group(3))
    assert rot == _triple(m.group(4))
    radii = (float(m.group(5)),) if m.group(5) else _triple(m.group(6))
    assert size == radii


def test_path_choices_wrap_via_or_straight():
    wrapped = {lg.name: lg for lg in L.read_lenhart_ligaments(wrap=True)}
    via = {lg.name: lg for lg in L.read_lenhart_ligaments(wrap="via")}
    straight = {lg.name: lg for lg in L.read_lenhart_ligaments(wrap=False)}
    assert wrapped.keys() == via.keys() == straight.keys()
    n_wrap = sum(lg.wrap_kind is not None for lg in wrapped.values())
    assert n_wrap == 24  # MCLd, MCLs, MCLp and pCAP: every bundle with a wrap object
    for name, lg in wrapped.items():
        assert lg.via_mm is None or name.startswith("ITB")  # its femoral path point
        if lg.wrap_kind is None:
            assert via[name].via_mm == lg.via_mm
        else:
            assert via[name].wrap_kind is None
        assert straight[name].wrap_kind is None
        assert straight[name].via_mm == lg.via_mm
        assert straight[name].femur_mm == via[name].femur_mm == lg.femur_mm
    # the via stand-in: a via point where the zero-pose line passes through the object
    assert sum(via[n].via_mm is not None for n in via if wrapped[n].wrap_kind) > 0
    with pytest.raises(ValueError, match="wrap must be"):
        L.read_lenhart_ligaments(wrap="yes")


@pytest.mark.parametrize("name", ["Capsule_r", "Med_Lig_r"])
def test_via_point_lies_on_the_object_where_the_line_passes_closest(name):
    """A line through the object's middle: the via point is on its surface (radial
    distance = radius on the cylinder, normalised radius 1 on the ellipsoid), where
    the line runs deepest; a line that clears the object has none."""
    _, t, rot, kind, size = L.WRAPS[name]
    r = L._rot_xyz(rot)
    # in the object's frame: a chord off the axis, through the inside
    a, b = np.array([-40.0, 0.3 * size[0], 2.0]), np.array([40.0, 0.3 * size[0], 1.0])
    if kind == "ellipsoid":
        a, b = (
            np.array([-40.0, 0.2 * size[1], 0.1 * size[2]]),
            np.array([40.0, 0.2 * size[1], 0.1 * size[2]]),
        )
    p1, p2 = a @ r.T + np.asarray(t), b @ r.T + np.asarray(t)
    v = L.wrap_via_point(p1, p2, name)
    local = (v - np.asarray(t)) @ r
    if kind == "cylinder":
        assert np.hypot(local[0], local[1]) == pytest.approx(size[0], rel=1e-9)
        assert abs(local[0]) < 0.5  # the line's deepest point is where x = 0
    else:
        assert np.sqrt(((local / np.asarray(size)) ** 2).sum()) == pytest.approx(1.0)
        assert abs(local[0]) < 0.5
    far = np.array([0.0, 0.0, 5.0 * max(size)]) if kind == "ellipsoid" else None
    off = np.array([0.0, 3.0 * size[0], 0.0]) if far is None else far
    assert L.wrap_via_point(p1 + r @ off, p2 + r @ off, name) is None


def test_template_reference_strains_are_the_source_s():
    """The transfer template's reference strains (each bundle's path at the zero pose,
    plus the constant segment of a held path, over its slack length): the straight
    bundles' are the source table's straight-line strains; the ITB's, whose pelvic
    segment is some 400 mm of its length, and the wrapped ones' are a knee's few
    percent."""
    import csv

    tpl = L._template()
    with (repo_root() / L.LIGAMENT_CSV).open() as fh:
        rows = {
            r["name"]: r
            for r in csv.DictReader(line for line in fh if not line.startswith("#"))
        }
    n_straight = 0
    for lg, eps in zip(tpl["ligaments"], tpl["reference_strain"], strict=True):
        row = rows.get(lg.name)
        if lg.wrap_kind is None and lg.via_mm is None:
            assert eps == pytest.approx(
                float(row["strain_default_pose_straight_line"]), abs=2e-5
            )
            n_straight += 1
        else:
            assert -0.25 < eps < 0.25, lg.name
    assert n_straight >= 20
    assert any(lg.name.startswith("ITB") for lg in tpl["ligaments"])
