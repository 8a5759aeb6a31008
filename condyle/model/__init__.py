"""The knee model: frozen, validated dataclasses; TOML/JSON; built from KneeGeometry."""

from condyle.model.io import (
    load_model,
    model_from_dict,
    model_from_geometry,
    model_to_dict,
    save_model,
)
from condyle.model.model import (
    HORN_NAMES,
    Condyle,
    ContactPoint,
    JointLoad,
    KneeModel,
    Ligament,
    MLRestraint,
)

__all__ = [
    "HORN_NAMES",
    "Condyle",
    "ContactPoint",
    "JointLoad",
    "KneeModel",
    "Ligament",
    "MLRestraint",
    "load_model",
    "model_from_dict",
    "model_from_geometry",
    "model_to_dict",
    "save_model",
]
