//! Array self-calibration (`gfimu_core::calibration::self_calibration::calibrate`) of a simulated
//! MIMU4444-like board: 8 triads (+-9.45 mm, +-1 mm), 24 accelerometer and 24 gyro channels,
//! 14 orientations at rest (150 samples each) and 3,000 samples of motion at 62.5 Hz, one
//! position per accelerometer channel: 265 board parameters jointly with the motion of every
//! sample. The time is dominated by the Schur complement of the per-sample motion (a stacked
//! rank-9 update per sample).
use criterion::{Criterion, criterion_group, criterion_main};
use gfimu_benches::{MIMU4444_IMUS, SplitMix};
use gfimu_core::calibration::Vec3;
use gfimu_core::calibration::gauge::{GaugeReference, ScaleGauge};
use gfimu_core::calibration::self_calibration::{
    BoardParameters, Estimate, Recording, Setup, calibrate,
};
use std::hint::black_box;

const G: f64 = 9.81;

struct Board {
    accel: Vec<f64>,
    gyro: Vec<f64>,
    setup: Setup,
}

fn normal(r: &mut SplitMix) -> f64 {
    // Box-Muller from two uniforms in (0, 1]
    let u = 0.5 * (r.uniform() + 1.0) + 1e-300;
    let v = 0.5 * (r.uniform() + 1.0);
    (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
}

fn nvec(r: &mut SplitMix) -> Vec3 {
    Vec3::new(normal(r), normal(r), normal(r))
}

fn board(n_dynamic: usize) -> Board {
    let mut r = SplitMix::new(7);
    let imu: Vec<Vec3> = MIMU4444_IMUS.iter().map(|&p| Vec3::from(p)).collect();
    let axes = [Vec3::x(), Vec3::y(), Vec3::z()];
    let dirs: Vec<Vec3> = (0..24).map(|j| axes[j % 3]).collect();
    let pos: Vec<Vec3> = (0..24).map(|j| imu[j / 3]).collect();
    let k: Vec<Vec3> = dirs
        .iter()
        .map(|d| d * (1.0 + 0.005 * normal(&mut r)) + nvec(&mut r) * 0.005)
        .collect();
    let b: Vec<f64> = (0..24).map(|_| 0.2 * normal(&mut r)).collect();
    let rr: Vec<Vec3> = pos.iter().map(|p| p + nvec(&mut r) * 2e-4).collect();
    let kg: Vec<Vec3> = dirs
        .iter()
        .map(|d| d * (1.0 + 0.01 * normal(&mut r)) + nvec(&mut r) * 0.005)
        .collect();
    let bg: Vec<f64> = (0..24).map(|_| 0.01 * normal(&mut r)).collect();
    let (mut accel, mut gyro, mut intervals) = (Vec::new(), Vec::new(), Vec::new());
    for m in 0..14 {
        let f = nvec(&mut r).normalize() * G;
        for _ in 0..150 {
            for j in 0..24 {
                accel.push(k[j].dot(&f) + b[j] + 0.04 * normal(&mut r));
                gyro.push(bg[j] + 0.005 * normal(&mut r));
            }
        }
        intervals.push((150 * m, 150 * (m + 1)));
    }
    let amp: Vec<Vec3> = (0..3).map(|_| nvec(&mut r) * 4.0).collect();
    let freq = [0.4, 1.1, 2.3];
    for i in 0..n_dynamic {
        let t = i as f64 / 62.5;
        let (mut w, mut a) = (Vec3::zeros(), Vec3::zeros());
        for c in 0..3 {
            let om = 2.0 * std::f64::consts::PI * freq[c];
            w += amp[c] * (om * t + c as f64).sin();
            a += amp[c] * (om * (om * t + c as f64).cos());
        }
        let s = Vec3::new(3.0 * (1.3 * t).sin(), 3.0 * (0.7 * t).cos(), G);
        for j in 0..24 {
            let u = s + a.cross(&rr[j]) + w.cross(&w.cross(&rr[j]));
            accel.push(k[j].dot(&u) + b[j] + 0.05 * normal(&mut r));
            gyro.push(kg[j].dot(&w) + bg[j] + 0.005 * normal(&mut r));
        }
    }
    let setup = Setup {
        intervals,
        accel_group: (0..24).collect(),
        gyro_delay_group: vec![0; 24],
        start: BoardParameters {
            accel_vector: dirs.clone(),
            accel_bias: vec![0.0; 24],
            position: pos.clone(),
            gyro_vector: dirs.clone(),
            gyro_bias: vec![0.0; 24],
            gyro_delay: vec![0.0],
        },
        reference: GaugeReference {
            accel_direction: dirs.clone(),
            position: pos,
            gyro_vector: dirs,
            position_class: (0..24).map(|j| j % 3).collect(),
        },
        estimate: Estimate {
            accel_vector: true,
            position: true,
            gyro_vector: true,
            gyro_delay: true,
            dynamic: true,
        },
        scale_gauge: ScaleGauge::GyroGain,
        gravity: G,
        max_iterations: 100,
        tolerance: 1e-10,
        variance_rounds: 6,
        min_rich_samples: 200,
    };
    Board { accel, gyro, setup }
}

fn bench(c: &mut Criterion) {
    let b = board(3000);
    let rec = Recording {
        accel: &b.accel,
        n_accel: 24,
        accel_range: f64::INFINITY,
        gyro: &b.gyro,
        n_gyro: 24,
        gyro_range: f64::INFINITY,
    };
    let cal = calibrate(&rec, &b.setup).expect("calibrates");
    assert!(cal.converged);
    let mut g = c.benchmark_group("calibration");
    g.sample_size(10);
    g.bench_function("self_calibrate_24x24_3000_samples", |bch| {
        bch.iter(|| calibrate(black_box(&rec), black_box(&b.setup)).expect("calibrates"))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
