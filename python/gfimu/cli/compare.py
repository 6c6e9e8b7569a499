"""``gfimu compare``: the EKF beside differential-only integration and algebraic-only recovery.

Simulates a preset (or layout file) on a trajectory with :func:`gfimu.simulate` (RBA-500
accelerometer noise by default, and gyros on the layout's gyro axes for a GR-IMU), runs the
three estimators on the same samples (:class:`gfimu.DifferentialAlgebraicEkf`,
:func:`gfimu.integrate_differential`, :func:`gfimu.recover_omega_algebraic`) and prints the RMS
error per axis of each, with the attitude and position error that rate error becomes through
strapdown navigation (true specific force, so only the rate error counts). An estimator whose
rate passes 1e6 rad/s (or becomes non-finite) has diverged: the table says when, and so does the
plot. ``--plot`` draws the error curves.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from gfimu import nav, trajectories
from gfimu._core import GfimuError
from gfimu.cli._common import (
    add_layout_arguments,
    add_old_spelling,
    check_picture,
    fmt,
    load_layout,
    nonnegative,
    positive,
    print_json,
    real,
    resolve_gyro,
    say,
    seed,
    table,
)
from gfimu.ekf import DifferentialAlgebraicEkf
from gfimu.estimators import integrate_differential, recover_omega_algebraic
from gfimu.noise import AccelNoise, GyroNoise
from gfimu.sim import simulate

TRAJECTORIES = ("stationary", "spin", "coning", "projectile")
_DEFAULT_RATE = {"stationary": 0.0, "spin": 10.0, "coning": 2 * math.pi, "projectile": 2 * math.pi * 25}
#: A generic spin axis: about a single body axis the squares-only layouts (Fig. 6) cannot see
#: the other two rates (their Kalman-filter index is infinite there).
_SPIN_AXIS = (1.0, 2.0, 3.0)


def _trajectory(kind: str, rate: float) -> trajectories.Trajectory:
    if kind == "stationary":
        return trajectories.stationary()
    if kind == "spin":
        return trajectories.spin(rate, _SPIN_AXIS)
    if kind == "coning":
        return trajectories.coning(rate, half_angle=0.2)
    return trajectories.projectile(roll_rate_hz=rate / (2 * math.pi))


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compare",
        help="EKF vs differential-only vs algebraic-only rate estimation on a simulated trajectory",
        description=(
            "Simulate a layout on a trajectory and compare the angular-rate estimators: the Kalman "
            "filter, differential-only integration (diverges) and algebraic-only recovery."
        ),
    )
    add_layout_arguments(p)
    p.add_argument(
        "--trajectory", choices=TRAJECTORIES, default="spin", help="motion to simulate (default spin)"
    )
    p.add_argument(
        "--rate",
        type=real,
        default=None,
        metavar="RAD_S",
        help="main rate in rad/s: spin rate about (1,2,3)/sqrt(14) (default 10), cone rate (2 pi), "
        "projectile roll rate (25 rev/s)",
    )
    p.add_argument("--duration", type=positive, default=5.0, metavar="S", help="seconds (default 5)")
    p.add_argument("--fs", type=positive, default=1000.0, metavar="HZ", help="sample rate (default 1000)")
    p.add_argument(
        "--accel-sd",
        type=positive,
        default=None,
        metavar="M_S2",
        help="white accelerometer noise sd per sample (default: RBA-500 VRW at --fs)",
    )
    add_old_spelling(p, "--accel-sigma", "--accel-sd")
    p.add_argument("--bias", action="store_true", help="add the RBA-500's 1 mg bias, drawn per run (Table 3)")
    p.add_argument(
        "--gyro-arw-deg-sqrt-h",
        type=nonnegative,
        default=0.3,
        metavar="DEG_SQRT_H",
        help="angle random walk of the gyros of a GR-IMU, deg/sqrt(h) (default 0.3)",
    )
    add_old_spelling(p, "--gyro-arw", "--gyro-arw-deg-sqrt-h")
    p.add_argument(
        "--omega0-error",
        type=nonnegative,
        default=0.5,
        metavar="RAD_S",
        help="initial error of the rate, rad/s (default 0.5)",
    )
    p.add_argument("--seed", type=seed, default=0, help="noise seed (default 0)")
    p.add_argument(
        "--settle",
        type=nonnegative,
        default=1.0,
        metavar="S",
        help="skip this long in the RMS (default 1)",
    )
    p.add_argument("--plot", default=None, metavar="FILE", help="save the error curves (png, pdf, svg)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


#: A rate estimate beyond this (rad/s) has diverged: its RMS and navigation error are infinite.
_DIVERGED = 1e6


def _diverged(omega: np.ndarray) -> bool:
    return not bool(np.all(np.isfinite(omega)) and np.max(np.abs(omega)) < _DIVERGED)


def _gone(omega: np.ndarray) -> np.ndarray:
    """(n,) bool: the sample's estimate is non-finite or beyond :data:`_DIVERGED`."""
    with np.errstate(invalid="ignore"):
        return ~np.all(np.isfinite(omega), axis=1) | (np.max(np.abs(omega), axis=1) >= _DIVERGED)


