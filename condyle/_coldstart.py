"""What a command does on a fresh installation, before the kernels are compiled.

Compiling every kernel takes about a minute (``condyle warmup``); a command must not
make a first-time user wait for it, and must not depend on *when* a compile ends.

* **Small work** (one fit, one model's flexion path, a small study): the kernels of
  the families it needs that are not compiled yet run as their interpreted twins
  (:mod:`condyle._numba`; the same answers, slower). Nothing compiles and no process
  is started; one line on stderr says so and names ``condyle warmup``.
* **Large work** (big studies, calibration): the kernels compile in this process on
  first use, with one line saying so.
* **The main job** (``condyle run``): it needs the solver kernels compiled, so it
  compiles them in child processes (:func:`start_compiles`) while its first stages run
  interpreted, and waits for them (:func:`wait_compiles`) before the batch stages. If a
  child fails, is killed or is slow, the job still runs: a family whose child did not
  mark it ready compiles in the job's own process on first use (the compiled modules
  never see an interpreted kernel, so nothing depends on the timing).

Children belong to the command that started them: a command waits for them, or stops
them when it exits (:func:`stop_compiles`, also run at interpreter exit), and a child
whose parent dies stops itself (:mod:`condyle._warmup`). No command leaves a process
behind. ``CONDYLE_KERNELS=compiled`` makes commands always compile in-process (the test
suite sets it); ``CONDYLE_KERNELS=interpreted`` always interpret.
"""

from __future__ import annotations

import atexit
import os
import subprocess
import sys
import threading
import time

from condyle._numba import FAMILIES, kernels_ready, lock_path

__all__ = [
    "compile_families",
    "first_use",
    "start_compiles",
    "stop_compiles",
    "wait_compiles",
]

_CHILDREN: dict[str, subprocess.Popen] = {}
_CHILDREN_LOCK = threading.Lock()


def names(families) -> str:
    return " and ".join(FAMILIES[f][1] for f in families)


def policy() -> str:
    """``CONDYLE_KERNELS``: ``auto`` (default), ``compiled`` or ``interpreted``."""
    p = os.environ.get("CONDYLE_KERNELS", "auto") or "auto"
    if p not in ("auto", "compiled", "interpreted"):
        raise ValueError(
            f"CONDYLE_KERNELS must be 'auto', 'compiled' or 'interpreted', got {p!r}"
        )
    return p


def cold_families(families) -> tuple[str, ...]:
    """Of ``families``, those whose kernels the cache does not hold completely."""
    fams = (families,) if isinstance(families, str) else tuple(families)
    return tuple(f for f in fams if not kernels_ready(f))


def first_use(what: str, families, *, small: bool) -> tuple[str, ...]:
    """Call before a command's first kernel. Returns the families to run interpreted:
    with ``small`` work, those not compiled yet; with large work, none (they compile
    in this process on first use). Prints one line on stderr when either happens."""
    fams = (families,) if isinstance(families, str) else tuple(families)
    p = policy()
    if p == "compiled":
        return ()
    if p == "interpreted":
        return fams
    cold = cold_families(fams)
    if not cold:
        return ()
    if small:
        sys.stderr.write(
            f"condyle {what}: the {names(cold)} kernels are not compiled yet; this run "
            "uses them interpreted (the same answers, slower). `condyle warmup` "
            "compiles them once, in about a minute\n"
        )
        return cold
    sys.stderr.write(
        f"condyle {what}: compiling the {names(cold)} kernels (once per "
        "installation, about a minute; `condyle warmup` does it ahead of time)\n"
    )
    return ()


def compiling_elsewhere(family: str) -> bool:
    """True while another live process compiles ``family`` (its lock file names it)."""
    p = lock_path(family)
    try:
        pid = int(p.read_text().strip() or "0")
    except (OSError, ValueError):
        return False
    if pid <= 0 or pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _spawn(family: str) -> subprocess.Popen | None:
    try:
        return subprocess.Popen(
            [
                sys.executable,
                "-m",
                "condyle._warmup",
                "--parent",
                str(os.getpid()),
                family,
            ],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    except OSError:
        return None


def start_compiles(families) -> list[str]:
    """Compile the families that are not ready in child processes of this one (one
    each), unless another live process compiles them already; returns the families
    being compiled. The children end with this process (:func:`stop_compiles`)."""
    out = []
    with _CHILDREN_LOCK:
        for f in cold_families(families):
            if compiling_elsewhere(f):
                out.append(f)
                continue
            proc = _CHILDREN.get(f)
            if proc is None or proc.poll() is not None:
                proc = _spawn(f)
                if proc is None:
                    continue
                _CHILDREN[f] = proc
            out.append(f)
    return out


def wait_compiles(families=None, timeout_s: float = 900.0) -> list[str]:
    """Wait for the compiles of ``families`` (all by default): this process's children
    and compiles that other processes hold the lock of. A child still running after
    ``timeout_s`` is stopped. Returns the families now ready; the others compile in
    this process on first use."""
    fams = list(_CHILDREN) if families is None else list(families)
    t0 = time.monotonic()
    for f in fams:
        with _CHILDREN_LOCK:
            proc = _CHILDREN.pop(f, None)
        if proc is not None:
            try:
                proc.wait(timeout=max(1.0, timeout_s - (time.monotonic() - t0)))
            except subprocess.TimeoutExpired:
                _stop(proc)
    for f in fams:
        while compiling_elsewhere(f) and time.monotonic() - t0 < timeout_s:
            time.sleep(0.25)
    return [f for f in fams if kernels_ready(f)]


def compile_families(families, jobs: int = 2) -> list[str]:
    """Compile ``families`` in child processes, at most ``jobs`` at once, and wait for
    them (``condyle warmup``); a family whose child failed compiles in this process.
    Returns the families compiled."""
    queue = list(cold_families(families))
    done = list(queue)
    running: list[str] = []
    while queue or running:
        while queue and len(running) < max(1, jobs):
            f = queue.pop(0)
            running += start_compiles([f]) or [f]
        f = running.pop(0)
        if f not in wait_compiles([f]):  # the child failed: compile here
            from condyle import _warmup

            _warmup.compile_family(f)
    return done


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def stop_compiles() -> None:
    """Stop every compile this process started and still runs (a command that ends
    early leaves nothing behind; the kernels compiled so far stay in the cache)."""
    with _CHILDREN_LOCK:
        procs = list(_CHILDREN.values())
        _CHILDREN.clear()
    for proc in procs:
        _stop(proc)


def children() -> dict[str, int]:
    """The running compiles of this process: family -> pid."""
    with _CHILDREN_LOCK:
        return {f: p.pid for f, p in _CHILDREN.items() if p.poll() is None}


atexit.register(stop_compiles)
