//! Runs `STEPS` tracker steps on the bench board, for instruction counts under valgrind.
//! `cargo run --release -p gfimu-benches --bin tracking_steps -- STEPS`
use gfimu_core::tracking::{
    GyroInformation, NoiseModel, RateTracker, TrackerOptions, TrackingModel,
};

fn main() {
    let steps: usize = std::env::args().nth(1).unwrap().parse().unwrap();
    let (mut pos, mut dir) = (vec![], vec![]);
    for c in 0..8 {
        let s = |b: usize| if c >> b & 1 == 0 { -1.0 } else { 1.0 };
        for d in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
            pos.push([0.00945 * s(0), 0.00945 * s(1), 0.001 * s(2)]);
            dir.push(d);
        }
    }
    let mut data = vec![];
    let mut rng = gfimu_benches::SplitMix::new(3);
    for k in 0..1024 {
        let t = k as f64 / 62.5;
        let w = [
            20.0 * (7.0 * t).sin(),
            15.0 * (5.0 * t).cos(),
            10.0 * (3.0 * t).sin(),
        ];
        for (r, d) in pos.iter().zip(&dir) {
            let wr = w[0] * r[0] + w[1] * r[1] + w[2] * r[2];
            let w2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
            let v: f64 = (0..3).map(|i| d[i] * (w[i] * wr - w2 * r[i])).sum::<f64>() - 9.81 * d[2];
            data.push(v + 0.3 * rng.uniform());
        }
    }
    let model = TrackingModel::new(&pos, &dir, &[0.04; 24]).unwrap();
    let o = TrackerOptions {
        fs: 62.5,
        jerk_psd: 1e7,
        rate_noise: 3.16,
        wdot_noise: 300.0,
        noise: NoiseModel::Motion {
            floor: 0.5,
            per_rate: 0.04,
        },
        iterations: 4,
    };
    let p0 = core::array::from_fn(|i| core::array::from_fn(|j| if i == j { 1.0 } else { 0.0 }));
    let mut t = RateTracker::new(model, o, [0.0; 6], p0).unwrap();
    let mut sum = 0.0;
    for k in 0..steps {
        sum += t
            .step(
                &data[(k % 1024) * 24..(k % 1024 + 1) * 24],
                &GyroInformation::NONE,
            )
            .unwrap()
            .posterior[0];
    }
    println!("{sum}");
}
