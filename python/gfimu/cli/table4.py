"""``gfimu reproduce table4``: Table 4 of Son, Han & Hwang (2026) beside its reproduction by
:func:`gfimu.paper.reproduce_table4`."""

from __future__ import annotations

import math

from gfimu import paper, presets
from gfimu.cli._common import say, table
from gfimu.model import VARIABLES
from gfimu.paper import TABLE4_DURATION as DURATION
from gfimu.paper import TABLE4_FS as FS
from gfimu.paper import TABLE4_REL_TOL as REL_TOL


def _fmt(v: float) -> str:
    """A predicted or simulated std; "-" for a variable no sensor sees (exactly 0: the minimum-norm
    estimate leaves it at 0, so its error is that of the truth, not an accuracy)."""
    return "-" if v == 0.0 else f"{v:.7f}"


def table4(seed: int = 0) -> int:
    """Print Table 4 beside gfimu's reproduction; 1 if an entry disagrees."""
    sd, entries = paper.reproduce_table4(seed)
    say("Table 4 of Son, Han & Hwang (2026): std of the least-squares error of the 12 variables")
    say(
        f"Fig. 11 layouts (l = 1 m), stationary {DURATION:g} s at {FS:g} Hz, RBA-500 VRW only "
        f"(sd {sd:.4e} m/s^2 per sample), pinv(H) per sample, seed {seed}."
    )
    say(
        "Each cell: paper / index prediction (per-axis DOP x sd) / simulated. Units m/s^2, rad/s^2, "
        "rad^2/s^2."
    )
    bad = []
    by = {(e.layout, e.variable): e for e in entries}
    names = list(presets.FIG11)
    for pair in (names[:2], names[2:]):
        headers = ["variable"] + [f"11{paper.FIG11_PANEL[n]} {n}" for n in pair]
        rows = []
        for v in VARIABLES:
            row = [v]
            for name in pair:
                e = by[(name, v)]
                ok = e.agrees(e.predicted) and e.agrees(e.simulated) and e.simulated_matches_prediction()
                row.append(f"{e.printed} / {_fmt(e.predicted)} / {_fmt(e.simulated)}{'' if ok else ' !'}")
                if not ok:
                    bad.append(
                        f"Fig. 11{paper.FIG11_PANEL[name]} {v}: paper {e.printed}, predicted "
                        f"{_fmt(e.predicted)}, simulated {_fmt(e.simulated)}"
                    )
            rows.append(row)
        print()
        print(table(headers, rows))
    if any(e.predicted == 0.0 for e in entries):
        say(
            "-: no sensor sees the variable (its column of H is zero, so least squares does not "
            "estimate it), which the paper prints as 0.",
            indent="    ",
        )
    worst = max(abs(e.simulated / e.predicted - 1.0) for e in entries if e.predicted > 0)
    fine = [e for e in entries if (paper.decimals(e.printed) or 0) >= 6]
    off = max(abs(e.predicted / e.printed_value - 1.0) for e in fine)
    print()
    say(
        f"Simulated vs predicted: worst {100 * worst:.1f} % (sampling spread of a "
        f"{int(DURATION * FS)}-sample std: {100 / math.sqrt(2 * DURATION * FS):.2f} % sd)."
    )
    rounds = all(
        round(e.predicted, paper.decimals(e.printed) or 0) == e.printed_value
        for e in entries
        if e not in fine
    )
    say(
        f"Predicted vs printed: the 1-2 digit entries {'all round' if rounds else 'do NOT all round'} to the "
        f"printed value; the 4-digit entries of Fig. 11b (the paper's own 100 s sample) are within {100 * off:.1f} %."
    )
    say(
        "Fig. 11b has rank 6: wdot_i and a cross product enter only as their sum, so the minimum-norm "
        "solution splits it, and its error is what the paper prints for both."
    )
    if bad:
        print()
        say(f"MISMATCH (beyond the printed rounding and {100 * REL_TOL:.2f} %):")
        print("  " + "\n  ".join(bad))
        return 1
    print()
    say(
        f"All {len(entries)} entries agree with the paper (to its printed digits and the {100 * REL_TOL:.2f} % "
        "sampling margin) and with the index prediction."
    )
    return 0