def divergence_time(t: np.ndarray, omega: np.ndarray) -> float | None:
    """Time (s) of the first sample whose estimate has diverged, or None."""
    gone = _gone(omega)
    return float(t[int(np.argmax(gone))]) if gone.any() else None


def _rms(err: np.ndarray) -> list[float]:
    if _diverged(err):
        return [math.inf] * 3
    return np.sqrt(np.mean(err**2, axis=0)).tolist()


def run(args: argparse.Namespace) -> int:
    lay = load_layout(args.layout, args.l)
    gyro = resolve_gyro(args.gyro, lay)
    if args.plot:
        check_picture(args.plot, "--plot")
    n = round(args.duration * args.fs)
    if n < 2:
        raise GfimuError("--duration * --fs must give at least 2 samples")
    rate = _DEFAULT_RATE[args.trajectory] if args.rate is None else args.rate
    noise = AccelNoise.rba500(include_bias=args.bias)
    if args.accel_sd is not None:
        noise = AccelNoise(vrw=args.accel_sd / math.sqrt(args.fs), bias_sd=noise.bias_sd)
    gyro_noise = GyroNoise.from_datasheet(arw_deg_sqrt_h=args.gyro_arw_deg_sqrt_h) if gyro else None
    sim = simulate(
        lay,
        _trajectory(args.trajectory, rate),
        args.fs,
        args.duration,
        noise=noise,
        seed=args.seed,
        gyro_axes=gyro,
        gyro_noise=gyro_noise,
    )
    t, w, y = sim.t, sim.omega, sim.y
    f = sim.truth[:, 9:12]
    accel_sd = sim.accel_sd
    e0 = args.omega0_error * np.array([1.0, -1.0, 1.0]) / math.sqrt(3.0)
    w0 = w[0] + e0
    gyro_sd = None
    if gyro and gyro_noise is not None:
        per_axis = np.broadcast_to(np.asarray(gyro_noise.white_sd(args.fs), float), (3,))
        gyro_sd = np.maximum(per_axis[["xyz".index(a) for a in gyro]], 1e-9)
    variance = args.omega0_error * args.omega0_error
    if not math.isfinite(variance):
        raise GfimuError(f"--omega0-error: {args.omega0_error:g} rad/s is too large (its square overflows)")
    ekf = DifferentialAlgebraicEkf(
        lay, args.fs, accel_sd, w0, p0=max(variance, 1e-6), gyro_axes=gyro, gyro_sd=gyro_sd
    )
    est = {"EKF": ekf.run(y, sim.gyro).omega}
    unavailable: dict[str, str] = {}
    for name, baseline in (
        ("differential only", lambda: integrate_differential(lay, y, args.fs, w0, sim.gyro, gyro_axes=gyro)),
        ("algebraic only", lambda: recover_omega_algebraic(lay, y, w0, sim.gyro, gyro_axes=gyro)),
    ):
        try:
            est[name] = baseline()
        except GfimuError as exc:  # the layout gives that estimator nothing to work with
            unavailable[name] = str(exc)
    settle = min(int(args.settle * args.fs), n - 1)
    truth_nav = nav.strapdown(t, w, f)
    rows: list[list[str]] = []
    report: dict[str, dict[str, Any]] = {}
    diverged: dict[str, float] = {}
    for name, omega in est.items():
        err = omega - w
        rms = _rms(err[settle:])
        when = divergence_time(t, omega)
        if when is None:
            sol = nav.strapdown(t, omega, f)
            att = float(np.degrees(nav.attitude_error(sol.q[-1:], truth_nav.q[-1:])[0]))
            pos = float(np.linalg.norm(sol.p[-1] - truth_nav.p[-1]))
            worst = float(np.nanmax(np.abs(err[settle:])))
            rows.append([name, *(_sci(v) for v in rms), _sci(worst), fmt(att, 4), _sci(pos)])
        else:
            att = pos = worst = math.inf
            diverged[name] = when
            rows.append([name, *(["-"] * 6)])
        report[name] = {"rms": rms, "max": worst, "attitude_error_deg": att, "position_error_m": pos}
        report[name]["diverged_after_s"] = when
    if args.plot:
        _plot(args.plot, t, w, est, f"{args.layout}, {args.trajectory}, {rate:g} rad/s", diverged)
    if args.json:
        print_json(
            {
                "layout": args.layout,
                "trajectory": args.trajectory,
                "rate": rate,
                "fs": args.fs,
                "duration": args.duration,
                "accel_sd": float(np.max(accel_sd)),
                "gyro_axes": gyro,
                "settle": args.settle,
                "estimators": report,
                "unavailable": unavailable,
            }
        )
        return 0
    say(
        f"{args.layout} (N = {lay.n}), {args.trajectory} at {rate:g} rad/s, {args.duration:g} s at {args.fs:g} Hz, "
        f"accel noise {np.max(accel_sd):.3g} m/s^2 per sample{', gyros ' + gyro if gyro else ''}, "
        f"initial error {args.omega0_error:g} rad/s"
    )
    print(f"RMS and max rate error after {args.settle:g} s (rad/s); navigation error at the end:\n")
    headers = ["estimator", "rms x", "rms y", "rms z", "max", "attitude (deg)", "position (m)"]
    print(table(headers, rows))
    for name, when in diverged.items():
        say(
            f"{name}: diverged after {when:.3g} s (its rate passed {_DIVERGED:g} rad/s), so it has no RMS "
            "or navigation error",
            indent="    ",
        )
    for name, why in unavailable.items():
        print()
        say(f"{name}: not available for this layout ({why})", indent="    ")
    if args.plot:
        print(f"\nerror curves: {args.plot}")
    return 0


