"""
Solve both contact modes and plot rotation against flexion
==========================================================

condyle has two knee models (:mod:`condyle.model`):

* ``contact = "paper"``: paper 001's model, four tibial points (the meniscal horns) on
  elastic springs touching the two condyle ellipsoids, a mediolateral restraint and a
  compressive load;
* ``contact = "ligament"``: the condyles slide on the tibial plateaus, held by the
  ligament bundles (here the OpenSim JAM Lenhart 2015 knee).

Flexion is imposed; :func:`condyle.solve` finds the secondary motions (internal
rotation, adduction, three translations), the contact forces and, in the ligament
mode, the ligament forces, frame by frame.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np

import condyle
from condyle.examples import resolve

paper = condyle.load_model(resolve("knee_a", "model"))
ligament = condyle.load_model(resolve("lenhart2015", "model"))
flexion_deg = np.arange(0.0, 121.0, 5.0)

kin_paper = condyle.solve(paper, flexion_deg)
kin_paper

# %%
kin_ligament = condyle.solve(ligament, flexion_deg)
print(kin_ligament.summary())

# %%
# One call plots a solution: rotations on the left, translations on the right.
fig = kin_ligament.plot(title=ligament.name)
plt.show()

# %%
# Both modes on one axis. The angles are Grood & Suntay's (internal rotation +,
# adduction + = varus); each curve is shown as it comes out, in its own knee's frames.
fig, ax = plt.subplots(figsize=(7, 4.2), layout="constrained")
for kin, label in (
    (kin_paper, "knee A, paper contact"),
    (kin_ligament, "Lenhart 2015, ligaments"),
):
    ax.plot(
        kin.flexion_deg,
        kin.internal_rotation_deg,
        "-",
        label=f"{label}: internal rotation",
    )
    ax.plot(kin.flexion_deg, kin.adduction_deg, "--", label=f"{label}: adduction")
ax.set_xlabel("knee flexion (deg)")
ax.set_ylabel("angle (deg)")
ax.legend(fontsize=8)
plt.show()

# %%
# The tidy table of a solution, one row per frame (the columns are documented in
# :mod:`condyle.solver.outputs`):
df = kin_ligament.to_dataframe()
df[["flexion_deg", "internal_rotation_deg", "adduction_deg", "anterior_drawer_mm"]].iloc[
    ::6
]

# %%
# The ligament forces at 90 degrees, largest first:
i = int(np.argmin(np.abs(kin_ligament.flexion_deg - 90.0)))
forces = sorted(
    zip(kin_ligament.ligament_names, kin_ligament.ligament_forces_n[i], strict=True),
    key=lambda t: -t[1],
)
for name, f in forces[:6]:
    print(f"{name:12s} {f:7.1f} N")
