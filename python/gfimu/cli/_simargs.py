"""Command-line options shared by ``gfimu simulate`` and ``gfimu plot errors``."""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
from collections.abc import Callable
from typing import Any

from gfimu import trajectories
from gfimu._core import GfimuError
from gfimu.cli._common import (
    add_layout_arguments,
    load_layout,
    nonnegative,
    positive,
    resolve_gyro,
    seed,
)
from gfimu.noise import AccelNoise, GyroNoise
from gfimu.sim import Simulation, simulate

#: Trajectory constructors by command-line name.
TRAJECTORIES: dict[str, Callable[..., trajectories.Trajectory]] = {
    "stationary": trajectories.stationary,
    "spin": trajectories.spin,
    "coning": trajectories.coning,
    "sinusoidal": trajectories.sinusoidal,
    "projectile": trajectories.projectile,
}

#: Accelerometer noise presets by command-line name.
NOISES = {
    "none": lambda: None,
    "rba500": lambda: AccelNoise.rba500(include_bias=True),
    "rba500-vrw": lambda: AccelNoise.rba500(include_bias=False),
}


def _value(text: str, what: str, key: str) -> float | tuple[float, ...]:
    parts = [p for p in re.split(r"[,\s]+", text.strip()) if p]
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        vals = ()
    if not vals:
        raise GfimuError(f"{what} {key}: {text!r} is not a number or a list of numbers (1,0,0 or '1 0 0')")
    if not all(math.isfinite(v) for v in vals):
        raise GfimuError(f"{what} {key}: values must be finite, got {text!r}")
    return vals[0] if len(vals) == 1 else vals


def parse_settings(items: list[str] | None, what: str) -> dict[str, Any]:
    """``["rate=3", "axis=1,0,0"]`` -> ``{"rate": 3.0, "axis": (1.0, 0.0, 0.0)}`` (a list also
    as ``"axis=1 0 0"``)."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, val = item.partition("=")
        if not sep or not key.strip():
            raise GfimuError(f"{what} settings look like KEY=VALUE, got {item!r}")
        out[key.strip()] = _value(val, what, key.strip())
    return out


def add_simulation_arguments(parser: argparse.ArgumentParser, *, default_noise: str = "rba500") -> None:
    """Layout, trajectory, sampling, noise and seed options."""
    add_layout_arguments(parser)
    parser.add_argument(
        "--trajectory", default="stationary", choices=sorted(TRAJECTORIES), help="motion (default stationary)"
    )
    parser.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="trajectory parameter in SI units (rad/s, rad, Hz, m/s^2), e.g. --set rate=20 "
        "--set axis=1,0,0 (or axis='1 0 0')",
    )
    parser.add_argument(
        "--fs", type=positive, default=100.0, metavar="HZ", help="sampling rate (default 100)"
    )
    parser.add_argument(
        "--duration", type=positive, default=10.0, metavar="S", help="length in s (default 10)"
    )
    what = {
        "rba500": "RBA-500 of Table 3 with its 1 mg per-run bias",
        "rba500-vrw": "RBA-500 velocity random walk only",
    }
    parser.add_argument(
        "--noise",
        default=default_noise,
        choices=sorted(NOISES),
        help=f"accelerometer errors: rba500 (Table 3, VRW and a 1 mg per-run bias), rba500-vrw (its VRW "
        f"only) or none (default {default_noise}: {what[default_noise]})",
    )
    parser.add_argument(
        "--noise-set",
        action="append",
        metavar="KEY=VALUE",
        help="override an AccelNoise field in SI units, e.g. --noise-set range=50 --noise-set quantization=1e-3",
    )
    parser.add_argument(
        "--gyro-arw-deg-sqrt-h",
        type=nonnegative,
        default=None,
        metavar="DEG_SQRT_H",
        help="angle random walk of the gyros, deg/sqrt(h) (default 0: ideal gyros)",
    )
    parser.add_argument(
        "--gyro-noise-set",
        action="append",
        metavar="KEY=VALUE",
        help="other GyroNoise fields in SI units (rad/s): bias, bias_sd, range, e.g. --gyro-noise-set bias_sd=1e-4",
    )
    parser.add_argument("--seed", type=seed, default=0, help="run seed (default 0)")


def trajectory_from_args(args: argparse.Namespace) -> trajectories.Trajectory:
    """The trajectory named by ``--trajectory`` with its ``--set`` parameters."""
    make = TRAJECTORIES[args.trajectory]
    settings = parse_settings(args.set, "--set")
    try:
        return make(**settings)
    except TypeError:
        import inspect

        known = ", ".join(inspect.signature(make).parameters)
        raise GfimuError(f"--set: {args.trajectory} takes {known}; got {', '.join(settings)}") from None


def noise_from_args(args: argparse.Namespace) -> AccelNoise | None:
    """The accelerometer noise of ``--noise`` with ``--noise-set`` overrides."""
    noise = NOISES[args.noise]()
    overrides = parse_settings(args.noise_set, "--noise-set")
    if not overrides:
        return noise
    names = {f.name for f in dataclasses.fields(AccelNoise)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise GfimuError(
            f"--noise-set: unknown field(s) {', '.join(unknown)}; fields are {', '.join(sorted(names))}"
        )
    return dataclasses.replace(noise if noise is not None else AccelNoise(), **overrides)


def gyro_noise_from_args(args: argparse.Namespace) -> GyroNoise | None:
    """The gyro noise of ``--gyro-arw-deg-sqrt-h`` and ``--gyro-noise-set`` (None when neither)."""
    overrides = parse_settings(args.gyro_noise_set, "--gyro-noise-set")
    if "arw" in overrides:
        raise GfimuError(
            "--gyro-noise-set: give the angle random walk as --gyro-arw-deg-sqrt-h (deg/sqrt(h))"
        )
    names = {f.name for f in dataclasses.fields(GyroNoise)} - {"arw"}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise GfimuError(
            f"--gyro-noise-set: unknown field(s) {', '.join(unknown)}; fields are {', '.join(sorted(names))}"
        )
    if args.gyro_arw_deg_sqrt_h is None and not overrides:
        return None
    arw = GyroNoise.from_datasheet(arw_deg_sqrt_h=args.gyro_arw_deg_sqrt_h or 0.0).arw
    return GyroNoise(arw=arw, **overrides)


def simulation_from_args(args: argparse.Namespace) -> Simulation:
    """Run the simulation the options describe."""
    lay = load_layout(args.layout, args.l)
    gyro = resolve_gyro(args.gyro, lay)
    gyro_noise = gyro_noise_from_args(args)
    return simulate(
        lay,
        trajectory_from_args(args),
        args.fs,
        args.duration,
        noise=noise_from_args(args),
        seed=args.seed,
        gyro_axes=gyro,
        gyro_noise=gyro_noise,
    )
