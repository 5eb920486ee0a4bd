"""The ``phalanx`` command line.

    phalanx run paper                  # the seed paper's section IV simulation
    phalanx run FILE.toml --out DIR    # any scenario file
    phalanx scenarios                  # the built-in scenarios
    phalanx check FILE.toml            # validate a scenario without running it

Each group of commands lives in its own module of this package and exposes
``register(subparsers)``, which adds its sub-commands with ``set_defaults(func=...)``.

Bad input prints one line on stderr and exits with code 2; no traceback, no output folder.
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["main", "build_parser", "number"]

#: Modules of this package that register sub-commands, in the order of ``phalanx --help``.
COMMAND_MODULES = ("scenario",)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr and exit code 2."""

    def error(self, message):
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def number(text: str) -> float:
    """argparse type: a float, with a one-line error otherwise."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def build_parser() -> argparse.ArgumentParser:
    from importlib import import_module

    from .. import __version__

    parser = _Parser(prog="phalanx", description="Leader-follower formation control of "
                     "non-holonomic mobile robots by virtual-robot tracking.")
    parser.add_argument("--version", action="version", version=f"phalanx {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv=None) -> int:
    """Entry point of the ``phalanx`` console script; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, OSError) as exc:
        message = " ".join(str(exc).split()) or type(exc).__name__
        sys.stderr.write(f"phalanx: error: {message}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("phalanx: interrupted\n")
        return 130
