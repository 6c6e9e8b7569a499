"""``gfimu reproduce``: the paper's tables next to gfimu's numbers."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from gfimu import paper, presets
from gfimu.cli._common import fmt, fmt_dop, say, table
from gfimu.cli.table4 import table4
from gfimu.indices import hanson_indices, indices


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reproduce",
        help="print one of the paper's tables beside gfimu's result",
        description="Reproduce a table of Son, Han & Hwang (2026); exit status 1 if an entry differs.",
    )
    p.add_argument("table", choices=sorted(TABLES), help="which table")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    return TABLES[args.table]()


def table2() -> int:
    """Table 2 (DOPs and condition numbers of the Fig. 11 layouts, l = 1 m) with Hanson's indices."""
    say("Table 2 of Son, Han & Hwang (2026): DOP and condition number of the Fig. 11 layouts (l = 1 m)")
    print("Each cell: published / gfimu.\n")
    headers = ["layout", "wdot_dop", "sq1_dop", "sq2_dop", "f_dop", "cond"]
    rows, hanson_rows, bad = [], [], []
    absent = False
    for name in presets.FIG11:
        ix = indices(presets.get(name, l=1.0))
        hx = hanson_indices(presets.get(name, l=1.0))
        ours = [ix.wdot_dop, ix.sq1_dop, ix.sq2_dop, ix.f_dop, ix.cond]
        cells = []
        for col, printed, value in zip(headers[1:], paper.TABLE2[name], ours, strict=True):
            places = paper.decimals(printed)
            digits = 4 if places is None or printed == "0" else max(places, 2 if col == "cond" else 4)
            shown = fmt(value, digits) if col == "cond" else fmt_dop(value, digits)
            absent |= shown == "-"
            mark = "" if paper.matches(printed, value) else " !"
            if mark:
                bad.append(f"Fig. 11{paper.FIG11_PANEL[name]} {col}: paper {printed}, gfimu {shown}")
            cells.append(f"{printed} / {shown}{mark}")
        label = f"11{paper.FIG11_PANEL[name]} {name}"
        rows.append([label, *cells])
        hanson_rows.append(
            [label, str(ix.rank), fmt_dop(hx.wdot_dop), fmt_dop(hx.f_dop), fmt(hx.cond, 2), str(hx.rank)]
        )
    print(table(headers, rows))
    if absent:
        say(
            "-: no sensor sees the group (its columns of H are zero, so least squares does not estimate "
            "it), which the paper prints as 0.",
            indent="    ",
        )
    print("\nRank of H, and Hanson's indices (on J only, which ignore the quadratic terms):\n")
    print(table(["layout", "rank H", "Hanson wdot_dop", "f_dop", "cond", "rank J"], hanson_rows))
    a, b = (hanson_indices(presets.get(n)) for n in ("tan2001", "vaknin2016"))
    print()
    say(
        "Section 5: Hanson's index rates Figs. 11a and 11b alike "
        f"(wdot {fmt(a.wdot_dop)} vs {fmt(b.wdot_dop)}, cond {fmt(a.cond, 2)} vs {fmt(b.cond, 2)}), "
        "while the extended index shows that 11b's H has rank 6, not 9 (cond inf): its angular "
        "accelerations cannot be separated from the cross products."
    )
    if bad:
        print("\nMISMATCH:\n  " + "\n  ".join(bad))
        return 1
    print(f"\nAll {5 * len(presets.FIG11)} published entries reproduced to the printed digits.")
    return 0


#: Reproducible tables by name.
TABLES: dict[str, Callable[[], int]] = {"table2": table2, "table4": table4}
