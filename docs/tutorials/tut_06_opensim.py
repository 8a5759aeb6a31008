"""
Export the knee to OpenSim and read it back
===========================================

:func:`condyle.io.opensim.export_osim` writes a solved knee as an OpenSim
``CustomJoint``: rotations and translations as natural cubic splines of the flexion
coordinate, in condyle's femoral and tibial frames. Reading the file back and
evaluating its joint at the solved angles gives the solved pose again; with the
OpenSim API installed (``pip install 'condyle[opensim]'``) OpenSim itself does the
same.
"""

# %%
import math
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

import condyle
from condyle.examples import resolve
from condyle.geometry.frames import jcs_rotation
from condyle.io.opensim import export_osim, kinematics_table, write_storage
from condyle.io.osim_host import read_host_joint

model = condyle.load_model(resolve("lenhart2015", "model"))
kin = condyle.solve(model, np.arange(0.0, 121.0, 2.0))
out = Path(tempfile.mkdtemp(prefix="condyle-osim-"))
info = export_osim(kin, out / "knee.osim")
print(info["joint"], info["coordinate"], info["range_deg"], info["frames"], "frames")
mot = write_storage(out / "knee.mot", kinematics_table(kin))  # for OpenSim's tools

# %%
# Read the joint back (condyle's own reader of OpenSim files) and compare its pose with
# the solved one at every solved frame.
joint = read_host_joint(ET.parse(out / "knee.osim"), "knee")


def angle_between_deg(r1, r2):
    return math.degrees(math.acos(np.clip((np.trace(r1.T @ r2) - 1.0) / 2.0, -1.0, 1.0)))


worst_deg = worst_mm = 0.0
for i, f in enumerate(kin.flexion_deg):
    pose = joint.tibia_in_femur(joint.transform(math.radians(f)))
    solved = jcs_rotation(
        math.radians(f),
        math.radians(kin.adduction_deg[i]),
        math.radians(kin.internal_rotation_deg[i]),
        kin.side,
    )
    worst_deg = max(worst_deg, angle_between_deg(pose.rotation, solved))
    worst_mm = max(
        worst_mm, float(np.abs(pose.translation - kin.translation_mm[i]).max())
    )
print(
    f"read back: worst rotation {worst_deg:.2e} deg, worst translation {worst_mm:.2e} mm"
)

# %%
# The same with the OpenSim API, where it is installed.
try:
    import opensim
except ImportError:
    opensim = None
    print("OpenSim is not installed here: pip install 'condyle[opensim]'")
if opensim is not None:
    osim = opensim.Model(str(out / "knee.osim"))
    state = osim.initSystem()
    coord = osim.getCoordinateSet().get("knee_flexion")
    femur, tibia = osim.getBodySet().get("femur"), osim.getBodySet().get("tibia")

    def matrix(t):
        r = np.array([[t.R().get(i, j) for j in range(3)] for i in range(3)])
        return r, np.array([t.p().get(i) for i in range(3)])

    worst_deg = 0.0
    for i, f in enumerate(kin.flexion_deg):
        coord.setValue(state, math.radians(f), True)
        osim.realizePosition(state)
        rf, _ = matrix(femur.getTransformInGround(state))
        rt, _ = matrix(tibia.getTransformInGround(state))
        solved = jcs_rotation(
            math.radians(f),
            math.radians(kin.adduction_deg[i]),
            math.radians(kin.internal_rotation_deg[i]),
            kin.side,
        )
        worst_deg = max(worst_deg, angle_between_deg(rf.T @ rt, solved))
    print(f"OpenSim {opensim.__version__}: worst rotation {worst_deg:.2e} deg")
