"""Where the shipped data live (meshes/, studies/, reference data)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["find_shipped", "repo_root"]


def repo_root() -> Path:
    """The repository root when running from a checkout (editable install), else CWD."""
    here = Path(__file__).resolve().parents[1]
    if (here / "meshes").is_dir() and (here / "pyproject.toml").is_file():
        return here
    return Path.cwd()


def find_shipped(relative: str | Path) -> Path:
    """Resolve a path to shipped data: as given, else under the repository root.

    Raises ``FileNotFoundError`` naming both places looked in.
    """
    p = Path(relative)
    if p.exists():
        return p
    q = repo_root() / p
    if q.exists():
        return q
    raise FileNotFoundError(
        f"{relative}: not found (looked in {Path.cwd()} and {repo_root()})"
    )
