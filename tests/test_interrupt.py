"""Ctrl-C interrupts every long call within half a second.

Each case runs in a subprocess: it prepares its inputs, prints ``ready`` and starts a call that
would take many seconds; the test sends SIGINT 0.3 s later and the subprocess reports when it
caught KeyboardInterrupt (on the system-wide monotonic clock).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from _mimu4444 import DATA
from _signals import default_sigint

pytestmark = [
    pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a subprocess is POSIX"),
    pytest.mark.latency,
]

SETUP = """
import numpy as np, gfimu
lay = gfimu.presets.get("son2026_fig6", l=0.1)
"""

#: name -> (set-up code, the long call). Each call would run for many seconds uninterrupted.
CASES = {
    "optimize": ("", "gfimu.design.optimize(6, 0.1, budget=10**9)"),
    "random_sweep": (
        "",
        "gfimu.design.random_sweep(6, 0.1, n_layouts=10**8, chunk_size=10**6, executor='serial', progress=False)",
    ),
    "random_sweep_processes": (
        "",
        "gfimu.design.random_sweep(6, 0.1, n_layouts=10**7, chunk_size=10**5, executor='process', workers=2, progress=False)",
    ),
    "sweep": (
        "grid = {'l': np.linspace(0.01, 1.0, 10**6)}",
        "gfimu.design.sweep('son2026_fig6', grid, executor='serial', progress=False, chunk_size=10**4)",
    ),
    "tolerance": (
        "",
        "gfimu.design.tolerance(lay, 1e-3, 1e-3, n_samples=10**8, chunk_size=10**6, executor='serial', progress=False)",
    ),
    "kf_index": (
        "",
        "gfimu.kf_index(lay, [0.0, 0.0, 0.0], fs=1000.0, accel_sd=1e-3, max_iterations=10**10)",
    ),
    "monte_carlo": (
        "traj = gfimu.trajectories.coning()",
        "gfimu.monte_carlo(lay, traj, 1000.0, 5000.0, gfimu.AccelNoise(vrw=1e-3), seeds=4, executor='serial', progress=False)",
    ),
    "simulate": (
        "traj = gfimu.trajectories.coning()",
        "gfimu.simulate(lay, traj, fs=1000.0, duration=2e4, noise=gfimu.AccelNoise(vrw=1e-3))",
    ),
    "ekf_run": (
        "ekf = gfimu.DifferentialAlgebraicEkf(lay, fs=1000.0, accel_sd=1e-3, omega0=[1.0, 2.0, 3.0])\n"
        "y = np.tile(lay.h_matrix() @ np.r_[0, 0, 0, 6.0, 3.0, 2.0, 1.0, 4.0, 9.0, 0, 0, -9.8], (4 * 10**6, 1))",
        "ekf.run(y)",
    ),
    "ekf_construction": (
        "rng = np.random.default_rng(0)\n"
        "big = gfimu.Layout(rng.normal(size=(1000, 3)) * 0.1, rng.normal(size=(1000, 3)))",
        "gfimu.DifferentialAlgebraicEkf(big, fs=1000.0, accel_sd=1e-3, omega0=[1.0, 2.0, 3.0])",
    ),
    "calibrate": (
        "from gfimu.calibration import calibrate, static_intervals\n"
        f"rec = gfimu.io.read_mimu4444({str(DATA / 'exp_1.bin')!r})\niv = static_intervals(rec)",
        "calibrate(rec, intervals=iv)",
    ),
    "static_intervals": (
        "from gfimu.calibration import static_intervals\n"
        "lay24 = gfimu.io.mimu4444_layout()\nn = 1_500_000\n"
        "rec = gfimu.io.ArrayRecording(t=np.arange(n) / 62.5, accel=np.random.default_rng(0).normal(size=(n, 24)), layout=lay24)",
        "static_intervals(rec)",
    ),
    "indices_batch": (
        "p = np.broadcast_to(lay.positions, (3 * 10**6, *lay.positions.shape))\n"
        "d = np.broadcast_to(lay.directions, p.shape)",
        "gfimu.indices_batch(p, d)",
    ),
    "estimate_ls": (
        "lay12 = gfimu.presets.get('edwan2011', l=0.1)\ny = np.ones((10**7, 12))",
        "gfimu.estimate_ls(lay12, y, threads=1)",
    ),
}

CHILD = """
import sys, time
{setup}
{prepare}
print("ready", flush=True)
start = time.monotonic()
try:
    {call}
except KeyboardInterrupt:
    print(f"interrupted {{time.monotonic():.6f}} after {{time.monotonic() - start:.3f}}", flush=True)
    sys.exit(0)
print(f"finished after {{time.monotonic() - start:.3f}} s", flush=True)
"""


@pytest.mark.parametrize("case", list(CASES))
def test_ctrl_c_raises_keyboard_interrupt_within_half_a_second(case: str) -> None:
    prepare, call = CASES[case]
    code = CHILD.format(setup=SETUP, prepare=textwrap.dedent(prepare), call=call)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-c", code],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        preexec_fn=default_sigint,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.strip() == "ready", f"the child did not start: {line!r} {proc.stderr.read()}"  # type: ignore[union-attr]
        time.sleep(0.3)
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    words = out.split()
    assert words and words[0] == "interrupted", f"{case}: {out!r} {err[-2000:]!r}"
    latency = float(words[1]) - sent
    print(f"{case}: KeyboardInterrupt {latency * 1e3:.0f} ms after SIGINT")
    assert latency < 0.5, f"{case}: KeyboardInterrupt {latency:.3f} s after SIGINT"


def test_ctrl_c_ends_reproduce_mimu4444_within_half_a_second() -> None:
    # Five seconds in, the reproduction is calibrating the board (or past it): SIGINT ends the
    # process with status 130 and one line, the process exit included.
    argv = [sys.executable, "-m", "gfimu.cli", "reproduce", "mimu4444", str(DATA)]
    proc = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=default_sigint
    )
    try:
        time.sleep(5.0)
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        latency = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err[-2000:]
    assert err.strip().splitlines()[-1] == "gfimu: error: interrupted"
    print(f"reproduce mimu4444: exited {latency * 1e3:.0f} ms after SIGINT")
    assert latency < 0.5, f"reproduce mimu4444 exited {latency:.3f} s after SIGINT"
