"""The paper-study file (``studies/paper.toml``), validated completely before any work.

::

    name = "paper"            # results go to results/<name> unless --out is given
    seed = 20261213
    [knee]                    # femur, tibia (required), menisci = [medial, lateral], side
    [model]                   # optional overrides by dotted name ("ml_restraint....")
    [gait]                    # file (required), stance_end_pct (default 61.58)
    [oat]                     # parameters (default: the ten ellipse parameters), levels,
                              # delta_mm, delta_deg, flexion_range_deg = [start, stop, step]
    [meniscus]                # flexion_deg (default 11.459, the paper's)
    [uncertainty]             # samples (default 200), seed (default 1)
    [calibration]             # parameters = {name = half-width}, outputs = [...]
    [ligament]                # the ligament knee of the same knee: load_n (700),
                              # calibration_slack = {group = half-width of its scale},
                              # full_knee (false): the OAT also of the knee with its
                              # menisci and patella
    [walking]                 # stance under walking loads: body_mass_kg (75),
                              # morris_trajectories (8; 0: no Morris screening)
    [[cohort.knees]]          # name, femur, tibia, side, frames; or template = true

Every key, number, range, parameter name and file is checked by :func:`load_paper_config`
and refused with :class:`PaperStudyError` naming it, before the first mesh is read.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from condyle.config import ConfigError, check_keys, integer, number, string, table
from condyle.io import names_file, read_toml
from condyle.model.model import DEFAULT_LOAD_N

__all__ = [
    "CALIBRATION_OUTPUTS",
    "TEN",
    "CalibrationConfig",
    "CohortKnee",
    "LigamentConfig",
    "OatConfig",
    "PaperConfig",
    "PaperStudyError",
    "WalkingConfig",
    "load_paper_config",
]

TEN = tuple(
    f"{s}.{p}"
    for s in ("lateral", "medial")
    for p in ("a_mm", "b_mm", "xc_mm", "yc_mm", "theta_deg")
)
CALIBRATION_OUTPUTS = ("internal_rotation_deg", "adduction_deg")


class PaperStudyError(ConfigError):
    """A missing or malformed input of the paper study (the message names it)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class OatConfig:
    """The one-at-a-time study of paper figures 3-12."""

    parameters: tuple[str, ...] = TEN
    levels: int = 11
    delta_mm: float = 2.5
    delta_deg: float = 10.0
    flexion_range_deg: tuple[float, float, float] = (0.0, 60.0, 1.0)

    def delta_of(self, name: str) -> float:
        """The half-range of a parameter: degrees for ``*_deg``, else millimetres."""
        return self.delta_deg if name.endswith("_deg") else self.delta_mm


@dataclass(frozen=True, slots=True, kw_only=True)
class CalibrationConfig:
    """Calibration of condyle parameters: half-widths of the bounds about the extracted
    values, and the curves fitted."""

    half_widths: dict[str, float]
    outputs: tuple[str, ...] = ("internal_rotation_deg",)


@dataclass(frozen=True, slots=True, kw_only=True)
class PaperConfig:
    """A validated paper-study file; paths are resolved against the file's folder."""

    source: Path
    name: str
    seed: int
    femur: Path
    tibia: Path
    menisci: tuple[Path, Path] | None
    side: str | None
    model_overrides: dict[str, float] = field(default_factory=dict)
    gait_file: Path
    stance_end_pct: float = 61.58
    oat: OatConfig = field(default_factory=OatConfig)
    meniscus_flexion_deg: float = 11.459
    uncertainty_samples: int = 200
    uncertainty_seed: int = 1
    calibration: CalibrationConfig | None = None
    ligament: LigamentConfig | None = None
    cohort: tuple[CohortKnee, ...] = ()
    walking: WalkingConfig | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class WalkingConfig:
    """The stance stage under walking loads (:mod:`condyle.paper.walking_stage`)."""

    body_mass_kg: float = 75.0
    morris_trajectories: int = 8


