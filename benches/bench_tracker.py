"""gfimu.estimate_rate(rec, "tracker") end to end beside gfimu.DifferentialAlgebraicEkf.run, in one run.

A simulated MIMU4444-like board: eight triads at the corners of a 19 x 19 x 2 mm box (24
channels; near-planar, so the image bank holds four images: w, -w, the mirror across the board
and its negative), 62.5 Hz, a hand-like tumble of rates up to about 20 rad/s, white noise of
0.04 m/s^2, each triad a chip on its own clock sampling 0-1 ms before the record time (a
sawtooth per chip). Timed, each from the same recording, in rounds that take every case in turn
(median over --repeats rounds of the CPU time of the process, which a machine busy with other
jobs inflates far less than wall time):

- ``estimate_rate(rec, "tracker", use_gyro=False)``: the image chosen (the default for the
  accelerometers alone), on the recording without ages;
- the same with ``choose_image=False`` (the plain tracker);
- with the timing model: ``use_timing=True, choose_image=False`` on the recording with
  ``accel_clock`` and ``sample_age``;
- ``estimate_rate(rec, "tracker", use_gyro=False)`` on the recording with ages (its defaults:
  the ages used, the image chosen on the channels moved to the record time);
- ``gfimu.DifferentialAlgebraicEkf(layout, fs, accel_sd, omega0).run(accel)``: the paper's
  filter on the same layout and samples.

A sample is one record (all 24 channels at one time).

    .venv/bin/python benches/bench_tracker.py [--duration 600] [--repeats 7]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Callable

import numpy as np

import gfimu
from gfimu import trajectories as tr
from gfimu.io import ArrayRecording
from gfimu.io.mimu4444 import IMU_POSITIONS

FS = 62.5
SD = 0.04
LAYOUT = gfimu.Layout(np.repeat(IMU_POSITIONS, 3, axis=0), np.tile(np.eye(3), (8, 1)))
CLOCK = np.repeat(np.arange(8), 3)
PHASE = np.array([0.12, 0.83, 0.47, 0.05, 0.66, 0.29, 0.91, 0.38])
DRIFT = np.array([-2.6, 1.1, -0.4, 2.3, -1.7, 0.6, -3.1, 1.9])
MOTION = tr.sinusoidal(amplitude=(1.2, 0.9, 0.7), frequency_hz=(2.1, 1.7, 1.3), rate=(2.0, 0.0, 5.0))


def sawtooth(t: np.ndarray) -> np.ndarray:
    """Per-chip ages, s: ``P frac(phase_g + drift_g t)`` with P = 1 ms."""
    return 1e-3 * np.mod(PHASE + DRIFT * np.asarray(t)[:, None], 1.0)


def recordings(duration: float) -> tuple[ArrayRecording, ArrayRecording, np.ndarray]:
    """The recording without ages, the one with them, and the true rate at the first sample."""
    noise = gfimu.AccelNoise(vrw=SD / math.sqrt(FS))
    plain = gfimu.simulate(LAYOUT, MOTION, fs=FS, duration=duration, noise=noise, seed=5)
    aged = gfimu.simulate(
        LAYOUT, MOTION, fs=FS, duration=duration, noise=noise, seed=5, sample_age=sawtooth, clock=CLOCK
    )
    rec = ArrayRecording(t=plain.t, accel=plain.y, layout=LAYOUT)
    rec_aged = ArrayRecording(
        t=aged.t, accel=aged.y, layout=LAYOUT, accel_clock=CLOCK, sample_age=aged.sample_age
    )
    return rec, rec_aged, np.asarray(plain.omega[0])


def cpu_time(run: Callable[[], object]) -> float:
    t0 = time.process_time()
    run()
    return time.process_time() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=600.0, help="s of recording (62.5 Hz)")
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    rec, rec_aged, w0 = recordings(args.duration)
    n = rec.accel.shape[0]
    kw = dict(accel_sd=SD, omega0=w0, progress=False, use_gyro=False)
    y = np.ascontiguousarray(rec.accel)
    cases: dict[str, Callable[[], object]] = {
        "tracker, image chosen": lambda: gfimu.estimate_rate(rec, "tracker", **kw),
        "tracker, choose_image=False": lambda: gfimu.estimate_rate(rec, "tracker", choose_image=False, **kw),
        "tracker, ages (use_timing, no image)": lambda: gfimu.estimate_rate(
            rec_aged, "tracker", use_timing=True, choose_image=False, **kw
        ),
        "tracker, ages, defaults": lambda: gfimu.estimate_rate(rec_aged, "tracker", **kw),
        "DifferentialAlgebraicEkf.run": lambda: gfimu.DifferentialAlgebraicEkf(LAYOUT, FS, SD, w0).run(y),
    }
    times: dict[str, list[float]] = {name: [] for name in cases}
    for run in cases.values():
        run()  # warm-up: imports, first-call set-up
    for _ in range(args.repeats):
        for name, run in cases.items():
            times[name].append(cpu_time(run))
    med = {name: statistics.median(v) for name, v in times.items()}
    ekf = med["DifferentialAlgebraicEkf.run"]
    print(
        f"estimate_rate(rec, 'tracker', use_gyro=False) beside DifferentialAlgebraicEkf.run: "
        f"{n} samples x 24 channels ({args.duration:g} s at {FS:g} Hz), median of {args.repeats} rounds (CPU time)"
    )
    for name, t in med.items():
        print(
            f"{name:40s}: {n / t / 1e6:6.2f} M samples/s  ({1e9 * t / n:7.1f} ns/sample)  "
            f"{t / ekf:5.2f}x the paper's filter   [min {n / min(times[name]) / 1e6:.2f} M/s]"
        )


if __name__ == "__main__":
    main()
