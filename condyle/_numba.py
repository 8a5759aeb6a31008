"""One place that decides how the numerical kernels run: compiled, or interpreted.

Every kernel is a numba dispatcher compiled with ``cache=True`` (machine code is reused
from the cache on the next run), ``error_model="numpy"`` (a division by zero gives
inf/nan, which the kernels check for) and ``nogil``. Compiling them all takes about a
minute on a fresh installation, so every kernel is also registered with its plain
Python function, and :func:`interpreted` runs a family of kernels as Python for a block:
it swaps, in every condyle module, each of the family's dispatchers for its Python
function and swaps them back after. The answers are the same (the same operations in
the same order; ``tests/test_coldstart.py`` checks fits and solves against the compiled
kernels), at a fraction of the speed: right for one fit or one model's path, wrong for
batches. Compiled code is not touched by any of this (a wrapper object in its place
would stop numba from inlining the ``inline="always"`` kernels).

``CONDYLE_KERNELS=compiled`` makes the commands always compile in-process (the test
suite sets it), ``CONDYLE_KERNELS=interpreted`` always interpret.

Whether the cache already holds every kernel of a family is recorded by a marker file
(:func:`kernels_ready`), written by the warm-up (:mod:`condyle._warmup`, ``condyle
warmup``) once it has compiled them all. :func:`first_use` is what a command calls: when
the kernels are not ready it starts that compile in a background process, prints one
line saying so on stderr, and lets the command run interpreted (small work) or compile
in-process (large work).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
from pathlib import Path

import numba

__all__ = ["first_use", "interpreted", "jit", "kernels_ready", "mode"]

FAMILIES = {
    # family: (kernel source files, what it is, for the messages)
    "fitting": (
        ("fitting/_kernels.py", "geometry/_ellipse_kernels.py"),
        "ellipse fitting",
    ),
    "solver": (("solver/_kernels.py",), "paper-mode knee solver"),
    "sliding": (("solver/_kernels.py", "solver/_sliding.py"), "ligament-knee solver"),
}
_MODE = {f: "compiled" for f in FAMILIES}
KERNEL_MODULES = (
    "condyle.geometry._ellipse_kernels",
    "condyle.geometry.ellipse",
    "condyle.fitting._kernels",
    "condyle.solver._kernels",
    "condyle.solver._sliding",
)


def _family(module: str) -> str:
    if module.endswith("_sliding"):
        return "sliding"
    if module.startswith("condyle.solver"):
        return "solver"
    return "fitting"


_REGISTRY: dict[int, tuple[object, object, str]] = {}  # id(dispatcher) -> (d, py, family)


def jit(func=None, *, py_func=None, family=None, **kwargs):
    """A numba dispatcher with the project's settings, registered with its Python
    function (``py_func`` replaces the source in interpreted mode, for kernels built on
    numba intrinsics) and its family (by default from its module)."""
    options = {"cache": True, "nogil": True, "error_model": "numpy"}
    options.update(kwargs)

    def make(f):
        d = numba.njit(**options)(f)
        _REGISTRY[id(d)] = (d, py_func or f, family or _family(f.__module__))
        return d

    if func is None:
        return make
    return make(func)


def mode(family: str = "fitting") -> str:
    """``"compiled"`` or ``"interpreted"`` for a kernel family."""
    return _MODE[family]


@contextlib.contextmanager
def interpreted(families=tuple(FAMILIES), on: bool = True):
    """Run the kernels of ``families`` interpreted (``on``) inside the block: every
    condyle module's global that is one of their dispatchers is replaced by its Python
    function for the block (so the interpreted kernels call each other interpreted),
    and restored after. Compiled code is untouched."""
    fams = (families,) if isinstance(families, str) else tuple(families)
    fams = tuple(f for f in fams if on and _MODE[f] != "interpreted")
    if not fams:
        yield
        return
    # every module that holds kernels is imported before the swap: one imported first
    # inside the block would copy a swapped function and keep it
    import importlib

    for mod_name in KERNEL_MODULES:
        importlib.import_module(mod_name)
    swapped = []
    for name, mod in list(sys.modules.items()):
        if not name.startswith("condyle") or mod is None:
            continue
        g = vars(mod)
        for key, val in list(g.items()):
            entry = _REGISTRY.get(id(val))
            if entry is not None and entry[0] is val and entry[2] in fams:
                g[key] = entry[1]
                swapped.append((g, key, val))
    old = dict(_MODE)
    for f in fams:
        _MODE[f] = "interpreted"
    try:
        yield
    finally:
        for g, key, val in swapped:
            g[key] = val
        _MODE.update(old)


def _source_hash(family: str) -> str:
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for rel in (*FAMILIES[family][0], "_numba.py"):
        p = root / rel
        h.update(rel.encode())
        h.update(p.read_bytes() if p.is_file() else b"")
    h.update(numba.__version__.encode())
    h.update(sys.version.encode())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    """Where numba caches the kernels (``NUMBA_CACHE_DIR`` or the package folders)."""
    d = os.environ.get("NUMBA_CACHE_DIR")
    return Path(d) if d else Path(__file__).resolve().parent / "__pycache__"


def marker(family: str) -> Path:
    """The marker file of a complete cache of one family (its source, numba, Python)."""
    return cache_dir() / f"condyle-kernels-{family}-{_source_hash(family)}.ready"


def kernels_ready(family: str) -> bool:
    """True when the warm-up compiled every kernel of ``family`` into the cache."""
    try:
        return marker(family).is_file()
    except OSError:
        return False


def mark_ready(family: str) -> None:
    """Record that the cache holds every kernel of ``family`` (the warm-up calls it)."""
    m = marker(family)
    m.parent.mkdir(parents=True, exist_ok=True)
    m.write_text("compiled\n")


_BACKGROUND: dict = {}


def lock_path(family: str) -> Path:
    """The lock file of a compile of ``family`` under way (holds the compiler's pid)."""
    return cache_dir() / f"condyle-kernels-{family}-{_source_hash(family)}.compiling"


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


def start_background(families) -> list[str]:
    """Compile the families that are not ready in background processes (one each);
    returns those started (or already running)."""
    from condyle import _warmup

    out = []
    for f in families:
        if kernels_ready(f):
            continue
        if compiling_elsewhere(f):
            out.append(f)
            continue
        if f not in _BACKGROUND:
            proc = _warmup.start([f])
            if proc is None:
                continue
            _BACKGROUND[f] = proc
        out.append(f)
    return out


def wait_background(families=None, timeout_s: float = 900.0) -> None:
    """Wait for background compiles (all, or those of ``families``)."""
    import time

    from condyle import _warmup

    fams = list(_BACKGROUND) if families is None else list(families)
    for f in fams:
        proc = _BACKGROUND.pop(f, None)
        if proc is not None:
            _warmup.finish(proc, timeout_s)
    t0 = time.monotonic()
    for f in fams:  # compiles started by another process (its lock file)
        while compiling_elsewhere(f) and time.monotonic() - t0 < timeout_s:
            time.sleep(0.5)


def first_use(what: str, families, *, small: bool) -> tuple[str, ...]:
    """Call before a command's first kernel. Returns the families to run interpreted:
    with ``small`` work, those not compiled yet (they compile in background processes
    meanwhile, for the next run); with large work, none (they compile in this process
    on first use). Prints one line on stderr when anything compiles."""
    fams = (families,) if isinstance(families, str) else tuple(families)
    policy = os.environ.get("CONDYLE_KERNELS", "auto")
    if policy == "compiled":
        return ()
    if policy == "interpreted":
        return fams
    cold = [f for f in fams if not kernels_ready(f)]
    if not cold:
        return ()
    names = " and ".join(FAMILIES[f][1] for f in cold)
    if small:
        start_background(cold)
        sys.stderr.write(
            f"condyle {what}: the {names} kernels are not compiled yet; they compile in "
            "the background now (once per installation, about a minute), and this run "
            "uses them interpreted (the same answers, slower)\n"
        )
        return tuple(cold)
    sys.stderr.write(
        f"condyle {what}: compiling the {names} kernels (once per installation, about "
        "a minute; `condyle warmup` does it ahead of time)\n"
    )
    return ()