@dataclass(frozen=True, slots=True, kw_only=True)
class LigamentConfig:
    """The paper's questions asked of the ligament knee of the same knee: the load of
    its stance, OAT and cohort solves, and the ligament groups whose slack lengths the
    second calibration may move (half-widths of their scale factors)."""

    load_n: float = DEFAULT_LOAD_N
    slack_half_widths: dict[str, float] = field(default_factory=dict)
    full_knee: bool = False


@dataclass(frozen=True, slots=True, kw_only=True)
class CohortKnee:
    """One knee of the cohort: meshes (or ``template = true`` for the Lenhart knee)."""

    name: str
    femur: Path | None = None
    tibia: Path | None = None
    side: str | None = None
    frames: str = "detect"
    template: bool = False


_TABLES = {
    "knee": {"femur", "tibia", "menisci", "side"},
    "gait": {"file", "stance_end_pct"},
    "oat": {"parameters", "levels", "delta_mm", "delta_deg", "flexion_range_deg"},
    "meniscus": {"flexion_deg"},
    "uncertainty": {"samples", "seed"},
    "calibration": {"parameters", "outputs"},
    "ligament": {"load_n", "calibration_slack", "full_knee"},
    "cohort": {"knees"},
    "walking": {"body_mass_kg", "morris_trajectories"},
    "model": None,  # dotted parameter names, checked against the model's names
}


def _resolve(base: Path, p: object, where: str) -> Path:
    q = Path(string(p, where, error=PaperStudyError))
    if not q.is_absolute() and not q.exists():
        q = base / q
    return q


def _existing(base: Path, p: object, where: str, what: str) -> Path:
    q = _resolve(base, p, where)
    if not q.is_file():
        raise PaperStudyError(f"{what} not found: {q} ({where})")
    return q


def _param_name(name: object, where: str, names: tuple[str, ...]) -> str:
    from condyle.config import suggest

    if not isinstance(name, str) or name not in names:
        raise PaperStudyError(
            f"{where}: {name!r} is not a numeric model parameter{suggest(str(name), names)}"
        )
    return name


def _oat(d: dict, src: str, names: tuple[str, ...]) -> OatConfig:
    w = f"{src}: [oat]"
    params = d.get("parameters", list(TEN))
    if not isinstance(params, list) or not params:
        raise PaperStudyError(f"{w} parameters: expected a non-empty list of names")
    fr = d.get("flexion_range_deg", [0, 60, 1])
    if not isinstance(fr, list) or len(fr) != 3:
        raise PaperStudyError(f"{w} flexion_range_deg: expected [start, stop, step]")
    a, b, s = (number(v, w, "flexion_range_deg", error=PaperStudyError) for v in fr)
    if s == 0 or (b - a) / s < 0 or max(abs(a), abs(b)) > 170:
        raise PaperStudyError(
            f"{w} flexion_range_deg: step {s:g} must go from {a:g} to {b:g} within "
            "-170..170 deg"
        )
    return OatConfig(
        parameters=tuple(_param_name(p, f"{w} parameters", names) for p in params),
        levels=integer(d.get("levels", 11), w, "levels", low=2, error=PaperStudyError),
        **{
            k: number(d.get(k, v), w, k, low=0, low_open=True, error=PaperStudyError)
            for k, v in (("delta_mm", 2.5), ("delta_deg", 10.0))
        },
        flexion_range_deg=(a, b, s),
    )


def _calibration(d: dict, src: str, names: tuple[str, ...]) -> CalibrationConfig:
    w = f"{src}: [calibration]"
    params = table(
        d.get("parameters", {"lateral.xc_mm": 2.0, "medial.xc_mm": 2.0}),
        f"{w} parameters",
    )
    if not params:
        raise PaperStudyError(f"{w} parameters: give at least one name = half-width")
    half = {
        _param_name(k, f"{w} parameters", names): number(
            v, w, f"parameters.{k}", low=0, low_open=True, error=PaperStudyError
        )
        for k, v in params.items()
    }
    outputs = d.get("outputs", ["internal_rotation_deg"])
    if not isinstance(outputs, list) or not outputs:
        raise PaperStudyError(f"{w} outputs: expected a non-empty list")
    outs = tuple(
        string(o, w, "outputs", choices=CALIBRATION_OUTPUTS, error=PaperStudyError)
        for o in outputs
    )
    return CalibrationConfig(half_widths=half, outputs=outs)


