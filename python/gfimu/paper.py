"""Published numbers of Son, Han & Hwang (2026), and their reproduction.

Values are copied from the paper's tables as printed (Table 2: DOPs and condition numbers of
the Fig. 11 layouts at l = 1 m; Table 3: the RBA-500 accelerometer; Table 4: standard deviation
of the least-squares error of the 12 variables, stationary 100 s at 100 Hz).
:func:`reproduce_table4` runs the procedure of Table 4 (``gfimu reproduce table4`` prints it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gfimu import presets
from gfimu.estimators import estimate_ls, ls_error_std
from gfimu.model import VARIABLES
from gfimu.noise import AccelNoise
from gfimu.sim import simulate
from gfimu.trajectories import stationary

#: Table 2: (wdot_dop, sq1_dop, sq2_dop, f_dop, cond) per Fig. 11 layout, as printed.
TABLE2: dict[str, tuple[str, str, str, str, str]] = {
    "tan2001": ("1.2247", "2.1213", "0", "1.7321", "3.23"),
    "vaknin2016": ("0.6124", "0.6124", "0", "1", "inf"),
    "padgaonkar1975": ("1.7321", "1.7321", "0", "1.7321", "3.23"),
    "son2026_fig6": ("1.2247", "1.2247", "2.1213", "1.7321", "4.22"),
}

#: Fig. 11 panel letter of each preset.
FIG11_PANEL = {"tan2001": "a", "vaknin2016": "b", "padgaonkar1975": "c", "son2026_fig6": "d"}

#: Table 3: RBA-500 error specification.
RBA500_BIAS_MG = 1.0
RBA500_VRW_M_S_SQRT_H = 0.00734

#: Table 4: error (std over the run) of the 12 variables, per Fig. 11 layout, as printed.
TABLE4: dict[str, tuple[str, ...]] = {
    "tan2001": ("0.0009",) * 3 + ("0.0015",) * 3 + ("0",) * 3 + ("0.0012",) * 3,
    "vaknin2016": ("0.0004250", "0.0004281", "0.0004284") * 2
    + ("0",) * 3
    + ("0.0007041", "0.0007070", "0.0007222"),
    "padgaonkar1975": ("0.0012",) * 6 + ("0",) * 3 + ("0.0012",) * 3,
    "son2026_fig6": ("0.0009",) * 6 + ("0.0015",) * 3 + ("0.0012",) * 3,
}


def decimals(printed: str) -> int | None:
    """Number of decimals of a printed value ("1.2247" -> 4, "1" -> 0, "inf" -> None)."""
    if printed == "inf":
        return None
    return len(printed.split(".")[1]) if "." in printed else 0


def matches(printed: str, value: float | None) -> bool:
    """Whether ``value`` rounds to the printed entry (``inf`` matches only ``inf``).

    A printed "0" is matched by a value that rounds to 0 at 4 decimals, the precision of the
    table's other entries.
    """
    if value is None:
        return False
    if printed == "inf":
        return math.isinf(value)
    if not math.isfinite(value):
        return False
    places = decimals(printed)
    if printed == "0":
        places = 4
    return round(value, places) == round(float(printed), places)


# -- Table 4, reproduced ---------------------------------------------------------------------

#: Sample rate of Table 4, Hz.
TABLE4_FS = 100.0
#: Length of each Table 4 run, s.
TABLE4_DURATION = 100.0
#: Relative margin for "within a few percent": 4 standard deviations of the std of 10,000
#: Gaussian samples (1 / sqrt(2 n) = 0.71 %), i.e. 2.83 %. The paper's own values are such a
#: sample, and so is ours.
TABLE4_REL_TOL = 4.0 / math.sqrt(2.0 * TABLE4_FS * TABLE4_DURATION)


@dataclass(frozen=True)
class Table4Entry:
    """One cell of Table 4: the printed value, the index prediction and the simulated std."""

    layout: str
    variable: str
    printed: str
    predicted: float
    simulated: float

    @property
    def printed_value(self) -> float:
        """The printed entry as a number."""
        return float(self.printed)

    def half_unit(self) -> float:
        """Half a unit in the last printed digit."""
        places = decimals(self.printed) or 0
        return 0.5 * 10.0 ** (-(4 if self.printed == "0" else places))

    def agrees(self, value: float) -> bool:
        """``value`` matches the printed entry up to its rounding (half a unit in the last printed
        digit) and the sampling spread of a 100 s std (:data:`TABLE4_REL_TOL`)."""
        p = self.printed_value
        if p == 0.0:
            return abs(value) < self.half_unit()
        return abs(value - p) <= self.half_unit() + TABLE4_REL_TOL * p

    def simulated_matches_prediction(self) -> bool:
        """The simulated std is within :data:`TABLE4_REL_TOL` of the prediction (exactly 0 when it
        is 0)."""
        if self.predicted == 0.0:
            return self.simulated == 0.0
        return abs(self.simulated / self.predicted - 1.0) <= TABLE4_REL_TOL


def reproduce_table4(seed: int = 0) -> tuple[float, list[Table4Entry]]:
    """Table 4 by its procedure: the white-noise sd per sample and every entry.

    The four Fig. 11 layouts (l = 1 m), stationary for :data:`TABLE4_DURATION` s at
    :data:`TABLE4_FS` Hz, RBA-500 velocity random walk only (sd 1.2233e-3 m/s^2 per sample),
    snapshot least squares with ``pinv(H)`` per sample; the error of a variable is the standard
    deviation over the run of ``estimate - truth``. Each entry is set beside the paper's printed
    value and the index prediction ``sqrt(diag(pinv(H^T H))) * sd`` (the per-axis DOP times the
    noise, :func:`gfimu.ls_error_std`). Every layout is simulated with the same ``seed``, so with
    the same noise.

    Parameters
    ----------
    seed : int, default 0

    Returns
    -------
    sd : float
        The white-noise sd per sample, m/s^2.
    entries : list of Table4Entry
        48 entries: per layout of :data:`gfimu.presets.FIG11`, the 12 variables in order.
    """
    noise = AccelNoise.rba500(include_bias=False)
    sd = float(noise.white_sd(TABLE4_FS))
    entries = []
    for name in presets.FIG11:
        lay = presets.get(name, l=1.0)
        sim = simulate(lay, stationary(), TABLE4_FS, TABLE4_DURATION, noise=noise, seed=seed)
        std = (estimate_ls(lay, sim.y) - sim.truth).std(axis=0)
        pred = ls_error_std(lay, sd)
        for j, v in enumerate(VARIABLES):
            entries.append(Table4Entry(name, v, TABLE4[name][j], float(pred[j]), float(std[j])))
    return sd, entries
