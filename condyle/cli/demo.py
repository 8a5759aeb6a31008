"""``condyle demo``: :func:`condyle.demo.run_demo` on a shipped femur."""

from __future__ import annotations

import argparse
from pathlib import Path

from condyle.cli._common import inputs, kernels


def add_parsers(sub, parent) -> None:
    p = sub.add_parser(
        "demo", parents=[parent], help="fit the condyle profiles of a shipped femur mesh"
    )
    p.add_argument("--out", default="results/demo", help="output folder")
    p.add_argument("--mesh", default=None, help="femur mesh (default: the shipped knee)")
    p.set_defaults(func=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    from condyle.demo import run_demo

    with inputs(), kernels("demo", "fitting", small=True):
        out = run_demo(Path(args.out), mesh=Path(args.mesh) if args.mesh else None)
    for line in out["summary"]:
        print(line)
    print(f"wrote {out['figure']} and {out['json']}")
    return 0
