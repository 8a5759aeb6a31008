"""One place that decides how compiled kernels are built.

Every kernel in condyle is compiled with ``cache=True`` so that a command-line run loads
machine code from ``__pycache__`` instead of compiling on every start (the cold start is
paid once per installation; ``benchmarks/fitting.py`` reports both).
``error_model="numpy"`` makes a division by zero give inf/nan instead of raising, which
is what the kernels check for explicitly; ``nogil`` lets threads share a process.
"""

from __future__ import annotations

import numba

__all__ = ["jit"]


def jit(func=None, **kwargs):
    """Compile ``func`` with the project's kernel settings (cached, numpy error model)."""
    options = {"cache": True, "nogil": True, "error_model": "numpy"}
    options.update(kwargs)
    if func is None:
        return lambda f: numba.njit(**options)(f)
    return numba.njit(**options)(func)
