"""The shipped studies and models by name: ``condyle run paper``, ``condyle solve
knee_a``, ``condyle examples`` to list them and copy one out to edit.

Names resolve to files of the shipped data (:func:`condyle._paths.shipped_root`): the
paper study and its OAT, the limb studies, the small example studies and the knee
models. A path given by the user always wins over a name.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from condyle._paths import shipped_root

__all__ = ["Example", "copy_example", "examples", "resolve"]

STUDIES = {
    "paper": "studies/paper.toml",
    "paper_oat": "studies/paper_oat.toml",
    "squat": "studies/squat.toml",
    "starting_motion": "studies/starting_motion.toml",
    "oat_small": "studies/examples/oat_small.toml",
    "lhs_small": "studies/examples/lhs_small.toml",
    "morris_small": "studies/examples/morris_small.toml",
    "oat_ligament": "studies/examples/oat_ligament.toml",
}
MODELS = {
    "knee_a": "studies/models/knee_a.toml",
    "knee_a_ligament": "studies/models/knee_a_ligament.toml",
    "lenhart2015": "studies/models/lenhart2015.toml",
    "symmetric_toy": "studies/models/symmetric_toy.toml",
}
KINDS = {"study": STUDIES, "model": MODELS}


@dataclass(frozen=True)
class Example:
    """A shipped study or model: its name, kind, file and first comment line."""

    name: str
    kind: str
    path: Path
    description: str


def _describe(path: Path, kind: str) -> str:
    if kind == "model":  # the model's own name says what it is
        m = re.search(r'^name = "([^"]+)"', path.read_text(), re.M)
        if m:
            return m.group(1)
    for line in path.read_text().splitlines():
        s = line.strip()
        if s.startswith("#"):
            return s.lstrip("# ").strip()
        if s:
            break
    return ""


def examples() -> list[Example]:
    """Every shipped study and model."""
    root = shipped_root()
    out = []
    for kind, table in KINDS.items():
        for name, rel in table.items():
            p = root / rel
            if p.is_file():
                out.append(Example(name, kind, p, _describe(p, kind)))
    return out


def resolve(name_or_path: str | Path, kind: str) -> Path:
    """A file given by the user (as a path), else a shipped one: by name (``paper``,
    ``knee_a``) or by its path in the repository (``studies/paper.toml``, from any
    folder). A name that is neither is returned as it is, for the reader to refuse
    (naming the file); a bare word that is no shipped name raises
    ``FileNotFoundError`` listing the names."""
    p = Path(name_or_path)
    if p.exists():
        return p
    table = KINDS[kind]
    try:
        root = shipped_root()
    except FileNotFoundError:
        root = None
    if root is not None:
        if str(name_or_path) in table:
            return root / table[str(name_or_path)]
        if (root / p).is_file():
            return root / p
    if p.suffix or len(p.parts) > 1:
        return p
    raise FileNotFoundError(
        f"{kind} file not found: {name_or_path} (nor a shipped {kind}: "
        f"{', '.join(sorted(table))})"
    )


_QUOTED = re.compile(r'"([^"\n]+)"')


def copy_example(name: str, dest: str | Path, *, force: bool = False) -> Path:
    """Copy a shipped study or model to ``dest`` (a folder, or a file name) for editing;
    its relative paths to shipped files (meshes, data, models) become absolute, so the
    copy runs from wherever it is put. An existing file (edits, perhaps) is kept:
    ``FileExistsError`` unless ``force``. Returns the file written."""
    found = [e for e in examples() if e.name == name]
    if not found:
        raise FileNotFoundError(
            f"no shipped study or model named {name!r} (condyle examples lists them)"
        )
    src = found[0].path
    d = Path(dest)
    out = d / src.name if d.is_dir() or not d.suffix else d
    if out.exists() and not force:
        raise FileExistsError(f"{out} exists: not overwritten (--force replaces it)")
    out.parent.mkdir(parents=True, exist_ok=True)

    def absolute(m: re.Match) -> str:
        text = m.group(1)
        if Path(text).is_absolute() or "/" not in text:
            return m.group(0)
        target = (src.parent / text).resolve()
        return f'"{target.as_posix()}"' if target.exists() else m.group(0)

    lines = []
    for line in src.read_text().splitlines(keepends=True):
        if line.lstrip().startswith("#"):
            lines.append(line)
            continue
        lines.append(_QUOTED.sub(absolute, line))
    out.write_text("".join(lines))
    return out
