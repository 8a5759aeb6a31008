"""Study files: TOML -> a validated, resolved :class:`StudySpec`.

A study file::

    name = "paper_oat"             # results go to results/<name> unless output is set
    seed = 20261213
    output = "results/paper_oat"   # optional

    [model]                        # the base model: a model file ...
    file = "studies/models/knee_a.toml"
    # ... or meshes to extract (condyle.anatomy.extract_knee):
    # femur = "meshes/..."  tibia = "meshes/..."  menisci = ["...", "..."]  side = "right"
    [model.set]                    # optional overrides by dotted name
    "ml_restraint.stiffness_n_per_mm" = 200.0

    [flexion]                      # one of:
    range_deg = [0, 90, 1]         # start, stop (inclusive), step
    # values_deg = [0, 10, 20]
    # file = "gait.csv"  column = "flexion_deg"  (CSV, or OpenSim .mot/.sto)
    # time_column = "time"  (optional, kept as time_s)

    [loads]                        # optional: one load per frame, in place of the
    file = "walking_loads.csv"     # model's (condyle.model.loads; frame, N, mm, N m)

    [design]
    kind = "oat"                   # oat | grid | lhs | sobol | morris | sobol_indices
    # n = 1000 (lhs, sobol; N of SALib's samplers), levels = 4 (morris)

    [parameters]                   # dotted model parameter names
    "lateral.a_mm" = { delta = 2.5, levels = 11 }     # baseline +- delta, 11 levels
    "lateral.b_mm" = { levels = [20.0, 22.0, 24.0] }  # explicit levels
    "medial.theta_deg" = { range = [-5.0, 15.0] }     # bounds (sampling designs)

    [run]
    batch_size = 100               # cases per task (default: chosen from the size)

Every problem is reported before anything runs, as ``StudyError`` naming the key.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from condyle.config import check_keys, integer, number, suggest
from condyle.io import names_file
from condyle.model.loads import LoadTable
from condyle.model.model import KneeModel
from condyle.study.inputs import (
    StudyError,
    _err,
    _flexion,
    _loads,
    _pnum,
)

__all__ = ["DESIGNS", "ParameterSpec", "StudyError", "StudySpec", "load_study"]

DESIGNS = ("oat", "grid", "lhs", "sobol", "morris", "sobol_indices")
SA_DESIGNS = ("morris", "sobol_indices")
REPORT_KEYS = ("meniscus_flexion_deg",)  # the [report] table: options of plot_study


@dataclass(frozen=True, slots=True)
class ParameterSpec:
    """One varied parameter: explicit levels (oat, grid) and bounds (sampling designs)."""

    name: str
    levels: tuple[float, ...]
    low: float
    high: float


@dataclass(frozen=True, slots=True, kw_only=True)
class StudySpec:
    """A resolved study (everything needed to run it, and nothing else)."""

    name: str
    seed: int
    base_model: KneeModel
    model_source: dict
    flexion_deg: np.ndarray
    time_s: np.ndarray | None
    flexion_source: dict
    design: str
    design_options: dict
    parameters: tuple[ParameterSpec, ...]
    batch_size: int | None
    output: Path | None
    report: dict = field(default_factory=dict)
    source_file: str = ""
    loads: LoadTable | None = None
    loads_source: dict | None = None

    def resolved(self) -> dict:
        """Plain-data form that identifies the study (hashed into the manifest)."""
        from condyle.model.io import model_to_dict

        return {
            "name": self.name,
            "seed": self.seed,
            "base_model": model_to_dict(self.base_model),
            "model_source": self.model_source,
            "flexion_deg": [float(v) for v in self.flexion_deg],
            "time_s": None if self.time_s is None else [float(v) for v in self.time_s],
            "design": self.design,
            "design_options": self.design_options,
            "parameters": [
                {"name": p.name, "levels": list(p.levels), "low": p.low, "high": p.high}
                for p in self.parameters
            ],
            "batch_size": self.batch_size,
        } | ({} if self.loads is None else {"loads": self._loads_resolved()})

    def _loads_resolved(self) -> dict:
        t = self.loads
        return {
            "source": self.loads_source,
            "rows": [[float(v) for v in row] for row in t.packed(1.0)],
        }

    def study_hash(self) -> str:
        """SHA-256 of the resolved study (what makes two studies 'the same')."""
        text = json.dumps(self.resolved(), sort_keys=True, default=_json_default)
        return hashlib.sha256(text.encode()).hexdigest()


def _json_default(o):
    if isinstance(o, float) and math.isinf(o):
        return "inf" if o > 0 else "-inf"
    raise TypeError(type(o).__name__)


def _model(d, src, base_dir: Path):
    from condyle.model.from_geometry import model_from_geometry
    from condyle.model.io import load_model

    if not isinstance(d, dict):
        raise _err(src, "[model]", "must be a table")
    allowed = {"file", "femur", "tibia", "menisci", "side", "set", "joint_consistent"}
    check_keys(d, allowed, f"{src}: [model]", error=StudyError)

    def path_of(key):
        p = Path(d[key])
        if not p.is_absolute() and not p.exists() and (base_dir / p).exists():
            p = base_dir / p
        return p

    if "file" in d:
        try:
            model = load_model(path_of("file"))
        except (FileNotFoundError, ValueError) as exc:
            raise _err(src, "[model] file", str(exc)) from None
        source = {"file": str(d["file"])}
    elif "femur" in d and "tibia" in d:
        from condyle.anatomy import AnatomyError, extract_knee

        men = d.get("menisci")
        if men is not None and (not isinstance(men, list) or len(men) != 2):
            raise _err(src, "[model] menisci", "expected [medial, lateral] mesh paths")
        try:
            geo = extract_knee(
                path_of("femur"),
                path_of("tibia"),
                menisci=None
                if men is None
                else tuple(
                    base_dir / m if not Path(m).exists() else Path(m) for m in men
                ),
                side=d.get("side"),
            )
        except (FileNotFoundError, AnatomyError, ValueError) as exc:
            raise _err(src, "[model]", f"mesh extraction failed: {exc}") from None
        model = model_from_geometry(geo, joint_consistent=bool(d.get("joint_consistent")))
        source = {
            "femur": str(d["femur"]),
            "tibia": str(d["tibia"]),
            "menisci": men,
            "side": d.get("side"),
        }
    else:
        raise _err(src, "[model]", "give file = ... or femur = ... and tibia = ...")
    overrides = d.get("set", {})
    if not isinstance(overrides, dict):
        raise _err(src, "[model.set]", "must be a table of dotted parameter names")
    if overrides:
        try:
            model = model.with_params(**overrides)
        except ValueError as exc:
            raise _err(src, "[model.set]", str(exc)) from None
        source["set"] = overrides
    return model, source


def _parameters(d, src, model: KneeModel, design: str):
    if not isinstance(d, dict) or not d:
        raise _err(src, "[parameters]", "give at least one parameter to vary")
    flat = model.to_flat_dict()
    out = []
    for name, spec in d.items():
        key = f"[parameters] {name!r}"
        if (
            name not in flat
            or not isinstance(flat[name], int | float)
            or isinstance(flat[name], bool)
        ):
            known = sorted(
                k for k, v in flat.items() if isinstance(v, float) and "." in k
            )
            raise _err(src, key, f"not a numeric model parameter{suggest(name, known)}")
        if (
            name.startswith(("medial.", "lateral."))
            and model.cartilage.has_femoral_surface
        ):
            raise _err(
                src,
                key,
                "the model's patch contact presses the femur's own surface "
                "(cartilage.femoral_samples_mm), so the condyle ellipsoid's shape no "
                "longer reaches the contact: vary it on the model without them",
            )
        base = float(flat[name])
        if not isinstance(spec, dict):
            raise _err(
                src,
                key,
                "expected a table like {delta = 2.0, levels = 11}, "
                "{levels = [...]} or {range = [lo, hi]}",
            )
        check_keys(spec, {"levels", "delta", "range"}, f"{src}: {key}", error=StudyError)
        levels_v = spec.get("levels")
        low = high = None
        if "range" in spec:
            r = spec["range"]
            if not isinstance(r, list) or len(r) != 2:
                raise _err(src, key, "range must be [low, high]")
            low, high = (_pnum(src, key, v) for v in r)
            if not low < high:
                raise _err(src, key, f"range must have low < high, got {r}")
        if "delta" in spec:
            dlt = _pnum(src, key, spec["delta"])
            if dlt <= 0:
                raise _err(src, key, "delta must be > 0")
            if low is not None:
                raise _err(src, key, "give delta or range, not both")
            low, high = base - dlt, base + dlt
        if isinstance(levels_v, list):
            if not levels_v:
                raise _err(src, key, "levels is empty")
            levels = tuple(_pnum(src, key, v) for v in levels_v)
            if low is None:
                low, high = min(levels), max(levels)
        else:
            if low is None:
                raise _err(src, key, "needs levels = [...], delta or range")
            n = 11 if levels_v is None else levels_v
            if isinstance(n, bool) or not isinstance(n, int) or not 2 <= n <= 10_000:
                raise _err(
                    src, key, f"levels must be a list or an integer 2..10000, got {n!r}"
                )
            levels = tuple(float(v) for v in np.linspace(low, high, n))
        if design in ("lhs", "sobol", "morris", "sobol_indices") and not low < high:
            raise _err(src, key, f"design {design!r} needs a range with low < high")
        out.append(
            ParameterSpec(name=name, levels=levels, low=float(low), high=float(high))
        )
    return tuple(out)


@names_file
def load_study(path: str | Path, *, output: str | Path | None = None) -> StudySpec:
    """Read and validate a study file (``StudyError`` names the key and the problem)."""
    from condyle.io import read_toml

    p = Path(path)
    d = read_toml(p, "study file", missing=StudyError, malformed=StudyError)
    return study_from_dict(d, src=str(p), base_dir=p.parent, output=output)


def _design(design_d, src: str) -> tuple[str, dict]:
    """The ``[design]`` table: its kind and validated options."""
    if not isinstance(design_d, dict) or "kind" not in design_d:
        raise _err(src, "[design]", "needs kind = one of " + ", ".join(DESIGNS))
    kind = design_d["kind"]
    if kind not in DESIGNS:
        raise _err(
            src,
            "[design] kind",
            f"unknown design {kind!r}{suggest(str(kind), DESIGNS)} "
            f"(choose from {', '.join(DESIGNS)})",
        )
    options = {k: v for k, v in design_d.items() if k != "kind"}
    allowed_opts = {
        "oat": set(),
        "grid": set(),
        "lhs": {"n"},
        "sobol": {"n"},
        "morris": {"n", "levels"},
        "sobol_indices": {"n"},
    }[kind]
    check_keys(
        options, allowed_opts, f"{src}: [design] (kind {kind!r})", error=StudyError
    )
    if kind in ("lhs", "sobol", "morris", "sobol_indices"):
        if "n" not in options:
            raise _err(src, "[design] n", f"design {kind!r} needs n = a positive integer")
        integer(options["n"], src, "[design] n", low=1, error=StudyError)
    if kind == "morris":
        options["levels"] = integer(
            options.get("levels", 4),
            src,
            "[design] levels",
            low=2,
            even=True,
            error=StudyError,
        )
    return kind, options


STUDY_KEYS = {
    "name",
    "seed",
    "output",
    "model",
    "flexion",
    "design",
    "parameters",
    "run",
    "report",
    "loads",
}


def _run_table(run, src: str) -> int | None:
    """``[run]``: the batch size, if given."""
    if not isinstance(run, dict):
        raise _err(src, "[run]", "must be a table")
    check_keys(run, {"batch_size"}, f"{src}: [run]", error=StudyError)
    bs = run.get("batch_size")
    if bs is not None:
        bs = integer(bs, src, "[run] batch_size", low=1, error=StudyError)
    return bs


def _report_table(report, src: str) -> dict:
    """``[report]``: the report's options, checked."""
    if not isinstance(report, dict):
        raise _err(src, "[report]", "must be a table")
    check_keys(report, REPORT_KEYS, f"{src}: [report]", error=StudyError)
    if "meniscus_flexion_deg" in report:
        number(
            report["meniscus_flexion_deg"],
            src,
            "[report] meniscus_flexion_deg",
            low=-170,
            high=170,
            error=StudyError,
        )
    return report


