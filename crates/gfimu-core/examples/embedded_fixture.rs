//! Writes the fixture that `scripts/embedded.sh` runs on a Cortex-M4F under QEMU: a recorded
//! 12-channel spin (Edwan et al.'s layout at 5 cm, the rate ramping from (20, -3, 5) rad/s at
//! 10 rad/s^2 about x, 1 kHz, white noise of 4 mg), the filter's constants and tables, and
//! the rates of the host's f64 filter on the same samples. The firmware rounds the constants,
//! tables and samples to `f32` and runs `gfimu_core::ekf32` on them.
//!
//! `cargo run -p gfimu-core --example embedded_fixture -- OUT [STEPS]`
//!
//! The file is little-endian f64 throughout: `[steps, n_sensors, constants_len, tables_len,
//! workspace_len, p0]`, `omega0 (3)`, the constants, the tables, the samples (steps x
//! n_sensors), then the host's posterior rates (steps x 3).
use gfimu_core::ekf::{Ekf, EkfModel, EkfSpec};
use gfimu_core::model::{output, variables};
use gfimu_core::presets::EDWAN2011;
use gfimu_core::sim::noise::splitmix64;
use std::io::Write;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let out = args.get(1).expect("usage: embedded_fixture OUT [STEPS]");
    let steps: usize = args.get(2).map_or(2000, |s| s.parse().expect("STEPS"));
    let fs = 1000.0;
    let sigma = 4e-3 * 9.80665;
    let sensors = EDWAN2011.sensors(0.05).expect("layout");
    // Uniform noise in [-sqrt(3), sqrt(3)) sigma from a SplitMix64 stream.
    let mut state = 11u64;
    let mut uniform = || {
        let z = splitmix64(state);
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        2.0 * ((z >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    };
    let (w0, wdot) = ([20.0, -3.0, 5.0], [10.0, 0.0, 0.0]);
    let samples: Vec<f64> = (0..steps)
        .flat_map(|i| {
            let t = i as f64 / fs;
            let w = [w0[0] + wdot[0] * t, w0[1], w0[2]];
            let x = variables(&w, &wdot, &[0.1, -0.2, 9.8]);
            sensors
                .iter()
                .map(|s| output(s, &x) + sigma * 3f64.sqrt() * uniform())
                .collect::<Vec<_>>()
        })
        .collect();
    let accel_sd = vec![sigma; sensors.len()];
    let model = EkfModel::new(&sensors, &EkfSpec::new(fs, &accel_sd)).expect("model");
    let (constants, tables) = (model.constants().to_array(), model.tables().to_vec());
    let workspace_len = model.workspace_len();
    let p0 = 1e-2;
    let mut ekf = Ekf::new(model, w0, p0).expect("filter");
    let mut rates = Vec::with_capacity(3 * steps);
    for row in samples.chunks_exact(sensors.len()) {
        rates.extend(ekf.step(row, &[]).expect("step").omega);
    }
    let head = [
        steps as f64,
        sensors.len() as f64,
        constants.len() as f64,
        tables.len() as f64,
        workspace_len as f64,
        p0,
    ];
    let mut bytes = Vec::new();
    for v in head
        .iter()
        .chain(&w0)
        .chain(&constants)
        .chain(&tables)
        .chain(&samples)
        .chain(&rates)
    {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::File::create(out)
        .and_then(|mut f| f.write_all(&bytes))
        .expect("write the fixture");
}
