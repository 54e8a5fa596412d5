"""The ``shearjam`` command line: one sub-command per module in this package."""

from __future__ import annotations

import argparse
import importlib
import sys

from shearjam._version import __version__
from shearjam.errors import ShearjamError

#: Sub-command modules; each defines ``register(subparsers)`` that sets ``func(args) -> int``.
COMMANDS = ("run", "sweep", "analyze", "plot", "exponents", "demo", "snapshot", "store")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="shearjam",
        description="Sheared frictionless grains near jamming: simulate, sweep, analyse, plot.",
    )
    parser.add_argument("--version", action="version", version=f"shearjam {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except ShearjamError as exc:
        print(f"shearjam {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"shearjam {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