def _tables(cfg: dict, src: str) -> dict[str, dict]:
    """Every table of the file (empty when absent), with its keys checked."""
    check_keys(
        cfg,
        {"name", "seed", *_TABLES},
        src,
        required=("knee", "gait"),
        error=PaperStudyError,
    )
    try:
        tabs = {k: table(cfg.get(k, {}), f"{src}: [{k}]") for k in _TABLES}
    except ConfigError as exc:
        raise PaperStudyError(str(exc)) from None
    required = {"knee": ("femur", "tibia"), "gait": ("file",)}
    for k, allowed in _TABLES.items():
        if allowed is not None:
            check_keys(
                tabs[k],
                allowed,
                f"{src}: [{k}]",
                required=required.get(k, ()),
                error=PaperStudyError,
            )
    return tabs


def _knee(knee: dict, src: str, base: Path) -> dict:
    """The ``[knee]`` table: existing mesh files and the side."""
    w = f"{src}: [knee]"
    men = knee.get("menisci")
    if men is not None and (not isinstance(men, list) or len(men) != 2):
        raise PaperStudyError(f"{w} menisci: expected [medial, lateral] paths")
    side = knee.get("side")
    if side is not None:
        string(side, w, "side", choices=("right", "left"), error=PaperStudyError)
    return {
        "femur": _existing(
            base, knee["femur"], f"{w} femur", "bone file (mesh or point cloud)"
        ),
        "tibia": _existing(
            base, knee["tibia"], f"{w} tibia", "bone file (mesh or point cloud)"
        ),
        "menisci": None
        if men is None
        else tuple(
            _existing(base, m, f"{w} menisci", "bone file (mesh or point cloud)")
            for m in men
        ),
        "side": side,
    }


def _scalars(tabs: dict, src: str) -> dict:
    """The numbers of ``[gait]``, ``[meniscus]`` and ``[uncertainty]``."""
    err = {"error": PaperStudyError}
    gait, unc = tabs["gait"], tabs["uncertainty"]
    return {
        "stance_end_pct": number(
            gait.get("stance_end_pct", 61.58),
            f"{src}: [gait]",
            "stance_end_pct",
            low=0,
            low_open=True,
            high=100,
            **err,
        ),
        "meniscus_flexion_deg": number(
            tabs["meniscus"].get("flexion_deg", 11.459),
            f"{src}: [meniscus]",
            "flexion_deg",
            low=0,
            high=170,
            **err,
        ),
        "uncertainty_samples": integer(
            unc.get("samples", 200), f"{src}: [uncertainty]", "samples", low=0, **err
        ),
        "uncertainty_seed": integer(
            unc.get("seed", 1), f"{src}: [uncertainty]", "seed", low=0, **err
        ),
    }


@names_file
def load_paper_config(path: str | Path) -> PaperConfig:
    """Read and validate a paper-study file (``PaperStudyError`` names the problem)."""
    from condyle.model.model import parameter_names

    p = Path(path)
    cfg = read_toml(p, "study file", missing=PaperStudyError, malformed=PaperStudyError)
    src = str(p)
    tabs = _tables(cfg, src)
    names = parameter_names()
    name = cfg.get("name", p.stem)
    if not isinstance(name, str) or not name or any(c in name for c in "/\\"):
        raise PaperStudyError(f"{src}: name: must be a plain non-empty string")
    overrides = {
        _param_name(k, f"{src}: [model]", names): number(
            v, f"{src}: [model]", k, error=PaperStudyError
        )
        for k, v in tabs["model"].items()
    }
    return PaperConfig(
        source=p,
        name=name,
        seed=integer(cfg.get("seed", 0), src, "seed", low=0, error=PaperStudyError),
        **_knee(tabs["knee"], src, p.parent),
        model_overrides=overrides,
        gait_file=_existing(
            p.parent, tabs["gait"]["file"], f"{src}: [gait] file", "gait data file"
        ),
        **_scalars(tabs, src),
        oat=_oat(tabs["oat"], src, names),
        calibration=_calibration(tabs["calibration"], src, names)
        if tabs["calibration"]
        else None,
        ligament=_ligament(tabs["ligament"], src) if "ligament" in cfg else None,
        cohort=_cohort(tabs["cohort"], src, p.parent),
        walking=_walking(tabs["walking"], src) if "walking" in cfg else None,
    )


