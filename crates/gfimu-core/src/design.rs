//! Placement design: the rule-based generator of Section 2.2 (Fig. 1), scoring of candidate
//! layouts, a seeded optimiser, and generators of random and mis-mounted layouts for sweeps.
//!
//! ## Scoring
//! A candidate is scored by an [`Objective`] (a weighted sum of [`Metric`]s: the group DOPs, the
//! total DOP `sqrt(trace P)`, `cond`, or the Cramér-Rao bound on `w` at a nominal rate) subject
//! to a [`Requirement`] on which unknown variables least squares must determine. Scores compare
//! lexicographically: first the *deficit* (how far the candidate is from meeting the
//! requirement, 0 when feasible), then the objective value.
//!
//! ## Search ([`optimize`])
//! Multi-start random search plus local refinement, all seeded:
//! 1. a quarter of the budget scores uniformly random layouts on the [`Surface`];
//! 2. the best `starts` distinct candidates each run a (1+lambda) evolution strategy: every
//!    generation perturbs one or two sensors of the incumbent (Gaussian steps on the surface
//!    parameters and the direction; on the circles a sensor may also jump to another plane) in
//!    `lambda = 16` offspring, keeps the best if it improves, and adapts the step size
//!    (x1.5 on success, x0.85 on failure, restarted from 0.3 when it falls below 1e-4);
//! 3. the best candidate over all starts is returned, or an error if none is feasible.
//!
//! Every evaluation counts against `budget`; the same seed gives the same result.

// Index loops over sensor and parameter arrays mirror the formulas.
#![allow(clippy::needless_range_loop)]

use alloc::vec::Vec;

use nalgebra::Vector3;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

use crate::crb::cramer_rao_bound;
use crate::detail;
use crate::ekf::kf_index::kf_index;
use crate::ekf::{EkfModel, EkfSpec};
use crate::error::{Error, Result};
use crate::indices::{Indices, indices};
use crate::interrupt::{self, KeepGoing};
use crate::layout::{GyroAxes, Sensor};
use crate::model::{Group, VariableSet};

/// Where the free accelerometers may be mounted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Surface {
    /// On the sphere of radius `l` about the origin.
    Sphere,
    /// Anywhere in the cube `[-l, l]^3`.
    Cube,
    /// On the three circles of radius `l` in the xy, yz and zx planes (Fig. 1).
    Circles,
}

impl Surface {
    /// The accepted names, in order.
    pub const NAMES: [&'static str; 3] = ["sphere", "cube", "circles"];

    /// Parse a name.
    ///
    /// # Errors
    /// [`Error::Unsupported`] listing the valid names.
    pub fn parse(name: &str) -> Result<Self> {
        match name {
            "sphere" => Ok(Surface::Sphere),
            "cube" => Ok(Surface::Cube),
            "circles" => Ok(Surface::Circles),
            _ => Err(Error::Unsupported(detail!(
                "constraint {name:?} is unknown; valid: sphere, cube, circles"
            ))),
        }
    }
}

/// `l` must be positive and small enough that every candidate position (up to `sqrt(3) l` on
/// the cube) is a valid sensor position ([`crate::layout::MAX_POSITION`]).
fn check_lever_arm(l: f64) -> Result<()> {
    let max = crate::layout::MAX_POSITION / 2.0;
    if l.is_finite() && l > 0.0 && l <= max {
        Ok(())
    } else {
        Err(Error::OutOfRange {
            argument: "l",
            requirement: "positive and at most 5e8 (m)",
            value: l,
        })
    }
}

/// A scalar index of a layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// Angular-acceleration DOP (Eq. 77).
    WdotDop = 0,
    /// Cross-product DOP (Eq. 78).
    Sq1Dop = 1,
    /// Squares DOP (Eq. 79).
    Sq2Dop = 2,
    /// Specific-force DOP (Eq. 80).
    FDop = 3,
    /// Total DOP `sqrt(trace pinv(H^T H))` over the unknowns.
    Gdop = 4,
    /// Condition number of H (Eq. 81).
    Cond = 5,
    /// `sqrt(trace CRB(w))` (rad/s) at the objective's nominal rate and noise.
    Crb = 6,
    /// Kalman-filter index: `sqrt(trace P)` (rad/s) of the EKF's steady-state posterior over the
    /// axes without gyro at the nominal rate, noise and sample rate (DESIGN §8); `inf` where the
    /// filter cannot work or has no steady state.
    Kf = 7,
}

