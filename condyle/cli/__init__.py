"""The ``condyle`` command: a thin argparse layer over the library.

One module per command group (``fit``, ``extract``, ``model``, ``solve``, ``study``, ``run`` and
``calibrate``, ``limb``, ``demo``); each command parses its arguments, calls the library
function of the same name, prints a summary and sets the exit code. Logging is
configured here only.
"""

from __future__ import annotations

import argparse
import logging
import sys

from condyle.cli._common import EXIT_INPUT, EXIT_OK, EXIT_USAGE, CliError, verbose_parent

__all__ = ["build_parser", "main"]

EPILOG = """exit codes:
  0  success
  1  failed input: a missing or malformed file, bad geometry, an input the
     library refuses (the message names it)
  2  usage error: unknown command or option, a malformed argument
  3  --strict: the command ran, but some results failed (a fit, frames, cases)

-v / --verbose (before or after the command) logs what each stage does."""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every command (imports no numerical library)."""
    from condyle import __version__
    from condyle.cli import (
        demo,
        examples,
        export,
        extract,
        fit,
        limb,
        model,
        paper,
        solve,
        study,
        warmup,
    )

    parser = argparse.ArgumentParser(
        prog="condyle",
        description="Knee condyle-contact kinematics: ellipse fits, knee solver, studies.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"condyle {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log each stage")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    parent = verbose_parent()
    for module in (
        fit,
        extract,
        model,
        solve,
        study,
        paper,
        limb,
        export,
        demo,
        examples,
        warmup,
    ):
        module.add_parsers(sub, parent)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``condyle`` console command; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help/--version (0) or a usage error (2)
        return EXIT_OK if exc.code in (0, None) else EXIT_USAGE
    level = logging.INFO if getattr(args, "verbose", False) else logging.WARNING
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("condyle").setLevel(level)  # also when a handler already exists
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        return int(args.func(args))
    except CliError as exc:
        print(f"condyle {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except ImportError as exc:  # an optional extra that is not installed
        print(f"condyle {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_INPUT


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
