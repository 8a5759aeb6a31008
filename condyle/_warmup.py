"""Compile the numerical kernels ahead of use: ``condyle warmup`` and background compiles.

On a fresh installation the numba kernels are compiled on first use and cached
(:mod:`condyle._numba`). :func:`compile_family` runs every entry point of one kernel
family on a tiny input, so that all of them are compiled and cached, then writes the
family's marker file (:func:`condyle._numba.mark_ready`). ``python -m condyle._warmup
[family ...]`` does it in a child process: :func:`start` launches one, :func:`finish`
waits for it (a failed child is harmless: the parent compiles on first use).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

__all__ = ["compile_family", "finish", "start"]


def compile_family(family: str) -> None:
    """Compile and cache every entry point of ``family`` and mark it ready."""
    from condyle import _numba

    lock = _numba.lock_path(family)
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
        lock.write_text(str(os.getpid()))
    except OSError:
        lock = None
    try:
        _compile(family)
        _numba.mark_ready(family)
    finally:
        if lock is not None:
            lock.unlink(missing_ok=True)


def _compile(family: str) -> None:
    import numpy as np

    data = Path(__file__).resolve().parent / "data"
    if family == "fitting":
        from condyle.fitting import fit_ellipse, fit_ellipses

        t = np.linspace(0.0, 2.0, 40)
        pts = np.column_stack([25.0 * np.cos(t), 20.0 * np.sin(t)])
        fit_ellipse(pts)
        fit_ellipse(pts, loss="soft_l1")
        fit_ellipses([pts, pts + 1.0])
    elif family in ("solver", "sliding"):
        from condyle.model import load_model
        from condyle.solver import solve, solve_batch

        name = "warmup_model.toml" if family == "solver" else "warmup_ligament.toml"
        model = load_model(data / name)
        solve(model, [0.0, 1.0])
        solve_batch([model, model], [0.0, 1.0])
    else:
        raise ValueError(f"unknown kernel family {family!r}")


def start(families) -> subprocess.Popen | None:
    """Launch a background compile of ``families``; ``None`` if it cannot be started."""
    try:
        return subprocess.Popen(
            [sys.executable, "-m", "condyle._warmup", *families],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    except OSError:
        return None


def finish(proc: subprocess.Popen | None, timeout_s: float = 900.0) -> None:
    """Wait for the background compile (its failure is harmless: the parent compiles)."""
    if proc is None:
        return
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()


if __name__ == "__main__":
    from condyle._numba import FAMILIES

    for fam in sys.argv[1:] or list(FAMILIES):
        compile_family(fam)