impl Metric {
    /// Number of metrics.
    pub const COUNT: usize = 8;
    /// The accepted names, in order.
    pub const NAMES: [&'static str; Self::COUNT] = [
        "wdot_dop", "sq1_dop", "sq2_dop", "f_dop", "gdop", "cond", "crb", "kf",
    ];
    /// All metrics, in order.
    pub const ALL: [Metric; Self::COUNT] = [
        Metric::WdotDop,
        Metric::Sq1Dop,
        Metric::Sq2Dop,
        Metric::FDop,
        Metric::Gdop,
        Metric::Cond,
        Metric::Crb,
        Metric::Kf,
    ];

    /// Parse a name.
    ///
    /// # Errors
    /// [`Error::Unsupported`] listing the valid names.
    pub fn parse(name: &str) -> Result<Self> {
        Self::NAMES
            .iter()
            .position(|n| *n == name)
            .map(|i| Self::ALL[i])
            .ok_or_else(|| {
                Error::Unsupported(detail!(
                    "objective {name:?} is unknown; valid: wdot_dop, sq1_dop, sq2_dop, f_dop, gdop, cond, crb, kf"
                ))
            })
    }
}

/// A weighted sum of metrics to minimise.
#[derive(Debug, Clone, PartialEq)]
pub struct Objective {
    /// Weight of each metric, indexed by `Metric as usize` (0 = unused).
    pub weights: [f64; Metric::COUNT],
    /// Nominal angular rate for [`Metric::Crb`] (rad/s).
    pub nominal_omega: [f64; 3],
    /// Accelerometer noise for [`Metric::Crb`] (m/s^2).
    pub accel_sigma: f64,
    /// Gyro noise for [`Metric::Crb`] (rad/s).
    pub gyro_sigma: f64,
    /// Sample rate for [`Metric::Kf`] (Hz); the noises are then per sample.
    pub fs: f64,
}

impl Objective {
    /// A single metric with weight 1 (CRB at 10 rad/s about (1, 1, 1)/sqrt(3), unit noise).
    pub fn single(metric: Metric) -> Self {
        let mut weights = [0.0; Metric::COUNT];
        weights[metric as usize] = 1.0;
        let c = 10.0 / crate::math::sqrt(3.0);
        Objective {
            weights,
            nominal_omega: [c, c, c],
            accel_sigma: 1.0,
            gyro_sigma: 1.0,
            fs: 1000.0,
        }
    }

    /// Check the weights and the CRB settings, and that every weighted DOP exists for `gyro`.
    ///
    /// # Errors
    /// [`Error::OutOfRange`], [`Error::NotFinite`] or [`Error::Unsupported`].
    pub fn validate(&self, gyro: GyroAxes) -> Result<()> {
        if self.weights.iter().all(|&w| w == 0.0) {
            return Err(Error::Unsupported(
                "objective: give at least one metric a non-zero weight".into(),
            ));
        }
        for &w in &self.weights {
            if !(w.is_finite() && w >= 0.0) {
                return Err(Error::OutOfRange {
                    argument: "objective weights",
                    requirement: "finite and non-negative",
                    value: w,
                });
            }
        }
        let unknown = VariableSet::unknown_for(gyro);
        for (m, g) in [
            (Metric::WdotDop, Group::AngularAcceleration),
            (Metric::Sq1Dop, Group::CrossProducts),
            (Metric::Sq2Dop, Group::Squares),
        ] {
            if self.weights[m as usize] != 0.0 && g.columns().and(unknown).count() == 0 {
                return Err(Error::Unsupported(detail!(
                    "objective {}: with gyros on {gyro} no variable of this group is unknown",
                    Metric::NAMES[m as usize]
                )));
            }
        }
        if self.weights[Metric::Kf as usize] != 0.0 && !(self.fs.is_finite() && self.fs > 0.0) {
            return Err(Error::OutOfRange {
                argument: "fs",
                requirement: "positive and finite (Hz)",
                value: self.fs,
            });
        }
        if self.weights[Metric::Crb as usize] != 0.0 || self.weights[Metric::Kf as usize] != 0.0 {
            for (i, v) in self.nominal_omega.iter().enumerate() {
                if !v.is_finite() {
                    return Err(Error::NotFinite {
                        argument: "nominal_omega",
                        detail: detail!("component {i}: {v}"),
                    });
                }
            }
            for (name, v) in [
                ("accel_sigma", self.accel_sigma),
                ("gyro_sigma", self.gyro_sigma),
            ] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(Error::OutOfRange {
                        argument: name,
                        requirement: "positive and finite",
                        value: v,
                    });
                }
            }
        }
        Ok(())
    }
}

