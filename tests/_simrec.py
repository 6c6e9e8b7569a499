"""Simulated MIMU4444-like recordings with a known calibration (independent of the core).

The truth model, written out here from first principles:
  at rest, orientation m:  y_j = k_j . f_m + b_j            (|f_m| = gravity)
                           y_i = b_i                        (gyros)
  in motion:               y_j = k_j . (s + wdot x r_j + w x (w x r_j)) + b_j
                           y_i = kg_i . w(t - tau) + bg_i
with white Gaussian noise; the motion is a sum of sinusoids (w analytic, wdot its derivative).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import gfimu
from gfimu.io.mimu4444 import IMU_POSITIONS, mimu4444_layout

G = 9.81


@dataclass
class Truth:
    k: np.ndarray  # (24, 3) sensing vectors
    b: np.ndarray  # (24,)
    r: np.ndarray  # (8, 3) IMU positions
    kg: np.ndarray  # (24, 3)
    bg: np.ndarray  # (24,)
    tau: float

    @property
    def gain(self) -> np.ndarray:
        return np.linalg.norm(self.k, axis=1)

    @property
    def gyro_gain(self) -> np.ndarray:
        return np.linalg.norm(self.kg, axis=1)


def truth(seed: int) -> Truth:
    rng = np.random.default_rng(seed)
    d = np.tile(np.eye(3), (8, 1))
    return Truth(
        k=d * (1 + 0.005 * rng.standard_normal((24, 1))) + 0.005 * rng.standard_normal((24, 3)),
        b=0.2 * rng.standard_normal(24),
        r=IMU_POSITIONS + 2e-4 * rng.standard_normal((8, 3)),
        kg=d * (1 + 0.01 * rng.standard_normal((24, 1))) + 0.005 * rng.standard_normal((24, 3)),
        bg=0.01 * rng.standard_normal(24),
        tau=4e-4,
    )


def _motion(rng: np.random.Generator):
    amp = 4.0 * rng.standard_normal((3, 3))
    phase = 3.0 * rng.standard_normal((3, 3))
    freq = np.array([0.4, 1.1, 2.3])

    def w(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        om = 2 * math.pi * freq
        arg = om[None, :, None] * t[:, None, None] + phase[None]
        wv = (amp[None] * np.sin(arg)).sum(axis=1)
        wd = (amp[None] * om[None, :, None] * np.cos(arg)).sum(axis=1)
        return wv, wd

    return w


def simulate(
    tr: Truth,
    seed: int,
    *,
    orientations: int = 14,
    per_interval: int = 150,
    n_dynamic: int = 2500,
    static_sd: float = 0.04,
    dynamic_sd: float = 0.05,
    gyro_sd: float = 0.005,
    gyro_range: float = math.inf,
    fs: float = 62.5,
) -> tuple[gfimu.io.ArrayRecording, list[tuple[int, int]]]:
    """A recording (static blocks back to back, then the dynamic phase) and its intervals."""
    rng = np.random.default_rng(seed)
    accel, gyro, iv = [], [], []
    for m in range(orientations):
        f = rng.standard_normal(3)
        f *= G / np.linalg.norm(f)
        accel.append(tr.k @ f + tr.b + static_sd * rng.standard_normal((per_interval, 24)))
        gyro.append(tr.bg + gyro_sd * rng.standard_normal((per_interval, 24)))
        iv.append((m * per_interval, (m + 1) * per_interval))
    if n_dynamic:
        w_of = _motion(rng)
        t = np.arange(n_dynamic) / fs
        w, wd = w_of(t)
        s = np.column_stack([3 * np.sin(1.3 * t), 3 * np.cos(0.7 * t), G + 2 * np.sin(2.1 * t)])
        r = np.repeat(tr.r, 3, axis=0)  # (24, 3) per channel
        u = (
            s[:, None, :]
            + np.cross(wd[:, None, :], r[None])
            + np.cross(w[:, None, :], np.cross(w[:, None, :], r[None]))
        )
        accel.append(
            np.einsum("jk,njk->nj", tr.k, u) + tr.b + dynamic_sd * rng.standard_normal((n_dynamic, 24))
        )
        wl, _ = w_of(t - tr.tau)
        g = wl @ tr.kg.T + tr.bg + gyro_sd * rng.standard_normal((n_dynamic, 24))
        gyro.append(np.clip(g, -gyro_range, gyro_range))
    a = np.vstack(accel)
    gy = np.vstack(gyro)
    n = a.shape[0]
    rec = gfimu.io.ArrayRecording(
        t=np.arange(n) / fs,
        accel=a,
        layout=mimu4444_layout(),
        gyro=gy,
        gyro_directions=np.tile(np.eye(3), (8, 1)),
        gyro_positions=np.repeat(IMU_POSITIONS, 3, axis=0),
        accel_range=math.inf,
        gyro_range=gyro_range,
        fs=fs,
        meta={"source": f"simulated seed {seed}"},
        gyro_names=tuple(f"imu{k + 1}.g{ax}" for k in range(8) for ax in "xyz"),
    )
    return rec, iv


def in_gauge(
    tr: Truth,
    nominal_dirs: np.ndarray,
    nominal_pos: np.ndarray,
    nominal_gyro: np.ndarray,
    *,
    per_axis: bool = False,
) -> Truth:
    """The truth expressed in the gauge of the calibration: rotation by orthogonal Procrustes
    of the sensing vectors onto the nominal directions, gyro gains scaled to the nominal mean,
    positions scaled accordingly and shifted to the nominal mean position (``per_axis``: one
    position per channel, the mean of each axis's channels shifted to its nominal mean; ``r``
    is then (24, 3))."""
    m = tr.k.T @ nominal_dirs  # sum_j k_j d_j^T
    u, _, vt = np.linalg.svd(m)
    rot = vt.T @ np.diag([1, 1, np.sign(np.linalg.det(vt.T @ u.T))]) @ u.T
    k = tr.k @ rot.T
    kg = tr.kg @ rot.T
    r = (np.repeat(tr.r, 3, axis=0) if per_axis else tr.r) @ rot.T
    c = np.linalg.norm(kg, axis=1).mean() / np.linalg.norm(nominal_gyro, axis=1).mean()
    kg = kg / c
    r = r / c**2
    if per_axis:
        nom = np.repeat(nominal_pos, 3, axis=0)
        for ax in range(3):
            r[ax::3] -= (r[ax::3] - nom[ax::3]).mean(axis=0)
    else:
        r = r - (r - nominal_pos).mean(axis=0)
    return Truth(k=k, b=tr.b, r=r, kg=kg, bg=tr.bg, tau=tr.tau / c)
