"""The knee model: :class:`KneeModel`, every part of it (:mod:`condyle.model.parts`,
which describes each) with the side, the contact mode and the reference translation,
validated on construction; and its flat-dict codec.

``KneeModel.to_flat_dict`` / ``from_flat_dict`` use dotted names (``lateral.a_mm``,
``medial.theta_deg``, ``horns.medial_anterior.stiffness_y_n_per_mm``, ``load.force_n``,
``ml_restraint.stiffness_n_per_mm``): the names studies vary.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np

from condyle.model.cartilage import (
    CARTILAGE_SCALARS,
    PLATEAU_SCALARS,
    Cartilage,
    Plateau,
)
from condyle.model.parts import (
    COMPARTMENTS,
    CONTACT_MODES,
    DEFAULT_LOAD_N,
    HORN_NAMES,
    PASSIVE_LOAD_N,
    Condyle,
    ContactPoint,
    JointLoad,
    Ligament,
    LigamentGroup,
    Meniscus,
    MLRestraint,
    _vec3,
)
from condyle.model.patella import Patella
from condyle.model.wedges import WEDGE_SCALARS, MeniscusWedge

__all__ = [
    "COMPARTMENTS",
    "CONTACT_MODES",
    "DEFAULT_LOAD_N",
    "HORN_NAMES",
    "PASSIVE_LOAD_N",
    "Cartilage",
    "Condyle",
    "ContactPoint",
    "JointLoad",
    "KneeModel",
    "Ligament",
    "LigamentGroup",
    "MLRestraint",
    "Meniscus",
    "Plateau",
    "parameter_names",
]


def _default_horns() -> dict[str, ContactPoint]:
    return {}


@dataclass(frozen=True, slots=True, kw_only=True)
class KneeModel:
    """The knee model: its parts (:mod:`condyle.model.parts`), side, contact mode and
    reference translation."""

    side: str
    medial: Condyle
    lateral: Condyle
    horns: dict[str, ContactPoint] = field(default_factory=_default_horns)
    ligaments: tuple[Ligament, ...] = ()
    ml_restraint: MLRestraint = field(default_factory=MLRestraint)
    load: JointLoad = field(default_factory=JointLoad)
    reference_translation_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = "knee"
    contact: str = "paper"
    plateaus: dict[str, Plateau] = field(default_factory=dict)
    cartilage: Cartilage = field(default_factory=Cartilage)
    menisci: dict[str, Meniscus] = field(default_factory=dict)
    ligament_groups: dict[str, LigamentGroup] = field(default_factory=dict)
    patella: Patella | None = None
    wedges: dict[str, MeniscusWedge] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.side not in ("right", "left"):
            raise ValueError(
                f"KneeModel.side must be 'right' or 'left', got {self.side!r}"
            )
        if self.contact not in CONTACT_MODES:
            raise ValueError(
                f"KneeModel.contact must be one of {list(CONTACT_MODES)}, got "
                f"{self.contact!r}"
            )
        self._check_mode()
        for n in ("medial", "lateral"):
            if not isinstance(getattr(self, n), Condyle):
                raise ValueError(f"KneeModel.{n} must be a Condyle")
        horns = dict(self.horns)
        missing = [h for h in HORN_NAMES if h not in horns]
        extra = [h for h in horns if h not in HORN_NAMES]
        if (missing or extra) and not (self.contact == "ligament" and not horns):
            raise ValueError(
                f"KneeModel.horns needs exactly {list(HORN_NAMES)}; "
                f"missing {missing}, unknown {extra}"
            )
        for h, p in horns.items():
            if not isinstance(p, ContactPoint):
                raise ValueError(f"KneeModel.horns[{h!r}] must be a ContactPoint")
        object.__setattr__(self, "horns", {h: horns[h] for h in HORN_NAMES if h in horns})
        ligs = tuple(self.ligaments)
        for lg in ligs:
            if not isinstance(lg, Ligament):
                raise ValueError("KneeModel.ligaments must hold Ligament objects")
        names = [lg.name for lg in ligs]
        if len(set(names)) != len(names):
            raise ValueError(f"KneeModel.ligaments: duplicate names {names}")
        object.__setattr__(self, "ligaments", ligs)
        _vec3(self, "reference_translation_mm")
        t0 = np.asarray(self.reference_translation_mm)
        for lg in ligs:
            if (
                np.linalg.norm(np.asarray(lg.femur_mm) - np.asarray(lg.tibia_mm) - t0)
                < 1e-6
            ):
                raise ValueError(
                    f"ligament {lg.name}: the femoral and tibial insertions coincide in "
                    f"the reference pose ({list(lg.femur_mm)}); a bundle needs two "
                    "distinct ends"
                )
        groups = {lg.group for lg in ligs}
        for g, v in self.ligament_groups.items():
            if g not in groups:
                from condyle.config import suggest

                raise ValueError(
                    f"ligament_groups.{g}: no ligament of that group"
                    f"{suggest(g, sorted(groups))}"
                )
            if not isinstance(v, LigamentGroup):
                raise ValueError(f"ligament_groups.{g} must be a LigamentGroup")
        # a condyle must sit on its own side: medial at -z for a right knee
        sm = -1.0 if self.side == "right" else 1.0
        if not (sm * self.medial.z_mm > 0 and -sm * self.lateral.z_mm > 0):
            raise ValueError(
                f"KneeModel: for a {self.side} knee the medial condyle must be at "
                f"{'-' if sm < 0 else '+'}z and the lateral at the other side; got medial "
                f"z={self.medial.z_mm}, lateral z={self.lateral.z_mm}"
            )
        for h, p in self.horns.items():
            want = sm if h.startswith("medial") else -sm
            if not want * p.z_mm > 0:
                raise ValueError(
                    f"KneeModel.horns[{h!r}].z_mm = {p.z_mm} is on the wrong "
                    f"side for a {self.side} knee"
                )

    def _check_mode(self) -> None:
        """The tables each contact mode needs, and none of the other mode's."""
        if self.contact == "paper":
            for n in ("plateaus", "menisci", "patella", "wedges"):
                if getattr(self, n):
                    raise ValueError(
                        f"KneeModel: [{n}] belongs to contact = 'ligament' but this "
                        "model has contact = 'paper' (the four horn points are its "
                        f"contacts); remove [{n}] or set contact = 'ligament'"
                    )
            return
        plats = dict(self.plateaus)
        miss = [k for k in COMPARTMENTS if k not in plats]
        extra = [k for k in plats if k not in COMPARTMENTS]
        if miss or extra:
            raise ValueError(
                "KneeModel: contact = 'ligament' needs [plateaus.medial] and "
                f"[plateaus.lateral]; missing {miss}, unknown {extra}"
            )
        for k, v in plats.items():
            if not isinstance(v, Plateau):
                raise ValueError(f"KneeModel.plateaus[{k!r}] must be a Plateau")
        object.__setattr__(self, "plateaus", {k: plats[k] for k in COMPARTMENTS})
        men = dict(self.menisci)
        extra = [k for k in men if k not in COMPARTMENTS]
        if extra:
            raise ValueError(f"KneeModel.menisci: unknown compartments {extra}")
        for k, v in men.items():
            if not isinstance(v, Meniscus):
                raise ValueError(f"KneeModel.menisci[{k!r}] must be a Meniscus")
        if not isinstance(self.cartilage, Cartilage):
            raise ValueError("KneeModel.cartilage must be a Cartilage")
        if self.patella is not None and not isinstance(self.patella, Patella):
            raise ValueError("KneeModel.patella must be a Patella (or None)")
        wed = dict(self.wedges)
        extra = [k for k in wed if k not in COMPARTMENTS]
        if extra:
            raise ValueError(f"KneeModel.wedges: unknown compartments {extra}")
        for k, v in wed.items():
            if not isinstance(v, MeniscusWedge):
                raise ValueError(f"KneeModel.wedges[{k!r}] must be a MeniscusWedge")
        object.__setattr__(self, "wedges", {k: wed[k] for k in COMPARTMENTS if k in wed})
        iso = [lg.name for lg in self.ligaments if lg.isometric]
        if iso:
            raise ValueError(
                f"KneeModel: isometric fibres {iso} are a paper-mode constraint; the "
                "ligament knee takes elastic bundles only"
            )

    # ---- flat dotted parameters ------------------------------------------------
    def to_flat_dict(self) -> dict[str, object]:
        """All parameters under dotted names (the names studies use)."""
        d: dict[str, object] = {"side": self.side, "name": self.name}
        for n in ("medial", "lateral"):
            for f in fields(Condyle):
                d[f"{n}.{f.name}"] = getattr(getattr(self, n), f.name)
        for h, p in self.horns.items():
            for f in fields(ContactPoint):
                d[f"horns.{h}.{f.name}"] = getattr(p, f.name)
        for f in fields(MLRestraint):
            d[f"ml_restraint.{f.name}"] = getattr(self.ml_restraint, f.name)
        load = self.load
        d["load.force_n"] = list(load.force_n)
        d["load.point_mm"] = list(load.point_mm)
        d["load.adduction_moment_nmm"] = load.adduction_moment_nmm
        d["load.internal_rotation_moment_nmm"] = load.internal_rotation_moment_nmm
        d["reference_translation_mm"] = list(self.reference_translation_mm)
        for lg in self.ligaments:
            for f in fields(Ligament):
                if f.name == "name":
                    continue
                v = getattr(lg, f.name)
                if v is None:
                    continue
                d[f"ligaments.{lg.name}.{f.name}"] = (
                    list(v) if isinstance(v, tuple) else v
                )
        if self.contact != "paper":
            d["contact"] = self.contact
            for k, pl in self.plateaus.items():
                for n in PLATEAU_SCALARS:
                    d[f"plateaus.{k}.{n}"] = getattr(pl, n)
            for n in CARTILAGE_SCALARS:
                d[f"cartilage.{n}"] = getattr(self.cartilage, n)
            for k, mn in self.menisci.items():
                for f in fields(Meniscus):
                    d[f"menisci.{k}.{f.name}"] = getattr(mn, f.name)
            for g in dict.fromkeys(lg.group for lg in self.ligaments):
                lgp = self.ligament_groups.get(g, LigamentGroup())
                for f in fields(LigamentGroup):
                    d[f"ligament_groups.{g}.{f.name}"] = getattr(lgp, f.name)
            if self.patella is not None:
                for n in PATELLA_SCALARS:
                    d[f"patella.{n}"] = getattr(self.patella, n)
            for k, w in self.wedges.items():
                for n in WEDGE_SCALARS:
                    d[f"wedges.{k}.{n}"] = getattr(w, n)
        return d

    @classmethod
    def from_flat_dict(cls, d: dict[str, object]) -> KneeModel:
        """Inverse of :meth:`to_flat_dict` (unknown keys raise ``ValueError``)."""
        d = dict(d)
        try:
            side = d.pop("side")
        except KeyError:
            raise ValueError("flat model parameters need 'side'") from None
        name = d.pop("name", "knee")
        contact = d.pop("contact", "paper")
        nested: dict[str, dict[str, dict[str, object]]] = {
            "plateaus": {},
            "menisci": {},
            "ligament_groups": {},
        }
        groups: dict[str, dict[str, object]] = {}
        ligs: dict[str, dict[str, object]] = {}
        horns: dict[str, dict[str, object]] = {}
        top: dict[str, object] = {}
        for key, val in d.items():
            parts = key.split(".")
            if parts[0] in nested and len(parts) == 3:
                nested[parts[0]].setdefault(parts[1], {})[parts[2]] = val
            elif (
                parts[0] in ("medial", "lateral", "ml_restraint", "load", "cartilage")
                and len(parts) == 2
            ):
                groups.setdefault(parts[0], {})[parts[1]] = val
            elif parts[0] == "horns" and len(parts) == 3:
                horns.setdefault(parts[1], {})[parts[2]] = val
            elif parts[0] == "ligaments" and len(parts) == 3:
                ligs.setdefault(parts[1], {})[parts[2]] = val
            elif len(parts) == 1 and key == "reference_translation_mm":
                top[key] = val
            elif parts[0] in ("patella", "wedges"):
                raise ValueError(
                    f"{key!r}: a {parts[0]} geometry is not carried by flat parameters; "
                    "build the model from its model file and change it with with_params"
                )
            else:
                raise ValueError(f"unknown model parameter {key!r}")
        try:
            kw = {
                "side": side,
                "name": name,
                "medial": Condyle(**groups.get("medial", {})),
                "lateral": Condyle(**groups.get("lateral", {})),
                "horns": {h: ContactPoint(**v) for h, v in horns.items()},
                "ml_restraint": MLRestraint(**groups.get("ml_restraint", {})),
                "load": JointLoad(**groups.get("load", {})),
                "ligaments": tuple(Ligament(name=n, **v) for n, v in ligs.items()),
                "contact": contact,
                "cartilage": Cartilage(**groups.get("cartilage", {})),
                "plateaus": {k: Plateau(**v) for k, v in nested["plateaus"].items()},
                "menisci": {k: Meniscus(**v) for k, v in nested["menisci"].items()},
                "ligament_groups": {
                    k: LigamentGroup(**v) for k, v in nested["ligament_groups"].items()
                },
            }
        except TypeError as exc:
            raise ValueError(f"bad model parameter: {exc}") from None
        kw.update(top)
        return cls(**kw)

    def with_params(self, **dotted: float) -> KneeModel:
        """A copy with some dotted parameters changed: ``m.with_params(**{"lateral.a_mm":
        27.0})``. An unknown name raises ``ValueError`` with the nearest valid one."""
        groups: dict[str, dict[str, object]] = {}
        horns: dict[str, dict[str, object]] = {}
        ligs: dict[str, dict[str, object]] = {}
        nested: dict[str, dict[str, dict[str, object]]] = {}
        top: dict[str, object] = {}
        lig_names = {lg.name for lg in self.ligaments}
        for key, val in dotted.items():
            parts = key.split(".")
            if len(parts) == 2 and parts[0] in _GROUP_FIELDS:
                ok = parts[1] in _GROUP_FIELDS[parts[0]]
                groups.setdefault(parts[0], {})[parts[1]] = val
            elif len(parts) == 3 and parts[0] == "horns":
                ok = parts[1] in self.horns and parts[2] in _HORN_FIELDS
                horns.setdefault(parts[1], {})[parts[2]] = val
            elif len(parts) == 3 and parts[0] == "ligaments":
                ok = parts[1] in lig_names and parts[2] in _LIG_FIELDS
                ligs.setdefault(parts[1], {})[parts[2]] = val
            elif len(parts) == 3 and parts[0] in _NESTED:
                cls, attr = _NESTED[parts[0]]
                known = (
                    {lg.group for lg in self.ligaments}
                    if parts[0] == "ligament_groups"
                    else getattr(self, attr)
                )
                ok = parts[1] in known and parts[2] in _FIELDS[cls]
                nested.setdefault(parts[0], {}).setdefault(parts[1], {})[parts[2]] = val
            elif len(parts) == 2 and parts[0] == "patella":
                ok = self.patella is not None and parts[1] in PATELLA_SCALARS
                top.setdefault("patella", {})[parts[1]] = val
            else:
                ok = key in ("reference_translation_mm", "name", "side")
                top[key] = val
            if not ok:
                from condyle.config import suggest

                flat = [k for k in self.to_flat_dict() if "." in k]
                raise ValueError(f"unknown model parameter {key!r}{suggest(key, flat)}")
        kw: dict[str, object] = dict(top)
        if "patella" in kw:
            kw["patella"] = replace(self.patella, **kw["patella"])
        for g, ch in groups.items():
            kw[g] = replace(getattr(self, g), **ch)
        if horns:
            kw["horns"] = {
                h: replace(p, **horns[h]) if h in horns else p
                for h, p in self.horns.items()
            }
        for g, ch in nested.items():
            cls, attr = _NESTED[g]
            cur = dict(getattr(self, attr))
            for k, v in ch.items():
                cur[k] = replace(cur[k], **v) if k in cur else cls(**v)
            kw[attr] = cur
        if ligs:
            kw["ligaments"] = tuple(
                replace(lg, **ligs[lg.name]) if lg.name in ligs else lg
                for lg in self.ligaments
            )
        return replace(self, **kw)

    def replace(self, **kw) -> KneeModel:
        """``dataclasses.replace`` for the top-level fields."""
        return replace(self, **kw)