/// What least squares must determine: full rank, and/or a set of identifiable variables.
///
/// The deficit of a candidate is the rank it lacks (when `full_rank`) plus the number of
/// required variables it does not identify.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Requirement {
    /// `rank(H) = min(N, number of unknowns)`: every sensor adds an independent combination.
    pub full_rank: bool,
    /// Every unknown variable identifiable (needs N >= number of unknowns).
    pub all: bool,
    /// These variables identifiable (they must be unknown for the gyro set).
    pub variables: VariableSet,
}

impl Requirement {
    /// The accepted names (besides variables or groups).
    pub const NAMES: [&'static str; 3] = ["none", "full_rank", "all"];

    /// No requirement.
    pub const NOTHING: Requirement = Requirement {
        full_rank: false,
        all: false,
        variables: VariableSet(0),
    };

    /// Full rank only.
    pub const FULL_RANK: Requirement = Requirement {
        full_rank: true,
        all: false,
        variables: VariableSet(0),
    };

    /// Every unknown identifiable.
    pub const ALL: Requirement = Requirement {
        full_rank: false,
        all: true,
        variables: VariableSet(0),
    };

    fn required(&self, unknowns: VariableSet) -> VariableSet {
        if self.all { unknowns } else { self.variables }
    }

    /// How many conditions `ix` misses (0 when met).
    pub fn deficit(&self, ix: &Indices, n_sensors: usize) -> usize {
        let rank = if self.full_rank {
            n_sensors.min(ix.unknowns.count()).saturating_sub(ix.rank)
        } else {
            0
        };
        let need = self.required(ix.unknowns);
        rank + need.count() - ix.identifiable.and(need).count()
    }

    /// Check that the requirement can be met by `n_sensors` sensors with gyros on `gyro`.
    ///
    /// # Errors
    /// [`Error::Unsupported`] when it asks for a known variable or more variables than sensors.
    pub fn validate(&self, n_sensors: usize, gyro: GyroAxes) -> Result<()> {
        let unknown = VariableSet::unknown_for(gyro);
        let need = self.required(unknown);
        if need.and(unknown) != need {
            return Err(Error::Unsupported(detail!(
                "require: with gyros on {gyro} some required variables are known, not estimated"
            )));
        }
        if need.count() > n_sensors {
            return Err(Error::Unsupported(detail!(
                "require: {} variables must be identifiable but the layout has only {n_sensors} sensors",
                need.count()
            )));
        }
        Ok(())
    }
}

/// The score of one candidate: smaller is better, deficit first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Score {
    /// Conditions of the requirement not met (0 = feasible).
    pub deficit: usize,
    /// Objective value (`inf` when undefined).
    pub value: f64,
}

impl Score {
    /// The worst possible score.
    pub const WORST: Score = Score {
        deficit: usize::MAX,
        value: f64::INFINITY,
    };

    /// Whether the requirement is met.
    pub fn feasible(&self) -> bool {
        self.deficit == 0
    }

    /// Strictly better than `other`.
    pub fn better_than(&self, other: &Score) -> bool {
        (self.deficit, self.value.is_nan()) < (other.deficit, other.value.is_nan())
            || (self.deficit == other.deficit && self.value < other.value)
    }
}

/// Value of one metric.
pub fn metric_value(
    metric: Metric,
    sensors: &[Sensor],
    ix: &Indices,
    gyro: GyroAxes,
    objective: &Objective,
) -> f64 {
    match metric {
        Metric::WdotDop => ix.wdot_dop.unwrap_or(f64::NAN),
        Metric::Sq1Dop => ix.sq1_dop.unwrap_or(f64::NAN),
        Metric::Sq2Dop => ix.sq2_dop.unwrap_or(f64::NAN),
        Metric::FDop => ix.f_dop,
        Metric::Gdop => crate::math::sqrt(
            ix.unknowns
                .iter()
                .map(|i| ix.covariance[i][i].max(0.0))
                .sum::<f64>(),
        ),
        Metric::Cond => ix.cond,
        Metric::Crb => match cramer_rao_bound(
            sensors,
            &objective.nominal_omega,
            &[objective.accel_sigma],
            gyro,
            &[objective.gyro_sigma; 3],
        ) {
            Ok(b) => {
                let v: f64 = (0..3).map(|i| b.covariance[(i, i)]).sum();
                crate::math::sqrt(v)
            }
            Err(_) => f64::INFINITY,
        },
        Metric::Kf => kf_metric(sensors, gyro, objective),
    }
}

