"""``gfimu compare``: the EKF beside differential-only integration and algebraic-only recovery.

Simulates a preset (or layout file) on a trajectory, runs the three estimators of DESIGN §7 on
the same samples and prints the RMS error per axis of each, with the attitude and position
error that error becomes through strapdown navigation (true specific force, so only the rate
error counts). ``--plot`` draws the error curves.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from gfimu import _compare_local as local
from gfimu import nav
from gfimu._core import GfimuError
from gfimu.cli._common import add_layout_arguments, fmt, load_layout, print_json, resolve_gyro, table
from gfimu.ekf import Ekf

#: RBA-500 velocity random walk, m/s/sqrt(s) (Table 3: 0.00734 m/s/sqrt(h)).
RBA500_VRW = 0.00734 / 60.0
_DEFAULT_RATE = {"stationary": 0.0, "spin": 10.0, "coning": 10.0, "projectile": 2 * math.pi * 25}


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
        "--trajectory", choices=local.TRAJECTORIES, default="spin", help="motion to simulate (default spin)"
    )
    p.add_argument("--rate", type=float, default=None, metavar="RAD_S", help="main rate (rad/s)")
    p.add_argument("--duration", type=float, default=5.0, metavar="S", help="seconds (default 5)")
    p.add_argument("--fs", type=float, default=1000.0, metavar="HZ", help="sample rate (default 1000)")
    p.add_argument(
        "--accel-sigma",
        type=float,
        default=None,
        metavar="M_S2",
        help="white noise per sample (default: RBA-500 VRW at --fs)",
    )
    p.add_argument(
        "--omega0-error", type=float, default=0.5, metavar="RAD_S", help="initial error (default 0.5)"
    )
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    p.add_argument(
        "--settle", type=float, default=1.0, metavar="S", help="skip this long in the RMS (default 1)"
    )
    p.add_argument("--plot", default=None, metavar="FILE", help="save the error curves (png, pdf, svg)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def _rms(err: np.ndarray) -> list[float]:
    if not np.all(np.isfinite(err)):
        return [math.inf] * 3
    return np.sqrt(np.mean(err**2, axis=0)).tolist()


def run(args: argparse.Namespace) -> int:
    lay = load_layout(args.layout, args.l)
    gyro = resolve_gyro(args.gyro, lay)
    if gyro:
        raise GfimuError("gfimu compare simulates GF-IMUs only for now (use --gyro '')")
    if not (args.fs > 0 and math.isfinite(args.fs)):
        raise GfimuError(f"--fs must be positive, got {args.fs}")
    if not (args.duration > 0 and math.isfinite(args.duration)):
        raise GfimuError(f"--duration must be positive, got {args.duration}")
    n = round(args.duration * args.fs)
    if n < 2:
        raise GfimuError("--duration * --fs must give at least 2 samples")
    sigma = RBA500_VRW * math.sqrt(args.fs) if args.accel_sigma is None else args.accel_sigma
    if not (sigma > 0 and math.isfinite(sigma)):
        raise GfimuError(f"--accel-sigma must be positive, got {sigma}")
    rate = _DEFAULT_RATE[args.trajectory] if args.rate is None else args.rate
    t, w, wd, f = local.truth(args.trajectory, n, args.fs, rate)
    y = local.outputs(lay, w, wd, f, sigma, args.seed)
    e0 = args.omega0_error * np.array([1.0, -1.0, 1.0]) / math.sqrt(3.0)
    w0 = w[0] + e0
    ekf = Ekf(lay, args.fs, sigma, w0, p0=max(args.omega0_error**2, 1e-6))
    est = {
        "EKF": ekf.run(y).omega,
        "differential only": local.differential_only(lay, y, args.fs, w0),
        "algebraic only": local.algebraic_only(lay, y, w0),
    }
    settle = min(int(args.settle * args.fs), n - 1)
    truth_nav = nav.strapdown(t, w, f)
    rows, report = [], {}
    for name, omega in est.items():
        err = omega - w
        rms = _rms(err[settle:])
        finite = bool(np.all(np.isfinite(omega)))
        if finite:
            sol = nav.strapdown(t, omega, f)
            att = float(np.degrees(nav.attitude_error(sol.q[-1:], truth_nav.q[-1:])[0]))
            pos = float(np.linalg.norm(sol.p[-1] - truth_nav.p[-1]))
        else:
            att = pos = math.inf
        report[name] = {"rms": rms, "max": float(np.nanmax(np.abs(err[settle:]))) if finite else math.inf}
        report[name].update({"attitude_error_deg": att, "position_error_m": pos})
        rows.append([name, *(_sci(v) for v in rms), _sci(report[name]["max"]), fmt(att, 4), _sci(pos)])
    if args.plot:
        _plot(args.plot, t, w, est, f"{args.layout}, {args.trajectory}, {rate:g} rad/s")
    if args.json:
        print_json(
            {
                "layout": args.layout,
                "trajectory": args.trajectory,
                "rate": rate,
                "fs": args.fs,
                "duration": args.duration,
                "accel_sigma": sigma,
                "settle": args.settle,
                "estimators": report,
            }
        )
        return 0
    print(
        f"{args.layout} (N = {lay.n}), {args.trajectory} at {rate:g} rad/s, {args.duration:g} s at {args.fs:g} Hz, "
        f"accel noise {sigma:.3g} m/s^2 per sample, initial error {args.omega0_error:g} rad/s"
    )
    print(f"RMS and max rate error after {args.settle:g} s (rad/s); navigation error at the end:\n")
    headers = ["estimator", "rms x", "rms y", "rms z", "max", "attitude (deg)", "position (m)"]
    print(table(headers, rows))
    if args.plot:
        print(f"\nerror curves: {args.plot}")
    return 0


def _sci(v: float) -> str:
    return "inf" if not math.isfinite(v) else f"{v:.3e}"


def _plot(path: str, t: np.ndarray, w: np.ndarray, est: dict[str, np.ndarray], title: str) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise GfimuError("--plot needs matplotlib: pip install 'gfimu[plot]'") from None
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    for name, omega in est.items():
        err = np.linalg.norm(omega - w, axis=1)
        ax.semilogy(t, np.where(np.isfinite(err), err, np.nan), label=name, lw=1)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("|rate error| (rad/s)")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.savefig(path, dpi=120)
    plt.close(fig)
