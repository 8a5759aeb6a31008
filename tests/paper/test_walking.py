"""The constructed walking loads, the Morris screening and the stance stage under
walking loads (condyle.paper.walking, condyle.paper.walking_stage)."""

from __future__ import annotations

import re
import types
from dataclasses import replace

import numpy as np
import pytest

from condyle._paths import repo_root
from condyle.model import JointLoad, load_model
from condyle.model.loads import read_load_table
from condyle.paper.config import WalkingConfig
from condyle.paper.gait import load_gait, stance_metrics
from condyle.paper.report_walking import section_walking
from condyle.paper.walking import (
    BODY_WEIGHT_N,
    WALKING,
    morris_effects,
    morris_trajectories,
    walking_loads,
)
from condyle.paper.walking_stage import _with_extra, required_moments, stage_walking
from condyle.solver import solve

ROOT = repo_root()
GAIT = ROOT / "studies/data/gray2019_biplane_tibiofemoral_gait_mean_sd.csv"


@pytest.fixture(scope="module")
def gait():
    return load_gait(GAIT)


def test_walking_loads_carry_the_published_peaks():
    pct = np.arange(0.0, 61.58, 0.25)
    t = walking_loads(np.r_[pct, 13.5, 61.58])
    f = np.asarray(t.force_n)[:, 1]
    # Kutzner 2010: peak resultant 261 % BW in level walking, at the loading response
    assert f[-2] == pytest.approx(2.61 * BODY_WEIGHT_N, rel=1e-12)
    assert f.max() == pytest.approx(2.61 * BODY_WEIGHT_N, rel=1e-12)  # no overshoot
    assert f[0] == pytest.approx(0.3 * BODY_WEIGHT_N)  # heel strike
    assert f[-1] == pytest.approx(0.3 * BODY_WEIGHT_N)  # toe-off
    # the assumed valley and second peak
    mid = walking_loads([30.0, 47.0]).force_n[:, 1]
    np.testing.assert_allclose(
        mid, [0.6 * 2.61 * BODY_WEIGHT_N, 0.92 * 2.61 * BODY_WEIGHT_N]
    )
    # the adduction moment follows the force to its own published peak (2.91 % BW m)
    m = np.asarray(t.adduction_moment_nm)
    assert m.max() == pytest.approx(0.0291 * BODY_WEIGHT_N, rel=1e-12)
    np.testing.assert_allclose(m / m.max(), f / f.max(), rtol=1e-12)
    assert not np.any(t.internal_rotation_moment_nm) and not np.any(t.force_n[:, 0])
    # components scale with the body weight
    t2 = walking_loads([13.5], body_weight_n=2 * BODY_WEIGHT_N)
    assert t2.force_n[0, 1] == pytest.approx(2 * f[-2])
    with pytest.raises(ValueError, match="body_weight_n"):
        walking_loads([0.0], body_weight_n=-1.0)
    # shear and rotation moment follow the same hump when given
    t3 = walking_loads(
        [13.5], shape=replace(WALKING, drawer_peak_bw=0.1, rotation_peak_nm=5)
    )
    assert t3.force_n[0, 0] == pytest.approx(0.1 * BODY_WEIGHT_N)
    assert t3.internal_rotation_moment_nm[0] == pytest.approx(5.0)


