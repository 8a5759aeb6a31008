"""What the A/B benchmarks share (``fitting_ab.py``, ``solver_ab.py``): an earlier
commit checked out in a temporary git worktree, a worker script run in a fresh
interpreter against either checkout (each with its own kernel cache), and the paired
ratio of rounds that alternate between the two (a shared machine's speed drifts
between rounds; the ratio within a round is steadier than either side's best)."""

from __future__ import annotations

import ast
import contextlib
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


@contextlib.contextmanager
def worktree(ref: str, tmp: Path) -> Iterator[Path]:
    """The commit ``ref`` checked out (detached) under ``tmp``, removed afterwards."""
    wt = Path(tmp) / "ref"
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(wt), ref],
        check=True,
        capture_output=True,
    )
    try:
        yield wt
    finally:
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(wt)],
            check=False,
            capture_output=True,
        )


def run_worker(src: Path, code: str, *args: str, cache: Path | None = None):
    """Run the worker ``code`` with ``args`` in a fresh interpreter that imports the
    condyle of the checkout ``src`` (compiled kernels; their cache in ``cache`` when
    given, so that two checkouts never share one); the literal on its last line."""
    env = dict(os.environ, PYTHONPATH=str(src), CONDYLE_KERNELS="compiled")
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    r = subprocess.run(
        [sys.executable, "-c", code, *args],
        env=env,
        cwd=src,
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        raise RuntimeError(f"worker in {src} failed:\n{r.stderr[-2000:]}")
    return ast.literal_eval(r.stdout.strip().splitlines()[-1])


def paired(new: list[float], ref: list[float]) -> tuple[float, float, float]:
    """(median, smallest, largest) of the rounds' ratios ``new / ref``."""
    r = [a / b for a, b in zip(new, ref, strict=True)]
    return float(np.median(r)), min(r), max(r)
