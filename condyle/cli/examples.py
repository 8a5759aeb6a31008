"""``condyle examples``: the shipped studies and models, listed or copied out to edit."""

from __future__ import annotations

import argparse

from condyle.cli._common import inputs


def add_parsers(sub, parent) -> None:
    p = sub.add_parser(
        "examples",
        parents=[parent],
        help="list the shipped studies and models (usable by name), or copy one out",
    )
    esub = p.add_subparsers(dest="examples_command", metavar="ACTION")
    esub.add_parser("list", parents=[parent], help="list them (the default)")
    c = esub.add_parser("copy", parents=[parent], help="copy one to edit it")
    c.add_argument("name", help="a name from `condyle examples`")
    c.add_argument("--to", default=".", help="folder or file to write (default: here)")
    c.add_argument("--force", action="store_true", help="replace an existing file")
    p.set_defaults(func=run_examples)


def run_examples(args: argparse.Namespace) -> int:
    from condyle.examples import copy_example, examples

    if getattr(args, "examples_command", None) == "copy":
        with inputs(FileNotFoundError, FileExistsError):
            out = copy_example(args.name, args.to, force=args.force)
        print(f"wrote {out} (its paths to shipped files are absolute; edit and run it)")
        return 0
    with inputs(FileNotFoundError):
        items = examples()
    for kind, title in (("study", "studies"), ("model", "models")):
        print(f"{title}:")
        for e in items:
            if e.kind == kind:
                print(f"  {e.name:18s} {e.description}")
    print(
        "\nuse a name where a file goes (condyle run paper, condyle solve knee_a, "
        "condyle study run oat_small); `condyle examples copy NAME` copies one to edit"
    )
    return 0
