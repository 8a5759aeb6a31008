"""One place that decides how the numerical kernels run: compiled, or interpreted.

Every kernel is compiled with ``cache=True`` (machine code is reused from the cache on
the next run), ``error_model="numpy"`` (a division by zero gives inf/nan, which the
kernels check for) and ``nogil``. Compiling them all takes about a minute on a fresh
installation, so a kernel is a :class:`Kernel`: it holds the numba dispatcher *and* the
plain Python function, and runs one or the other according to :func:`mode`:

* ``"compiled"``: the dispatcher (compiles on first use, then from the cache);
* ``"interpreted"``: the same source executed by Python, calling the other kernels
  interpreted too. The answers are the same (the same operations in the same order;
  ``tests/test_coldstart.py`` checks fits and solves against the compiled kernels), at
  a fraction of the speed: right for one fit or one model's path, wrong for batches.

Inside compiled code a :class:`Kernel` global is typed as its dispatcher, so the
compiled kernels call each other directly, as before.

``CONDYLE_KERNELS=compiled`` makes the commands always compile in-process (the test
suite sets it), ``CONDYLE_KERNELS=interpreted`` always interpret.

Whether the cache already holds every kernel of this source is recorded by a marker
file (:func:`kernels_ready`), written by ``condyle warmup`` (:mod:`condyle._warmup`)
once it has compiled them all. :func:`first_use` is what a command calls: when the
kernels are not ready it starts that compile in a background process, prints one line
saying so on stderr, and lets the command run interpreted (``small=True``) or wait for
the compile (``small=False``).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
from pathlib import Path

import numba
from numba.extending import typeof_impl

__all__ = ["Kernel", "first_use", "interpreted", "jit", "kernels_ready", "mode"]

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


def _family(module: str) -> str:
    if module.endswith("_sliding"):
        return "sliding"
    if module.startswith("condyle.solver"):
        return "solver"
    return "fitting"


class Kernel:
    """A kernel: the numba dispatcher and the Python function of the same source."""

    def __init__(self, dispatcher, py_func, family: str):
        self.dispatcher = dispatcher
        self.py_func = py_func
        self.family = family
        self.__name__ = py_func.__name__
        self.__doc__ = py_func.__doc__
        self.__wrapped__ = py_func

    def __call__(self, *args, **kwargs):
        if _MODE[self.family] == "interpreted":
            return self.py_func(*args, **kwargs)
        return self.dispatcher(*args, **kwargs)

    def __repr__(self) -> str:
        return f"<condyle kernel {self.__name__}>"


@typeof_impl.register(Kernel)
def _typeof_kernel(val, c):
    """In compiled code a kernel is its dispatcher."""
    from numba.core import types

    return types.Dispatcher(val.dispatcher)


def jit(func=None, *, py_func=None, **kwargs):
    """A :class:`Kernel` with the project's settings; ``py_func`` replaces the source in
    interpreted mode (for kernels built on numba intrinsics)."""
    options = {"cache": True, "nogil": True, "error_model": "numpy"}
    options.update(kwargs)

    def make(f):
        return Kernel(numba.njit(**options)(f), py_func or f, _family(f.__module__))

    if func is None:
        return make
    return make(func)


def mode(family: str = "fitting") -> str:
    """``"compiled"`` or ``"interpreted"`` for a kernel family."""
    return _MODE[family]


@contextlib.contextmanager
def interpreted(families=tuple(FAMILIES), on: bool = True):
    """Run the kernels of ``families`` interpreted (``on``) inside the block."""
    fams = (families,) if isinstance(families, str) else tuple(families)
    old = dict(_MODE)
    if on:
        for f in fams:
            _MODE[f] = "interpreted"
    try:
        yield
    finally:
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