/// [`Metric::Kf`]: the filter's steady state at the objective's nominal rate.
fn kf_metric(sensors: &[Sensor], gyro: GyroAxes, objective: &Objective) -> f64 {
    let sigma = alloc::vec![objective.accel_sigma; sensors.len()];
    let gyro_sigma = alloc::vec![objective.gyro_sigma; gyro.count()];
    let mut spec = EkfSpec::new(objective.fs, &sigma);
    spec.gyro_axes = gyro;
    if !gyro.is_empty() {
        spec.gyro_sigma = Some(&gyro_sigma);
    }
    let Ok(model) = EkfModel::new(sensors, &spec) else {
        return f64::INFINITY;
    };
    match kf_index(&model, objective.nominal_omega, KF_MAX_ITERATIONS) {
        Ok(ix) if ix.converged => {
            let v: f64 = (0..3)
                .filter(|&i| !gyro.contains_index(i))
                .map(|i| ix.posterior[i][i])
                .sum();
            crate::math::sqrt(v)
        }
        _ => f64::INFINITY,
    }
}

/// Samples the Riccati iteration of [`Metric::Kf`] may take to settle.
const KF_MAX_ITERATIONS: usize = 200_000;

/// Score one layout.
///
/// # Errors
/// As [`indices`].
pub fn score(
    sensors: &[Sensor],
    gyro: GyroAxes,
    objective: &Objective,
    requirement: &Requirement,
) -> Result<Score> {
    let ix = indices(sensors, gyro)?;
    let mut value = 0.0;
    for m in Metric::ALL {
        let w = objective.weights[m as usize];
        if w != 0.0 {
            value += w * metric_value(m, sensors, &ix, gyro, objective);
        }
    }
    Ok(Score {
        deficit: requirement.deficit(&ix, sensors.len()),
        value,
    })
}

/// Score `B` layouts of `n_sensors` each (rows layout after layout) into `out` (`B` values;
/// `inf` for a layout that misses the requirement). Validates every sensor first.
///
/// # Errors
/// As [`crate::indices::indices_batch`]; [`Error::ShapeMismatch`] for a wrong `out` length.
pub fn score_batch(
    positions: &[[f64; 3]],
    directions: &[[f64; 3]],
    n_sensors: usize,
    gyro: GyroAxes,
    objective: &Objective,
    requirement: &Requirement,
    out: &mut [f64],
) -> Result<()> {
    score_batch_with(
        positions,
        directions,
        n_sensors,
        gyro,
        objective,
        requirement,
        out,
        &mut interrupt::never(),
    )
}

/// [`score_batch`], calling `keep_going` before every layout.
///
/// # Errors
/// As [`score_batch`], and [`Error::Interrupted`] when `keep_going` returns `false`.
#[allow(clippy::too_many_arguments)]
pub fn score_batch_with(
    positions: &[[f64; 3]],
    directions: &[[f64; 3]],
    n_sensors: usize,
    gyro: GyroAxes,
    objective: &Objective,
    requirement: &Requirement,
    out: &mut [f64],
    keep_going: KeepGoing<'_>,
) -> Result<()> {
    objective.validate(gyro)?;
    if n_sensors == 0 || positions.len() % n_sensors != 0 || directions.len() != positions.len() {
        return Err(Error::ShapeMismatch {
            argument: "positions/directions (rows, a multiple of n_sensors)",
            expected: n_sensors,
            got: positions.len(),
        });
    }
    let b = positions.len() / n_sensors;
    if out.len() != b {
        return Err(Error::ShapeMismatch {
            argument: "out",
            expected: b,
            got: out.len(),
        });
    }
    let mut sensors = Vec::with_capacity(positions.len());
    for (i, (p, d)) in positions.iter().zip(directions).enumerate() {
        if i % interrupt::CHECK_EVERY == 0 {
            interrupt::check(keep_going)?;
        }
        sensors.push(Sensor::at_index(*p, *d, i % n_sensors)?);
    }
    for (layout, o) in sensors.chunks_exact(n_sensors).zip(out.iter_mut()) {
        interrupt::check(keep_going)?;
        let s = score(layout, gyro, objective, requirement)?;
        *o = if s.feasible() { s.value } else { f64::INFINITY };
    }
    Ok(())
}