def study_from_dict(
    d: dict,
    *,
    src: str = "study",
    base_dir: Path | None = None,
    output: str | Path | None = None,
    model: KneeModel | None = None,
) -> StudySpec:
    """Validate a parsed study (see :func:`load_study`).

    ``model`` gives the base model in memory (then the study has no ``[model]`` table):
    how the paper study runs its parameter study on the model it has just built.
    """
    base_dir = base_dir or Path.cwd()
    check_keys(
        d,
        STUDY_KEYS,
        src,
        required=("flexion", "design", "parameters") + (() if model else ("model",)),
        error=StudyError,
    )
    if model is not None and "model" in d:
        raise _err(src, "[model]", "the base model is given in memory; drop [model]")
    name = d.get("name", Path(src).stem)
    if not isinstance(name, str) or not name or any(c in name for c in "/\\"):
        raise _err(src, "name", f"must be a plain non-empty string, got {name!r}")
    seed = integer(d.get("seed", 0), src, "seed", low=0, error=StudyError)
    kind, options = _design(d["design"], src)
    if model is None:
        model, msrc = _model(d["model"], src, base_dir)
    else:
        msrc = {"in_memory": model.name}
    flex, t, fsrc = _flexion(d["flexion"], src, base_dir)
    loads, lsrc = (
        _loads(d["loads"], src, base_dir, len(flex)) if "loads" in d else (None, None)
    )
    params = _parameters(d["parameters"], src, model, kind)
    bs = _run_table(d.get("run", {}), src)
    report = _report_table(d.get("report", {}), src)
    out = output if output is not None else d.get("output")
    return StudySpec(
        name=name,
        seed=seed,
        base_model=model,
        model_source=msrc,
        flexion_deg=flex,
        time_s=t,
        flexion_source=fsrc,
        design=kind,
        design_options=options,
        parameters=params,
        batch_size=bs,
        output=Path(out) if out else None,
        report=report,
        source_file=src,
        loads=loads,
        loads_source=lsrc,
    )
