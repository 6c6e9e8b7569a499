"""Invocations of every ``gfimu`` sub-command, shared by the CLI tests."""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from pathlib import Path

from gfimu.cli import build_parser
from gfimu.cli._common import VectorAction

#: A small valid invocation of each sub-command ("{tmp}" is a scratch directory, "{sim}" a
#: simulation file in it), quick to run.
BASE: dict[tuple[str, ...], list[str]] = {
    ("presets",): [],
    ("indices",): ["tan2001", "--kf-omega", "1", "2", "3"],
    ("reproduce",): ["table2"],
    ("analyze",): ["son2026_fig6"],
    ("optimize",): ["--n", "3", "--budget", "300"],
    ("sweep", "lever"): ["edwan2011", "--steps", "3", "--executor", "serial"],
    ("sweep", "random"): ["--n", "3", "--count", "200", "--executor", "serial"],
    ("sweep", "tolerance"): [
        "tan2001",
        "--position-sd",
        "0.001",
        "--direction-sd",
        "0.01",
        "--samples",
        "20",
        "--executor",
        "serial",
    ],
    ("compare",): ["son2026_fig6", "--duration", "0.3"],
    ("simulate",): ["tan2001", "--duration", "0.5", "-o", "{tmp}/s.npz"],
    ("estimate",): ["{sim}"],
    ("plot", "layout"): ["tan2001", "-o", "{tmp}/l.png"],
    ("plot", "errors"): ["tan2001", "--duration", "0.5", "-o", "{tmp}/e.png"],
}


def subparsers(
    parser: argparse.ArgumentParser | None = None, path: tuple[str, ...] = ()
) -> Iterator[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    """Every leaf sub-command: (its words, its parser)."""
    parser = parser or build_parser()
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs and path:
        yield path, parser
    for action in subs:
        for name, child in action.choices.items():
            yield from subparsers(child, (*path, name))


def expand(argv: list[str], tmp: Path, sim: Path | None = None) -> list[str]:
    return [a.replace("{tmp}", str(tmp)).replace("{sim}", str(sim)) for a in argv]


def options(parser: argparse.ArgumentParser) -> Iterator[argparse.Action]:
    """The optional arguments that take values (no flags, help or hidden aliases)."""
    for a in parser._actions:
        if a.option_strings and a.nargs != 0 and a.help != argparse.SUPPRESS:
            yield a


def is_vector(action: argparse.Action) -> bool:
    return isinstance(action, VectorAction)
