"""How the numerical kernels run: compiled, or as their interpreted twins.

Every kernel is a numba dispatcher made by :func:`jit`, compiled with ``cache=True``
(machine code is reused from the cache on the next run), ``error_model="numpy"`` (a
division by zero gives inf/nan, which the kernels check for) and ``nogil``.

Each kernel module also has an **interpreted twin**: a second module object executed
from the same source, in which :func:`jit` returns the plain Python function (or the
``py_func`` given for kernels built on numba intrinsics), and whose imports of other
kernel modules get their twins. The answers are the same (the same operations in the
same order; ``tests/test_coldstart.py`` checks fits and solves against the compiled
kernels), at a fraction of the speed: right for one fit or one model's path, wrong for
batches. The twins are separate objects: nothing in a compiled module is ever swapped,
so a kernel compiled at any moment sees only compiled kernels, and code running
interpreted sees only Python functions. There is no mix, whatever the timing.

Python code that calls a kernel writes ``kernels(module).name(...)``: inside
``with interpreted(family):`` (a context variable, so per thread and per task) that is
the twin's function, otherwise the dispatcher. Constants may be read from either.

Families group the kernel modules whose compile the cold-start policy
(:mod:`condyle._coldstart`) tracks together; their source files make the hash of the
family's marker file, written once every kernel of the family is in the cache
(:func:`mark_ready`). This module imports nothing from condyle.
"""

from __future__ import annotations

import builtins
import contextlib
import contextvars
import hashlib
import importlib.util
import os
import sys
import threading
import types
from pathlib import Path

import numba

__all__ = [
    "FAMILIES",
    "cache_dir",
    "interpreted",
    "jit",
    "kernel_family",
    "kernels",
    "kernels_ready",
    "mark_ready",
    "mode",
]

_SOLVER_FILES = (
    "solver/_solver_base.py",
    "solver/_solver_eval.py",
    "solver/_continuation.py",
    "solver/_solver_newton.py",
    "solver/_solver_loads.py",
    "solver/_kernels.py",
)
FAMILIES = {
    # family: (kernel modules (relative to the package), what it is, for the messages)
    "fitting": (
        (
            "geometry/_ellipse_kernels.py",
            "fitting/_fit_base.py",
            "fitting/_fit_conic.py",
            "fitting/_fit_sampson.py",
            "fitting/_fit_geometric.py",
            "fitting/_fit_summary.py",
            "fitting/_fit_inliers.py",
            "fitting/_fit_subsets.py",
            "fitting/_fit_bounded.py",
            "fitting/_fit_stages.py",
            "fitting/_fit_robust.py",
            "fitting/_fit_polish.py",
            "fitting/_fit_one.py",
            "fitting/_kernels.py",
        ),
        "ellipse fitting",
    ),
    "solver": (_SOLVER_FILES, "paper-mode knee solver"),
    "sliding": (
        (
            # the ligament knee's kernels call the paper mode's (they are its base)
            *_SOLVER_FILES,
            "solver/_wrap_paths.py",
            "solver/_wrap.py",
            "solver/_linalg.py",
            "solver/_patella_layout.py",
            "solver/_patella_contact.py",
            "solver/_patella.py",
            "solver/_meniscus.py",
            "geometry/bspline.py",
            "solver/_sliding_layout.py",
            "solver/_sliding_elements.py",
            "solver/_sliding_contact.py",
            "solver/_sliding_potential.py",
            "solver/_sliding_newton.py",
            "solver/_sliding.py",
        ),
        "ligament-knee solver",
    ),
}
# the kernel modules, each in the family whose mode decides which of its two copies
# (compiled or interpreted) a caller gets; dependencies come first
KERNEL_FAMILY = {
    "condyle.geometry._ellipse_kernels": "fitting",
    "condyle.fitting._fit_base": "fitting",
    "condyle.fitting._fit_conic": "fitting",
    "condyle.fitting._fit_sampson": "fitting",
    "condyle.fitting._fit_geometric": "fitting",
    "condyle.fitting._fit_summary": "fitting",
    "condyle.fitting._fit_inliers": "fitting",
    "condyle.fitting._fit_subsets": "fitting",
    "condyle.fitting._fit_bounded": "fitting",
    "condyle.fitting._fit_stages": "fitting",
    "condyle.fitting._fit_robust": "fitting",
    "condyle.fitting._fit_polish": "fitting",
    "condyle.fitting._fit_one": "fitting",
    "condyle.fitting._kernels": "fitting",
    "condyle.solver._solver_base": "solver",
    "condyle.solver._solver_eval": "solver",
    "condyle.solver._continuation": "solver",
    "condyle.solver._solver_newton": "solver",
    "condyle.solver._solver_loads": "solver",
    "condyle.solver._kernels": "solver",
    "condyle.solver._wrap_paths": "sliding",
    "condyle.solver._wrap": "sliding",
    "condyle.solver._linalg": "sliding",
    "condyle.solver._patella_layout": "sliding",
    "condyle.solver._patella_contact": "sliding",
    "condyle.solver._patella": "sliding",
    "condyle.solver._meniscus": "sliding",
    "condyle.geometry.bspline": "sliding",
    "condyle.solver._sliding_layout": "sliding",
    "condyle.solver._sliding_elements": "sliding",
    "condyle.solver._sliding_contact": "sliding",
    "condyle.solver._sliding_potential": "sliding",
    "condyle.solver._sliding_newton": "sliding",
    "condyle.solver._sliding": "sliding",
}

