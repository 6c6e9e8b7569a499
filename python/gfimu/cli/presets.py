"""``gfimu presets``: list the built-in layouts."""

from __future__ import annotations

import argparse

from gfimu import presets
from gfimu.cli._common import print_json, table


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "presets",
        help="list the built-in layouts",
        description="List the built-in layouts and their sources.",
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    infos = [presets.info(n) for n in presets.names()]
    if args.json:
        print_json([i.__dict__ for i in infos])
        return 0
    rows = [[i.name, str(i.n), i.gyro_axes or "-", i.figure, i.title] for i in infos]
    print(table(["preset", "N", "gyro", "figure", "layout"], rows, align_left=5))
    print("\nEvery preset takes a lever arm: `gfimu indices PRESET --l 0.05`.")
    return 0
