"""``gfimu plot``: pictures of a layout (3-D arrows) and of estimation errors (needs matplotlib)."""

from __future__ import annotations

import argparse

from gfimu.cli._common import load_layout
from gfimu.cli._simargs import add_simulation_arguments, simulation_from_args


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plot",
        help="draw a layout in 3-D, or estimation errors against the predicted std (needs matplotlib)",
        description="Pictures (PNG, PDF or SVG from the -o suffix). Needs matplotlib: pip install 'gfimu[plot]'.",
    )
    kinds = p.add_subparsers(dest="what", required=True, metavar="WHAT")
    lay = kinds.add_parser("layout", help="the array in 3-D with arrows along the sensing directions")
    lay.add_argument("layout", metavar="PRESET_OR_FILE", help="a preset name or a .toml/.json layout file")
    lay.add_argument("--l", type=float, default=None, metavar="M", help="lever arm of a preset in m")
    lay.add_argument("--names", action="store_true", help="label each sensor")
    lay.add_argument("-o", "--output", required=True, metavar="FILE", help="picture file, e.g. layout.png")
    lay.set_defaults(func=run_layout)
    err = kinds.add_parser(
        "errors",
        help="simulate, estimate by least squares, and draw the errors with the predicted std",
        description="Simulate the layout (options as for `gfimu simulate`), estimate by snapshot least "
        "squares and draw the error time series and histograms against the index-predicted std.",
    )
    add_simulation_arguments(err)
    err.add_argument("-o", "--output", required=True, metavar="FILE", help="picture file, e.g. errors.png")
    err.set_defaults(func=run_errors)


def run_layout(args: argparse.Namespace) -> int:
    from gfimu.plots import plot_layout

    lay = load_layout(args.layout, args.l)
    plot_layout(lay, names=args.names, path=args.output)
    print(f"wrote {args.output}")
    return 0


def run_errors(args: argparse.Namespace) -> int:
    import numpy as np

    from gfimu.estimators import estimate_ls, ls_error_std
    from gfimu.plots import plot_errors

    sim = simulation_from_args(args)
    gyro = None if sim.gyro is None else np.where(np.isnan(sim.gyro), 0.0, sim.gyro)
    est = estimate_ls(sim.layout, sim.y, sim.gyro_axes, gyro)
    pred = ls_error_std(sim.layout, sim.accel_sd, gyro_axes=sim.gyro_axes)
    title = f"{args.layout}, {args.trajectory}, {sim.n} samples at {sim.fs:g} Hz, noise {args.noise}"
    plot_errors(sim.t, sim.errors(est), predicted_std=pred, title=title, path=args.output)
    print(f"wrote {args.output}")
    return 0
