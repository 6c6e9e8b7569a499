//! The simulator's sample loop and the snapshot least squares, on 12 sensors (Edwan et al. 2011
//! layout, l = 5 cm): 1,000,000 samples with the full accelerometer error model, and the LS
//! estimate of the 12 variables for the same number of samples.
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use gfimu_benches::{SplitMix, edwan};
use gfimu_core::estimators::SnapshotLs;
use gfimu_core::layout::GyroAxes;
use gfimu_core::sim::{AccelErrors, AngleProfile, SimConfig, SimOutput, Trajectory, simulate};
use std::hint::black_box;

const N_SAMPLES: usize = 1_000_000;

/// Every error source on (the "full error model").
fn full_errors() -> AccelErrors {
    AccelErrors {
        bias: 1e-3,
        bias_sd: 9.8e-3,
        vrw: 1.2233e-4,
        bias_instability: 5e-4,
        bias_instability_tau: 100.0,
        scale_factor: 1e-4,
        scale_factor_sd: 5e-4,
        misalignment: [1e-3, -1e-3, 5e-4],
        misalignment_sd: 1e-3,
        position_error: [1e-4, 0.0, -1e-4],
        position_error_sd: 1e-4,
        quantization: 1e-4,
        range: 700.0,
    }
}

fn projectile() -> Trajectory {
    let two_pi = 2.0 * std::f64::consts::PI;
    let p = |rate: f64, amplitude: f64, frequency: f64, phase: f64| AngleProfile {
        offset: 0.0,
        rate,
        amplitude,
        frequency,
        phase,
    };
    Trajectory::euler(
        p(two_pi * 20.0, 0.0, 0.0, 0.0),
        p(0.0, 0.05, 1.0, std::f64::consts::FRAC_PI_2),
        p(0.0, 0.05, 1.0, 0.0),
        [-20.0, 0.0, 0.0],
        0.0,
    )
    .unwrap()
}

fn bench_sim(c: &mut Criterion) {
    let sensors = edwan(0.05);
    let n_s = sensors.len();
    let errors = vec![full_errors(); n_s];
    let mut group = c.benchmark_group("sim");
    group.sample_size(10);
    group.throughput(Throughput::Elements(N_SAMPLES as u64));
    let (mut t, mut y, mut x, mut w) = (
        vec![0.0; N_SAMPLES],
        vec![0.0; N_SAMPLES * n_s],
        vec![0.0; N_SAMPLES * 12],
        vec![0.0; N_SAMPLES * 3],
    );
    for (name, traj) in [
        ("projectile_full_errors", projectile()),
        (
            "coning_full_errors",
            Trajectory::coning(std::f64::consts::TAU, 0.1, 9.80665).unwrap(),
        ),
    ] {
        group.bench_function(BenchmarkId::new(name, n_s), |b| {
            let mut seed = 0;
            b.iter(|| {
                seed += 1;
                let cfg = SimConfig {
                    fs: 1000.0,
                    n_samples: N_SAMPLES,
                    seed,
                    accel: Some(&errors),
                    gyro_axes: GyroAxes::NONE,
                    gyro: Default::default(),
                };
                let out = SimOutput {
                    t: &mut t,
                    y: &mut y,
                    truth: &mut x,
                    omega: &mut w,
                    gyro: None,
                };
                black_box(simulate(&sensors, &traj, &cfg, out).unwrap())
            })
        });
    }
    group.finish();

    let mut group = c.benchmark_group("ls");
    group.sample_size(20);
    group.throughput(Throughput::Elements(N_SAMPLES as u64));
    let mut rng = SplitMix::new(3);
    for n_sensors in [9usize, 12] {
        let layout = if n_sensors == 12 {
            sensors.clone()
        } else {
            rng.layout(9, 0.05)
        };
        let ls = SnapshotLs::new(&layout, GyroAxes::NONE, None).unwrap();
        let y: Vec<f64> = (0..N_SAMPLES * n_sensors).map(|_| rng.uniform()).collect();
        let mut out = vec![0.0; N_SAMPLES * 12];
        group.bench_function(BenchmarkId::new("estimate", n_sensors), |b| {
            b.iter(|| ls.solve(black_box(&y), None, None, &mut out).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, bench_sim);
criterion_main!(benches);
