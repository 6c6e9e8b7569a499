"""gfimu.simulate against a vectorised numpy implementation of the same simulation, one core.

1,000,000 samples (1 kHz, 1000 s) of the 12-sensor Edwan et al. (2011) layout (l = 5 cm) on the
projectile trajectory (20 rev/s roll, 1 Hz coning of the nose) with the full accelerometer error
model: fixed + per-run bias, VRW, Gauss-Markov bias instability, scale factor, misalignment,
position error, quantisation and range. The numpy reference evaluates the same Euler-angle
kinematics, builds H for the same perturbed geometry, and draws the same kinds of noise (its own
random numbers); the Gauss-Markov recursion runs block-wise in closed form (blocks of 1000
samples). Before timing, both are run without noise and must agree to 1e-9.

Prints the best of the repeats, samples/s, and the ratio gfimu / numpy (lower is better). The
target is under 1 s for gfimu.

Run: .venv/bin/python benches/bench_sim.py [--samples 1000000] [--repeat 3]
"""

from __future__ import annotations

import os

for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse
import math
import time

import numpy as np

import gfimu

FS = 1000.0


def full_noise() -> gfimu.AccelNoise:
    return gfimu.AccelNoise(
        vrw=1.2233e-4,
        bias=1e-3,
        bias_sd=9.8e-3,
        bias_instability=5e-4,
        bias_instability_tau=100.0,
        scale_factor=1e-4,
        scale_factor_sd=5e-4,
        misalignment=(1e-3, -1e-3, 5e-4),
        misalignment_sd=1e-3,
        position_error=(1e-4, 0.0, -1e-4),
        position_error_sd=1e-4,
        quantization=1e-4,
        range=700.0,
    )


def h_rows(p: np.ndarray, d: np.ndarray) -> np.ndarray:
    rx, ry, rz = p.T
    dx, dy, dz = d.T
    sq1 = np.stack([dy * rz + dz * ry, dx * rz + dz * rx, dx * ry + dy * rx], axis=-1)
    sq2 = -np.stack([dy * ry + dz * rz, dx * rx + dz * rz, dx * rx + dy * ry], axis=-1)
    return np.concatenate([np.cross(p, d), sq1, sq2, d], axis=-1)


def angle(traj: gfimu.trajectories.Sinusoidal, i: int, t: np.ndarray) -> tuple[np.ndarray, ...]:
    w = 2 * np.pi * traj.frequency_hz[i]
    arg = w * t + traj.phase[i]
    a, r = traj.amplitude[i], traj.rate[i]
    return traj.offset[i] + r * t + a * np.sin(arg), r + a * w * np.cos(arg), -a * w * w * np.sin(arg)


