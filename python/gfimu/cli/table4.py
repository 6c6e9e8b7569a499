"""Table 4 of Son, Han & Hwang (2026): least-squares errors of the 12 variables, reproduced.

The procedure of the paper's Table 4: the four Fig. 11 layouts (l = 1 m), stationary for 100 s at
100 Hz, RBA-500 velocity random walk only (sd 1.2233e-3 m/s^2 per sample), snapshot least
squares with ``pinv(H)`` per sample, error = standard deviation over the run of
``estimate - truth`` per variable. Each entry is set beside the paper's printed value and the
index prediction ``sqrt(diag(pinv(H^T H))) * sd`` (the per-axis DOP times the noise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gfimu import paper, presets
from gfimu.cli._common import say, table
from gfimu.estimators import estimate_ls, ls_error_std
from gfimu.model import VARIABLES
from gfimu.noise import AccelNoise
from gfimu.sim import simulate
from gfimu.trajectories import stationary

FS = 100.0  # Hz
DURATION = 100.0  # s
#: Relative margin for "within a few percent": 4 standard deviations of the std of 10,000
#: Gaussian samples (1 / sqrt(2 n) = 0.71 %), i.e. 2.83 %. The paper's own values are such a
#: sample, and so is ours.
REL_TOL = 4.0 / math.sqrt(2.0 * FS * DURATION)


@dataclass(frozen=True)
class Entry:
    """One cell of Table 4."""

    layout: str
    variable: str
    printed: str
    predicted: float
    simulated: float

    @property
    def printed_value(self) -> float:
        return float(self.printed)

    def half_unit(self) -> float:
        """Half a unit in the last printed digit."""
        places = paper.decimals(self.printed) or 0
        return 0.5 * 10.0 ** (-(4 if self.printed == "0" else places))

    def agrees(self, value: float) -> bool:
        """``value`` matches the printed entry up to its rounding (half a unit in the last printed
        digit) and the sampling spread of a 100 s std (:data:`REL_TOL`)."""
        p = self.printed_value
        if p == 0.0:
            return abs(value) < self.half_unit()
        return abs(value - p) <= self.half_unit() + REL_TOL * p

    def simulated_matches_prediction(self) -> bool:
        """The simulated std is within :data:`REL_TOL` of the prediction (exactly 0 when it is 0)."""
        if self.predicted == 0.0:
            return self.simulated == 0.0
        return abs(self.simulated / self.predicted - 1.0) <= REL_TOL


def compute(seed: int = 0) -> tuple[float, list[Entry]]:
    """The white-noise sd and every entry of Table 4 (same seed, so the same noise, per layout)."""
    noise = AccelNoise.rba500(include_bias=False)
    sd = float(noise.white_sd(FS))
    entries = []
    for name in presets.FIG11:
        lay = presets.get(name, l=1.0)
        sim = simulate(lay, stationary(), FS, DURATION, noise, seed)
        err = estimate_ls(lay, sim.y) - sim.truth
        std = err.std(axis=0)
        pred = ls_error_std(lay, sd)
        for j, v in enumerate(VARIABLES):
            entries.append(Entry(name, v, paper.TABLE4[name][j], float(pred[j]), float(std[j])))
    return sd, entries


def _fmt(v: float) -> str:
    """A predicted or simulated std; "-" for a variable no sensor sees (exactly 0: the minimum-norm
    estimate leaves it at 0, so its error is that of the truth, not an accuracy)."""
    return "-" if v == 0.0 else f"{v:.7f}"


def table4(seed: int = 0) -> int:
    """Print Table 4 beside gfimu's reproduction; 1 if an entry disagrees."""
    sd, entries = compute(seed)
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


def summary_array(entries: list[Entry]) -> np.ndarray:
    """(4, 12, 3) array of (printed, predicted, simulated) per layout and variable."""
    return np.array(
        [
            [[e.printed_value, e.predicted, e.simulated] for e in entries[i * 12 : (i + 1) * 12]]
            for i in range(4)
        ]
    )
