"""The printed report of a calibration."""

from __future__ import annotations

import math
import textwrap
from typing import TYPE_CHECKING

import numpy as np

from gfimu._core import GfimuError
from gfimu._display import table
from gfimu.calibration.constants import ESTIMATED, FROM_PRIOR, NOMINAL, PARAMETER_KINDS

#: The width of the report, columns.
WIDTH = 100

if TYPE_CHECKING:
    from gfimu.calibration.result import ArrayCalibration


def _pm(v: float, s: float, fmt: str) -> str:
    if math.isfinite(s):
        return f"{v:{fmt}} ± {s:.2g}"
    return f"{v:{fmt}}"


def _vectors(kind: str, names: list[str], d: np.ndarray, ds: np.ndarray) -> str:
    rows = [[name, *(_pm(d[j, a], ds[j, a], ".5f") for a in range(3))] for j, name in enumerate(names)]
    return table([kind, "direction x", "y", "z"], rows, indent="")


def report(cal: ArrayCalibration) -> str:
    """The printed report of a calibration: every parameter with its standard deviation, and
    what the recording could not determine, in tables of at most 100 columns."""
    from gfimu.calibration.result import ArrayCalibration

    if not isinstance(cal, ArrayCalibration):
        raise GfimuError(f"cal must be a gfimu.calibration.ArrayCalibration, got {type(cal).__name__}")
    s = cal.summary
    out = [
        f"Array calibration: {cal.n_accel} accelerometer and {cal.n_gyro} gyro channels, gravity {cal.gravity:g} m/s^2",
    ]
    if s:
        out.append(
            f"source {s.get('source') or '?'}"
            + (f", prior {s.get('prior')}" if s.get("prior") else "")
            + f": {s.get('intervals', 0)} intervals at rest, {s.get('dynamic_samples', 0)} dynamic samples;"
            + f" {s.get('iterations', 0)} iterations, {'converged' if s.get('converged') else 'NOT converged'}"
        )
        out.append(f"gauges fixed against the {s.get('reference', 'reference')}: {s.get('gauges', 'none')}")
        out.append(
            f"residuals: static {1e3 * float(s.get('static_rms', math.nan)):.2f} mm/s^2 RMS "
            f"(variance factor {float(s.get('static_variance_factor', math.nan)):.2f}, median of the channels, "
            "against the noise of the means), "
            f"gyro at rest {1e3 * float(s.get('static_gyro_rms', math.nan)):.2f} mrad/s; "
            f"dynamic {float(s.get('dynamic_rms', math.nan)):.3f} m/s^2 (accel), "
            f"{float(s.get('dynamic_gyro_rms', math.nan)):.4f} rad/s (gyro)"
        )
    out = [line for text in out for line in textwrap.wrap(text, WIDTH, subsequent_indent="    ")]
    names, gnames = list(cal.names), list(cal.gyro_names)
    r, rs = 1e3 * cal.accel_positions, 1e3 * cal.accel_positions_std
    static_res = 1e3 * np.asarray(cal.accel_static_rms)
    accel = [
        [
            name,
            _pm(cal.accel_bias[j], cal.accel_bias_std[j], ".4f"),
            _pm(cal.accel_gain[j], cal.accel_gain_std[j], ".5f"),
            f"{cal.accel_noise_sd[j]:.4f}",
            f"{cal.accel_dynamic_sd[j]:.3f}",
            f"{static_res[j]:.2f}",
        ]
        for j, name in enumerate(names)
    ]
    heads = ["accelerometer", "bias (m/s^2)", "gain", "noise (m/s^2)", "in motion", "rest RMS (mm/s^2)"]
    out += ["", table(heads, accel, indent="")]
    out.append("noise, in motion: sd per sample at rest and in motion; rest RMS: residuals at rest")
    out += ["", _vectors("accelerometer", names, cal.accel_directions, cal.accel_directions_std)]
    pos = [[name, *(_pm(r[j, a], rs[j, a], ".3f") for a in range(3))] for j, name in enumerate(names)]
    out += ["", table(["accelerometer", "position x (mm)", "y (mm)", "z (mm)"], pos, indent="")]
    if cal.n_gyro:
        gyro = [
            [
                name,
                _pm(cal.gyro_bias[i], cal.gyro_bias_std[i], ".5f"),
                _pm(cal.gyro_gain[i], cal.gyro_gain_std[i], ".5f"),
                _pm(1e3 * cal.gyro_time_offset[i], 1e3 * cal.gyro_time_offset_std[i], ".4f"),
                f"{cal.gyro_noise_sd[i]:.5f}",
                f"{cal.gyro_dynamic_sd[i]:.4f}",
            ]
            for i, name in enumerate(gnames)
        ]
        heads = ["gyro", "bias (rad/s)", "gain", "time offset (ms)", "noise (rad/s)", "in motion"]
        out += ["", table(heads, gyro, indent="")]
        out += ["", _vectors("gyro", gnames, cal.gyro_directions, cal.gyro_directions_std)]
    notes = []
    for key, label in PARAMETER_KINDS.items():
        vals = cal.status.get(key, ())
        bad = [i for i, v in enumerate(vals) if v != ESTIMATED]
        if bad:
            chans = cal.names if not key.startswith("gyro") else cal.gyro_names
            which = "all channels" if len(bad) == len(vals) else ", ".join(chans[i] for i in bad)
            src = {FROM_PRIOR: "taken from the prior", NOMINAL: "nominal values kept"}.get(
                vals[bad[0]], vals[bad[0]]
            )
            notes.append(f"  {label}: {which} ({src})")
    out.append("")
    if notes:
        out.append("not identifiable from this recording:")
        out += notes
    else:
        out.append("every parameter was identifiable from this recording")
    return "\n".join(out)
