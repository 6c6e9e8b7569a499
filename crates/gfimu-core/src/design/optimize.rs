//! The seeded search of [`optimize`] (see the module docs of [`crate::design`]).

use alloc::vec::Vec;

use rand::RngExt;

use super::objective::{Objective, Requirement, Score, score};
use super::sampling::{Gene, rng_for};
use super::{Surface, check_lever_arm, origin_triad};
use crate::detail;
use crate::error::{Error, Result};
use crate::interrupt::{self, KeepGoing};
use crate::layout::{GyroAxes, Sensor};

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
