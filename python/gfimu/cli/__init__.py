"""The ``gfimu`` command line.

Each sub-command lives in its own module with ``add_parser(subparsers)``; the parser sets
``func`` to the function that runs it. Errors from invalid input exit with status 2 and a
one-line message; a reproduction that does not match the paper exits with status 1.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from gfimu import __version__
from gfimu._core import GfimuError
from gfimu.cli import analyze as _analyze
from gfimu.cli import compare as _compare
from gfimu.cli import estimate as _estimate
from gfimu.cli import indices as _indices
from gfimu.cli import optimize as _optimize
from gfimu.cli import plot as _plot
from gfimu.cli import presets as _presets
from gfimu.cli import reproduce as _reproduce
from gfimu.cli import simulate as _simulate
from gfimu.cli import sweep as _sweep

#: The sub-command modules, in the order ``gfimu --help`` lists them.
COMMANDS = [
    _presets,
    _indices,
    _reproduce,
    _analyze,
    _optimize,
    _sweep,
    _compare,
    _simulate,
    _estimate,
    _plot,
]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command."""
    parser = argparse.ArgumentParser(
        prog="gfimu",
        description="Gyro-free / gyro-reduced IMU toolkit: placement indices, simulation, estimation.",
    )
    parser.add_argument("--version", action="version", version=f"gfimu {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMANDS:
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except GfimuError as exc:
        print(f"gfimu: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `gfimu presets | head`
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
