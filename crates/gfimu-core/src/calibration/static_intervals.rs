//! Automatic detection of the intervals at rest in a recording.
//!
//! A sample is at rest when, over a centred window, every channel's standard deviation stays
//! below `threshold` times that channel's noise floor (the `floor_quantile` quantile of its
//! windowed standard deviations over the whole recording, which needs a fraction of at least
//! `floor_quantile` of the recording at rest), and every gyro's windowed mean stays within
//! `threshold` noise floors of its median at rest (a slow steady rotation has a low
//! standard deviation but a rate). Runs at rest of at least `min_length` samples are kept,
//! shortened by `margin` samples at both ends to leave out the settling after a move.
//! Samples that are not finite or are saturated are left out of every statistic.
//!
//! ```
//! use gfimu_core::calibration::static_intervals::{StaticDetector, static_intervals};
//! // One channel: rest, a burst of motion, rest.
//! let mut x = vec![0.0; 3000];
//! for (i, v) in x.iter_mut().enumerate() {
//!     *v = 1e-3 * ((i * 7919 % 101) as f64 - 50.0); // small deterministic "noise"
//!     if (1000..2000).contains(&i) { *v += (i as f64 * 0.1).sin(); }
//! }
//! let det = StaticDetector { window: 31, threshold: 3.0, floor_quantile: 0.1, min_length: 200, margin: 10 };
//! let iv = static_intervals(&x, 1, f64::INFINITY, None, &det).unwrap();
//! assert_eq!(iv.len(), 2);
//! assert!(iv[0].1 <= 1000 && iv[1].0 >= 2000);
//! ```

use alloc::vec;
use alloc::vec::Vec;

use super::static_positions::usable;
use crate::error::{Error, Result};
use crate::interrupt::{self, KeepGoing};

/// Settings of [`static_intervals`] (all lengths in samples).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticDetector {
    /// Length of the centred window of the statistics (at least 3).
    pub window: usize,
    /// Multiple of a channel's noise floor below which it is at rest (> 1).
    pub threshold: f64,
    /// Quantile of the windowed standard deviations taken as the noise floor, in (0, 1).
    pub floor_quantile: f64,
    /// Shortest run at rest kept (before the margins are cut).
    pub min_length: usize,
    /// Samples cut at both ends of every run.
    pub margin: usize,
}

/// One channel of an `(n, width)` row-major table.
struct Column<'a> {
    data: &'a [f64],
    width: usize,
    col: usize,
    range: f64,
}

impl Column<'_> {
    fn get(&self, i: usize) -> Option<f64> {
        let v = self.data[i * self.width + self.col];
        usable(v, self.range).then_some(v)
    }
}

/// Windowed mean and standard deviation of one channel (NaN where fewer than half the window
/// is usable).
fn windowed(col: &Column<'_>, n: usize, window: usize) -> (Vec<f64>, Vec<f64>) {
    let offset = (0..n).find_map(|i| col.get(i)).unwrap_or(0.0);
    let mut c0 = vec![0u32; n + 1];
    let mut c1 = vec![0.0; n + 1];
    let mut c2 = vec![0.0; n + 1];
    for i in 0..n {
        let (k, s, q) = match col.get(i) {
            Some(v) => (1, v - offset, (v - offset) * (v - offset)),
            None => (0, 0.0, 0.0),
        };
        c0[i + 1] = c0[i] + k;
        c1[i + 1] = c1[i] + s;
        c2[i + 1] = c2[i] + q;
    }
    let h = window / 2;
    let need = (window / 2).max(2) as u32;
    let mut mean = vec![f64::NAN; n];
    let mut sd = vec![f64::NAN; n];
    for i in 0..n {
        let a = i.saturating_sub(h);
        let b = (i + h + 1).min(n);
        let k = c0[b] - c0[a];
        if k >= need {
            let kf = k as f64;
            let m = (c1[b] - c1[a]) / kf;
            let var = ((c2[b] - c2[a]) / kf - m * m).max(0.0) * kf / (kf - 1.0);
            mean[i] = m + offset;
            sd[i] = var.sqrt();
        }
    }
    (mean, sd)
}

fn quantile(values: &mut [f64], q: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let k = ((values.len() - 1) as f64 * q).round() as usize;
    let (_, v, _) = values.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    Some(*v)
}

