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
//!
//! Modules: `objective` (metrics, objectives, requirements, scores), `rule` (Section 2.2),
//! `optimize` (the search), `sampling` (seeded random and mis-mounted layouts).

use crate::detail;
use crate::error::{Error, Result};
use crate::layout::Sensor;

mod objective;
mod optimize;
mod rule;
mod sampling;
#[cfg(test)]
mod tests;

pub use objective::{
    Metric, Objective, Requirement, Score, metric_value, score, score_batch, score_batch_with,
};
pub use optimize::{OptimizeResult, OptimizeSettings, optimize, optimize_with};
pub use rule::rule_based;
pub use sampling::{
    perturbed_layouts, perturbed_layouts_with, random_layouts, random_layouts_with, rng_for,
};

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

/// The origin triad ([`crate::presets::ORIGIN_TRIAD`]) as sensors.
fn origin_triad() -> [Sensor; 3] {
    let t = &crate::presets::ORIGIN_TRIAD;
    core::array::from_fn(|k| Sensor::new(t.positions[k], t.directions[k]).expect("unit vector"))
}
