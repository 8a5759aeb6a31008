"""Knee models to and from TOML and JSON (models from an extracted KneeGeometry:
:mod:`condyle.model.from_geometry`)."""

from __future__ import annotations

import json
import math
from dataclasses import fields
from pathlib import Path

from condyle.config import ConfigError, check_keys
from condyle.io import names_file
from condyle.model.cartilage import PLATEAU_SURFACE_FIELDS
from condyle.model.from_geometry import model_from_geometry
from condyle.model.model import (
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
from condyle.model.patella import Patella
from condyle.model.wedges import MeniscusWedge

__all__ = ["load_model", "model_from_dict", "model_to_dict", "save_model"]


def model_to_dict(m: KneeModel) -> dict:
    """Nested plain-data form (the TOML/JSON layout)."""
    d: dict = {
        "name": m.name,
        "side": m.side,
        "reference_translation_mm": list(m.reference_translation_mm),
    }
    for n in ("medial", "lateral"):
        d[n] = {f.name: getattr(getattr(m, n), f.name) for f in fields(Condyle)}
    d["horns"] = {
        h: {f.name: getattr(p, f.name) for f in fields(ContactPoint)}
        for h, p in m.horns.items()
    }
    d["ml_restraint"] = {
        f.name: getattr(m.ml_restraint, f.name) for f in fields(MLRestraint)
    }
    d["load"] = {
        "force_n": list(m.load.force_n),
        "point_mm": list(m.load.point_mm),
        "adduction_moment_nmm": m.load.adduction_moment_nmm,
        "internal_rotation_moment_nmm": m.load.internal_rotation_moment_nmm,
    }
    d["ligaments"] = [
        {
            f.name: (
                list(getattr(lg, f.name))
                if isinstance(getattr(lg, f.name), tuple)
                else getattr(lg, f.name)
            )
            for f in fields(Ligament)
            if getattr(lg, f.name) is not None
        }
        for lg in m.ligaments
    ]
    if m.contact != "paper":
        d["contact"] = m.contact
        if not m.horns:
            del d["horns"]
        d["plateaus"] = {k: _plateau(v) for k, v in m.plateaus.items()}
        d["cartilage"] = _plain(m.cartilage)
        if m.cartilage.patch_spacing_mm == 0.0:
            del d["cartilage"]["patch_spacing_mm"]  # the point contact: files as before
        if not m.cartilage.has_femoral_surface:
            del d["cartilage"]["femoral_samples_mm"]
        if m.menisci:
            d["menisci"] = {k: _plain(v) for k, v in m.menisci.items()}
        if m.ligament_groups:
            d["ligament_groups"] = {k: _plain(v) for k, v in m.ligament_groups.items()}
        if m.patella is not None:
            d["patella"] = m.patella.to_dict()
        if m.wedges:
            d["wedges"] = {k: w.to_dict() for k, w in m.wedges.items()}
    return d


def _plain(obj) -> dict:
    return {f.name: getattr(obj, f.name) for f in fields(obj)}


def _plateau(p: Plateau) -> dict:
    """A plateau's table: the quadratic, and the spline surface where it has one."""
    d = _plain(p)
    if not p.has_surface:
        for n in PLATEAU_SURFACE_FIELDS:
            del d[n]
    return d


def model_from_dict(d: dict, *, source: str = "model") -> KneeModel:
    """Build a :class:`KneeModel` from the nested layout; errors name the key."""
    if not isinstance(d, dict):
        raise ConfigError(f"{source}: a model must be a table/object")
    known = {
        "name",
        "side",
        "reference_translation_mm",
        "medial",
        "lateral",
        "horns",
        "ml_restraint",
        "load",
        "ligaments",
        "contact",
        "plateaus",
        "cartilage",
        "menisci",
        "ligament_groups",
        "patella",
        "wedges",
    }
    contact = d.get("contact", "paper")
    required = ("side", "medial", "lateral")
    if contact != "ligament":
        required += ("horns",)
    check_keys(d, known, source, required=required)

    def build(cls, key, val):
        if not isinstance(val, dict):
            raise ConfigError(f"{source}: [{key}] must be a table")
        check_keys(val, {f.name for f in fields(cls)}, f"{source}: [{key}]")
        try:
            return cls(**val)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{source}: [{key}]: {exc}") from None

    horns_in = d.get("horns", {})
    if not isinstance(horns_in, dict):
        raise ConfigError(f"{source}: [horns] must be a table of the four horns")

    def tables(key, cls):
        val = d.get(key, {})
        if not isinstance(val, dict):
            raise ConfigError(f"{source}: [{key}] must be a table of tables")
        return {k: build(cls, f"{key}.{k}", v) for k, v in val.items()}

    try:
        return KneeModel(
            name=str(d.get("name", "knee")),
            side=d["side"],
            medial=build(Condyle, "medial", d["medial"]),
            lateral=build(Condyle, "lateral", d["lateral"]),
            horns={h: build(ContactPoint, f"horns.{h}", v) for h, v in horns_in.items()},
            ml_restraint=build(MLRestraint, "ml_restraint", d.get("ml_restraint", {})),
            load=build(JointLoad, "load", d.get("load", {})),
            ligaments=tuple(
                build(Ligament, f"ligaments[{i}]", v)
                for i, v in enumerate(d.get("ligaments", []))
            ),
            reference_translation_mm=tuple(d.get("reference_translation_mm", (0, 0, 0))),
            contact=contact,
            plateaus=tables("plateaus", Plateau),
            cartilage=build(Cartilage, "cartilage", d.get("cartilage", {})),
            menisci=tables("menisci", Meniscus),
            ligament_groups=tables("ligament_groups", LigamentGroup),
            patella=_patella(d.get("patella"), source),
            wedges=_wedges(d.get("wedges", {}), source),
        )
    except ValueError as exc:
        msg = str(exc)
        raise ConfigError(msg if msg.startswith(source) else f"{source}: {msg}") from None


def _patella(d, source: str) -> Patella | None:
    if d is None:
        return None
    if not isinstance(d, dict):
        raise ConfigError(f"{source}: [patella] must be a table")
    try:
        return Patella.from_dict(d)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: [patella]: {exc}") from None


def _wedges(d, source: str) -> dict:
    if not isinstance(d, dict):
        raise ConfigError(f"{source}: [wedges] must be a table of tables")
    out = {}
    for k, v in d.items():
        if not isinstance(v, dict):
            raise ConfigError(f"{source}: [wedges.{k}] must be a table")
        try:
            out[k] = MeniscusWedge.from_dict(v)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{source}: [wedges.{k}]: {exc}") from None
    return out


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        f = float(v)
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return repr(f)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def to_toml(d: dict) -> str:
    """TOML text of the nested model layout (tables, arrays of tables, scalars)."""
    lines = []

    def scalars(table: dict) -> list[str]:
        return [
            f"{k} = {_toml_value(v)}"
            for k, v in table.items()
            if not isinstance(v, dict)
            and not (isinstance(v, list) and v and isinstance(v[0], dict))
        ]

    lines += scalars(d)

    def tables(table: dict, prefix: str) -> None:
        for k, v in table.items():
            if isinstance(v, dict):
                name = f"{prefix}{k}"
                body = scalars(v)
                if body or not any(isinstance(x, dict) for x in v.values()):
                    lines.append("")
                    lines.append(f"[{name}]")
                    lines.extend(body)
                tables(v, name + ".")
            elif isinstance(v, list) and v and isinstance(v[0], dict):
                for item in v:
                    lines.append("")
                    lines.append(f"[[{prefix}{k}]]")
                    lines.extend(scalars(item))

    tables(d, "")
    return "\n".join(lines) + "\n"


def save_model(m: KneeModel, path: str | Path) -> Path:
    """Write the model as TOML (``.toml``) or JSON (``.json``)."""
    p = Path(path)
    d = model_to_dict(m)
    if p.suffix == ".toml":
        text = (
            "# condyle knee model (units in the names; frames: x anterior, y proximal, "
            "z right)\n" + to_toml(d)
        )
    elif p.suffix == ".json":
        text = json.dumps(d, indent=2)
    else:
        raise ValueError(f"{p}: model files are .toml or .json")
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_suffix(p.suffix + ".tmp")
    tmp.write_text(text)
    tmp.replace(p)
    return p


@names_file
def load_model(path: str | Path) -> KneeModel:
    """Read a model file (TOML or JSON); a KneeGeometry JSON is converted."""
    from condyle.io import read_json, read_toml

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"model file not found: {p}")
    if p.suffix == ".toml":
        d = read_toml(p, "model file")
        if "model" in d and isinstance(d["model"], dict) and "side" not in d:
            d = d["model"]
    elif p.suffix == ".json":
        d = read_json(p, "model file")
        if isinstance(d, dict) and str(d.get("format", "")).startswith(
            "condyle.KneeGeometry"
        ):
            from condyle.model.geometry import KneeGeometry

            return model_from_geometry(KneeGeometry.from_dict(d))
    else:
        raise ValueError(f"{p}: model files are .toml or .json")
    return model_from_dict(d, source=str(p))