_INTERPRETED: contextvars.ContextVar[frozenset[str]] = contextvars.ContextVar(
    "condyle_interpreted_families", default=frozenset()
)


def _options(kwargs: dict) -> dict:
    options = {"cache": True, "nogil": True, "error_model": "numpy"}
    options.update(kwargs)
    return options


def jit(func=None, *, py_func=None, **kwargs):
    """A numba dispatcher with the project's settings (``@jit``, ``@jit(inline=...)``,
    ``jit(f)``). ``py_func`` is the function the interpreted twin uses in its place,
    for kernels built on numba intrinsics that have no Python meaning. Under numba's
    own switch ``NUMBA_DISABLE_JIT=1`` every kernel is its Python function, as in the
    twins (the mutation tests run so: a changed kernel costs no compile)."""

    def make(f):
        if numba.config.DISABLE_JIT:
            return py_func if py_func is not None else f
        return numba.njit(**_options(kwargs))(f)

    return make if func is None else make(func)


def _twin_jit(func=None, *, py_func=None, **kwargs):
    """:func:`jit` as the interpreted twins see it: the Python function itself."""

    def make(f):
        return py_func if py_func is not None else f

    return make if func is None else make(func)


# ------------------------------------------------------------------ the twins
_TWINS: dict[str, types.ModuleType] = {}
_TWIN_LOCK = threading.RLock()


def _twin_import(name, globals=None, locals=None, fromlist=(), level=0):
    """``__import__`` inside a twin: kernel modules (and ``jit``) resolve to the twins'."""
    if level == 0 and name in KERNEL_FAMILY:
        twin = _twin(name)
        return twin if fromlist else builtins.__import__(name, globals, locals, (), 0)
    if level == 0 and name == __name__:
        return types.SimpleNamespace(jit=_twin_jit)
    mod = builtins.__import__(name, globals, locals, fromlist, level)
    if level == 0 and fromlist:
        subs = {f: f"{name}.{f}" for f in fromlist if f"{name}.{f}" in KERNEL_FAMILY}
        if subs:
            view = types.SimpleNamespace(**{f: getattr(mod, f) for f in fromlist})
            for f, full in subs.items():
                setattr(view, f, _twin(full))
            return view
    return mod


def _twin(name: str) -> types.ModuleType:
    """The interpreted twin of kernel module ``name`` (built once, on first use)."""
    twin = _TWINS.get(name)
    if twin is not None:
        return twin
    with _TWIN_LOCK:
        if name in _TWINS:
            return _TWINS[name]
        real = sys.modules.get(name) or importlib.import_module(name)
        spec = real.__spec__
        code = spec.loader.get_code(name)  # the same source (and .pyc) as the module
        twin = types.ModuleType(name, real.__doc__)
        twin.__file__ = real.__file__
        twin.__package__ = real.__package__
        twin.__dict__["__condyle_twin__"] = True
        twin.__builtins__ = {**vars(builtins), "__import__": _twin_import}
        exec(code, twin.__dict__)
        _TWINS[name] = twin
        return twin


def kernel_family(module: types.ModuleType | str) -> str:
    """The family of a kernel module (or of its name)."""
    name = module if isinstance(module, str) else module.__name__
    try:
        return KERNEL_FAMILY[name]
    except KeyError:
        raise ValueError(f"{name!r} is not a condyle kernel module") from None


def kernels(module: types.ModuleType) -> types.ModuleType:
    """``module`` itself (compiled), or its interpreted twin when its family runs
    interpreted in this context (:func:`interpreted`)."""
    if KERNEL_FAMILY[module.__name__] in _INTERPRETED.get():
        return _twin(module.__name__)
    return module


