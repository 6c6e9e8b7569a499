//! Scoring of candidate layouts: [`Metric`]s, their weighted sum ([`Objective`]), the
//! [`Requirement`] on what least squares must determine, and the lexicographic [`Score`].

use crate::crb::cramer_rao_bound;
use crate::detail;
use crate::ekf::kf_index::kf_index;
use crate::ekf::{EkfModel, EkfSpec};
use crate::error::{Error, Result};
use crate::indices::{Indices, indices};
use crate::interrupt::{self, KeepGoing};
use crate::layout::{GyroAxes, Sensor};
use crate::model::{Group, VariableSet};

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
    /// axes without gyro at the nominal rate, noise and sample rate ([`crate::ekf::kf_index`]);
    /// `inf` where the filter cannot work or has no steady state.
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
        Metric::Gdop => ix.gdop(),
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
    let sensors = crate::indices::batch_sensors(positions, directions, n_sensors, keep_going)?;
    let b = sensors.len() / n_sensors;
    if out.len() != b {
        return Err(Error::ShapeMismatch {
            argument: "out",
            expected: b,
            got: out.len(),
        });
    }
    for (layout, o) in sensors.chunks_exact(n_sensors).zip(out.iter_mut()) {
        interrupt::check(keep_going)?;
        let s = score(layout, gyro, objective, requirement)?;
        *o = if s.feasible() { s.value } else { f64::INFINITY };
    }
    Ok(())
}
