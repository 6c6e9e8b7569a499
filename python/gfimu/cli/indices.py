"""``gfimu indices``: placement indices of a preset or a layout file."""

from __future__ import annotations

import argparse

from gfimu.cli._common import (
    ABSENT_NOTE,
    add_layout_arguments,
    fmt,
    fmt_dop,
    load_layout,
    print_json,
    resolve_gyro,
    say,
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
    say(f"{args.layout}{title}")
    print(f"N = {lay.n} accelerometers, gyro axes: {gyro or 'none (GF-IMU)'}\n")
    dops = [ix.wdot_dop, ix.sq1_dop, ix.sq2_dop, ix.f_dop]
    rows = [
        ["extended (H)", *(fmt_dop(v) for v in dops), fmt(ix.cond, 2), f"{ix.rank}/{len(ix.variables)}"],
        ["Hanson (J)", fmt_dop(hx.wdot_dop), "", "", fmt_dop(hx.f_dop), fmt(hx.cond, 2), f"{hx.rank}/6"],
    ]
    print(table(["index", "wdot_dop", "sq1_dop", "sq2_dop", "f_dop", "cond", "rank"], rows))
    if any(fmt_dop(v) == "-" for v in dops):
        print(ABSENT_NOTE)
    print("\nper-variable std for unit accelerometer noise (multiply by the noise std):")
    rows = [
        [v, fmt(float(s), 4) if s > 0 else "-", "yes" if ok else "no"]
        for v, s, ok in zip(ix.variables, ix.std, ix.identifiable, strict=True)
    ]
    print(table(["variable", "std", "identifiable"], rows))
    notes = []
    if any(s == 0 for s in ix.std):
        notes.append("-: no sensor sees the variable (its column of H is zero).")
    if not all(ix.identifiable[ix.std > 0]):
        notes.append(
            "no: the layout does not determine the variable on its own; its std is that of the "
            "minimum-norm solution (the diagonal of pinv(H^T H), which the DOPs sum)."
        )
    for note in notes:
        say(note, indent="    ")
    if kf is not None:
        print("\n" + kf[1])
    return 0
