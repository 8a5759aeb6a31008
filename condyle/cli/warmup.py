"""``condyle warmup``: compile every numerical kernel ahead of use (cluster images, CI)."""

from __future__ import annotations

import argparse


def add_parsers(sub, parent) -> None:
    p = sub.add_parser(
        "warmup",
        parents=[parent],
        help="compile the numerical kernels now (once per installation)",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=2,
        help="kernel families compiled at once, one process each (default 2)",
    )
    p.set_defaults(func=warmup)


def warmup(args: argparse.Namespace) -> int:
    import sys
    import time

    from condyle import _coldstart, _numba

    todo = _coldstart.cold_families(_numba.FAMILIES)
    if not todo:
        print(f"all kernels are compiled (cache: {_numba.cache_dir()})")
        return 0
    names = ", ".join(_numba.FAMILIES[f][1] for f in todo)
    sys.stderr.write(f"condyle warmup: compiling the {names} kernels (once)\n")
    t0 = time.perf_counter()
    _coldstart.compile_families(todo, jobs=args.jobs)
    print(f"compiled {len(todo)} kernel families in {time.perf_counter() - t0:.1f} s")
    return 0