_GROUP_FIELDS = {
    g: frozenset(f.name for f in fields(cls))
    for g, cls in (
        ("medial", Condyle),
        ("lateral", Condyle),
        ("ml_restraint", MLRestraint),
        ("load", JointLoad),
    )
} | {"cartilage": frozenset(CARTILAGE_SCALARS)}
_NESTED = {
    "plateaus": (Plateau, "plateaus"),
    "menisci": (Meniscus, "menisci"),
    "ligament_groups": (LigamentGroup, "ligament_groups"),
    "wedges": (MeniscusWedge, "wedges"),
}
_FIELDS = {
    cls: frozenset(f.name for f in fields(cls)) for cls in (Meniscus, LigamentGroup)
} | {MeniscusWedge: frozenset(WEDGE_SCALARS), Plateau: frozenset(PLATEAU_SCALARS)}
# the patella's numbers a study may vary (its geometry stays with the model file)
PATELLA_SCALARS = ("quadriceps_force_n", "foundation_modulus_n_per_mm3")
_HORN_FIELDS = frozenset(f.name for f in fields(ContactPoint))
_LIG_FIELDS = frozenset(f.name for f in fields(Ligament)) - {"name"}


def parameter_names(
    horns=HORN_NAMES, ligaments: tuple[str, ...] = (), contact: str = "paper"
) -> tuple[str, ...]:
    """The dotted names of the numeric (scalar) parameters of a model with these horns
    and ligaments: ``lateral.a_mm``, ``horns.medial_anterior.stiffness_x_n_per_mm``,
    ``ml_restraint.stiffness_n_per_mm``, ``ligaments.<name>.stiffness_n`` ...

    Available before any model is built, so that input files can be checked up front.
    """

    def scalars(cls) -> list[str]:
        return [f.name for f in fields(cls) if f.type in ("float", "bool")]

    out = [f"{g}.{n}" for g in ("medial", "lateral") for n in scalars(Condyle)]
    out += [f"horns.{h}.{n}" for h in horns for n in scalars(ContactPoint)]
    out += [f"ml_restraint.{n}" for n in scalars(MLRestraint)]
    out += [f"load.{n}" for n in scalars(JointLoad)]
    out += [f"ligaments.{lg}.{n}" for lg in ligaments for n in scalars(Ligament)]
    out += [f"ligaments.{lg}.slack_length_mm" for lg in ligaments]
    if contact == "ligament":
        out += [f"plateaus.{k}.{n}" for k in COMPARTMENTS for n in scalars(Plateau)]
        out += [f"cartilage.{n}" for n in scalars(Cartilage)]
        out += [f"menisci.{k}.{n}" for k in COMPARTMENTS for n in scalars(Meniscus)]
        groups = sorted({lg.rstrip("0123456789") or lg for lg in ligaments})
        out += [
            f"ligament_groups.{g}.{n}" for g in groups for n in scalars(LigamentGroup)
        ]
    return tuple(out)