def _walking(d: dict, src: str) -> WalkingConfig:
    w = f"{src}: [walking]"
    return WalkingConfig(
        body_mass_kg=number(
            d.get("body_mass_kg", 75.0),
            w,
            "body_mass_kg",
            low=20.0,
            high=250.0,
            error=PaperStudyError,
        ),
        morris_trajectories=integer(
            d.get("morris_trajectories", 8),
            w,
            "morris_trajectories",
            low=0,
            error=PaperStudyError,
        ),
    )


def _ligament(d: dict, src: str) -> LigamentConfig:
    from condyle.anatomy.lenhart import TIBIOFEMORAL_GROUPS
    from condyle.config import suggest

    w = f"{src}: [ligament]"
    slack = table(d.get("calibration_slack", {}), f"{w} calibration_slack")
    for g in slack:
        if g not in TIBIOFEMORAL_GROUPS:
            raise PaperStudyError(
                f"{w} calibration_slack: {g!r} is not a ligament group"
                f"{suggest(g, TIBIOFEMORAL_GROUPS)}"
            )
    full = d.get("full_knee", False)
    if not isinstance(full, bool):
        raise PaperStudyError(f"{w} full_knee must be true or false, got {full!r}")
    return LigamentConfig(
        full_knee=full,
        load_n=number(
            d.get("load_n", DEFAULT_LOAD_N), w, "load_n", low=0, error=PaperStudyError
        ),
        slack_half_widths={
            g: number(
                v,
                w,
                f"calibration_slack.{g}",
                low=0,
                low_open=True,
                high=0.5,
                error=PaperStudyError,
            )
            for g, v in slack.items()
        },
    )


def _cohort(d: dict, src: str, base: Path) -> tuple[CohortKnee, ...]:
    knees = d.get("knees", [])
    w = f"{src}: [cohort]"
    if not isinstance(knees, list):
        raise PaperStudyError(f"{w} knees: expected an array of tables [[cohort.knees]]")
    out = []
    for i, k in enumerate(knees):
        wi = f"{w} knees[{i}]"
        if not isinstance(k, dict):
            raise PaperStudyError(f"{wi}: expected a table")
        check_keys(
            k,
            {"name", "femur", "tibia", "side", "frames", "template"},
            wi,
            required=("name",),
            error=PaperStudyError,
        )
        template = bool(k.get("template", False))
        if not template and not ("femur" in k and "tibia" in k):
            raise PaperStudyError(f"{wi}: give femur and tibia, or template = true")
        side = k.get("side")
        if side is not None:
            string(side, wi, "side", choices=("right", "left"), error=PaperStudyError)
        frames = string(
            k.get("frames", "detect"),
            wi,
            "frames",
            choices=("detect", "given"),
            error=PaperStudyError,
        )
        out.append(
            CohortKnee(
                name=string(k["name"], wi, "name", error=PaperStudyError),
                femur=None
                if template
                else _existing(
                    base, k["femur"], f"{wi} femur", "bone file (mesh or point cloud)"
                ),
                tibia=None
                if template
                else _existing(
                    base, k["tibia"], f"{wi} tibia", "bone file (mesh or point cloud)"
                ),
                side=side,
                frames=frames,
                template=template,
            )
        )
    names = [k.name for k in out]
    if len(set(names)) != len(names):
        raise PaperStudyError(f"{w}: duplicate knee names {names}")
    return tuple(out)