def mode(family: str = "fitting") -> str:
    """``"compiled"`` or ``"interpreted"`` for a kernel family, in this context."""
    if family not in FAMILIES:
        raise ValueError(f"unknown kernel family {family!r}")
    return "interpreted" if family in _INTERPRETED.get() else "compiled"


@contextlib.contextmanager
def interpreted(families=tuple(FAMILIES), on: bool = True):
    """Inside the block, :func:`kernels` gives the interpreted twins of the kernel
    modules of ``families`` (a name or names); ``on=False`` changes nothing. Nothing
    is swapped: the compiled modules are untouched, and other threads and tasks keep
    their own mode."""
    fams = (families,) if isinstance(families, str) else tuple(families)
    for f in fams:
        mode(f)  # an unknown family is refused
    if not on or not fams:
        yield
        return
    token = _INTERPRETED.set(_INTERPRETED.get() | frozenset(fams))
    try:
        yield
    finally:
        _INTERPRETED.reset(token)


# ------------------------------------------------------------------ the markers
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


def source_stamp(family: str) -> Path:
    """The stamp of the sources a process last imported this family's kernels from
    (written at import, compiled or not): a later import of other sources finds it and
    purges, even when no warm-up ever wrote a marker (:func:`purge_stale`)."""
    return cache_dir() / f"condyle-kernels-{family}-{_source_hash(family)}.source"


def lock_path(family: str) -> Path:
    """The lock file of a compile of ``family`` under way (holds the compiler's pid)."""
    return cache_dir() / f"condyle-kernels-{family}-{_source_hash(family)}.compiling"


def kernels_ready(family: str) -> bool:
    """True when the warm-up compiled every kernel of ``family`` into the cache."""
    try:
        return marker(family).is_file()
    except OSError:
        return False


def mark_ready(family: str) -> None:
    """Record that the cache holds every kernel of ``family`` (the warm-up calls it).
    Under ``NUMBA_DISABLE_JIT`` nothing was compiled, and nothing is recorded."""
    if numba.config.DISABLE_JIT:
        return
    m = marker(family)
    m.parent.mkdir(parents=True, exist_ok=True)
    m.write_text("compiled\n")


def _stems(family: str) -> set[str]:
    return {Path(rel).stem for rel in FAMILIES[family][0]}


def purge_stale(family: str) -> bool:
    """Remove the cached kernels of ``family`` when its sources changed since they were
    compiled (a marker or source stamp of another source hash, and neither of this
    one). Numba checks each cached function against its own file only; a kernel that
    calls into another file of the family, or reads its constants, would otherwise run
    the old code of that file. The stamps, written at every import, cover kernels
    compiled lazily, where no warm-up wrote a marker. Families sharing a module lose
    their markers and stamps too (their next use compiles). True when it purged."""
    root = Path(__file__).resolve().parent
    d = cache_dir()
    try:
        if marker(family).is_file() or source_stamp(family).is_file():
            return False
        stale = [
            *d.glob(f"condyle-kernels-{family}-*.ready"),
            *d.glob(f"condyle-kernels-{family}-*.source"),
        ]
    except OSError:
        return False
    if not stale:
        return False
    stems = _stems(family)
    dirs = [d] if os.environ.get("NUMBA_CACHE_DIR") else []
    dirs += [(root / rel).parent / "__pycache__" for rel in FAMILIES[family][0]]
    for base in dict.fromkeys(dirs):
        files = (
            base.rglob("*.nb[ic]")
            if base == d and dirs[0] == d
            else base.glob("*.nb[ic]")
        )
        for f in files:
            if f.name.split(".")[0] in stems:
                with contextlib.suppress(OSError):
                    f.unlink()
    for other in FAMILIES:
        if other == family or _stems(other) & stems:
            for m in (
                *d.glob(f"condyle-kernels-{other}-*.ready"),
                *d.glob(f"condyle-kernels-{other}-*.source"),
            ):
                with contextlib.suppress(OSError):
                    m.unlink()
    return True


def stamp_sources(family: str) -> None:
    """Write this family's :func:`source_stamp` (nothing on a read-only cache)."""
    with contextlib.suppress(OSError):
        p = source_stamp(family)
        if not p.is_file():
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text("imported\n")


for _family in FAMILIES:
    purge_stale(_family)
for _family in FAMILIES:
    stamp_sources(_family)
