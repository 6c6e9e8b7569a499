//! EKF step (one sample) for the Fig. 6 layout (N = 9), Edwan et al.'s 12-accelerometer layout
//! and a random 24-accelerometer layout; default options (trapezoid, second order), the
//! first-order Euler filter of DESIGN §7.4, and a sample with one dropped channel (general path).
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use gfimu_benches::SplitMix;
use gfimu_core::ekf::{Ekf, EkfModel, EkfOptions, EkfSpec, Integration};
use gfimu_core::layout::Sensor;
use gfimu_core::model::{output, variables};
use std::hint::black_box;

fn sensors(spec: &[([f64; 3], [f64; 3])]) -> Vec<Sensor> {
    spec.iter()
        .map(|(p, d)| Sensor::new(*p, *d).unwrap())
        .collect()
}

fn fig6(l: f64) -> Vec<Sensor> {
    let (o, x, y, z) = ([0.0; 3], [l, 0.0, 0.0], [0.0, l, 0.0], [0.0, 0.0, l]);
    let (ex, ey, ez) = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]);
    sensors(&[
        (o, ex),
        (o, ey),
        (o, ez),
        (x, [-1.0, 0.0, 0.0]),
        (x, ey),
        (y, [0.0, -1.0, 0.0]),
        (y, ez),
        (z, ex),
        (z, [0.0, 0.0, -1.0]),
    ])
}

/// Origin triad plus a triad at +l on each axis (Edwan et al. 2011): 12 accelerometers.
fn edwan(l: f64) -> Vec<Sensor> {
    let e = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let mut spec = vec![];
    for d in e {
        spec.push(([0.0; 3], d));
    }
    for a in e {
        for d in e {
            spec.push(([a[0] * l, a[1] * l, a[2] * l], d));
        }
    }
    sensors(&spec)
}

/// 1024 noisy samples of a constant spin.
fn samples(s: &[Sensor], w: [f64; 3], sigma: f64, rng: &mut SplitMix) -> Vec<Vec<f64>> {
    let x = variables(&w, &[0.0; 3], &[0.1, -0.2, 9.8]);
    (0..1024)
        .map(|_| {
            s.iter()
                .map(|k| output(k, &x) + sigma * 1.7 * rng.uniform())
                .collect()
        })
        .collect()
}

fn bench_ekf(c: &mut Criterion) {
    let mut group = c.benchmark_group("ekf_step");
    let mut rng = SplitMix::new(7);
    let layouts = [
        ("fig6", fig6(1.0)),
        ("edwan12", edwan(0.05)),
        ("random24", rng.layout(24, 0.05)),
    ];
    let first_order = EkfOptions {
        integration: Integration::Euler,
        second_order: false,
        ..EkfOptions::default()
    };
    let w = [20.0, -3.0, 5.0];
    for (name, s) in &layouts {
        let sigma = vec![4e-3; s.len()];
        let data = samples(s, w, 4e-3, &mut rng);
        for (label, options) in [
            ("default", EkfOptions::default()),
            ("first_order_euler", first_order),
        ] {
            let mut spec = EkfSpec::new(1000.0, &sigma);
            spec.options = options;
            let model = EkfModel::new(s, &spec).unwrap();
            let mut ekf = Ekf::new(model, w, 1e-2).unwrap();
            group.bench_with_input(
                BenchmarkId::new(label, format!("{name}/N={}", s.len())),
                &data,
                |b, data| {
                    let mut i = 0;
                    b.iter(|| {
                        i = (i + 1) % data.len();
                        black_box(ekf.step(black_box(&data[i]), &[]).unwrap())
                    })
                },
            );
        }
        // One channel dropped on every sample: the Gram-matrix path.
        let mut dropped = data.clone();
        for row in &mut dropped {
            row[1] = f64::NAN;
        }
        let model = EkfModel::new(s, &EkfSpec::new(1000.0, &sigma)).unwrap();
        let mut ekf = Ekf::new(model, w, 1e-2).unwrap();
        group.bench_with_input(
            BenchmarkId::new("one_dropped", format!("{name}/N={}", s.len())),
            &dropped,
            |b, data| {
                let mut i = 0;
                b.iter(|| {
                    i = (i + 1) % data.len();
                    black_box(ekf.step(black_box(&data[i]), &[]).unwrap())
                })
            },
        );
    }
    group.finish();
}

criterion_group!(benches, bench_ekf);
criterion_main!(benches);
