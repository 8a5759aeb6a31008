"""The knee model: frozen, validated dataclasses; TOML/JSON; built from KneeGeometry."""

from condyle.model.from_geometry import model_from_geometry, paper_model_from_ligament
from condyle.model.io import load_model, model_from_dict, model_to_dict, save_model
from condyle.model.loads import LoadTable, LoadTableError, read_load_table
from condyle.model.model import (
    DEFAULT_LOAD_N,
    HORN_NAMES,
    PASSIVE_LOAD_N,
    Cartilage,
    Condyle,
    ContactPoint,
    JointLoad,
    KneeModel,
    Ligament,
    LigamentGroup,
    Meniscus,
    MLRestraint,
    Plateau,
)
from condyle.model.patella import (
    DEFAULT_QUADRICEPS_FORCE_N,
    Patella,
    PatellarBundle,
    QuadricepsLine,
)
from condyle.model.wedges import MeniscusWedge

__all__ = [
    "DEFAULT_LOAD_N",
    "DEFAULT_QUADRICEPS_FORCE_N",
    "HORN_NAMES",
    "PASSIVE_LOAD_N",
    "Cartilage",
    "Condyle",
    "ContactPoint",
    "JointLoad",
    "KneeModel",
    "Ligament",
    "LigamentGroup",
    "LoadTable",
    "LoadTableError",
    "MLRestraint",
    "Meniscus",
    "MeniscusWedge",
    "Patella",
    "PatellarBundle",
    "Plateau",
    "QuadricepsLine",
    "load_model",
    "model_from_dict",
    "model_from_geometry",
    "model_to_dict",
    "paper_model_from_ligament",
    "read_load_table",
    "save_model",
]
