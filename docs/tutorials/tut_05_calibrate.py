"""
Calibrate to a measured curve
=============================

:func:`condyle.calibrate` fits chosen model parameters, within bounds, so that the
model's internal rotation (and, if asked, adduction) against flexion matches a target
curve. Each curve carries a free constant offset (the zero of an angle depends on the
frames of model and measurement), so the fit matches the pattern of the curve.

The target here is real: the mean tibiofemoral internal rotation of healthy adults
during the stance phase of walking, from mobile biplane X-ray (Gray et al. 2019),
shipped with condyle.
"""

# %%
import matplotlib.pyplot as plt

import condyle
from condyle.calibration import read_target
from condyle.examples import resolve

model = condyle.load_model(resolve("knee_a", "model"))
flexion_deg, target = read_target("gray2019")
print(
    f"{len(flexion_deg)} frames, flexion {flexion_deg.min():.1f} to {flexion_deg.max():.1f} deg"
)

# %%
# Three lateral-condyle parameters, each within a plausible range of its fitted value.
flat = model.to_flat_dict()
bounds = {
    "lateral.xc_mm": (flat["lateral.xc_mm"] - 3.0, flat["lateral.xc_mm"] + 3.0),
    "lateral.yc_mm": (flat["lateral.yc_mm"] - 3.0, flat["lateral.yc_mm"] + 3.0),
    "lateral.theta_deg": (
        flat["lateral.theta_deg"] - 15.0,
        flat["lateral.theta_deg"] + 15.0,
    ),
}
result = condyle.calibrate(
    model, flexion_deg, {"internal_rotation_deg": target["internal_rotation_deg"]}, bounds
)
result

# %%
# Parameters at a bound have no standard error: the data push them beyond it, and the
# calibration says that the shape changes allowed cannot explain the curve (the same
# finding as the paper study's section on calibration, ``docs/papers.md`` item 10).
result.table()

# %%
fig = result.plot()
plt.show()

# %%
# The fitted model is a :class:`condyle.KneeModel` like any other:
kin = condyle.solve(result.fitted_model, flexion_deg)
print(kin.summary())
