//! Seeded inputs shared by the criterion benchmarks in `benches/benches/`.

use gfimu_core::layout::Sensor;

/// A small deterministic generator (SplitMix64), so every run benchmarks the same layouts.
pub struct SplitMix(u64);

impl SplitMix {
    /// Generator from a seed.
    pub fn new(seed: u64) -> Self {
        SplitMix(seed)
    }

    /// Uniform in [-1, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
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

fn sensors(spec: &[([f64; 3], [f64; 3])]) -> Vec<Sensor> {
    spec.iter()
        .map(|(p, d)| Sensor::new(*p, *d).expect("valid sensor"))
        .collect()
}

/// The paper's Fig. 6 layout (origin triad plus six rotation accelerometers) at lever arm `l`.
pub fn fig6(l: f64) -> Vec<Sensor> {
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
pub fn edwan(l: f64) -> Vec<Sensor> {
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
