"""Where the shipped data live: the knee meshes (with their provenance and licence
notices), the study files and models, the reference and in-vivo data.

In a checkout (or an editable install) they are the repository's top-level ``meshes/``
and ``studies/``; in an installed wheel they are package data under
``condyle/_shipped/`` (copied there by the build, ``setup.py``), found with
``importlib.resources``. :func:`shipped_root` is whichever holds them.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["find_shipped", "repo_root", "shipped_root"]


def _checkout() -> Path | None:
    here = Path(__file__).resolve().parents[1]
    if (here / "meshes").is_dir() and (here / "pyproject.toml").is_file():
        return here
    return None


def shipped_root() -> Path:
    """The folder holding ``meshes/`` and ``studies/``: the checkout, or the installed
    package's data."""
    root = _checkout()
    if root is not None:
        return root
    from importlib.resources import files

    data = Path(str(files("condyle") / "_shipped"))
    if (data / "meshes").is_dir():
        return data
    raise FileNotFoundError(
        "condyle's shipped data (meshes/, studies/) are not installed: reinstall "
        "condyle from its wheel or a checkout"
    )


def repo_root() -> Path:
    """Where the shipped data are (:func:`shipped_root`); kept under its old name, which
    dates from when only a checkout held them."""
    return shipped_root()


def find_shipped(relative: str | Path) -> Path:
    """Resolve a path to shipped data: as given (relative to the current folder), else
    under :func:`shipped_root` (``meshes/...``, ``studies/...``).

    Raises ``FileNotFoundError`` naming both places looked in.
    """
    p = Path(relative)
    if p.exists():
        return p
    try:
        root = shipped_root()
    except FileNotFoundError:
        root = None
    if root is not None and (root / p).exists():
        return root / p
    raise FileNotFoundError(
        f"{relative}: not found (looked in {Path.cwd()}"
        + (f" and {root}" if root is not None else "")
        + ")"
    )
