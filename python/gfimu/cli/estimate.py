"""``gfimu estimate``: run an estimator on recorded or simulated outputs; write ``.npz`` or CSV."""

from __future__ import annotations

import argparse
import json
import math
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from gfimu._core import GfimuError
from gfimu.cli._common import (
    add_output_argument,
    add_vector_argument,
    check_output,
    fmt,
    load_layout,
    positive,
    read_file_safely,
    say,
    table,
)
from gfimu.estimators import estimate_ls, integrate_differential, ls_error_std, recover_omega_algebraic
from gfimu.indices import indices
from gfimu.layout import Layout
from gfimu.model import VARIABLES
from gfimu.sim import Simulation

METHODS = ("ls", "algebraic", "differential")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "estimate",
        help="estimate the 12 variables (ls) or the rate (algebraic, differential) from outputs",
        description=(
            "Read accelerometer outputs - a file from `gfimu simulate`, or a plain .csv/.npz of y with "
            "--layout - and run an estimator. With the truth in the file it also prints the error "
            "statistics beside the index prediction."
        ),
    )
    p.add_argument(
        "data", metavar="DATA", help="a gfimu simulation (.npz/.csv) or plain y (.csv: n x N; .npz: array y)"
    )
    p.add_argument(
        "--layout", metavar="PRESET_OR_FILE", help="the layout (default: the one in a simulation file)"
    )
    p.add_argument("--l", type=positive, default=None, metavar="M", help="lever arm of a preset --layout, m")
    p.add_argument("--gyro", default=None, metavar="AXES", help="gyro axes (default: the simulation's)")
    p.add_argument("--method", choices=METHODS, default="ls", help="estimator (default ls)")
    p.add_argument(
        "--fs", type=positive, default=None, metavar="HZ", help="sampling rate for plain data (differential)"
    )
    add_vector_argument(
        p,
        "--prior",
        default=(1.0, 0.0, 0.0),
        metavar=("WX", "WY", "WZ"),
        help="algebraic: initial rate prior, rad/s (default 1 0 0)",
    )
    add_vector_argument(
        p,
        "--omega0",
        default=None,
        metavar=("WX", "WY", "WZ"),
        help="differential: initial rate, rad/s (default: the truth in a simulation file, else 0)",
    )
    add_output_argument(p, help="write the estimates to .npz or .csv")
    p.set_defaults(func=run)


def _read(args: argparse.Namespace) -> tuple[Layout, np.ndarray, Simulation | None, float | None]:
    path = Path(args.data)
    if path.suffix.lower() == ".npz" and path.is_file() and not zipfile.is_zipfile(path):
        raise GfimuError(f"{path}: not a valid .npz file (not a zip archive, or truncated)")
    sim = None
    try:
        sim = read_file_safely(lambda: Simulation.from_file(path), path, "simulation file")
    except GfimuError:
        if path.suffix.lower() not in (".csv", ".npz") or not path.is_file():
            raise
    if sim is not None:
        lay = load_layout(args.layout, args.l) if args.layout else sim.layout
        return lay, np.asarray(sim.y), sim, sim.fs
    if not args.layout:
        raise GfimuError(f"{path.name} is not a gfimu simulation: give --layout for plain outputs")
    lay = load_layout(args.layout, args.l)

    def read() -> np.ndarray:
        if path.suffix.lower() == ".npz":
            with np.load(path, allow_pickle=False) as z:
                if "y" not in z.files:
                    raise GfimuError(f"{path.name}: a plain .npz needs an array named y (n, N)")
                return np.asarray(z["y"], dtype=float)
        return np.asarray(np.loadtxt(path, delimiter=",", comments="#", ndmin=2), dtype=float)

    y = read_file_safely(read, path, "file of outputs (.npz with an array y, or .csv)")
    return lay, y, None, args.fs


