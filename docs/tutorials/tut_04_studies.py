"""
Run and plot an OAT and a Sobol' study
======================================

A study varies model parameters over a design and solves every case along the same
flexion path (:mod:`condyle.study`). Results go to a folder of Parquet parts, so an
interrupted study resumes where it stopped, and a failed case is recorded, never
fatal. Here a one-at-a-time (OAT) study and a Sobol' sensitivity study (Saltelli
sampling, SALib) of knee A's lateral condyle.
"""

# %%
# One at a time
# -------------
# A study is a TOML file or the same content as a dictionary.
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

from condyle.examples import resolve
from condyle.study import run_study, study_from_dict

out = Path(tempfile.mkdtemp(prefix="condyle-tutorial-"))
knee_a = str(resolve("knee_a", "model"))

oat = study_from_dict(
    {
        "name": "lateral_oat",
        "model": {"file": knee_a},
        "flexion": {"range_deg": [0, 60, 5]},
        "design": {"kind": "oat"},
        "parameters": {
            "lateral.a_mm": {"delta": 2.5, "levels": 5},
            "lateral.xc_mm": {"delta": 2.5, "levels": 5},
            "lateral.theta_deg": {"delta": 10.0, "levels": 5},
        },
    },
    output=out / "oat",
)
res = run_study(oat, workers=1, progress=False)
res

# %%
fig = res.plot("internal_rotation_deg")
fig.suptitle("internal rotation, one lateral-condyle parameter at a time")
plt.show()

# %%
# The table of cases: parameters, status and the range of each rotation.
res.summary()[["varied_parameter", "param_lateral.a_mm", "internal_rotation_range_deg"]]

# %%
# Sobol' indices
# --------------
# First-order and total indices of the three parameters, per flexion frame, from
# ``n * (k + 2)`` cases (``calc_second_order`` off).
sobol = study_from_dict(
    {
        "name": "lateral_sobol",
        "seed": 1,
        "model": {"file": knee_a},
        "flexion": {"range_deg": [0, 60, 10]},
        "design": {"kind": "sobol_indices", "n": 128},
        "parameters": {
            "lateral.a_mm": {"range": [24.0, 28.0]},
            "lateral.xc_mm": {"range": [-0.8, 4.2]},
            "lateral.theta_deg": {"range": [0.0, 16.0]},
        },
    },
    output=out / "sobol",
)
res_s = run_study(sobol, workers=1, progress=False)
print(res_s.n_cases, "cases in", round(res_s.seconds, 1), "s")
fig = res_s.plot()
plt.show()

# %%
# The indices as a table (``condyle.study.report.sensitivity_table``):
from condyle.study.report import sensitivity_table

sens = sensitivity_table(res_s.dataframe(), res_s.manifest())
sens[(sens["output"] == "internal_rotation_deg") & (sens["flexion_deg"] == 60.0)]
