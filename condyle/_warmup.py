"""Compile the solver's kernels in a background process.

On a fresh installation the numba kernels are compiled on first use and cached
(``condyle._numba``). The paper study needs both the fitting kernels (stage 1) and the
solver kernels (stage 2 onwards); compiling them one after the other costs about
45 s + 35 s. :func:`start` compiles the solver in a child process while the parent
compiles the fitting kernels, so the two overlap on a two-core machine; :func:`finish`
waits for the child before the solver is first used (a warm cache makes the child a
two-second no-op). Run as ``python -m condyle._warmup`` to warm the cache by hand.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def compile_solver() -> None:
    """Solve a tiny model once, so that every solver entry point is compiled and cached."""
    from condyle.model import load_model
    from condyle.solver import solve, solve_batch

    data = Path(__file__).resolve().parent / "data"
    model = load_model(data / "warmup_model.toml")
    solve(model, [0.0, 1.0])
    solve_batch([model, model], [0.0, 1.0])
    lig = load_model(data / "warmup_ligament.toml")  # the ligament knee's kernels
    solve(lig, [0.0, 1.0])
    solve_batch([lig, lig], [0.0, 1.0])


def start() -> subprocess.Popen | None:
    """Launch the background compile; ``None`` if it cannot be started."""
    try:
        return subprocess.Popen(
            [sys.executable, "-m", "condyle._warmup"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    except OSError:
        return None


def finish(proc: subprocess.Popen | None, timeout_s: float = 600.0) -> None:
    """Wait for the background compile (its failure is harmless: the parent compiles)."""
    if proc is None:
        return
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()


if __name__ == "__main__":
    compile_solver()
