"""``gfimu analyze``: which equations a layout gives and whether a Kalman filter can use them."""

from __future__ import annotations

import argparse

from gfimu.analysis import analyze
from gfimu.cli._common import add_layout_arguments, load_layout, print_json, resolve_gyro


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "analyze",
        help="differential/algebraic equations of a layout and whether a Kalman filter can estimate w",
        description="The Section 2 analysis of Son, Han & Hwang (2026): identifiable variables, "
        "differential equations (process model), algebraic equations (measurement model), per axis.",
    )
    add_layout_arguments(p)
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    lay = load_layout(args.layout, args.l)
    rep = analyze(lay, gyro_axes=resolve_gyro(args.gyro, lay))
    if args.json:
        print_json({"layout": args.layout, **rep.as_dict()})
    else:
        print(rep)
    return 0
