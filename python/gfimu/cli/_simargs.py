"""Command-line options shared by ``gfimu simulate`` and ``gfimu plot errors``."""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Callable
from typing import Any

from gfimu import trajectories
from gfimu._core import GfimuError
from gfimu.cli._common import add_layout_arguments, load_layout, resolve_gyro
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


def _value(text: str) -> float | tuple[float, ...]:
    parts = [p.strip() for p in text.split(",")]
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        raise GfimuError(f"{text!r} is not a number or a comma-separated list of numbers") from None
    return vals[0] if len(vals) == 1 else vals


def parse_settings(items: list[str] | None, what: str) -> dict[str, Any]:
    """``["rate=3", "axis=1,0,0"]`` -> ``{"rate": 3.0, "axis": (1.0, 0.0, 0.0)}``."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, val = item.partition("=")
        if not sep or not key.strip():
            raise GfimuError(f"{what} settings look like KEY=VALUE, got {item!r}")
        out[key.strip()] = _value(val)
    return out


def add_simulation_arguments(parser: argparse.ArgumentParser) -> None:
    """Layout, trajectory, sampling, noise and seed options."""
    add_layout_arguments(parser)
    parser.add_argument(
        "--trajectory", default="stationary", choices=sorted(TRAJECTORIES), help="motion (default stationary)"
    )
    parser.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="trajectory parameter in SI units (rad/s, rad, Hz, m/s^2), e.g. --set rate=20 --set axis=1,0,0",
    )
    parser.add_argument("--fs", type=float, default=100.0, metavar="HZ", help="sampling rate (default 100)")
    parser.add_argument("--duration", type=float, default=10.0, metavar="S", help="length in s (default 10)")
    parser.add_argument(
        "--noise",
        default="rba500",
        choices=sorted(NOISES),
        help="accelerometer errors: RBA-500 of Table 3 (default), its VRW only, or none",
    )
    parser.add_argument(
        "--noise-set",
        action="append",
        metavar="KEY=VALUE",
        help="override an AccelNoise field in SI units, e.g. --noise-set range=50 --noise-set quantization=1e-3",
    )
    parser.add_argument(
        "--gyro-noise-set",
        action="append",
        metavar="KEY=VALUE",
        help="GyroNoise field in SI units (rad/sqrt(s), rad/s), e.g. --gyro-noise-set arw=1e-4",
    )
    parser.add_argument("--seed", type=int, default=0, help="run seed (default 0)")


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
    overrides = parse_settings(args.gyro_noise_set, "--gyro-noise-set")
    if not overrides:
        return None
    names = {f.name for f in dataclasses.fields(GyroNoise)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise GfimuError(
            f"--gyro-noise-set: unknown field(s) {', '.join(unknown)}; fields are {', '.join(sorted(names))}"
        )
    return GyroNoise(**overrides)


def simulation_from_args(args: argparse.Namespace) -> Simulation:
    """Run the simulation the options describe."""
    lay = load_layout(args.layout, args.l)
    gyro = resolve_gyro(args.gyro, lay)
    if not (math.isfinite(args.fs) and args.fs > 0):
        raise GfimuError(f"--fs must be positive, got {args.fs}")
    gyro_noise = gyro_noise_from_args(args)
    return simulate(
        lay,
        trajectory_from_args(args),
        args.fs,
        args.duration,
        noise_from_args(args),
        args.seed,
        gyro_axes=gyro,
        gyro_noise=gyro_noise,
    )