def test_the_shipped_walking_table_is_the_function_at_grays_stance(gait):
    """``studies/data/walking_loads_constructed.csv`` is walking_loads at Gray 2019's
    stance percentages, with Gray's mean flexion: time-aligned, and unable to drift."""
    t = read_load_table(ROOT / "studies/data/walking_loads_constructed.csv")
    pct = gait["gait_cycle_pct"].to_numpy()
    ref = walking_loads(pct, flexion_deg=gait["flexion_deg"].to_numpy())
    np.testing.assert_allclose(t.time, pct)
    np.testing.assert_allclose(t.flexion_deg, gait["flexion_deg"], rtol=1e-5)
    np.testing.assert_allclose(t.force_n, ref.force_n, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(t.adduction_moment_nm, ref.adduction_moment_nm, rtol=1e-5)


def test_morris_design_moves_one_parameter_at_a_time():
    b = np.array([[0.0, 1.0], [10.0, 30.0], [-1.0, 1.0]])
    x = morris_trajectories(b, r=5, levels=4, seed=3)
    assert x.shape == (5 * 4, 3)
    assert np.all(x >= b[:, 0] - 1e-12) and np.all(x <= b[:, 1] + 1e-12)
    xs = ((x - b[:, 0]) / (b[:, 1] - b[:, 0])).reshape(5, 4, 3)
    for t in range(5):
        d = np.diff(xs[t], axis=0)
        assert np.all((np.abs(d) > 1e-12).sum(axis=1) == 1)  # one at a time
        np.testing.assert_allclose(np.abs(d).sum(axis=1), 4 / 6)  # delta = p/(2(p-1))
        assert sorted(np.argmax(np.abs(d), axis=1)) == [0, 1, 2]  # each once
    np.testing.assert_array_equal(x, morris_trajectories(b, 5, 4, 3))  # seeded
    with pytest.raises(ValueError, match="even"):
        morris_trajectories(b, 2, 3, 0)


def test_morris_effects_known_answers():
    b = np.array([[0.0, 2.0], [0.0, 1.0], [5.0, 6.0]])
    x = morris_trajectories(b, r=6, levels=4, seed=1)
    y = 3.0 * x[:, 0] - 2.0 * x[:, 1] + 0.0 * x[:, 2]
    e = morris_effects(x, y, b, 6)
    # per whole range: 3 * 2, -2 * 1, 0; no interaction: sigma 0
    np.testing.assert_allclose(e["mu"], [6.0, -2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(e["mu_star"], [6.0, 2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(e["sigma"], 0.0, atol=1e-12)
    # an interaction shows in sigma
    e2 = morris_effects(x, x[:, 0] * x[:, 1], b, 6)
    assert e2["sigma"][0] > 0.1 and e2["sigma"][1] > 0.1 and e2["mu_star"][2] == 0
    # a failed point drops its two steps, counted in n
    y3 = y.copy()
    y3[1] = np.nan
    e3 = morris_effects(x, y3, b, 6)
    assert e3["n"].sum() == 6 * 3 - 2
    np.testing.assert_allclose(e3["mu"], [6.0, -2.0, 0.0], atol=1e-12)


def test_required_moment_reproduces_the_in_vivo_rotation(gait):
    """Solving again with the required moment added frame by frame gives the in-vivo
    change of rotation from heel strike (to the accuracy of the interpolation between the 1 N m levels)."""
    g = gait.iloc[::6].reset_index(drop=True)
    m = load_model(ROOT / "studies/models/knee_a_ligament.toml").replace(
        load=JointLoad.compressive(700.0)
    )
    pct, flex = g["gait_cycle_pct"].to_numpy(), g["flexion_deg"].to_numpy()
    table = walking_loads(pct)
    req = required_moments(m, g, table)["ir"]
    mom = req["moment_nm"]
    assert req["frames_found"] == len(g) and np.all(np.isfinite(mom))
    assert mom[0] == pytest.approx(0.0, abs=1e-9)  # none needed at heel strike
    again = replace(
        table,
        internal_rotation_moment_nm=np.asarray(table.internal_rotation_moment_nm) + mom,
    )
    kin = solve(m, flex, loads=again)
    vivo = g["internal_rotation_deg"].to_numpy()
    got = kin.internal_rotation_deg - kin.internal_rotation_deg[0]
    # linear interpolation between 1 N m levels: within 0.1 deg (1 % of the excursion)
    np.testing.assert_allclose(got, vivo - vivo[0], atol=0.1)
    # and without it the model does not follow: the answer is not trivially true
    plain = solve(m, flex, loads=table).internal_rotation_deg
    assert np.abs((plain - plain[0]) - (vivo - vivo[0])).max() > 1.0
    assert req["stiffness_nm_per_deg"] > 0
    with_extra = _with_extra(table, ir_nm=2.0)
    np.testing.assert_allclose(with_extra.internal_rotation_moment_nm, 2.0)


def test_stage_writes_the_comparison_and_renders(gait, tmp_path):
    g = gait.iloc[::4].reset_index(drop=True)
    flex = g["flexion_deg"].to_numpy()
    pm = load_model(ROOT / "studies/models/knee_a.toml")
    lm = load_model(ROOT / "studies/models/knee_a_ligament.toml").replace(
        load=JointLoad.compressive(700.0)
    )
    k = solve(pm, flex)
    stance = types.SimpleNamespace(
        gait=g, kinematics=k, flexion_deg=flex, metrics=stance_metrics(g, k)
    )
    cfg = types.SimpleNamespace(
        walking=WalkingConfig(body_mass_kg=75.0, morris_trajectories=2), seed=1
    )
    w = stage_walking(cfg, pm, lm, stance, tmp_path)
    assert [(r["mode"], r["loads"]) for r in w.rows] == [
        (mode, case)
        for mode in ("paper", "ligament")
        for case in ("constant", "walking", "walking, peak = constant load")
    ]
    # the paper mode's constant row is the stance stage's own solve
    assert w.rows[0]["ir_corr"] == stance.metrics["ir_corr"]
    # the ligament mode carries the full walking force at every frame
    lig_walk = w.rows[4]
    assert lig_walk["frames_converged"] == len(g) and lig_walk["peak_n"] > 1900
    assert len(g) == 31
    for f in (
        "walking_loads.csv",
        "stance_walking_comparison.csv",
        "stance_kinematics_walking.csv",
        "stance_kinematics_walking_lig.csv",
        "stance_walking_required_moments.csv",
        "stance_walking_morris.csv",
        "fig_stance_walking.png",
    ):
        assert (tmp_path / f).is_file(), f
    assert len(read_load_table(tmp_path / "walking_loads.csv")) == len(g)
    text = "\n".join(section_walking(types.SimpleNamespace(walking=w)))
    assert "Stance under the loads of walking" in text
    assert re.search(r"\| ligament \| walking \| 19\d\d \| 31/31 \|", text)
    assert "Morris screening (2 trajectories" in text
    assert "n/a" not in text.split("Morris")[0].split("| paper | walking |")[0]


def test_the_claims_verdict_follows_the_numbers():
    from condyle.paper.report_walking import _claim, _goal_met

    def row(mode, loads, corr, exc, conv=124):
        return {
            "mode": mode,
            "loads": loads,
            "frames": 124,
            "frames_converged": conv,
            "ir_corr": corr,
            "ir_excursion_model_deg": exc,
            "ir_excursion_invivo_deg": 7.37,
            "ir_sd_mean_deg": 5.79,
        }

    rows = [
        row("paper", "constant", -0.8, 3.0),
        row("paper", "walking", -1.0, 2.3, conv=22),
        row("paper", "walking, peak = constant load", -0.8, 2.8),
        row("ligament", "constant", -0.8, 3.2),
        row("ligament", "walking", 0.7, 6.0),
    ]
    w = types.SimpleNamespace(rows=rows, required={})
    assert _goal_met(w) == ["ligament"]
    text = _claim(w)
    assert "ligament mode follows the in-vivo rotation" in text
    assert "cannot carry the walking force (it converges at 22 of 124" in text
    rows[4]["ir_corr"] = 0.5  # below the goal's correlation
    assert _goal_met(w) == []
    assert "still does not follow" in _claim(w)
    rows[4]["ir_corr"], rows[4]["ir_excursion_model_deg"] = 0.7, 0.5  # outside 1 SD
    assert _goal_met(w) == []
