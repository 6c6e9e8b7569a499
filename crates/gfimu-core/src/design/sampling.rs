//! Seeded draws: the random stream of a (seed, stream) pair, sensors on a [`Surface`], random
//! layouts for sweeps and mis-mounted copies of a layout.

// Index loops over sensor and parameter arrays mirror the formulas.
#![allow(clippy::needless_range_loop)]

use nalgebra::Vector3;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

use super::{Surface, check_lever_arm, origin_triad};
use crate::error::{Error, Result};
use crate::interrupt::{self, KeepGoing};
use crate::layout::Sensor;
use crate::sim::noise::splitmix64;

/// A seeded generator for stream `stream` of seed `seed` (independent streams per chunk).
pub fn rng_for(seed: u64, stream: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(
        splitmix64(seed) ^ splitmix64(stream.wrapping_mul(0xD6E8_FEB8_6659_FD93)),
    )
}

pub(super) fn normal3(rng: &mut Xoshiro256PlusPlus) -> Vector3<f64> {
    Vector3::new(
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
    )
}

pub(super) fn unit3(rng: &mut Xoshiro256PlusPlus) -> Vector3<f64> {
    loop {
        let v = normal3(rng);
        let n = v.norm();
        if n > 1e-6 {
            return v / n;
        }
    }
}

/// The two in-plane unit axes of the plane normal to `axis` (xy for z, yz for x, zx for y).
fn plane_axes(axis: usize) -> (usize, usize) {
    match axis {
        0 => (1, 2),
        1 => (2, 0),
        _ => (0, 1),
    }
}

pub(super) fn on_circle(axis: usize, angle: f64, l: f64) -> [f64; 3] {
    let (a, b) = plane_axes(axis);
    let mut p = [0.0; 3];
    p[a] = l * libm::cos(angle);
    p[b] = l * libm::sin(angle);
    p
}

/// Free parameters of one sensor on a surface.
#[derive(Debug, Clone, Copy)]
pub(super) struct Gene {
    /// Sphere: unit vector; cube: the position; circles: (cos, sin, plane axis as f64).
    pos: Vector3<f64>,
    /// Circles only: angle (rad) and the plane's normal axis.
    angle: f64,
    axis: usize,
    dir: Vector3<f64>,
}

impl Gene {
    pub(super) fn random(surface: Surface, l: f64, rng: &mut Xoshiro256PlusPlus) -> Gene {
        let dir = unit3(rng);
        match surface {
            Surface::Sphere => Gene {
                pos: unit3(rng),
                angle: 0.0,
                axis: 0,
                dir,
            },
            Surface::Cube => Gene {
                pos: Vector3::new(
                    rng.random_range(-l..=l),
                    rng.random_range(-l..=l),
                    rng.random_range(-l..=l),
                ),
                angle: 0.0,
                axis: 0,
                dir,
            },
            Surface::Circles => Gene {
                pos: Vector3::zeros(),
                angle: rng.random_range(0.0..core::f64::consts::TAU),
                axis: rng.random_range(0..3usize),
                dir,
            },
        }
    }

    pub(super) fn sensor(&self, surface: Surface, l: f64) -> Sensor {
        let p = match surface {
            Surface::Sphere => (self.pos * l).into(),
            Surface::Cube => self.pos.into(),
            Surface::Circles => on_circle(self.axis, self.angle, l),
        };
        Sensor::new(p, self.dir.into()).expect("finite, unit direction")
    }

    pub(super) fn perturb(
        &mut self,
        surface: Surface,
        l: f64,
        step: f64,
        rng: &mut Xoshiro256PlusPlus,
    ) {
        match surface {
            Surface::Sphere => {
                let p = self.pos + normal3(rng) * step;
                if p.norm() > 1e-9 {
                    self.pos = p / p.norm();
                }
            }
            Surface::Cube => {
                let p = self.pos + normal3(rng) * (step * l);
                self.pos = p.map(|v| v.clamp(-l, l));
            }
            Surface::Circles => {
                if rng.random_range(0.0..1.0) < 0.1 * step.min(1.0) {
                    self.axis = rng.random_range(0..3usize);
                }
                let n: f64 = rng.sample(StandardNormal);
                self.angle += core::f64::consts::PI * step * n;
            }
        }
        let d = self.dir + normal3(rng) * step;
        if d.norm() > 1e-9 {
            self.dir = d / d.norm();
        }
    }
}

/// `count` random layouts of `n_accel` sensors on `surface` (plus the origin triad first when
/// asked), written as rows layout after layout into `positions` and `directions`
/// (each `count * (n_accel + 3 or 0)` rows).
///
/// # Errors
/// [`Error::OutOfRange`] for a non-positive `l`; [`Error::ShapeMismatch`] for wrong buffers.
#[allow(clippy::too_many_arguments)]
pub fn random_layouts(
    n_accel: usize,
    l: f64,
    surface: Surface,
    include_origin_triad: bool,
    seed: u64,
    stream: u64,
    positions: &mut [[f64; 3]],
    directions: &mut [[f64; 3]],
) -> Result<()> {
    random_layouts_with(
        n_accel,
        l,
        surface,
        include_origin_triad,
        seed,
        stream,
        positions,
        directions,
        &mut interrupt::never(),
    )
}

