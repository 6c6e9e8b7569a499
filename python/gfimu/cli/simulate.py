"""``gfimu simulate``: simulate a preset or layout file and write ``.npz`` or CSV."""

from __future__ import annotations

import argparse

from gfimu.cli._common import add_output_argument, check_output, say
from gfimu.cli._simargs import add_simulation_arguments, simulation_from_args


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate accelerometer (and gyro) outputs on a trajectory; write .npz or .csv",
        description=(
            "Simulate a layout on a trajectory with a sensor error model. The file holds t, the outputs "
            "y (one column per sensor), the 12 true variables, the true rate and the gyro outputs; "
            "`gfimu estimate` reads it back."
        ),
    )
    add_simulation_arguments(p)
    add_output_argument(p, required=True, help="output file, .npz or .csv")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_output(args.output, "--out", (".npz", ".csv"))
    sim = simulation_from_args(args)
    sim.to_file(args.output)
    gyro = f", gyros on {sim.gyro_axes}" if sim.gyro_axes else ""
    say(
        f"{args.output}: {sim.n} samples at {sim.fs:g} Hz of {sim.layout.n} accelerometers{gyro} "
        f"({args.trajectory}, noise {args.noise}, seed {sim.seed})"
    )
    return 0
