"""``gfimu plot``: pictures of a layout (3-D arrows) and of estimation errors (needs matplotlib)."""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from gfimu.cli._common import add_output_argument, check_picture, load_layout, positive
from gfimu.cli._simargs import add_simulation_arguments, noise_from_args, simulation_from_args
from gfimu.noise import AccelNoise

#: AccelNoise fields whose effect the predicted band leaves out (with what they are called).
_NOT_IN_BAND = {
    "bias_instability": "bias instability",
    "scale_factor": "scale factor",
    "scale_factor_sd": "scale factor",
    "misalignment": "misalignment",
    "misalignment_sd": "misalignment",
    "position_error": "position error",
    "position_error_sd": "position error",
    "quantization": "quantisation",
}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plot",
        help="draw a layout in 3-D, or estimation errors against the predicted std (needs matplotlib)",
        description="Pictures (PNG, PDF or SVG from the -o suffix). Needs matplotlib: pip install 'gfimu[plot]'.",
    )
    kinds = p.add_subparsers(dest="what", required=True, metavar="WHAT")
    lay = kinds.add_parser(
        "layout",
        help="the array in 3-D with arrows along the sensing directions",
        description="Draw the array in 3-D: an arrow per accelerometer along its sensing direction, "
        "coloured by kind, with the lever arm.",
    )
    lay.add_argument("layout", metavar="PRESET_OR_FILE", help="a preset name or a .toml/.json layout file")
    lay.add_argument("--l", type=positive, default=None, metavar="M", help="lever arm of a preset in m")
    lay.add_argument("--names", action="store_true", help="label each sensor")
    add_output_argument(lay, required=True, help="picture file, e.g. layout.png")
    lay.set_defaults(func=run_layout)
    err = kinds.add_parser(
        "errors",
        help="simulate, estimate by least squares, and draw the errors with the predicted std",
        description="Simulate the layout (options as for `gfimu simulate`, but the accelerometers "
        "default to white noise only, rba500-vrw, which is what the predicted std describes), "
        "estimate by snapshot least squares and draw the error time series and histograms against "
        "the index-predicted distribution. A constant accelerometer bias in the run (--noise "
        "rba500) shifts the predicted mean by the error it causes; other error sources are not in "
        "the prediction (the title says which).",
    )
    add_simulation_arguments(err, default_noise="rba500-vrw")
    add_output_argument(err, required=True, help="picture file, e.g. errors.png")
    err.set_defaults(func=run_errors)


def run_layout(args: argparse.Namespace) -> int:
    from gfimu.plots import plot_layout

    check_picture(args.output, "--out")
    lay = load_layout(args.layout, args.l)
    plot_layout(lay, names=args.names, path=args.output)
    print(f"wrote {args.output}")
    return 0


def _left_out(noise: AccelNoise | None) -> list[str]:
    """The error sources of ``noise`` that the predicted band does not describe."""
    if noise is None:
        return []
    out = []
    for f in dataclasses.fields(AccelNoise):
        if f.name not in _NOT_IN_BAND:
            continue
        if np.any(np.asarray(getattr(noise, f.name)) != 0) and _NOT_IN_BAND[f.name] not in out:
            out.append(_NOT_IN_BAND[f.name])
    if np.any(np.isfinite(np.asarray(noise.range))):
        out.append("range (clipping)")
    return out


def run_errors(args: argparse.Namespace) -> int:
    from gfimu.estimators import estimate_ls, ls_error_std
    from gfimu.indices import indices
    from gfimu.model import VARIABLES
    from gfimu.plots import plot_errors

    check_picture(args.output, "--out")
    sim = simulation_from_args(args)
    gyro = None if sim.gyro is None else np.where(np.isnan(sim.gyro), 0.0, sim.gyro)
    est = estimate_ls(sim.layout, sim.y, gyro, gyro_axes=sim.gyro_axes)
    pred = np.array(ls_error_std(sim.layout, sim.accel_sd, gyro_axes=sim.gyro_axes), dtype=float)
    # No prediction for what the layout does not determine (its error depends on the motion).
    ix = indices(sim.layout, gyro_axes=sim.gyro_axes)
    undetermined = [
        v for v, ok, sd in zip(ix.variables, ix.identifiable, ix.std, strict=True) if not ok and sd > 0
    ]
    for v in undetermined:
        pred[VARIABLES.index(v)] = np.nan
    # Least squares is linear: this run's constant bias b moves the error by pinv(H) b.
    zero_gyro = None if gyro is None else np.zeros((1, gyro.shape[1]))
    shift = estimate_ls(sim.layout, np.asarray(sim.bias)[None, :], zero_gyro, gyro_axes=sim.gyro_axes)[0]
    has_bias = bool(np.any(np.asarray(sim.bias) != 0))
    band = "predicted mean $\\pm$1 sd (white noise + this run's bias)" if has_bias else "predicted $\\pm$1 sd"
    left = _left_out(noise_from_args(args))
    title = f"{args.layout}, {args.trajectory}, {sim.n} samples at {sim.fs:g} Hz, noise {args.noise}"
    if left:
        title += f"\nnot in the prediction: {', '.join(left)}"
    if undetermined:
        title += f"\nno prediction for what the layout does not determine ({', '.join(undetermined)})"
    notes = {v: "not identifiable" for v in undetermined}
    notes.update({v: "from the gyros" for v in VARIABLES if v not in ix.variables})
    plot_errors(
        sim.t,
        sim.errors(est),
        predicted_std=pred,
        predicted_mean=np.where(np.isfinite(shift), shift, 0.0) if has_bias else None,
        title=title,
        band_label=band,
        notes=notes,
        path=args.output,
    )
    print(f"wrote {args.output}")
    return 0
