"""
Extract a knee from two meshes
==============================

:func:`condyle.extract_knee` takes a femur and a tibia (triangle meshes or point
clouds, any pose, mm/cm/m) and finds the anatomical frames, the sagittal planes of the
condyles, the ellipse fits, the tibial horn points (from the menisci if given, else by
rule), the plateau shapes and, when asked, ligament attachments transferred from a
template knee. The record it returns builds a knee model directly.
"""

# %%
import matplotlib.pyplot as plt

import condyle
from condyle._paths import find_shipped

femur = find_shipped("meshes/mskt_kneeA_R_femur_bone.ply")
tibia = find_shipped("meshes/mskt_kneeA_R_tibia_bone.ply")
geo, extras = condyle.extract_knee(
    femur, tibia, ligaments="lenhart2015", return_profiles=True
)
print("side:", geo.side, "| horn points:", geo.horn_method)
for side, c in geo.condyles.items():
    print(
        f"{side:8s} plane z = {c.plane_z_mm:6.2f} mm: a = {c.a_mm:.2f} +- {c.se_a_mm:.2f},"
        f" b = {c.b_mm:.2f} +- {c.se_b_mm:.2f} mm, theta = {c.theta_deg:.1f} deg, "
        f"frontal radius {c.frontal_radius_mm:.1f} mm"
    )

# %%
# The horn points (tibial frame, mm) and the notes the extraction made:
for name, p in geo.horns_mm.items():
    print(f"{name:18s} {p[0]:7.2f} {p[1]:7.2f} {p[2]:7.2f}")
for note in geo.notes:
    print("note:", note)

# %%
# The figure a user checks first: the profiles with their ellipses, the planes and the
# horn points.
from condyle.plots.anatomy import plot_knee_geometry

fig = plot_knee_geometry(geo, extras)
plt.show()

# %%
# The same record builds both kinds of knee model:
paper = condyle.model_from_geometry(geo, name="knee A (paper)")
ligament = condyle.model_from_geometry(geo, contact="ligament", name="knee A (ligament)")
print(paper.name, "|", ligament.name, "with", len(ligament.ligaments), "ligament bundles")