/// [`random_layouts`], calling `keep_going` every [`interrupt::CHECK_EVERY`] layouts.
///
/// # Errors
/// As [`random_layouts`], and [`Error::Interrupted`] when `keep_going` returns `false`.
#[allow(clippy::too_many_arguments)]
pub fn random_layouts_with(
    n_accel: usize,
    l: f64,
    surface: Surface,
    include_origin_triad: bool,
    seed: u64,
    stream: u64,
    positions: &mut [[f64; 3]],
    directions: &mut [[f64; 3]],
    keep_going: KeepGoing<'_>,
) -> Result<()> {
    check_lever_arm(l)?;
    let n = n_accel + if include_origin_triad { 3 } else { 0 };
    let mut rng = rng_for(seed, stream);
    let triad = origin_triad();
    for_each_layout(n, positions, directions, keep_going, |pos, dir| {
        let mut k = 0;
        if include_origin_triad {
            for t in &triad {
                pos[k] = (*t.position()).into();
                dir[k] = (*t.direction()).into();
                k += 1;
            }
        }
        for _ in 0..n_accel {
            let s = Gene::random(surface, l, &mut rng).sensor(surface, l);
            pos[k] = (*s.position()).into();
            dir[k] = (*s.direction()).into();
            k += 1;
        }
    })
}

/// Call `fill` on the rows of every layout of `n` sensors in `positions` / `directions`, in
/// order, and `keep_going` every [`interrupt::CHECK_EVERY`] layouts.
fn for_each_layout(
    n: usize,
    positions: &mut [[f64; 3]],
    directions: &mut [[f64; 3]],
    keep_going: KeepGoing<'_>,
    mut fill: impl FnMut(&mut [[f64; 3]], &mut [[f64; 3]]),
) -> Result<()> {
    if n == 0 || positions.len() % n != 0 || directions.len() != positions.len() {
        return Err(Error::ShapeMismatch {
            argument: "positions/directions buffers",
            expected: n,
            got: positions.len(),
        });
    }
    for (b, (pos, dir)) in positions
        .chunks_exact_mut(n)
        .zip(directions.chunks_exact_mut(n))
        .enumerate()
    {
        if b % interrupt::CHECK_EVERY == 0 {
            interrupt::check(keep_going)?;
        }
        fill(pos, dir);
    }
    Ok(())
}

/// `count` copies of `sensors` with mounting errors: every position moves by
/// `N(0, position_sd^2 I)` (m) and every direction tilts by two independent `N(0,
/// direction_sd^2)` angles (rad) about axes normal to it. Rows layout after layout.
///
/// # Errors
/// [`Error::OutOfRange`] for negative or non-finite tolerances; [`Error::ShapeMismatch`] for
/// wrong buffers.
pub fn perturbed_layouts(
    sensors: &[Sensor],
    position_sd: f64,
    direction_sd: f64,
    seed: u64,
    stream: u64,
    positions: &mut [[f64; 3]],
    directions: &mut [[f64; 3]],
) -> Result<()> {
    perturbed_layouts_with(
        sensors,
        position_sd,
        direction_sd,
        seed,
        stream,
        positions,
        directions,
        &mut interrupt::never(),
    )
}

/// [`perturbed_layouts`], calling `keep_going` every [`interrupt::CHECK_EVERY`] layouts.
///
/// # Errors
/// As [`perturbed_layouts`], and [`Error::Interrupted`] when `keep_going` returns `false`.
#[allow(clippy::too_many_arguments)]
pub fn perturbed_layouts_with(
    sensors: &[Sensor],
    position_sd: f64,
    direction_sd: f64,
    seed: u64,
    stream: u64,
    positions: &mut [[f64; 3]],
    directions: &mut [[f64; 3]],
    keep_going: KeepGoing<'_>,
) -> Result<()> {
    for (name, v) in [("position_sd", position_sd), ("direction_sd", direction_sd)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(Error::OutOfRange {
                argument: name,
                requirement: "finite and non-negative",
                value: v,
            });
        }
    }
    let mut rng = rng_for(seed, stream);
    for_each_layout(
        sensors.len(),
        positions,
        directions,
        keep_going,
        |pos, dir| {
            for (k, s) in sensors.iter().enumerate() {
                let p = s.position() + normal3(&mut rng) * position_sd;
                let d = *s.direction();
                // Two unit axes normal to d.
                let helper = if d.x.abs() < 0.9 {
                    Vector3::x()
                } else {
                    Vector3::y()
                };
                let u = d.cross(&helper).normalize();
                let v = d.cross(&u);
                let (a, b): (f64, f64) = (rng.sample(StandardNormal), rng.sample(StandardNormal));
                let (a, b) = (a * direction_sd, b * direction_sd);
                // Rotate d by the small rotation vector a u + b v (exact rotation, Rodrigues).
                let axis = u * a + v * b;
                let angle = axis.norm();
                let dn = if angle > 0.0 {
                    let k_ = axis / angle;
                    d * libm::cos(angle)
                        + k_.cross(&d) * libm::sin(angle)
                        + k_ * k_.dot(&d) * (1.0 - libm::cos(angle))
                } else {
                    d
                };
                pos[k] = p.into();
                dir[k] = dn.into();
            }
        },
    )
}
