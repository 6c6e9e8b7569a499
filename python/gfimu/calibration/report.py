"""The printed report of a calibration."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from gfimu._core import GfimuError
from gfimu.calibration.constants import ESTIMATED, FROM_PRIOR, NOMINAL, PARAMETER_KINDS

if TYPE_CHECKING:
    from gfimu.calibration.result import ArrayCalibration


def _pm(v: float, s: float, fmt: str) -> str:
    if math.isfinite(s):
        return f"{v:{fmt}} ± {s:.2g}"
    return f"{v:{fmt}}"


def report(cal: ArrayCalibration) -> str:
    """The printed report of a calibration: every parameter with its standard deviation, and
    what the recording could not determine."""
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
    out.append("")
    out.append(
        f"{'accelerometer':<14} {'bias m/s^2':>22} {'gain':>22} {'direction (x, y, z)':>62} "
        f"{'position mm (x, y, z)':>54} {'noise sd':>9} {'in motion':>9} {'static res':>10}"
    )
    for j, name in enumerate(cal.names):
        d = cal.accel_directions[j]
        ds = cal.accel_directions_std[j]
        r = 1e3 * cal.accel_positions[j]
        rs = 1e3 * cal.accel_positions_std[j]
        out.append(
            f"{name:<14} {_pm(cal.accel_bias[j], cal.accel_bias_std[j], '.4f'):>22} "
            f"{_pm(cal.accel_gain[j], cal.accel_gain_std[j], '.5f'):>22} "
            f"{', '.join(_pm(d[a], ds[a], '.5f') for a in range(3)):>62} "
            f"{', '.join(_pm(r[a], rs[a], '.3f') for a in range(3)):>54} "
            f"{cal.accel_noise_sd[j]:>9.4f} {cal.accel_dynamic_sd[j]:>9.3f} "
            f"{1e3 * np.asarray(cal.accel_static_rms)[j]:>8.2f}mm"
        )
    if cal.n_gyro:
        out.append("")
        out.append(
            f"{'gyro':<14} {'bias rad/s':>22} {'gain':>22} {'direction (x, y, z)':>62} "
            f"{'time offset ms':>20} {'noise sd':>9} {'in motion':>9}"
        )
        for i, name in enumerate(cal.gyro_names):
            d = cal.gyro_directions[i]
            ds = cal.gyro_directions_std[i]
            out.append(
                f"{name:<14} {_pm(cal.gyro_bias[i], cal.gyro_bias_std[i], '.5f'):>22} "
                f"{_pm(cal.gyro_gain[i], cal.gyro_gain_std[i], '.5f'):>22} "
                f"{', '.join(_pm(d[a], ds[a], '.5f') for a in range(3)):>62} "
                f"{_pm(1e3 * cal.gyro_time_offset[i], 1e3 * cal.gyro_time_offset_std[i], '.4f'):>20} "
                f"{cal.gyro_noise_sd[i]:>9.5f} {cal.gyro_dynamic_sd[i]:>9.4f}"
            )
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
