//! The single-precision filter against the double-precision one on the same samples.

use alloc::vec::Vec;

use nalgebra::Matrix3;
use proptest::prelude::*;

use super::precision::rounding_tol;
use super::{Ekf, EkfModel, flags};
use crate::ekf;
use crate::layout::Sensor;
use crate::model::{output, variables};
use crate::presets;

/// A spin of Edwan's 12-channel layout (5 cm) from `w0` at the angular acceleration `wdot`,
/// 1 kHz, with uniform noise of standard deviation `sigma` from the seed: the samples (n x 12).
fn spin(w0: [f64; 3], wdot: [f64; 3], sigma: f64, n: usize, seed: u64) -> (Vec<Sensor>, Vec<f64>) {
    let sensors = presets::EDWAN2011.sensors(0.05).unwrap();
    let mut state = seed;
    let mut uniform = || {
        let z = crate::sim::noise::splitmix64(state);
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        2.0 * ((z >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    };
    let mut y = Vec::with_capacity(n * sensors.len());
    for k in 0..n {
        let t = k as f64 / 1000.0;
        let w = [
            w0[0] + wdot[0] * t,
            w0[1] + wdot[1] * t,
            w0[2] + wdot[2] * t,
        ];
        let x = variables(&w, &wdot, &[0.1, -0.2, 9.8]);
        for s in &sensors {
            y.push(output(s, &x) + sigma * 3f64.sqrt() * uniform());
        }
    }
    (sensors, y)
}

/// What the two filters did on the same samples.
struct Comparison {
    /// Largest `|w32 - w64| / |w64|` over the samples.
    deviation: f64,
    /// Whether every f32 covariance was symmetric positive definite on the state axes.
    spd: bool,
    /// Whether every f32 NIS was non-negative (or NaN where the sample was not used).
    nis_ok: bool,
    /// Whether the two filters flagged every sample alike.
    same_flags: bool,
}

fn compare(sensors: &[Sensor], y: &[f64], sigma: f64, omega0: [f64; 3], p0: f64) -> Comparison {
    let n = sensors.len();
    let sd = alloc::vec![sigma; n];
    let m64 = ekf::EkfModel::new(sensors, &ekf::EkfSpec::new(1000.0, &sd)).unwrap();
    let m32 = EkfModel::from_f64(&m64).unwrap();
    let mut f64_filter = ekf::Ekf::new(m64, omega0, p0).unwrap();
    let omega0_32 = omega0.map(|v| v as f32);
    let mut f32_filter = Ekf::new(m32, omega0_32, p0 as f32).unwrap();
    let mut out = Comparison {
        deviation: 0.0,
        spd: true,
        nis_ok: true,
        same_flags: true,
    };
    let mut y32 = alloc::vec![0.0f32; n];
    for row in y.chunks_exact(n) {
        for (a, &b) in y32.iter_mut().zip(row) {
            *a = b as f32;
        }
        let a = f64_filter.step(row, &[]).unwrap();
        let b = f32_filter.step(&y32, &[]).unwrap();
        let diff: f64 = (0..3)
            .map(|i| (f64::from(b.omega[i]) - a.omega[i]).powi(2))
            .sum();
        let norm: f64 = a.omega.iter().map(|v| v * v).sum();
        out.deviation = out.deviation.max((diff / norm).sqrt());
        let p = Matrix3::from_fn(|i, j| f64::from(b.covariance[i][j]));
        out.spd &= p == p.transpose() && p.cholesky().is_some();
        out.nis_ok &= b.nis >= 0.0 || (b.nis.is_nan() && b.flags & flags::USED == 0);
        out.same_flags &= a.flags == b.flags;
    }
    out
}

#[test]
fn follows_the_double_precision_filter_on_the_recorded_spin() {
    // The spin of `scripts/embedded.sh`'s fixture: from (20, -3, 5) rad/s at 10 rad/s^2 about x.
    let sigma = 4e-3 * 9.80665;
    let (s, y) = spin([20.0, -3.0, 5.0], [10.0, 0.0, 0.0], sigma, 2000, 11);
    let c = compare(&s, &y, sigma, [20.0, -3.0, 5.0], 1e-2);
    assert!(c.deviation <= 1e-4, "relative deviation {}", c.deviation);
    assert!(c.spd && c.nis_ok && c.same_flags);
}

#[test]
fn a_biased_channel_is_isolated_as_in_double_precision() {
    let sigma = 4e-3 * 9.80665;
    let (s, mut y) = spin([3.0, -4.0, 5.0], [0.0; 3], sigma, 1500, 3);
    for row in y.chunks_exact_mut(12).skip(500) {
        row[7] += 25.0 * sigma;
    }
    let c = compare(&s, &y, sigma, [3.0, -4.0, 5.0], 1e-2);
    assert!(c.deviation <= 1e-4, "relative deviation {}", c.deviation);
    assert!(c.spd && c.nis_ok && c.same_flags);
}

#[test]
fn strikes_are_counted_across_the_wrap_of_the_sample_clock() {
    // Rejections of one channel at `times` (samples), the f32 sample clock of the strikes
    // wrapping at 2^24: isolated (3 strikes within the 20-sample window) as with a clock that
    // does not wrap.
    let sigma = 4e-3 * 9.80665;
    let sensors = presets::EDWAN2011.sensors(0.05).unwrap();
    let sd = alloc::vec![sigma; 12];
    let m64 = ekf::EkfModel::new(&sensors, &ekf::EkfSpec::new(1000.0, &sd)).unwrap();
    let model = EkfModel::from_f64(&m64).unwrap();
    let isolated_after = |times: &[u64]| {
        let mut ws = alloc::vec![0.0f32; model.workspace_len()];
        super::state::clear_workspace(&mut ws);
        let mut state = super::state::initial_state(
            &nalgebra::Vector3::new(3.0, -4.0, 5.0),
            &Matrix3::identity(),
            20,
        );
        for &t in times {
            super::robust::strike(&model, &mut ws, &mut state, 7, t);
        }
        state.n_isolated
    };
    let wrap = 1u64 << 24;
    assert_eq!(isolated_after(&[wrap - 3, wrap + 2, wrap + 7]), 1);
    assert_eq!(isolated_after(&[100, 105, 110]), 1);
    // Far apart (beyond the window) the count starts again, across the wrap too.
    assert_eq!(isolated_after(&[wrap - 3, wrap + 100, wrap + 105]), 0);
    assert_eq!(
        isolated_after(&[3 * wrap - 40, 3 * wrap - 10, 3 * wrap + 15]),
        0
    );
    // At 2^30 samples f32 spaces its integers 128 apart: the time itself would not tell
    // 30 samples from 0.
    let late = 1u64 << 30;
    assert_eq!(isolated_after(&[late, late + 30, late + 60]), 0);
    assert_eq!(isolated_after(&[late, late + 5, late + 10]), 1);
}

#[test]
fn the_local_jacobian_is_the_models() {
    let w = [0.3f32, -1.7, 2.9];
    let local = super::small::dquad(&nalgebra::Vector3::from(w));
    let model = crate::model::quadratic_jacobian(&w.map(f64::from));
    assert_eq!(local, model.map(|v| v as f32));
}

#[test]
fn precision_dependent_tolerances_scale_with_the_unit_roundoff() {
    // Single precision: the multiple of f32::EPSILON; the double-precision values are above it.
    assert_eq!(rounding_tol(1e-9, 64.0), 64.0 * f32::EPSILON);
    assert_eq!(rounding_tol(1e-2, 64.0), 1e-2);
    assert_eq!(super::SECOND_ORDER_NEGLIGIBLE, f32::EPSILON);
    assert_eq!(crate::ekf::SECOND_ORDER_NEGLIGIBLE, 1e-9);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Garbage in single precision (NaN channels, a NaN sample, values near f32's overflow,
    /// infinities): the covariance stays finite, symmetric and positive semi-definite, the NIS
    /// non-negative, nothing panics.
    #[test]
    fn garbage_keeps_the_covariance_spd(seed in any::<u64>(), bad in 0u8..5) {
        let sigma = 4e-3 * 9.80665;
        let (s, y) = spin([20.0, -3.0, 5.0], [10.0, 0.0, 0.0], sigma, 300, seed);
        let sd = alloc::vec![sigma; 12];
        let m64 = ekf::EkfModel::new(&s, &ekf::EkfSpec::new(1000.0, &sd)).unwrap();
        let mut f = Ekf::new(EkfModel::from_f64(&m64).unwrap(), [20.0, -3.0, 5.0], 1e-2).unwrap();
        for (k, row) in y.chunks_exact(12).enumerate() {
            let mut y32: Vec<f32> = row.iter().map(|&v| v as f32).collect();
            match bad {
                1 if k % 5 == 0 => y32[k % 12] = f32::NAN,
                2 if k % 11 == 0 => y32.iter_mut().for_each(|v| *v = f32::NAN),
                3 if k % 13 == 0 => y32[0] = 1e37,
                4 if k % 7 == 0 => y32[k % 12] = f32::INFINITY,
                _ => {}
            }
            let r = f.step(&y32, &[]).unwrap();
            let p = Matrix3::from_fn(|i, j| r.covariance[i][j]);
            prop_assert!(p.iter().all(|v| v.is_finite()));
            prop_assert!(p == p.transpose());
            let eig = p.symmetric_eigenvalues();
            prop_assert!(eig.min() >= -64.0 * f32::EPSILON * eig.max(), "{eig}");
            prop_assert!(r.nis >= 0.0 || (r.nis.is_nan() && r.flags & flags::USED == 0));
        }
    }

    /// Random spins (rates of 5-30 rad/s about any axis, angular accelerations up to 5
    /// rad/s^2 per axis over 0.6 s, so the rate stays above 2 rad/s; noise seeds): the f32 rates stay within 1e-4 of the f64 ones, the covariance
    /// symmetric positive definite, the NIS non-negative.
    #[test]
    fn single_precision_stays_within_1e_4_of_double(
        axis in prop::array::uniform3(-1.0f64..1.0),
        rate in 5.0f64..30.0,
        wdot in prop::array::uniform3(-5.0f64..5.0),
        seed in any::<u64>(),
    ) {
        let norm = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        prop_assume!(norm > 0.1);
        let w0 = axis.map(|v| rate * v / norm);
        let sigma = 4e-3 * 9.80665;
        let (s, y) = spin(w0, wdot, sigma, 600, seed);
        let c = compare(&s, &y, sigma, w0, 1e-2);
        prop_assert!(c.deviation <= 1e-4, "relative deviation {}", c.deviation);
        prop_assert!(c.spd && c.nis_ok);
    }
}
