"""The ``gfimu`` command line.

Each sub-command lives in its own module with ``add_parser(subparsers)``; the parser sets
``func`` to the function that runs it. :func:`main` is the one place errors are reported: a
single line ``gfimu: error: ...`` on stderr and

* exit status 2 for a usage error: a malformed command line, or an option value, input file or
  output name that gfimu refuses (:class:`gfimu.GfimuError`);
* exit status 1 when the run itself fails: an output that cannot be written (refused names
  aside: a missing directory or a wrong suffix is found before any work, exit 2), memory
  exhausted, an internal error; a reproduction that does not match the paper also exits with 1;
* exit status 130 on Ctrl-C.

No traceback is printed unless ``--debug`` is given (anywhere on the command line).
"""

from __future__ import annotations

import argparse
import sys
import traceback
from collections.abc import Sequence

from gfimu import __version__
from gfimu._core import GfimuError
from gfimu._files import WriteError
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
from gfimu.cli._common import ArgumentParser, UsageError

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
    parser = ArgumentParser(
        prog="gfimu",
        description="Gyro-free / gyro-reduced IMU toolkit: placement indices, simulation, estimation.",
    )
    parser.add_argument("--version", action="version", version=f"gfimu {__version__}")
    parser.add_argument("--debug", action="store_true", help="on an error, print the Python traceback")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMANDS:
        module.add_parser(sub)
    for p in _parsers(parser):
        if p is not parser:
            p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    return parser


def _parsers(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    """``parser`` and every sub-parser below it."""
    out = [parser]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in dict.fromkeys(action.choices.values()):
                out.extend(_parsers(child))
    return out


def _one_line(text: object) -> str:
    return " ".join(str(text).split()) or "(no message)"


def _fail(message: str, status: int, debug: bool) -> int:
    if debug:
        traceback.print_exc()
    print(f"gfimu: error: {_one_line(message)}", file=sys.stderr)
    return status


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (see the module docs)."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args_list[: args_list.index("--") if "--" in args_list else None]
    try:
        args = build_parser().parse_args(args_list)
        return int(args.func(args) or 0)
    except UsageError as exc:
        return _fail(str(exc), 2, debug)
    except WriteError as exc:
        return _fail(str(exc), 1, debug)
    except GfimuError as exc:
        message = _one_line(exc)
        return _fail(message, 1 if message.startswith("internal error") else 2, debug)
    except BrokenPipeError:  # e.g. `gfimu presets | head`
        _silence_stdout()
        return 0
    except KeyboardInterrupt:
        return _fail("interrupted", 130, debug)
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        return _fail(f"{where}{exc.strerror or exc}", 1, debug)
    except MemoryError:
        return _fail("out of memory (try smaller sizes)", 1, debug)
    except SystemExit:
        raise
    except BaseException as exc:
        hint = "" if debug else " (run with --debug for the traceback)"
        return _fail(f"internal error: {type(exc).__name__}: {exc}{hint}", 1, debug)


def _silence_stdout() -> None:
    """After a broken pipe, stop Python from complaining when it flushes stdout at exit."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
