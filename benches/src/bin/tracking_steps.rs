//! Runs `STEPS` steps of the rate tracker on the MIMU4444-like bench board (eight triads at the
//! corners of a 19 x 19 x 2 mm box, 24 channels, 62.5 Hz, hand-like motion), for instruction
//! counts under valgrind (`valgrind --tool=callgrind`; the difference of two step counts is the
//! per-step cost, independent of how busy the machine is).
//!
//! `cargo run --release -p gfimu-benches --bin tracking_steps -- MODE STEPS` with MODE
//! `plain` (`RateTracker::step`), `images` (`ImageTracker::step`, the image chosen 31 samples
//! late, as `estimate_rate(rec, "tracker")` does at 62.5 Hz) or `aged` (`RateTracker::step_aged`,
//! each triad on its own clock with sawtooth ages of 0-1 ms, the data sampled at those ages).
use gfimu_benches::{SplitMix, mimu4444_board};
use gfimu_core::tracking::age::{SampleClocks, StateInformation};
use gfimu_core::tracking::images::{ImageOptions, ImageSet, ImageTracker};
use gfimu_core::tracking::{
    GyroInformation, NoiseModel, RateTracker, TrackerOptions, TrackingModel,
};
use nalgebra::Vector3;

const FS: f64 = 62.5;
const RECORDS: usize = 1024;
const CLOCKS: usize = 8;

/// The rate (rad/s) and angular acceleration (rad/s^2) at `t` (s).
fn motion(t: f64) -> (Vector3<f64>, Vector3<f64>) {
    (
        Vector3::new(
            20.0 * (7.0 * t).sin(),
            15.0 * (5.0 * t).cos(),
            10.0 * (3.0 * t).sin() + 3.0,
        ),
        Vector3::new(
            140.0 * (7.0 * t).cos(),
            -75.0 * (5.0 * t).sin(),
            30.0 * (3.0 * t).cos(),
        ),
    )
}

/// Age (s) of clock `g`'s sample of record `k`: a sawtooth of 0-1 ms per clock.
fn age(k: usize, g: usize) -> f64 {
    let v = 0.37 * g as f64 + 0.002 * (g as f64 - 3.5) * k as f64;
    1e-3 * (v - v.floor())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mode = args[1].as_str();
    let steps: usize = args[2].parse().unwrap();
    let (pos, dir) = mimu4444_board();
    let n_ch = pos.len();
    let clock: Vec<usize> = (0..n_ch).map(|k| k / 3).collect();
    let aged_data = mode == "aged";
    let mut rng = SplitMix::new(3);
    let mut data = Vec::with_capacity(RECORDS * n_ch);
    let mut ages = Vec::with_capacity(RECORDS * CLOCKS);
    for k in 0..RECORDS {
        for g in 0..CLOCKS {
            ages.push(if aged_data { age(k, g) } else { 0.0 });
        }
        for (c, (r, d)) in pos.iter().zip(&dir).enumerate() {
            let (w, a) = motion(k as f64 / FS - ages[k * CLOCKS + clock[c]]);
            let (r, d) = (Vector3::from(*r), Vector3::from(*d));
            let f = Vector3::new(0.3, -0.2, -9.81) + a.cross(&r) + w.cross(&w.cross(&r));
            data.push(d.dot(&f) + 0.3 * rng.uniform());
        }
    }
    let model = TrackingModel::new(&pos, &dir, &[0.04; 24]).unwrap();
    let options = TrackerOptions {
        fs: FS,
        jerk_psd: 1e7,
        rate_noise: 3.16,
        wdot_noise: 300.0,
        noise: NoiseModel::Motion {
            floor: 0.5,
            per_rate: 0.04,
        },
        iterations: 3,
    };
    let (w0, a0) = motion(0.0);
    let x0 = [w0.x, w0.y, w0.z, a0.x, a0.y, a0.z];
    let p0 = core::array::from_fn(|i| {
        core::array::from_fn(|j| match (i == j, i < 3) {
            (true, true) => 1.0,
            (true, false) => 1e4,
            _ => 0.0,
        })
    });
    let tracker = RateTracker::new(model.clone(), options, x0, p0).unwrap();
    let y = |k: usize| &data[(k % RECORDS) * n_ch..(k % RECORDS + 1) * n_ch];
    let mut sum = 0.0;
    match mode {
        "plain" => {
            let mut t = tracker;
            for k in 0..steps {
                sum += t.step(y(k), &GyroInformation::NONE).unwrap().posterior[0];
            }
        }
        "images" => {
            let set = ImageSet::of_layout(&pos, &dir, 0.2).unwrap();
            let o = ImageOptions {
                lag: Some(31),
                switch_probability: 1e-3,
                iterations: 3,
            };
            let mut bank = ImageTracker::new(tracker, set, o).unwrap();
            for k in 0..steps {
                if let Some(d) = bank.step(y(k), &GyroInformation::NONE).unwrap() {
                    sum += d.report.posterior[0];
                }
            }
        }
        "aged" => {
            let mut t = tracker;
            let mut clocks = SampleClocks::new(&model, &clock, CLOCKS).unwrap();
            for k in 0..steps {
                let a = &ages[(k % RECORDS) * CLOCKS..(k % RECORDS + 1) * CLOCKS];
                sum += t
                    .step_aged(y(k), &StateInformation::NONE, &mut clocks, a)
                    .unwrap()
                    .posterior[0];
            }
        }
        other => panic!("unknown mode {other:?} (plain, images, aged)"),
    }
    println!("{sum}");
}
