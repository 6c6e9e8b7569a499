"""``gfimu indices``: placement indices of a preset or a layout file."""

from __future__ import annotations

import argparse

from gfimu.cli._common import (
    add_layout_arguments,
    fmt,
    load_layout,
    print_json,
    resolve_gyro,
    table,
)
from gfimu.cli.kf_option import add_kf_arguments, kf_report
from gfimu.indices import hanson_indices, indices


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "indices",
        help="DOPs, condition number and rank of a layout (extended and Hanson's)",
        description="Extended placement indices of Son, Han & Hwang (2026) and Hanson's (2005).",
    )
    add_layout_arguments(p)
    p.add_argument("--json", action="store_true", help="print JSON")
    add_kf_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    lay = load_layout(args.layout, args.l)
    gyro = resolve_gyro(args.gyro, lay)
    ix = indices(lay, gyro_axes=gyro)
    hx = hanson_indices(lay)
    kf = kf_report(args, lay, gyro)
    if args.json:
        out = {"layout": args.layout, "n": lay.n, "indices": ix.as_dict(), "hanson": hx.as_dict()}
        if kf is not None:
            out["kf_index"] = kf[0]
        print_json(out)
        return 0
    title = f" - {lay.title}" if lay.title else ""
    print(f"{args.layout}{title}")
    print(f"N = {lay.n} accelerometers, gyro axes: {gyro or 'none (GF-IMU)'}\n")
    rows = [
        [
            "extended (H)",
            fmt(ix.wdot_dop),
            fmt(ix.sq1_dop),
            fmt(ix.sq2_dop),
            fmt(ix.f_dop),
            fmt(ix.cond, 2),
            f"{ix.rank}/{len(ix.variables)}",
        ],
        ["Hanson (J)", fmt(hx.wdot_dop), "", "", fmt(hx.f_dop), fmt(hx.cond, 2), f"{hx.rank}/6"],
    ]
    print(table(["index", "wdot_dop", "sq1_dop", "sq2_dop", "f_dop", "cond", "rank"], rows))
    print("\nper-variable std for unit accelerometer noise (multiply by the noise std):")
    rows = [
        [v, fmt(float(s), 4), "yes" if ok else "no"]
        for v, s, ok in zip(ix.variables, ix.std, ix.identifiable, strict=True)
    ]
    print(table(["variable", "std", "identifiable"], rows))
    if kf is not None:
        print("\n" + kf[1])
    return 0
