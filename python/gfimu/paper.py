"""Published numbers of Son, Han & Hwang (2026), for side-by-side reproduction.

Values are copied from the paper's tables as printed (Table 2: DOPs and condition numbers of
the Fig. 11 layouts at l = 1 m; Table 3: the RBA-500 accelerometer; Table 4: standard deviation
of the least-squares error of the 12 variables, stationary 100 s at 100 Hz).
"""

from __future__ import annotations

import math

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