/// A seeded generator for stream `stream` of seed `seed` (independent streams per chunk).
pub fn rng_for(seed: u64, stream: u64) -> Xoshiro256PlusPlus {
    fn mix(mut z: u64) -> u64 {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    Xoshiro256PlusPlus::seed_from_u64(mix(seed) ^ mix(stream.wrapping_mul(0xD6E8_FEB8_6659_FD93)))
}

fn normal3(rng: &mut Xoshiro256PlusPlus) -> Vector3<f64> {
    Vector3::new(
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
    )
}

fn unit3(rng: &mut Xoshiro256PlusPlus) -> Vector3<f64> {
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

fn on_circle(axis: usize, angle: f64, l: f64) -> [f64; 3] {
    let (a, b) = plane_axes(axis);
    let mut p = [0.0; 3];
    p[a] = l * libm::cos(angle);
    p[b] = l * libm::sin(angle);
    p
}

fn origin_triad() -> [Sensor; 3] {
    let e = |i: usize| {
        let mut d = [0.0; 3];
        d[i] = 1.0;
        Sensor::new([0.0; 3], d).expect("unit vector")
    };
    [e(0), e(1), e(2)]
}

/// The rule-based placement of Section 2.2 (Fig. 1), drawn at random.
///
/// For every axis without a gyro (all three for a GF-IMU) the plane normal to it (xy for z,
/// yz for x, zx for y) gets `per_plane = n_rot / (number of such axes)` accelerometers on its
/// circle of radius `l` (m): the 1st anywhere with any direction, the 2nd anywhere with a
/// different direction, the 3rd with the direction normal to the plane. With the origin triad
/// (first, when `include_origin_triad`) a GF-IMU draw has rank `3 + n_rot` with probability one.
///
/// ```
/// use gfimu_core::{design::rule_based, indices::indices, layout::GyroAxes};
/// let s = rule_based(6, 0.05, 7, GyroAxes::NONE, true).unwrap();
/// assert_eq!((s.len(), indices(&s, GyroAxes::NONE).unwrap().rank), (9, 9));
/// ```
///
/// # Errors
/// [`Error::Unsupported`] for an `n_rot` the rule does not define (the message lists the valid
/// ones) or gyros on all three axes; [`Error::OutOfRange`] for a non-positive `l`.
pub fn rule_based(
    n_rot: usize,
    l: f64,
    seed: u64,
    gyro: GyroAxes,
    include_origin_triad: bool,
) -> Result<Vec<Sensor>> {
    check_lever_arm(l)?;
    let axes: Vec<usize> = (0..3).filter(|&i| !gyro.contains_index(i)).collect();
    if axes.is_empty() {
        return Err(Error::Unsupported(
            "n_rot: with gyros on x, y and z no rotation accelerometers are needed".into(),
        ));
    }
    let k = axes.len();
    if n_rot == 0 || n_rot % k != 0 || n_rot / k > 3 {
        return Err(Error::Unsupported(detail!(
            "n_rot = {n_rot} is not covered by the rule of Fig. 1 for gyro axes \"{}\"; valid: {}, {}, {}",
            gyro,
            k,
            2 * k,
            3 * k
        )));
    }
    let per_plane = n_rot / k;
    let mut rng = rng_for(seed, 0);
    let mut out = Vec::with_capacity(n_rot + 3);
    if include_origin_triad {
        out.extend(origin_triad());
    }
    // Sensors are listed round by round: the 1st of every plane, then the 2nd, then the 3rd.
    let mut first_dir = [Vector3::zeros(); 3];
    for round in 0..per_plane {
        for &axis in &axes {
            let angle = rng.random_range(0.0..core::f64::consts::TAU);
            let pos = on_circle(axis, angle, l);
            let dir = match round {
                0 => {
                    let d = unit3(&mut rng);
                    first_dir[axis] = d;
                    d
                }
                1 => loop {
                    let d = unit3(&mut rng);
                    // "Different direction": not parallel to the first one of the plane.
                    if d.cross(&first_dir[axis]).norm() > 0.1 {
                        break d;
                    }
                },
                _ => {
                    let mut d = Vector3::zeros();
                    d[axis] = 1.0;
                    d
                }
            };
            out.push(Sensor::new(pos, dir.into())?);
        }
    }
    Ok(out)
}

/// Free parameters of one sensor on a surface.
#[derive(Debug, Clone, Copy)]
struct Gene {
    /// Sphere: unit vector; cube: the position; circles: (cos, sin, plane axis as f64).
    pos: Vector3<f64>,
    /// Circles only: angle (rad) and the plane's normal axis.
    angle: f64,
    axis: usize,
    dir: Vector3<f64>,
}

impl Gene {
    fn random(surface: Surface, l: f64, rng: &mut Xoshiro256PlusPlus) -> Gene {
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

    fn sensor(&self, surface: Surface, l: f64) -> Sensor {
        let p = match surface {
            Surface::Sphere => (self.pos * l).into(),
            Surface::Cube => self.pos.into(),
            Surface::Circles => on_circle(self.axis, self.angle, l),
        };
        Sensor::new(p, self.dir.into()).expect("finite, unit direction")
    }

    fn perturb(&mut self, surface: Surface, l: f64, step: f64, rng: &mut Xoshiro256PlusPlus) {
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

/// Settings of [`optimize`].
#[derive(Debug, Clone, PartialEq)]
pub struct OptimizeSettings {
    /// Free accelerometers to place.
    pub n_accel: usize,
    /// Radius or half-side (m).
    pub l: f64,
    /// Where they go.
    pub surface: Surface,
    /// What to minimise.
    pub objective: Objective,
    /// What must be identifiable.
    pub requirement: Requirement,
    /// Gyro axes.
    pub gyro: GyroAxes,
    /// Prepend the origin triad (fixed, not optimised).
    pub include_origin_triad: bool,
    /// Seed.
    pub seed: u64,
    /// Candidate layouts to score in total.
    pub budget: usize,
    /// Local-refinement starts.
    pub starts: usize,
}

/// What [`optimize`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct OptimizeResult {
    /// The best layout (the origin triad first when included).
    pub sensors: Vec<Sensor>,
    /// Its score.
    pub score: Score,
    /// Candidates scored.
    pub evaluations: usize,
    /// Best objective value after each local-refinement generation (the search history).
    pub history: Vec<f64>,
}

fn build(genes: &[Gene], settings: &OptimizeSettings, triad: &[Sensor; 3], out: &mut Vec<Sensor>) {
    out.clear();
    if settings.include_origin_triad {
        out.extend_from_slice(triad);
    }
    out.extend(genes.iter().map(|g| g.sensor(settings.surface, settings.l)));
}

/// Search positions and directions that minimise the objective (see the module docs).
///
/// # Errors
/// [`Error::OutOfRange`] for a non-positive `l`, `n_accel` or `budget`; the validation errors of
/// [`Objective::validate`] and [`Requirement::validate`]; [`Error::Unsupported`] when no
/// candidate within the budget meets the requirement.
pub fn optimize(settings: &OptimizeSettings) -> Result<OptimizeResult> {
    optimize_with(settings, &mut interrupt::never())
}

/// [`optimize`], calling `keep_going` before every candidate (see [`crate::interrupt`]).
///
/// # Errors
/// As [`optimize`], and [`Error::Interrupted`] when `keep_going` returns `false`.
pub fn optimize_with(
    settings: &OptimizeSettings,
    keep_going: KeepGoing<'_>,
) -> Result<OptimizeResult> {
    let s = settings;
    check_lever_arm(s.l)?;
    if s.n_accel == 0 {
        return Err(Error::OutOfRange {
            argument: "n_accel",
            requirement: "at least 1",
            value: 0.0,
        });
    }
    if s.budget == 0 {
        return Err(Error::OutOfRange {
            argument: "budget",
            requirement: "a positive number of evaluations",
            value: 0.0,
        });
    }
    let n_total = s.n_accel + if s.include_origin_triad { 3 } else { 0 };
    s.objective.validate(s.gyro)?;
    s.requirement.validate(n_total, s.gyro)?;
    let triad = origin_triad();
    let mut rng = rng_for(s.seed, 1);
    let mut buf = Vec::with_capacity(n_total);
    let mut evaluations = 0usize;
    let eval = |genes: &[Gene], buf: &mut Vec<Sensor>, evaluations: &mut usize| -> Score {
        build(genes, s, &triad, buf);
        *evaluations += 1;
        score(buf, s.gyro, &s.objective, &s.requirement).unwrap_or(Score::WORST)
    };

    // 1. Global random phase.
    let starts = s.starts.max(1);
    let n_global = (s.budget / 4).max(starts.min(s.budget));
    let mut pool: Vec<(Score, Vec<Gene>)> = Vec::with_capacity(starts.min(n_global) + 1);
    for _ in 0..n_global {
        interrupt::check(keep_going)?;
        let genes: Vec<Gene> = (0..s.n_accel)
            .map(|_| Gene::random(s.surface, s.l, &mut rng))
            .collect();
        let sc = eval(&genes, &mut buf, &mut evaluations);
        if pool.len() < starts || sc.better_than(&pool[pool.len() - 1].0) {
            let at = pool
                .iter()
                .position(|(p, _)| sc.better_than(p))
                .unwrap_or(pool.len());
            pool.insert(at, (sc, genes));
            pool.truncate(starts);
        }
    }

    // 2. Local refinement: a (1 + lambda) evolution strategy per start.
    const LAMBDA: usize = 16;
    let remaining = s.budget.saturating_sub(evaluations);
    let per_start = remaining / pool.len().max(1);
    let mut history = Vec::new();
    let mut best: Option<(Score, Vec<Gene>)> = None;
    for (start_score, start_genes) in pool {
        let (mut inc_score, mut inc) = (start_score, start_genes);
        let mut step = 0.3;
        let mut used = 0;
        let mut child = inc.clone();
        let mut best_child = inc.clone();
        while used + LAMBDA <= per_start {
            let mut gen_best = Score::WORST;
            for _ in 0..LAMBDA {
                interrupt::check(keep_going)?;
                child.copy_from_slice(&inc);
                let k = if rng.random_range(0.0..1.0) < 0.7 {
                    1
                } else {
                    2
                };
                for _ in 0..k {
                    let i = rng.random_range(0..child.len());
                    child[i].perturb(s.surface, s.l, step, &mut rng);
                }
                let sc = eval(&child, &mut buf, &mut evaluations);
                if sc.better_than(&gen_best) {
                    gen_best = sc;
                    best_child.copy_from_slice(&child);
                }
            }
            used += LAMBDA;
            if gen_best.better_than(&inc_score) {
                inc_score = gen_best;
                inc.copy_from_slice(&best_child);
                step = (step * 1.5).min(1.0);
            } else {
                step *= 0.85;
                if step < 1e-4 {
                    step = 0.3;
                }
            }
            let current = match &best {
                Some((b, _)) if b.better_than(&inc_score) => b.value,
                _ => inc_score.value,
            };
            history.push(current);
        }
        if best.as_ref().is_none_or(|(b, _)| inc_score.better_than(b)) {
            best = Some((inc_score, inc));
        }
    }
    let (sc, genes) = best.ok_or(Error::Unsupported("budget: nothing was evaluated".into()))?;
    if !sc.feasible() {
        return Err(Error::Unsupported(detail!(
            "no feasible layout found in {evaluations} evaluations (best misses {} condition(s) of the requirement); raise the budget, add sensors or relax the requirement",
            sc.deficit
        )));
    }
    let mut sensors = Vec::new();
    build(&genes, s, &triad, &mut sensors);
    Ok(OptimizeResult {
        sensors,
        score: sc,
        evaluations,
        history,
    })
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
    if n == 0 || positions.len() % n != 0 || directions.len() != positions.len() {
        return Err(Error::ShapeMismatch {
            argument: "positions/directions buffers",
            expected: n,
            got: positions.len(),
        });
    }
    let mut rng = rng_for(seed, stream);
    let triad = origin_triad();
    for (b, (pos, dir)) in positions
        .chunks_exact_mut(n)
        .zip(directions.chunks_exact_mut(n))
        .enumerate()
    {
        if b % interrupt::CHECK_EVERY == 0 {
            interrupt::check(keep_going)?;
        }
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
    let n = sensors.len();
    if n == 0 || positions.len() % n != 0 || directions.len() != positions.len() {
        return Err(Error::ShapeMismatch {
            argument: "positions/directions buffers",
            expected: n,
            got: positions.len(),
        });
    }
    let mut rng = rng_for(seed, stream);
    for (b, (pos, dir)) in positions
        .chunks_exact_mut(n)
        .zip(directions.chunks_exact_mut(n))
        .enumerate()
    {
        if b % interrupt::CHECK_EVERY == 0 {
            interrupt::check(keep_going)?;
        }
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
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::analyze;

    #[test]
    fn rule_based_draws_have_the_predicted_rank_and_equations() {
        for seed in 0..40 {
            for (n_rot, alg) in [(3usize, 0usize), (6, 3), (9, 6)] {
                let s = rule_based(n_rot, 0.1, seed, GyroAxes::NONE, true).unwrap();
                let ix = indices(&s, GyroAxes::NONE).unwrap();
                assert_eq!(ix.rank, 3 + n_rot, "seed {seed} n_rot {n_rot}");
                let a = analyze(&s, GyroAxes::NONE).unwrap();
                assert_eq!(a.differential.len(), 3);
                assert_eq!(a.algebraic_rank(), alg, "seed {seed} n_rot {n_rot}");
                assert_eq!(a.kalman_filter, n_rot >= 6);
                for k in 3..s.len() {
                    assert!((s[k].position().norm() - 0.1).abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn rule_based_refuses_what_the_rule_does_not_define() {
        let e = rule_based(4, 0.1, 0, GyroAxes::NONE, true).unwrap_err();
        assert!(e.to_string().contains("valid: 3, 6, 9"), "{e}");
        let e = rule_based(4, 0.1, 0, GyroAxes::parse("yz").unwrap(), true).unwrap_err();
        assert!(e.to_string().contains("valid: 1, 2, 3"), "{e}");
        assert!(rule_based(3, -1.0, 0, GyroAxes::NONE, true).is_err());
        assert!(rule_based(3, 1.0, 0, GyroAxes::parse("xyz").unwrap(), true).is_err());
    }

    #[test]
    fn optimizer_is_reproducible_and_feasible() {
        let settings = OptimizeSettings {
            n_accel: 6,
            l: 1.0,
            surface: Surface::Sphere,
            objective: Objective::single(Metric::WdotDop),
            requirement: Requirement::FULL_RANK,
            gyro: GyroAxes::NONE,
            include_origin_triad: true,
            seed: 3,
            budget: 3000,
            starts: 4,
        };
        let a = optimize(&settings).unwrap();
        let b = optimize(&settings).unwrap();
        assert_eq!(a.sensors, b.sensors);
        assert!(a.score.feasible());
        assert!(a.evaluations <= 3000);
        let ix = indices(&a.sensors, GyroAxes::NONE).unwrap();
        assert_eq!(ix.rank, 9);
        assert!((ix.wdot_dop.unwrap() - a.score.value).abs() < 1e-12);
    }

    #[test]
    fn impossible_requests_are_errors() {
        let mut settings = OptimizeSettings {
            n_accel: 6,
            l: 1.0,
            surface: Surface::Sphere,
            objective: Objective::single(Metric::WdotDop),
            requirement: Requirement::ALL,
            gyro: GyroAxes::NONE,
            include_origin_triad: true,
            seed: 0,
            budget: 100,
            starts: 2,
        };
        let e = optimize(&settings).unwrap_err();
        assert!(e.to_string().contains("only 9 sensors"), "{e}");
        // The three squares asked of three free accelerometers: their f parts would have to
        // cancel, which a random search never meets.
        settings.requirement = Requirement {
            variables: VariableSet(0b111 << 6),
            ..Requirement::NOTHING
        };
        settings.n_accel = 3;
        settings.include_origin_triad = false;
        settings.surface = Surface::Circles;
        let e = optimize(&settings).unwrap_err();
        assert!(e.to_string().contains("no feasible layout"), "{e}");
        settings.budget = 0;
        assert!(optimize(&settings).is_err());
        assert!(
            Metric::parse("nope")
                .unwrap_err()
                .to_string()
                .contains("wdot_dop")
        );
        assert!(
            Surface::parse("torus")
                .unwrap_err()
                .to_string()
                .contains("circles")
        );
    }

    #[test]
    fn perturbation_statistics() {
        let s = rule_based(6, 0.1, 1, GyroAxes::NONE, true).unwrap();
        let count = 2000;
        let mut p = vec![[0.0; 3]; count * s.len()];
        let mut d = p.clone();
        perturbed_layouts(&s, 0.002, 0.01, 5, 0, &mut p, &mut d).unwrap();
        let (mut sp, mut sa) = (0.0, 0.0);
        for (i, (pp, dd)) in p.iter().zip(&d).enumerate() {
            let k = i % s.len();
            sp += (Vector3::from(*pp) - s[k].position()).norm_squared();
            let c = Vector3::from(*dd).dot(s[k].direction()).clamp(-1.0, 1.0);
            sa += c.acos().powi(2);
            assert!((Vector3::from(*dd).norm() - 1.0).abs() < 1e-12);
        }
        let m = (count * s.len()) as f64;
        // E|dp|^2 = 3 sd^2; E(tilt^2) = 2 sd^2 (two independent small angles).
        assert!((sp / m / (3.0 * 0.002f64.powi(2)) - 1.0).abs() < 0.05);
        assert!((sa / m / (2.0 * 0.01f64.powi(2)) - 1.0).abs() < 0.05);
    }
}