def _sci(v: float) -> str:
    return "inf" if not math.isfinite(v) else f"{v:.3e}"


#: What each estimator of the plot is, for its legend entry.
METHOD_NOTES = {
    "EKF": "differential eqs. predict,\nalgebraic eqs. update",
    "differential only": "wdot integrated",
    "algebraic only": "w from the squared terms\nof one sample",
}


def _plot(
    path: str,
    t: np.ndarray,
    w: np.ndarray,
    est: dict[str, np.ndarray],
    title: str,
    diverged: dict[str, float],
) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise GfimuError("--plot needs matplotlib: pip install 'gfimu[plot]'") from None
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    for i, (name, omega) in enumerate(est.items()):
        gone = _gone(omega)
        diff = np.where(gone[:, None], 0.0, omega - w)
        err = np.where(gone, np.nan, np.linalg.norm(diff, axis=1))
        label = f"{name}\n({METHOD_NOTES[name]})" if name in METHOD_NOTES else name
        # The first (the filter) on top: the noisier snapshot estimates would hide it.
        (line,) = ax.semilogy(t, err, label=label, lw=1, zorder=3 + len(est) - i)
        if name in diverged:
            k = int(np.argmax(gone))
            last = k - 1 if k > 0 else 0
            ax.axvline(diverged[name], color=line.get_color(), ls=":", lw=1)
            if np.isfinite(err[last]):
                ax.plot(t[last], err[last], "x", color=line.get_color(), ms=8, mew=2)
            ax.annotate(
                f"{name}:\ndiverged after {diverged[name]:.3g} s",
                xy=(diverged[name], 0.5),
                xycoords=("data", "axes fraction"),
                xytext=(6, 0),
                textcoords="offset points",
                color=line.get_color(),
                fontsize=9,
                va="center",
                bbox={"fc": "white", "ec": "none", "alpha": 0.8, "pad": 1.5},
            )
    ax.set_xlabel("time (s)")
    ax.set_ylabel("|rate error| (rad/s)")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, fontsize=9)
    fig.savefig(path, dpi=120)
    plt.close(fig)
