//! Run EKF steps in a loop (for profiling): `cargo run --release -p gfimu-benches --example ekf_probe`.
use gfimu_benches::SplitMix;
use gfimu_core::ekf::{Ekf, EkfModel, EkfSpec};
use gfimu_core::layout::Sensor;
use gfimu_core::model::{output, variables};
use std::hint::black_box;

fn main() {
    let e = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let l = 0.05;
    let mut s = vec![];
    for d in e {
        s.push(Sensor::new([0.0; 3], d).unwrap());
    }
    for a in e {
        for d in e {
            s.push(Sensor::new([a[0] * l, a[1] * l, a[2] * l], d).unwrap());
        }
    }
    let w = [20.0, -3.0, 5.0];
    let x = variables(&w, &[0.0; 3], &[0.1, -0.2, 9.8]);
    let mut rng = SplitMix::new(3);
    let data: Vec<Vec<f64>> = (0..1024)
        .map(|_| {
            s.iter()
                .map(|k| output(k, &x) + 7e-3 * rng.uniform())
                .collect()
        })
        .collect();
    let sigma = vec![4e-3; s.len()];
    let model = EkfModel::new(&s, &EkfSpec::new(1000.0, &sigma)).unwrap();
    let mut ekf = Ekf::new(model, w, 1e-2).unwrap();
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(5_000_000);
    let t = std::time::Instant::now();
    for i in 0..n {
        black_box(ekf.step(black_box(&data[i % 1024]), &[]).unwrap());
    }
    let dt = t.elapsed().as_secs_f64();
    println!("{:.1} ns/step", dt / n as f64 * 1e9);
}
