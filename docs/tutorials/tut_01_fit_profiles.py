"""
Fit condyle profiles and read the uncertainties
================================================

A condyle's sagittal profile is the articular outline of the femur cut by a sagittal
plane. condyle fits an ellipse to it by orthogonal distance (the geometric fit), with
a covariance of the five parameters from the residuals, and says when the arc is too
short for the semi-axes to be determined one by one.

Here: the shipped MRI right knee (knee A of the MSK tutorials data set), cut at its
medial and lateral planes, and the fits' parameters with their standard errors.
"""

# %%
# The profile of each condyle
# ---------------------------
# The femur mesh ships with condyle. ``find_shipped`` finds a shipped file whether condyle
# was installed from a wheel or is a clone.
import matplotlib.pyplot as plt
import numpy as np

from condyle._paths import find_shipped
from condyle.anatomy import load_mesh, sagittal_profile
from condyle.demo import DEMO_PLANES
from condyle.fitting import fit_ellipse

femur = load_mesh(find_shipped("meshes/mskt_kneeA_R_femur_bone.ply"))
print(femur.summary())

profiles = {
    side: sagittal_profile(femur.vertices_mm, femur.faces, z)
    for side, z in DEMO_PLANES.items()
}
for side, prof in profiles.items():
    print(f"{side}: {len(prof.points_mm)} points at z = {prof.plane_z_mm:.2f} mm")

# %%
# The fits
# --------
# A fit shows its parameters with their standard errors (in a notebook, as a table).
fits = {side: fit_ellipse(prof.points_mm) for side, prof in profiles.items()}
fits["medial"]

# %%
print(fits["lateral"].summary())

# %%
# The standard errors come from the covariance ``fit.cov`` of ``(xc, yc, a, b, theta)``.
# Its correlations say which parameters the arc separates: on a partial arc, the
# semi-axes and the centre move together.
for side, fit in fits.items():
    se = fit.stderr
    corr = fit.cov / np.outer(se, se)
    print(
        f"{side}: a = {fit.a:.2f} +- {se[2]:.2f} mm, b = {fit.b:.2f} +- {se[3]:.2f} mm, "
        f"corr(a, xc) = {corr[2, 0]:+.3f}, arc {fit.arc_span_deg:.0f} deg, "
        f"short arc: {fit.short_arc}"
    )

# %%
# One call draws a fit: the points, the ellipse over the data's arc (solid) and its
# extrapolation (dashed), and the residuals along the arc.
fig = fits["medial"].plot(profiles["medial"].points_mm)
fig.suptitle("medial condyle of knee A")
plt.show()

# %%
# What a shorter arc does
# -----------------------
# Keep only the distal 60 degrees of the medial profile: the curve is still fitted
# well, but the semi-axes' standard errors grow, and the fit says so.
prof = profiles["medial"]
short = prof.points_mm[(prof.phi_deg > -20) & (prof.phi_deg < 40)]
fit_short = fit_ellipse(short)
print(
    f"full arc: se(a) = {fits['medial'].stderr[2]:.2f} mm; "
    f"60 deg arc: se(a) = {fit_short.stderr[2]:.2f} mm, short arc: {fit_short.short_arc}"
)
