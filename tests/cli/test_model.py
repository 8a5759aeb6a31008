"""condyle model: the shipped ligament models rebuilt, with the patella and the menisci."""

from __future__ import annotations

import tomllib

import numpy as np
import pandas as pd
import pytest

from condyle._paths import repo_root
from condyle.cli import main
from condyle.model import load_model

ROOT = repo_root()


LENHART = ROOT / "studies" / "models" / "lenhart2015.toml"


def test_model_command_rebuilds_the_shipped_file(tmp_path, capsys):
    out = tmp_path / "l.toml"
    assert main(["model", "lenhart2015", "--out", str(out)]) == 0
    assert "56 ligament bundles" in capsys.readouterr().out
    # the same file, numbers to rounding (the compiled fits sum in a vectorised order)
    _assert_same_toml(tomllib.loads(out.read_text()), tomllib.loads(LENHART.read_text()))
    lines = [ln for ln in out.read_text().splitlines() if "=" not in ln]
    assert lines == [ln for ln in LENHART.read_text().splitlines() if "=" not in ln]


def _assert_same_toml(a, b, path="") -> None:
    assert type(a) is type(b), path
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            _assert_same_toml(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same_toml(x, y, f"{path}[{i}]")
    elif isinstance(a, float):
        assert a == pytest.approx(b, rel=1e-10, abs=1e-12), path
    else:
        assert a == b, path


def test_model_command_path_options(tmp_path, capsys):
    out = tmp_path / "s.toml"
    args = ["model", "lenhart2015", "--paths", "straight", "--no-itb", "--out", str(out)]
    assert main(args) == 0
    assert "55 ligament bundles" in capsys.readouterr().out
    m = load_model(out)
    assert not any(lg.wrap_kind or lg.via_mm for lg in m.ligaments)
    via = tmp_path / "v.toml"
    assert main(["model", "lenhart2015", "--paths", "via", "--out", str(via)]) == 0
    mv = load_model(via)
    assert {lg.group for lg in mv.ligaments if lg.via_mm} == {
        "MCLs",
        "MCLp",
        "pCAP",
        "ITB",
    }
    assert not any(lg.wrap_kind for lg in mv.ligaments)


def test_model_command_patella_and_menisci(tmp_path, capsys):
    out = tmp_path / "p.toml"
    args = ["model", "lenhart2015", "--patella", "--quadriceps-n", "80", "--menisci"]
    assert main([*args, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "patella: 20 bundles, 4 quadriceps lines at 80 N" in text
    assert "medial meniscus:" in text and "lateral meniscus:" in text
    m = load_model(out)
    assert m.patella.quadriceps_force_n == 80.0
    assert set(m.wedges) == {"medial", "lateral"}
    csv = tmp_path / "k.csv"
    assert main(["solve", str(out), "--flexion", "0:60:30", "--out", str(csv)]) == 0
    import pandas as pd

    df = pd.read_csv(csv)
    assert (df.status == "ok").all()
    assert df.quadriceps_force_n.tolist() == [80.0, 80.0, 80.0]
    assert (df.meniscus_share_lateral > 0).all()


def test_model_command_mobile_menisci(tmp_path, capsys):
    out = tmp_path / "m.toml"
    args = ["model", "lenhart2015", "--meniscus-roots-n-per-mm"]
    assert main([*args, "300", "--paths", "straight", "--out", str(out)]) == 0
    assert "mobile on roots of 300 N/mm" in capsys.readouterr().out
    m = load_model(out)
    assert all(w.mobile and w.root_stiffness_n_per_mm == 300.0 for w in m.wedges.values())
    csv = tmp_path / "k.csv"
    assert main(["solve", str(out), "--flexion", "0:60:30", "--out", str(csv)]) == 0
    df = pd.read_csv(csv)
    assert (df.status == "ok").all()
    # the roots' forces are their stiffness times the horns' in-plane displacements
    d = df[["delta_medial_posterior_x_mm", "delta_medial_posterior_z_mm"]].to_numpy()
    np.testing.assert_allclose(
        df.root_force_medial_posterior_n, 300.0 * np.hypot(*d.T), rtol=1e-6
    )
    # fixed menisci on request; a root stiffness for them is a usage error, named
    fx = tmp_path / "f.toml"
    args = ["model", "lenhart2015", "--fixed-menisci", "--paths", "straight"]
    assert main([*args, "--out", str(fx)]) == 0
    assert "fixed" in capsys.readouterr().out
    assert not any(w.mobile for w in load_model(fx).wedges.values())
    bad = ["model", "lenhart2015", "--fixed-menisci", "--meniscus-roots-n-per-mm", "3"]
    assert main([*bad, "--out", str(tmp_path / "x.toml")]) == 1
    assert "not --fixed-menisci" in capsys.readouterr().err


def test_model_command_patch_contact_on_the_knees_own_surfaces(tmp_path, capsys):
    """``--patch-mm`` is the patch contact on the ellipsoids; ``--own-surfaces`` the
    patch on the tibial cartilage's splines and the femur's mesh + 2 mm (1 mm samples
    unless given), which the model file keeps and ``condyle solve`` solves."""
    patch = tmp_path / "p.toml"
    args = ["model", "lenhart2015", "--paths", "straight", "--patch-mm", "2"]
    assert main([*args, "--out", str(patch)]) == 0
    assert "patch contact: 2 mm samples of the condyle ellipsoids" in (
        capsys.readouterr().out
    )
    mp = load_model(patch)
    assert mp.cartilage.patch_spacing_mm == 2.0
    assert not mp.cartilage.has_femoral_surface
    assert not any(p.has_surface for p in mp.plateaus.values())
    own = tmp_path / "o.toml"
    args = ["model", "lenhart2015", "--paths", "straight", "--own-surfaces"]
    assert main([*args, "--out", str(own)]) == 0
    text = capsys.readouterr().out
    assert "spline surface RMS 0.01" in text
    assert "patch contact: 1 mm samples of the femur's own surface (" in text
    mo = load_model(own)
    assert mo.cartilage.patch_spacing_mm == 1.0 and mo.cartilage.has_femoral_surface
    assert all(p.has_surface for p in mo.plateaus.values())
    csv = tmp_path / "k.csv"
    assert main(["solve", str(own), "--flexion", "0:90:45", "--out", str(csv)]) == 0
    assert (pd.read_csv(csv).status == "ok").all()
