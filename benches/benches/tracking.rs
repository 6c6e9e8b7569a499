//! The rate tracker (`gfimu_core::tracking`) for a MIMU4444-like board: eight triads on the
//! corners of a 19 x 19 x 2 mm box (24 channels), hand-like motion at 62.5 Hz: one step of the
//! filter, the snapshot solution, and a whole recording through the filter and the smoother.
use criterion::{Criterion, criterion_group, criterion_main};
use gfimu_benches::{SplitMix, mimu4444_board};
use gfimu_core::tracking::series::{Samples, track};
use gfimu_core::tracking::{
    GyroInformation, NoiseModel, RateTracker, TrackerOptions, TrackingModel, snapshot,
};
use nalgebra::{Vector3, Vector6};
use std::hint::black_box;

fn samples(pos: &[[f64; 3]], dir: &[[f64; 3]], n: usize) -> Vec<f64> {
    let mut rng = SplitMix::new(11);
    let mut out = Vec::with_capacity(n * pos.len());
    for k in 0..n {
        let t = k as f64 / 62.5;
        let w = Vector3::new(
            20.0 * (7.0 * t).sin(),
            15.0 * (5.0 * t).cos(),
            10.0 * (3.0 * t).sin(),
        );
        let a = Vector3::new(
            140.0 * (7.0 * t).cos(),
            -75.0 * (5.0 * t).sin(),
            30.0 * (3.0 * t).cos(),
        );
        for (r, d) in pos.iter().zip(dir) {
            let r = Vector3::from(*r);
            let d = Vector3::from(*d);
            let f = Vector3::new(0.0, 0.0, -9.81) + a.cross(&r) + w.cross(&w.cross(&r));
            out.push(d.dot(&f) + 0.3 * rng.uniform());
        }
    }
    out
}

fn options() -> TrackerOptions {
    TrackerOptions {
        fs: 62.5,
        jerk_psd: 1e7,
        rate_noise: 3.16,
        wdot_noise: 300.0,
        noise: NoiseModel::Motion {
            floor: 0.5,
            per_rate: 0.04,
        },
        iterations: 4,
    }
}

fn p0() -> [[f64; 6]; 6] {
    core::array::from_fn(|i| core::array::from_fn(|j| if i == j { 1.0 } else { 0.0 }))
}

fn bench_tracking(c: &mut Criterion) {
    let (pos, dir) = mimu4444_board();
    let n_ch = pos.len();
    let data = samples(&pos, &dir, 4096);
    let mut group = c.benchmark_group("tracking");
    let model = TrackingModel::new(&pos, &dir, &vec![0.04; n_ch]).unwrap();
    let mut tracker = RateTracker::new(model.clone(), options(), [0.0; 6], p0()).unwrap();
    group.bench_function("step/board24", |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % 4096;
            black_box(
                tracker
                    .step(
                        black_box(&data[i * n_ch..(i + 1) * n_ch]),
                        &GyroInformation::NONE,
                    )
                    .unwrap(),
            )
        })
    });
    group.bench_function("snapshot/board24", |b| {
        let mut i = 0;
        let start = Vector6::new(1.0, 14.0, 1.0, 0.0, 0.0, 0.0);
        b.iter(|| {
            i = (i + 1) % 4096;
            black_box(
                snapshot(
                    &model,
                    black_box(&data[i * n_ch..(i + 1) * n_ch]),
                    &GyroInformation::NONE,
                    &start,
                    20,
                )
                .unwrap(),
            )
        })
    });
    for smooth in [false, true] {
        let label = if smooth {
            "smoother_4096/board24"
        } else {
            "filter_4096/board24"
        };
        group.bench_function(label, |b| {
            b.iter(|| {
                let mut t = RateTracker::new(model.clone(), options(), [0.0; 6], p0()).unwrap();
                black_box(
                    track(
                        &mut t,
                        &Samples {
                            accel: &data,
                            gyro: None,
                            timing: None,
                        },
                        smooth,
                        &mut || true,
                    )
                    .unwrap(),
                )
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_tracking);
criterion_main!(benches);