def numpy_truth(traj: gfimu.trajectories.Sinusoidal, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(truth (n, 12), omega (n, 3)) from the z-y-x Euler kinematics."""
    p, pd, pdd = angle(traj, 0, t)
    th, thd, thdd = angle(traj, 1, t)
    _, psd, psdd = angle(traj, 2, t)
    sp, cp, st, ct = np.sin(p), np.cos(p), np.sin(th), np.cos(th)
    w = np.column_stack([pd - psd * st, thd * cp + psd * ct * sp, psd * ct * cp - thd * sp])
    wd = np.column_stack(
        [
            pdd - psdd * st - psd * thd * ct,
            thdd * cp - thd * pd * sp + psdd * ct * sp - psd * thd * st * sp + psd * pd * ct * cp,
            psdd * ct * cp - psd * thd * st * cp - psd * pd * ct * sp - thdd * sp - thd * pd * cp,
        ]
    )
    g = traj.gravity
    f = np.column_stack([traj.f_body[0] + g * st, traj.f_body[1] - g * ct * sp, traj.f_body[2] - g * ct * cp])
    q = np.column_stack(
        [w[:, 1] * w[:, 2], w[:, 0] * w[:, 2], w[:, 0] * w[:, 1], w[:, 0] ** 2, w[:, 1] ** 2, w[:, 2] ** 2]
    )
    return np.column_stack([wd, q, f]), w


def rodrigues(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    a = np.linalg.norm(m, axis=1, keepdims=True)
    k = np.divide(m, a, out=np.zeros_like(m), where=a > 0)
    return (
        v * np.cos(a)
        + np.cross(k, v) * np.sin(a)
        + k * np.sum(k * v, axis=1, keepdims=True) * (1 - np.cos(a))
    )


def gauss_markov(
    rng: np.random.Generator, n: int, m: int, sd: float, tau: float, block: int = 1000
) -> np.ndarray:
    phi = math.exp(-1.0 / (FS * tau))
    q = sd * math.sqrt(1 - phi * phi)
    out = np.empty((n, m))
    b = sd * rng.standard_normal(m)
    powers = phi ** np.arange(block + 1)
    for s in range(0, n, block):
        length = min(block, n - s)
        w = q * rng.standard_normal((length, m))
        # b_{s+i} = phi^i b_s + sum_{j < i} phi^(i-1-j) w_j, by a scaled cumulative sum.
        scaled = np.cumsum(w / powers[1 : length + 1, None], axis=0) * powers[1 : length + 1, None]
        out[s : s + length] = powers[:length, None] * b
        out[s + 1 : s + length] += scaled[: length - 1]
        b = powers[length] * b + scaled[length - 1]
    return out


def numpy_simulate(lay: gfimu.Layout, traj, n: int, noise: gfimu.AccelNoise | None, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    truth, _ = numpy_truth(traj, t)
    m = lay.n
    pos, dirs = lay.positions, lay.directions
    if noise is None:
        return truth @ h_rows(pos, dirs).T
    # Per-run constants: misalignment (fixed + drawn perpendicular to d), position, bias, scale.
    e1 = np.cross(dirs, np.eye(3)[np.argmin(np.abs(dirs), axis=1)])
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(dirs, e1)
    z = rng.standard_normal((m, 7))
    mis = np.asarray(noise.misalignment) + noise.misalignment_sd * (z[:, 2:3] * e1 + z[:, 3:4] * e2)
    d_act = rodrigues(mis, dirs)
    p_act = pos + np.asarray(noise.position_error) + noise.position_error_sd * z[:, 4:7]
    bias = noise.bias + noise.bias_sd * z[:, 0]
    gain = 1 + noise.scale_factor + noise.scale_factor_sd * z[:, 1]
    y = (truth @ h_rows(p_act, d_act).T) * gain + bias
    y += float(noise.white_sd(FS)) * rng.standard_normal((n, m))
    y += gauss_markov(rng, n, m, float(noise.bias_instability), float(noise.bias_instability_tau))
    np.clip(y, -noise.range, noise.range, out=y)
    step = noise.quantization
    return step * np.round(y / step)


def timed(fn, repeat: int):
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
        del out
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    n = args.samples
    lay = gfimu.presets.get("edwan2011", l=0.05)
    traj = gfimu.trajectories.projectile()
    noise = full_noise()

    exact = gfimu.simulate(lay, traj, FS, 10_000 / FS)
    ref = numpy_simulate(lay, traj, 10_000, None, 0)
    diff = float(np.abs(exact.y - ref).max())
    assert diff < 1e-9, diff

    t_gf = timed(lambda: gfimu.simulate(lay, traj, FS, n / FS, noise=noise, seed=1), args.repeat)
    t_np = timed(lambda: numpy_simulate(lay, traj, n, noise, 1), args.repeat)
    t_gf0 = timed(lambda: gfimu.simulate(lay, traj, FS, n / FS), args.repeat)
    print(f"simulate {n:,} samples x {lay.n} sensors, projectile, full error model, one core")
    print(f"  gfimu.simulate (full errors)   {t_gf:7.3f} s   {n / t_gf / 1e6:6.2f} M samples/s")
    print(f"  gfimu.simulate (exact)         {t_gf0:7.3f} s   {n / t_gf0 / 1e6:6.2f} M samples/s")
    print(f"  numpy reference (full errors)  {t_np:7.3f} s   {n / t_np / 1e6:6.2f} M samples/s")
    print(f"  ratio gfimu / numpy = {t_gf / t_np:.2f}   (noise-free outputs agree to {diff:.1e} m/s^2)")


if __name__ == "__main__":
    main()
