"""What produced a result: package versions and the git revision of this checkout.

Cache keys (:mod:`condyle.paper.cache`) and study manifests (:mod:`condyle.study.runner`)
include :func:`code_version`, so that results computed by one version of the code are
never silently mixed with, or reused by, another.
"""

from __future__ import annotations

import functools
import platform
import subprocess
from pathlib import Path

__all__ = ["code_version", "git_revision", "versions"]

_PACKAGES = ("condyle", "numpy", "scipy", "pandas", "pyarrow", "numba", "trimesh")


def versions() -> dict:
    """Python's and the main packages' versions (``None`` for a missing package)."""
    import importlib.metadata as md

    out = {"python": platform.python_version()}
    for pkg in _PACKAGES:
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = None
    return out


@functools.cache
def git_revision() -> str | None:
    """``git describe --always --dirty --tags`` of the checkout condyle runs from, or
    ``None`` outside a git checkout (an installed wheel)."""
    root = Path(__file__).resolve().parents[1]
    if not (root / ".git").exists():
        return None
    try:
        r = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--tags"],
            capture_output=True,
            text=True,
            timeout=5,
            cwd=root,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout.strip() or None


def code_version() -> str:
    """``"<condyle version>+<git revision>"`` (just the version outside a checkout)."""
    from condyle import __version__

    rev = git_revision()
    return f"{__version__}+{rev}" if rev else __version__