def run(args: argparse.Namespace) -> int:
    if args.output:
        check_output(args.output, "--out", (".npz", ".csv"))
    lay, y, sim, fs = _read(args)
    gyro_axes = args.gyro if args.gyro is not None else (sim.gyro_axes if sim else lay.gyro_axes)
    gyro = None
    if gyro_axes:
        if sim is None or sim.gyro is None:
            raise GfimuError(f"gyro axes {gyro_axes!r} need gyro data: only gfimu simulation files carry it")
        gyro = np.where(np.isnan(sim.gyro), 0.0, sim.gyro)
    needs_dot = False
    if gyro_axes:
        from gfimu import _core

        needs_dot = bool(_core.ls_info(lay.positions, lay.directions, gyro_axes).needs_gyro_dot)
    gyro_dot = np.gradient(gyro, 1.0 / fs, axis=0) if needs_dot and gyro is not None and fs else None
    t = (
        np.asarray(sim.t)
        if sim is not None
        else (np.arange(y.shape[0]) / fs if fs else np.arange(y.shape[0], dtype=float))
    )
    if args.method == "differential" and not fs:
        raise GfimuError("--method differential needs the sampling rate: --fs HZ")

    def estimate(y: np.ndarray) -> np.ndarray:
        if args.method == "ls":
            return estimate_ls(lay, y, gyro, gyro_dot, gyro_axes=gyro_axes)
        if args.method == "algebraic":
            return recover_omega_algebraic(lay, y, np.array(args.prior), gyro, gyro_dot, gyro_axes=gyro_axes)
        if args.omega0 is not None:
            w0 = np.array(args.omega0)
        else:
            w0 = np.asarray(sim.omega[0]) if sim is not None else np.zeros(3)
        return integrate_differential(lay, y, float(fs or 0.0), w0, gyro, gyro_dot, gyro_axes=gyro_axes)

    est = estimate(y)
    if args.method == "ls":
        cols = list(VARIABLES)
        truth = np.asarray(sim.truth) if sim is not None else None
    else:
        cols = ["omega_x", "omega_y", "omega_z"]
        truth = np.asarray(sim.omega) if sim is not None else None
    say(f"{args.data}: {est.shape[0]} samples, {lay.n} accelerometers, method {args.method}")
    if truth is not None:
        err = est - truth
        rows = []
        pred = None
        determined = dict.fromkeys(cols, True)
        if args.method == "ls":
            ix = indices(lay, gyro_axes=gyro_axes)
            determined.update(zip(ix.variables, (bool(v) for v in ix.identifiable), strict=True))
            if sim is not None and np.all(np.isfinite(sim.accel_sd)):
                pred = ls_error_std(lay, sim.accel_sd, gyro_axes=gyro_axes)
        # The part of the mean error that the simulated accelerometer biases cause: the same
        # estimate on the outputs less the biases, subtracted.
        bias = None if sim is None or sim.layout.n != lay.n else np.asarray(sim.bias)
        by_bias = None
        if bias is not None and np.all(np.isfinite(bias)) and np.any(bias != 0):
            with np.errstate(invalid="ignore"):
                by_bias = np.nanmean(est - estimate(y - bias), axis=0)
        for j, c in enumerate(cols):
            e = err[:, j][np.isfinite(err[:, j])]
            p = None if pred is None or not math.isfinite(pred[j]) else float(pred[j])
            rows.append(
                [
                    c,
                    fmt(float(e.mean()) if e.size else None, 7),
                    *([fmt(float(by_bias[j]), 7)] if by_bias is not None else []),
                    fmt(float(e.std()) if e.size else None, 7),
                    fmt(float(np.sqrt(np.mean(e**2))) if e.size else None, 7),
                    fmt(p, 7) if determined[c] else "not identifiable",
                ]
            )
        bias_head = ["from bias"] if by_bias is not None else []
        print(table(["variable", "mean error", *bias_head, "std", "rms", "predicted std"], rows))
        if by_bias is not None and bias is not None:
            white = "; the predicted std is the white noise's alone" if args.method == "ls" else ""
            say(
                "from bias: the part of the mean error that the simulated accelerometer biases (up to "
                f"{fmt(float(np.max(np.abs(bias))), 7)} m/s^2) cause, from the same estimate on y less "
                f"the biases{white}. Simulate with --noise rba500-vrw for white noise only.",
                indent="    ",
            )
        if not all(determined.values()):
            say(
                "not identifiable: the layout does not determine the variable on its own (rank H < "
                "unknowns), so its error depends on the motion and has no predicted std.",
                indent="    ",
            )
    if args.output:
        _write(Path(args.output), t, est, cols, truth, args)
        print(f"wrote {args.output}")
    return 0


def _write(
    path: Path,
    t: np.ndarray,
    est: np.ndarray,
    cols: list[str],
    truth: np.ndarray | None,
    args: argparse.Namespace,
) -> None:
    meta = {
        "format": "gfimu-estimate",
        "version": 1,
        "method": args.method,
        "data": str(args.data),
        "columns": cols,
    }
    if path.suffix.lower() == ".npz":
        arrays: dict[str, Any] = {"t": t, "estimate": est}
        if truth is not None:
            arrays["truth"] = truth
        np.savez(path, meta=np.array(json.dumps(meta)), **arrays)
    elif path.suffix.lower() == ".csv":
        np.savetxt(
            path,
            np.column_stack([t, est]),
            delimiter=",",
            header=f"{json.dumps(meta)}\n{','.join(['t', *cols])}",
            comments="# ",
            fmt="%.17g",
        )
    else:
        raise GfimuError(f"--out: estimates are written as .npz or .csv, got {path.name!r}")
