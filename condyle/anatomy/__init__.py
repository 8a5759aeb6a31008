"""From bone meshes or point clouds to condyle profiles, fitted ellipses and tibial
contact points."""

from condyle.anatomy.bone import load_bone
from condyle.anatomy.extract import (
    CondyleGeometry,
    KneeGeometry,
    extract_knee,
    load_knee_geometry,
)
from condyle.anatomy.frames import (
    AnatomyError,
    FemurFrame,
    TibiaFrame,
    femur_frame,
    tibia_frame,
)
from condyle.anatomy.mesh import BoneMesh, UnitsWarning, load_mesh, mesh_from_arrays
from condyle.anatomy.point_files import read_points
from condyle.anatomy.points import BonePoints, PointCloudError, points_from_arrays
from condyle.anatomy.profiles import SagittalProfile, sagittal_profile
from condyle.anatomy.tibia import (
    HORN_RULE,
    HornPoints,
    horns_from_menisci,
    horns_from_rule,
)

__all__ = [
    "HORN_RULE",
    "AnatomyError",
    "BoneMesh",
    "BonePoints",
    "CondyleGeometry",
    "FemurFrame",
    "HornPoints",
    "KneeGeometry",
    "PointCloudError",
    "SagittalProfile",
    "TibiaFrame",
    "UnitsWarning",
    "extract_knee",
    "femur_frame",
    "horns_from_menisci",
    "horns_from_rule",
    "load_bone",
    "load_knee_geometry",
    "load_mesh",
    "mesh_from_arrays",
    "points_from_arrays",
    "read_points",
    "sagittal_profile",
    "tibia_frame",
]
