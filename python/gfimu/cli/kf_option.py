"""The ``--kf-omega`` option of ``gfimu indices``: the Kalman-filter index beside the DOPs."""

from __future__ import annotations

import argparse
import math
from typing import Any

from gfimu._core import GfimuError
from gfimu.cli._common import add_old_spelling, add_vector_argument, positive, table, wrap
from gfimu.ekf import kf_index
from gfimu.layout import Layout

#: RBA-500 velocity random walk, m/s/sqrt(s) (Table 3: 0.00734 m/s/sqrt(h)).
RBA500_VRW = 0.00734 / 60.0


def add_kf_arguments(parser: argparse.ArgumentParser) -> None:
    """``--kf-omega WX WY WZ``, ``--fs``, ``--accel-sd``."""
    g = parser.add_argument_group("Kalman-filter index (steady-state rate accuracy at a nominal rate)")
    add_vector_argument(
        g,
        "--kf-omega",
        default=None,
        metavar=("WX", "WY", "WZ"),
        help="nominal angular rate in rad/s (enables the KF index)",
    )
    g.add_argument("--fs", type=positive, default=1000.0, metavar="HZ", help="sample rate (default 1000)")
    g.add_argument(
        "--accel-sd",
        type=positive,
        default=None,
        metavar="M_S2",
        help="accelerometer noise sd per sample (default: RBA-500 VRW at --fs)",
    )
    add_old_spelling(g, "--accel-sigma", "--accel-sd")


def kf_report(args: argparse.Namespace, layout: Layout, gyro: str) -> tuple[dict[str, Any], str] | None:
    """(JSON dict, text) of the KF index, or None without ``--kf-omega``."""
    if args.kf_omega is None:
        return None
    accel_sd = RBA500_VRW * math.sqrt(args.fs) if args.accel_sd is None else args.accel_sd
    w = ", ".join(f"{v:g}" for v in args.kf_omega)
    head = wrap(
        f"Kalman-filter index at w = ({w}) rad/s, fs = {args.fs:g} Hz, "
        f"accel noise {accel_sd:.3g} m/s^2 per sample:"
    )
    try:
        ix = kf_index(layout, args.kf_omega, args.fs, accel_sd, gyro_axes=gyro)
    except GfimuError as exc:
        return {"available": False, "reason": str(exc)}, wrap(f"{head}\n  not available: {exc}", indent="  ")
    rows = [
        [axis + (" (gyro)" if axis in gyro else ""), "inf" if not math.isfinite(s) else f"{s:.3e}"]
        for axis, s in zip("xyz", ix.std, strict=True)
    ]
    text = [head, table(["axis", "steady-state std (rad/s)"], rows)]
    value = "inf" if not math.isfinite(ix.value) else f"{ix.value:.3e}"
    text.append(f"  index sqrt(trace P) over the axes without gyro: {value} rad/s (the kf objective)")
    if not ix.converged:
        text.append("inf: no steady state, the axis is not observable at this rate")
    data = {"available": True, "fs": args.fs, "accel_sd": accel_sd, **ix.as_dict()}
    return data, "\n".join(text)