/// The intervals at rest, as half-open `(start, stop)` sample ranges in increasing order.
///
/// `accel` is `(n, n_accel)` row-major with saturation threshold `accel_range`; `gyro`, when
/// present, is `(data, n_gyro, gyro_range)` with `n` rows too.
///
/// # Errors
/// [`Error::ShapeMismatch`] for tables of the wrong size, [`Error::OutOfRange`] for bad
/// settings.
pub fn static_intervals(
    accel: &[f64],
    n_accel: usize,
    accel_range: f64,
    gyro: Option<(&[f64], usize, f64)>,
    det: &StaticDetector,
) -> Result<Vec<(usize, usize)>> {
    static_intervals_with(
        accel,
        n_accel,
        accel_range,
        gyro,
        det,
        &mut interrupt::never(),
    )
}

/// [`static_intervals`] that calls `keep_going` before each channel's pass over the samples
/// (see [`crate::interrupt`]).
///
/// # Errors
/// Those of [`static_intervals`], and [`Error::Interrupted`] when `keep_going` says stop.
pub fn static_intervals_with(
    accel: &[f64],
    n_accel: usize,
    accel_range: f64,
    gyro: Option<(&[f64], usize, f64)>,
    det: &StaticDetector,
    keep_going: KeepGoing<'_>,
) -> Result<Vec<(usize, usize)>> {
    if n_accel == 0 || accel.len() % n_accel != 0 {
        return Err(Error::ShapeMismatch {
            argument: "accel (a multiple of the channel count)",
            expected: n_accel,
            got: accel.len(),
        });
    }
    let n = accel.len() / n_accel;
    if det.window < 3 {
        return Err(Error::OutOfRange {
            argument: "window",
            requirement: "at least 3 samples",
            value: det.window as f64,
        });
    }
    if !(det.threshold > 1.0 && det.threshold.is_finite()) {
        return Err(Error::OutOfRange {
            argument: "threshold",
            requirement: "a finite multiple of the noise floor above 1",
            value: det.threshold,
        });
    }
    if !(det.floor_quantile > 0.0 && det.floor_quantile < 1.0) {
        return Err(Error::OutOfRange {
            argument: "floor_quantile",
            requirement: "in (0, 1)",
            value: det.floor_quantile,
        });
    }
    let mut columns: Vec<(Column<'_>, bool)> = (0..n_accel)
        .map(|c| {
            (
                Column {
                    data: accel,
                    width: n_accel,
                    col: c,
                    range: accel_range,
                },
                false,
            )
        })
        .collect();
    if let Some((g, m, range)) = gyro {
        if m == 0 || g.len() != n * m {
            return Err(Error::ShapeMismatch {
                argument: "gyro (one row per accelerometer sample)",
                expected: n * m.max(1),
                got: g.len(),
            });
        }
        for c in 0..m {
            columns.push((
                Column {
                    data: g,
                    width: m,
                    col: c,
                    range,
                },
                true,
            ));
        }
    }
    let mut rest = vec![true; n];
    let mut seen = vec![false; n];
    let mut gyro_stats = Vec::new();
    for (col, is_gyro) in &columns {
        interrupt::check(keep_going)?;
        let (mean, sd) = windowed(col, n, det.window);
        let mut finite: Vec<f64> = sd.iter().copied().filter(|v| v.is_finite()).collect();
        let Some(floor) = quantile(&mut finite, det.floor_quantile) else {
            continue;
        };
        let scale = mean
            .iter()
            .copied()
            .find(|v| v.is_finite())
            .unwrap_or(0.0)
            .abs();
        let floor = floor.max(1e-12 * (1.0 + scale));
        for i in 0..n {
            if sd[i].is_finite() {
                seen[i] = true;
                if sd[i] > det.threshold * floor {
                    rest[i] = false;
                }
            }
        }
        if *is_gyro {
            gyro_stats.push((mean, floor));
        }
    }
    for i in 0..n {
        rest[i] &= seen[i];
    }
    // A steady rotation: the gyro's windowed mean away from its level at rest.
    for (mean, floor) in &gyro_stats {
        interrupt::check(keep_going)?;
        let mut at_rest: Vec<f64> = (0..n)
            .filter(|&i| rest[i] && mean[i].is_finite())
            .map(|i| mean[i])
            .collect();
        let Some(level) = quantile(&mut at_rest, 0.5) else {
            continue;
        };
        for i in 0..n {
            if mean[i].is_finite() && (mean[i] - level).abs() > det.threshold * floor {
                rest[i] = false;
            }
        }
    }
    let mut out = Vec::new();
    let mut i = 0;
    while i < n {
        if !rest[i] {
            i += 1;
            continue;
        }
        let a = i;
        while i < n && rest[i] {
            i += 1;
        }
        let b = i;
        if b - a >= det.min_length.max(1) && b - a > 2 * det.margin {
            out.push((a + det.margin, b - det.margin));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise(i: usize, c: usize) -> f64 {
        // deterministic zero-mean pseudo noise in [-0.5, 0.5]
        let x = (i as u64)
            .wrapping_mul(6364136223846793005)
            .wrapping_add(c as u64 * 1442695040888963407);
        ((x >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    }

    #[test]
    fn finds_rests_between_moves_and_ignores_nan() {
        let n = 6000;
        let (na, ng) = (3, 3);
        let mut acc = vec![0.0; n * na];
        let mut gyr = vec![0.0; n * ng];
        let moving = |i: usize| (1500..1800).contains(&i) || (3500..4000).contains(&i);
        for i in 0..n {
            for c in 0..na {
                acc[i * na + c] = [0.0, 0.0, 9.81][c] + 0.04 * noise(i, c);
            }
            for c in 0..ng {
                gyr[i * ng + c] = 0.01 + 0.005 * noise(i, c + 10);
            }
            if moving(i) {
                let t = i as f64 * 0.016;
                acc[i * na] += 3.0 * (7.0 * t).sin();
                gyr[i * ng + 2] += 2.0 * (5.0 * t).cos();
            }
            if i % 97 == 0 {
                acc[i * na + 1] = f64::NAN;
            }
        }
        let det = StaticDetector {
            window: 31,
            threshold: 3.0,
            floor_quantile: 0.1,
            min_length: 125,
            margin: 15,
        };
        let iv = static_intervals(&acc, na, 150.0, Some((&gyr, ng, 35.0)), &det).unwrap();
        assert_eq!(iv.len(), 3, "{iv:?}");
        for &(a, b) in &iv {
            assert!((a..b).all(|i| !moving(i)));
        }
        assert!(iv[0].0 <= 30 && iv[0].1 >= 1450);
        assert!(iv[2].1 >= n - 30);
    }

    #[test]
    fn steady_rotation_is_not_rest() {
        let n = 4000;
        let mut acc = vec![0.0; n];
        let mut gyr = vec![0.0; n];
        for i in 0..n {
            acc[i] = 9.81 + 0.04 * noise(i, 0);
            // a steady 0.2 rad/s over [2000, 3000): low standard deviation, but a rate
            gyr[i] = 0.005 * noise(i, 1) + if (2000..3000).contains(&i) { 0.2 } else { 0.0 };
        }
        let det = StaticDetector {
            window: 31,
            threshold: 3.0,
            floor_quantile: 0.1,
            min_length: 100,
            margin: 0,
        };
        let iv = static_intervals(&acc, 1, 150.0, Some((&gyr, 1, 35.0)), &det).unwrap();
        assert_eq!(iv.len(), 2, "{iv:?}");
        assert!(iv[0].1 <= 2000 + 16 && iv[1].0 >= 3000 - 16);
    }

    #[test]
    fn bad_settings_are_errors() {
        let x = [0.0; 30];
        let mut det = StaticDetector {
            window: 2,
            threshold: 3.0,
            floor_quantile: 0.1,
            min_length: 10,
            margin: 0,
        };
        assert!(static_intervals(&x, 1, 1.0, None, &det).is_err());
        det.window = 5;
        det.threshold = 0.5;
        assert!(static_intervals(&x, 1, 1.0, None, &det).is_err());
        det.threshold = 3.0;
        assert!(static_intervals(&x, 7, 1.0, None, &det).is_err());
        assert!(static_intervals(&x, 1, 1.0, Some((&x[..10], 1, 1.0)), &det).is_err());
        // all missing: no interval, no panic
        let nan = [f64::NAN; 30];
        assert!(
            static_intervals(&nan, 1, 1.0, None, &det)
                .unwrap()
                .is_empty()
        );
    }
}
