"""Compile the numerical kernels ahead of use: ``condyle warmup`` and the main job's
compiles in child processes.

:func:`compile_family` runs every entry point of one kernel family on a tiny input, so
that all of them are compiled and cached, then writes the family's marker file
(:func:`condyle._numba.mark_ready`). ``python -m condyle._warmup [--parent PID]
[family ...]`` does it in a child process (:mod:`condyle._coldstart` starts them). A
child with a ``--parent`` stops itself as soon as that process is gone, so a killed or
cancelled command leaves no compile running; a failed child is harmless (the parent
compiles on first use).

Test hook: ``CONDYLE_TEST_COMPILE_HOOK`` makes a child misbehave on purpose, to test that
nothing depends on it: ``delay:S`` waits S seconds before compiling, ``die`` kills
itself (SIGKILL) before compiling, ``die:S`` S seconds into the compile; for one family
only, ``FAMILY=HOOK`` (comma-separated, e.g. ``sliding=die,solver=delay:30``).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from pathlib import Path

__all__ = ["compile_family"]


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


def _die_with(parent: int) -> None:
    """Stop this process when ``parent`` ends: at once on Linux (the kernel's parent
    death signal), and by polling everywhere (a thread; compiling releases the GIL
    often enough)."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the parent ended before the signal was set
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="condyle-parent-watch").start()


def _test_hook(families: list[str]) -> None:
    spec = os.environ.get("CONDYLE_TEST_COMPILE_HOOK", "")
    hook = ""
    for item in filter(None, (s.strip() for s in spec.split(","))):
        fam, eq, h = item.rpartition("=")
        if not eq or fam in families:
            hook = h
    if not hook:
        return
    kind, _, arg = hook.partition(":")
    if kind == "delay":
        time.sleep(float(arg or 10))
    elif kind == "die":
        if not arg:
            os.kill(os.getpid(), signal.SIGKILL)
        timer = threading.Timer(float(arg), os.kill, (os.getpid(), signal.SIGKILL))
        timer.daemon = True
        timer.start()
    else:
        raise SystemExit(f"CONDYLE_TEST_COMPILE_HOOK: unknown hook {spec!r}")


def main(argv: list[str]) -> int:
    from condyle._numba import FAMILIES

    if argv[:1] == ["--parent"]:
        _die_with(int(argv[1]))
        argv = argv[2:]
    fams = argv or list(FAMILIES)
    _test_hook(fams)
    for fam in fams:
        compile_family(fam)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
