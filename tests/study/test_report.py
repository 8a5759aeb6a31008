"""Study figures and sensitivity tables."""

import numpy as np
import pandas as pd
import pytest

from condyle.study import (
    load_results,
    load_study,
    plot_study,
    run_study,
)

from ._study_files import OAT, ROOT, write_study


def test_morris_sensitivity_and_figures(tmp_path):
    pytest.importorskip("SALib")
    body = OAT.replace('kind = "oat"', 'kind = "morris"\nn = 3\nlevels = 4').replace(
        '"lateral.a_mm" = { levels = [25.0, 26.0] }',
        '"lateral.a_mm" = { range = [25.0, 27.0] }',
    )
    spec = load_study(write_study(tmp_path, body))
    out = tmp_path / "m"
    run_study(spec, output=out, workers=1)
    written = plot_study(out)
    sens = pd.read_csv(written["sensitivity_csv"][0])
    assert set(sens["index"]) == {"mu_star", "sigma"}
    assert set(sens["parameter"]) == {"lateral.a_mm", "medial.theta_deg"}
    assert written["sensitivity"][0].stat().st_size > 20_000


def test_morris_indices_equal_the_elementary_effects_by_hand(tmp_path):
    """mu* = mean |EE| and sigma = SD of EE, with EE the change of the output per unit
    of the scaled parameter along each trajectory, computed here from the results table."""
    pytest.importorskip("SALib")
    body = OAT.replace('kind = "oat"', 'kind = "morris"\nn = 4\nlevels = 4').replace(
        '"lateral.a_mm" = { levels = [25.0, 26.0] }',
        '"lateral.a_mm" = { range = [25.0, 27.0] }',
    )
    spec = load_study(write_study(tmp_path, body))
    out = tmp_path / "m"
    run_study(spec, output=out, workers=1)
    df = load_results(out)
    assert df["converged"].all()
    sens = pd.read_csv(plot_study(out)["sensitivity_csv"][0])
    names = [p.name for p in spec.parameters]
    lo = np.array([p.low for p in spec.parameters])
    hi = np.array([p.high for p in spec.parameters])
    k = len(names)
    for f in (10.0, 30.0):
        sub = df[df["flexion_deg"] == f].sort_values("case_id")
        u = (sub[[f"param_{n}" for n in names]].to_numpy() - lo) / (hi - lo)
        y = sub["internal_rotation_deg"].to_numpy()
        ee = {n: [] for n in names}
        for t in range(4):
            ut, yt = (
                u[t * (k + 1) : (t + 1) * (k + 1)],
                y[t * (k + 1) : (t + 1) * (k + 1)],
            )
            for s in range(k):
                du = ut[s + 1] - ut[s]
                i = int(np.argmax(np.abs(du)))
                ee[names[i]].append((yt[s + 1] - yt[s]) / du[i])
        for n in names:
            row = sens[
                (sens["flexion_deg"] == f)
                & (sens["output"] == "internal_rotation_deg")
                & (sens["parameter"] == n)
            ].set_index("index")["value"]
            assert row["mu_star"] == pytest.approx(np.mean(np.abs(ee[n])), rel=1e-9)
            assert row["sigma"] == pytest.approx(np.std(ee[n], ddof=1), rel=1e-9)


def test_sobol_indices_of_a_parameter_without_effect_are_zero(tmp_path):
    """On the mirror-symmetric toy knee the contacts sit in the condyles' mid-planes,
    where a meniscal point's mediolateral stiffness does nothing (its displacement
    there is lambda n_z / k_z with n_z = 0). It acts only through the small tilt that
    an asymmetric condyle causes (about 1e-4 deg): its total index is below 1e-5, while
    the condyle semi-axis carries the variance (the estimators' sampling error at
    N = 32 leaves S1, ST of 0.9-1 rather than exactly 1). A table whose rows were
    matched to the wrong cases gives neither."""
    pytest.importorskip("SALib")
    body = f"""
name = "sobol"
seed = 5
[model]
file = "{ROOT / "studies/models/symmetric_toy.toml"}"
[flexion]
values_deg = [5.0, 10.0]
[design]
kind = "sobol_indices"
n = 32
[parameters]
"lateral.a_mm" = {{ range = [25.0, 27.0] }}
"horns.medial_anterior.stiffness_z_n_per_mm" = {{ range = [300.0, 3000.0] }}
"""
    p = tmp_path / "sobol.toml"
    p.write_text(body)
    out = tmp_path / "s"
    run_study(load_study(p), output=out, workers=1)
    sens = pd.read_csv(plot_study(out)["sensitivity_csv"][0])
    rot = sens[sens["output"] == "internal_rotation_deg"]
    for f in (5.0, 10.0):
        v = rot[rot["flexion_deg"] == f].set_index(["parameter", "index"])["value"]
        kz = "horns.medial_anterior.stiffness_z_n_per_mm"
        assert abs(v[(kz, "ST")]) < 1e-5 and abs(v[(kz, "S1")]) < 1e-2
        assert 0.9 < v[("lateral.a_mm", "S1")] < 1.1
        assert 0.9 < v[("lateral.a_mm", "ST")] < 1.1
