//! Seeded inputs shared by the criterion benchmarks in `benches/benches/`.

use gfimu_core::layout::Sensor;
use gfimu_core::presets;
use gfimu_core::sim::noise::splitmix64;

/// A small deterministic generator (SplitMix64), so every run benchmarks the same layouts.
pub struct SplitMix(u64);

impl SplitMix {
    /// Generator from a seed.
    pub fn new(seed: u64) -> Self {
        SplitMix(seed)
    }

    /// Uniform in [-1, 1).
    pub fn uniform(&mut self) -> f64 {
        let z = splitmix64(self.0);
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        2.0 * ((z >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    }

    /// A random layout of `n` sensors inside the cube of half-side `l` (m).
    pub fn layout(&mut self, n: usize, l: f64) -> Vec<Sensor> {
        (0..n)
            .map(|_| {
                let p = [l * self.uniform(), l * self.uniform(), l * self.uniform()];
                let d = [self.uniform(), self.uniform(), self.uniform() + 2.0];
                Sensor::new(p, d).expect("valid sensor")
            })
            .collect()
    }
}

/// The paper's Fig. 6 layout (origin triad plus six rotation accelerometers) at lever arm `l`.
pub fn fig6(l: f64) -> Vec<Sensor> {
    presets::SON2026_FIG6.sensors(l).expect("valid lever arm")
}

/// Origin triad plus a triad at +l on each axis (Edwan et al. 2011): 12 accelerometers.
pub fn edwan(l: f64) -> Vec<Sensor> {
    presets::EDWAN2011.sensors(l).expect("valid lever arm")
}

/// Nominal positions (m) of the MIMU4444 board's eight IMUs: the corners of a 18.9 mm square,
/// top and bottom of a board +-1 mm thick.
pub const MIMU4444_IMUS: [[f64; 3]; 8] = [
    [-0.00945, 0.00945, 0.001],
    [-0.00945, 0.00945, -0.001],
    [-0.00945, -0.00945, 0.001],
    [-0.00945, -0.00945, -0.001],
    [0.00945, 0.00945, 0.001],
    [0.00945, 0.00945, -0.001],
    [0.00945, -0.00945, 0.001],
    [0.00945, -0.00945, -0.001],
];

/// The board's 24 accelerometer channels: positions and unit directions, an x, y, z triad per
/// IMU of [`MIMU4444_IMUS`].
pub fn mimu4444_board() -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let axes = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let pos = MIMU4444_IMUS.iter().flat_map(|&p| [p; 3]).collect();
    let dir = MIMU4444_IMUS.iter().flat_map(|_| axes).collect();
    (pos, dir)
}

/// The positions and directions of `layouts`, layout after layout (the batch functions' input).
pub fn flatten(layouts: &[Vec<Sensor>]) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let sensors = layouts.iter().flatten();
    let pos = sensors.clone().map(|s| (*s.position()).into()).collect();
    let dir = sensors.map(|s| (*s.direction()).into()).collect();
    (pos, dir)
}
