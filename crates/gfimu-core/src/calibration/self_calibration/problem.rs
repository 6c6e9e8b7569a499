//! The problem prepared from a recording: the residual rows of the static and dynamic phases,
//! the per-sample motion (re-optimised after every step), the cost, the normal equations and
//! the variance components.

// Index loops over small fixed-size blocks read more clearly than iterator chains.
#![allow(clippy::needless_range_loop)]

use alloc::vec;
use alloc::vec::Vec;

use nalgebra::{DMatrix, DVector, Matrix3, SMatrix, SVector};

use super::normal::{Normal, Row};
use super::*;
use crate::calibration::array_model::{accel_model, gyro_model};
use crate::calibration::gauge::Gauges;
use crate::calibration::static_positions::{IntervalStatistics, gravity_vector};
use crate::error::{Error, Result};
use crate::interrupt::{self, KeepGoing};

/// Dynamic samples between two calls of the `KeepGoing` check in a pass over the recording
/// (each sample is tens of microseconds of work: its motion refined, or its block of the
/// normal equations eliminated).
pub(super) const CHECK_SAMPLES: usize = 64;

/// The `KeepGoing` check at every [`CHECK_SAMPLES`]-th sample `d` of a pass.
#[inline]
pub(super) fn every(d: usize, keep_going: KeepGoing<'_>) -> Result<()> {
    if d % CHECK_SAMPLES == 0 {
        interrupt::check(keep_going)
    } else {
        Ok(())
    }
}

/// The data of the problem, prepared from the recording.
pub(super) struct Problem<'s> {
    pub(super) setup: &'s Setup,
    pub(super) n_accel: usize,
    pub(super) n_gyro: usize,
    /// Static interval statistics.
    pub(super) stat: IntervalStatistics,
    pub(super) gstat: IntervalStatistics,
    /// Static weights (K x N), (K x M): count / (sd^2 * factor).
    pub(super) stat_w: Vec<f64>,
    pub(super) gstat_w: Vec<f64>,
    /// Dynamic samples (Nd x N), (Nd x M), NaN where unusable; saturation sign of gyros.
    pub(super) dyn_accel: Vec<f64>,
    pub(super) dyn_gyro: Vec<f64>,
    pub(super) dyn_gyro_sat: Vec<i8>,
    pub(super) dyn_samples: Vec<usize>,
    /// Dynamic weight per channel (1 / variance).
    pub(super) dyn_accel_w: Vec<f64>,
    pub(super) dyn_gyro_w: Vec<f64>,
    pub(super) index: ParameterIndex,
    pub(super) gauges: Gauges,
    /// Variance factors applied to the static weights so far (per accelerometer channel, and
    /// one for the gyros).
    pub(super) static_factor: Vec<f64>,
    pub(super) static_gyro_factor: f64,
    /// Largest dynamic weights: the noise in motion is taken to be at least
    /// [`MIN_DYNAMIC_SD_RATIO`] times the static noise.
    pub(super) max_accel_w: Vec<f64>,
    pub(super) max_gyro_w: Vec<f64>,
}

/// Sums of squared dynamic residuals per channel and their degrees of freedom.
pub(super) struct DynamicResiduals {
    pub(super) accel_ss: Vec<f64>,
    pub(super) accel_dof: Vec<f64>,
    pub(super) accel_count: Vec<f64>,
    pub(super) gyro_ss: Vec<f64>,
    pub(super) gyro_dof: Vec<f64>,
    pub(super) gyro_count: Vec<f64>,
}

pub(super) fn check(
    cond: bool,
    argument: &'static str,
    reason: crate::error::Detail,
) -> Result<()> {
    if cond {
        Ok(())
    } else {
        Err(Error::InvalidGeometry { argument, reason })
    }
}

impl<'s> Problem<'s> {
    pub(super) fn static_rows(
        &self,
        m: usize,
        p: &BoardParameters,
        f: &Vec3,
        basis: &(Vec3, Vec3),
        out: &mut Vec<Row<2>>,
    ) {
        let n = self.n_accel;
        out.clear();
        for j in 0..n {
            let w = self.stat_w[m * n + j];
            let y = self.stat.means[m * n + j];
            if w <= 0.0 || !y.is_finite() {
                continue;
            }
            let k = &p.accel_vector[j];
            let e = y - k.dot(f) - p.accel_bias[j];
            let mut row = Row::new(j, w, e, [k.dot(&basis.0), k.dot(&basis.1)]);
            row.push(self.index.accel_vector[j], &[f.x, f.y, f.z]);
            row.push(self.index.accel_bias[j], &[1.0]);
            out.push(row);
        }
    }

    pub(super) fn static_gyro_rows(&self, m: usize, p: &BoardParameters, out: &mut Vec<Row<0>>) {
        let g = self.n_gyro;
        out.clear();
        for i in 0..g {
            let w = self.gstat_w[m * g + i];
            let y = self.gstat.means[m * g + i];
            if w <= 0.0 || !y.is_finite() {
                continue;
            }
            let mut row = Row::new(self.n_accel + i, w, y - p.gyro_bias[i], []);
            row.push(self.index.gyro_bias[i], &[1.0]);
            out.push(row);
        }
    }

    pub(super) fn dynamic_rows(
        &self,
        d: usize,
        p: &BoardParameters,
        x: &Motion,
        out: &mut Vec<Row<9>>,
    ) {
        let (n, g) = (self.n_accel, self.n_gyro);
        out.clear();
        for j in 0..n {
            let y = self.dyn_accel[d * n + j];
            if !y.is_finite() {
                continue;
            }
            let r = &p.position[self.setup.accel_group[j]];
            let m = accel_model(&p.accel_vector[j], &x.w, &x.a, &x.s, r);
            let e = y - m.value - p.accel_bias[j];
            let mut loc = [0.0; 9];
            loc[..3].copy_from_slice(m.d_w.as_slice());
            loc[3..6].copy_from_slice(m.d_a.as_slice());
            loc[6..].copy_from_slice(m.d_s.as_slice());
            let mut row = Row::new(j, self.dyn_accel_w[j], e, loc);
            row.push(self.index.accel_vector[j], m.force.as_slice());
            row.push(self.index.accel_bias[j], &[1.0]);
            row.push(
                self.index.position[self.setup.accel_group[j]],
                m.d_r.as_slice(),
            );
            out.push(row);
        }
        for i in 0..g {
            let y = self.dyn_gyro[d * g + i];
            if !y.is_finite() {
                continue;
            }
            let q = self.setup.gyro_delay_group[i];
            let m = gyro_model(&p.gyro_vector[i], &x.w, &x.a, p.gyro_delay[q]);
            let e = y - m.value - p.gyro_bias[i];
            let mut loc = [0.0; 9];
            loc[..3].copy_from_slice(m.d_w.as_slice());
            loc[3..6].copy_from_slice(m.d_a.as_slice());
            let mut row = Row::new(n + i, self.dyn_gyro_w[i], e, loc);
            row.push(self.index.gyro_vector[i], m.rate.as_slice());
            row.push(self.index.gyro_bias[i], &[1.0]);
            row.push(self.index.gyro_delay[q], &[m.d_tau]);
            out.push(row);
        }
    }

    pub(super) fn sample_cost(rows: &[Row<9>]) -> f64 {
        rows.iter()
            .map(|r| r.weight * r.residual * r.residual)
            .sum()
    }

    /// Re-optimise every local block given the board parameters.
    pub(super) fn refine_locals(
        &self,
        p: &BoardParameters,
        forces: &mut [Vec3],
        motion: &mut [Motion],
        keep_going: KeepGoing<'_>,
    ) -> Result<()> {
        let n = self.n_accel;
        let mut y = vec![0.0; n];
        for (m, f) in forces.iter_mut().enumerate() {
            for j in 0..n {
                y[j] = self.stat.means[m * n + j] - p.accel_bias[j];
            }
            if let Some(nf) = gravity_vector(
                &p.accel_vector,
                &y,
                &self.stat_w[m * n..(m + 1) * n],
                self.setup.gravity,
            ) {
                *f = nf;
            }
        }
        let mut rows = Vec::with_capacity(self.n_accel + self.n_gyro);
        for (d, x) in motion.iter_mut().enumerate() {
            every(d, keep_going)?;
            self.refine_sample(d, p, x, &mut rows);
        }
        Ok(())
    }

    pub(super) fn refine_sample(
        &self,
        d: usize,
        p: &BoardParameters,
        x: &mut Motion,
        rows: &mut Vec<Row<9>>,
    ) {
        self.dynamic_rows(d, p, x, rows);
        let mut cost = Self::sample_cost(rows);
        for _ in 0..30 {
            let mut u = SMatrix::<f64, 9, 9>::zeros();
            let mut gl = SVector::<f64, 9>::zeros();
            for r in rows.iter() {
                let jl = SVector::<f64, 9>::from_column_slice(&r.local);
                u += jl * jl.transpose() * r.weight;
                gl += jl * (r.weight * r.residual);
            }
            for l in 0..9 {
                u[(l, l)] *= 1.0 + 1e-12;
            }
            let Some(ch) = u.cholesky() else {
                return;
            };
            let step = ch.solve(&gl);
            let mut t = 1.0;
            let mut accepted = false;
            for _ in 0..8 {
                let cand = Motion {
                    w: x.w + Vec3::new(step[0], step[1], step[2]) * t,
                    a: x.a + Vec3::new(step[3], step[4], step[5]) * t,
                    s: x.s + Vec3::new(step[6], step[7], step[8]) * t,
                };
                self.dynamic_rows(d, p, &cand, rows);
                let c = Self::sample_cost(rows);
                if c <= cost {
                    let dec = cost - c;
                    *x = cand;
                    cost = c;
                    accepted = true;
                    if dec <= 1e-13 * (1.0 + c) {
                        return;
                    }
                    break;
                }
                t *= 0.5;
            }
            if !accepted {
                self.dynamic_rows(d, p, x, rows);
                return;
            }
        }
    }

    pub(super) fn cost(
        &self,
        p: &BoardParameters,
        forces: &[Vec3],
        motion: &[Motion],
        keep_going: KeepGoing<'_>,
    ) -> Result<f64> {
        let mut c = 0.0;
        let mut srows = Vec::new();
        let mut grows = Vec::new();
        let mut drows = Vec::new();
        for (m, f) in forces.iter().enumerate() {
            self.static_rows(m, p, f, &tangent(f), &mut srows);
            c += srows
                .iter()
                .map(|r| r.weight * r.residual * r.residual)
                .sum::<f64>();
            self.static_gyro_rows(m, p, &mut grows);
            c += grows
                .iter()
                .map(|r| r.weight * r.residual * r.residual)
                .sum::<f64>();
        }
        for (d, x) in motion.iter().enumerate() {
            every(d, keep_going)?;
            self.dynamic_rows(d, p, x, &mut drows);
            c += Self::sample_cost(&drows);
        }
        Ok(c)
    }

    pub(super) fn normal_equations(
        &self,
        p: &BoardParameters,
        forces: &[Vec3],
        motion: &[Motion],
        keep_going: KeepGoing<'_>,
    ) -> Result<Normal> {
        let np = self.index.len;
        let mut ne = Normal::new(np);
        let mut v2 = DMatrix::zeros(2, np);
        let mut v9 = DMatrix::zeros(9, np);
        let mut v0 = DMatrix::zeros(0, np);
        let mut srows = Vec::new();
        let mut grows = Vec::new();
        let mut drows = Vec::new();
        for (m, f) in forces.iter().enumerate() {
            self.static_rows(m, p, f, &tangent(f), &mut srows);
            ne.add_block(&srows, &mut v2);
            self.static_gyro_rows(m, p, &mut grows);
            ne.add_block(&grows, &mut v0);
        }
        for (d, x) in motion.iter().enumerate() {
            every(d, keep_going)?;
            self.dynamic_rows(d, p, x, &mut drows);
            ne.add_block(&drows, &mut v9);
        }
        ne.finish();
        Ok(ne)
    }

    pub(super) fn apply_step(&self, p: &BoardParameters, delta: &DVector<f64>) -> BoardParameters {
        let mut q = p.clone();
        let ix = &self.index;
        let add3 = |v: &mut Vec3, i: Option<usize>| {
            if let Some(i) = i {
                *v += Vec3::new(delta[i], delta[i + 1], delta[i + 2]);
            }
        };
        let add1 = |v: &mut f64, i: Option<usize>| {
            if let Some(i) = i {
                *v += delta[i];
            }
        };
        for (v, &i) in q.accel_vector.iter_mut().zip(&ix.accel_vector) {
            add3(v, i);
        }
        for (v, &i) in q.accel_bias.iter_mut().zip(&ix.accel_bias) {
            add1(v, i);
        }
        for (v, &i) in q.position.iter_mut().zip(&ix.position) {
            add3(v, i);
        }
        for (v, &i) in q.gyro_vector.iter_mut().zip(&ix.gyro_vector) {
            add3(v, i);
        }
        for (v, &i) in q.gyro_bias.iter_mut().zip(&ix.gyro_bias) {
            add1(v, i);
        }
        for (v, &i) in q.gyro_delay.iter_mut().zip(&ix.gyro_delay) {
            add1(v, i);
        }
        q
    }

    /// Unweighted dynamic residuals per channel, with their degrees of freedom: each row
    /// counts `1 - h` with `h = w j^T U^-1 j` its leverage on the sample's own motion.
    pub(super) fn dynamic_residuals(
        &self,
        p: &BoardParameters,
        motion: &[Motion],
        keep_going: KeepGoing<'_>,
    ) -> Result<DynamicResiduals> {
        let (n, g) = (self.n_accel, self.n_gyro);
        let mut r = DynamicResiduals {
            accel_ss: vec![0.0; n],
            accel_dof: vec![0.0; n],
            accel_count: vec![0.0; n],
            gyro_ss: vec![0.0; g],
            gyro_dof: vec![0.0; g],
            gyro_count: vec![0.0; g],
        };
        let mut rows = Vec::with_capacity(n + g);
        for (d, x) in motion.iter().enumerate() {
            every(d, keep_going)?;
            self.dynamic_rows(d, p, x, &mut rows);
            let mut u = SMatrix::<f64, 9, 9>::zeros();
            for row in &rows {
                let jl = SVector::<f64, 9>::from_column_slice(&row.local);
                u += jl * jl.transpose() * row.weight;
            }
            for l in 0..9 {
                u[(l, l)] *= 1.0 + 1e-12;
            }
            let ch = u.cholesky();
            for row in &rows {
                let lev = match &ch {
                    Some(ch) => {
                        let jl = SVector::<f64, 9>::from_column_slice(&row.local);
                        (row.weight * jl.dot(&ch.solve(&jl))).clamp(0.0, 1.0)
                    }
                    None => 1.0,
                };
                let e2 = row.residual * row.residual;
                if row.tag < n {
                    r.accel_ss[row.tag] += e2;
                    r.accel_dof[row.tag] += 1.0 - lev;
                    r.accel_count[row.tag] += 1.0;
                } else {
                    let i = row.tag - n;
                    r.gyro_ss[i] += e2;
                    r.gyro_dof[i] += 1.0 - lev;
                    r.gyro_count[i] += 1.0;
                }
            }
        }
        Ok(r)
    }

    /// Re-estimate the variance components from the residuals (the static ones only with
    /// `with_static`); returns the largest relative change of a standard deviation.
    pub(super) fn reestimate_variances(
        &mut self,
        p: &BoardParameters,
        forces: &[Vec3],
        motion: &[Motion],
        with_static: bool,
        keep_going: KeepGoing<'_>,
    ) -> Result<f64> {
        let (n, g) = (self.n_accel, self.n_gyro);
        let mut change: f64 = 0.0;
        let mut rel = |old_w: f64, new_w: f64| {
            change = change.max(((old_w / new_w).sqrt() - 1.0).abs());
        };
        // Static: one variance factor per accelerometer channel (the spread of its interval
        // means against the noise they should have; each orientation's 2 unknowns are shared
        // by the channels that see it).
        let kk = if with_static { forces.len() } else { 0 };
        let mut chi = vec![0.0; n];
        let mut dof = vec![0.0; n];
        let mut srows = Vec::new();
        for (m, f) in forces.iter().enumerate().take(kk) {
            self.static_rows(m, p, f, &tangent(f), &mut srows);
            let share = 2.0 / srows.len().max(1) as f64;
            for r in &srows {
                chi[r.tag] += r.weight * r.residual * r.residual;
                dof[r.tag] += 1.0 - share;
            }
        }
        for j in 0..n {
            let params = if self.index.accel_vector[j].is_some() {
                4.0
            } else {
                1.0
            };
            let d = dof[j] - params;
            if d >= 1.0 && chi[j] > 0.0 {
                let factor = (self.static_factor[j] * chi[j] / d).max(MIN_VARIANCE_FACTOR);
                let ratio = factor / self.static_factor[j];
                rel(1.0, 1.0 / ratio);
                for m in 0..kk {
                    self.stat_w[m * n + j] /= ratio;
                }
                self.static_factor[j] = factor;
            }
        }
        let mut gchi = 0.0;
        let mut gcount = 0usize;
        let mut grows = Vec::new();
        for m in 0..kk {
            self.static_gyro_rows(m, p, &mut grows);
            for r in &grows {
                gchi += r.weight * r.residual * r.residual;
                gcount += 1;
            }
        }
        let gdof = gcount as f64 - g as f64;
        if gdof >= 1.0 && gchi > 0.0 {
            let factor = (self.static_gyro_factor * gchi / gdof).max(MIN_VARIANCE_FACTOR);
            let ratio = factor / self.static_gyro_factor;
            for w in self.gstat_w.iter_mut() {
                *w /= ratio;
            }
            self.static_gyro_factor = factor;
        }
        // Dynamic: per channel, each row counting 1 - its leverage.
        if !motion.is_empty() {
            let res = self.dynamic_residuals(p, motion, keep_going)?;
            for j in 0..n {
                let dof = res.accel_dof[j] - 4.0;
                if dof >= 1.0 && res.accel_ss[j] > 0.0 {
                    let w = (dof / res.accel_ss[j]).min(self.max_accel_w[j]);
                    rel(self.dyn_accel_w[j], w);
                    self.dyn_accel_w[j] = w;
                }
            }
            for i in 0..g {
                let dof = res.gyro_dof[i] - 4.0;
                if dof >= 1.0 && res.gyro_ss[i] > 0.0 {
                    let w = (dof / res.gyro_ss[i]).min(self.max_gyro_w[i]);
                    rel(self.dyn_gyro_w[i], w);
                    self.dyn_gyro_w[i] = w;
                }
            }
        }
        Ok(change)
    }
}

pub(super) fn median(v: &[f64]) -> f64 {
    let mut w: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if w.is_empty() {
        return f64::NAN;
    }
    w.sort_by(|a, b| a.total_cmp(b));
    let k = w.len() / 2;
    if w.len() % 2 == 1 {
        w[k]
    } else {
        0.5 * (w[k - 1] + w[k])
    }
}

/// An orthonormal basis of the plane perpendicular to `f`.
pub(super) fn tangent(f: &Vec3) -> (Vec3, Vec3) {
    let u = f.normalize();
    let pick = if u.x.abs() < 0.6 {
        Vec3::x()
    } else if u.y.abs() < 0.6 {
        Vec3::y()
    } else {
        Vec3::z()
    };
    let e1 = (pick - u * u.dot(&pick)).normalize();
    (e1, u.cross(&e1))
}

/// The initial motion of a dynamic sample: `w` from the gyros (a saturated gyro at its
/// clipped value, the sign it gives), `a` and `s` zero.
pub(super) fn initial_rate(
    p: &BoardParameters,
    y: &[f64],
    sat: &[i8],
    range: f64,
    prev: Option<&Vec3>,
) -> Option<Vec3> {
    let mut a = Matrix3::zeros();
    let mut c = Vec3::zeros();
    for i in 0..y.len() {
        let k = &p.gyro_vector[i];
        let v = if y[i].is_finite() {
            y[i] - p.gyro_bias[i]
        } else if sat[i] != 0 {
            sat[i] as f64 * range - p.gyro_bias[i]
        } else {
            continue;
        };
        a += k * k.transpose();
        c += k * v;
    }
    let w = a.cholesky()?.solve(&c);
    // Where a saturated gyro limits the value, keep the larger magnitude of the previous
    // estimate (same sign): the rate is at least the clipped value.
    let Some(prev) = prev else {
        return Some(w);
    };
    let mut w = w;
    for i in 0..y.len() {
        if sat[i] != 0 {
            let k = p.gyro_vector[i].normalize();
            let now = k.dot(&w);
            let before = k.dot(prev);
            if before.signum() == now.signum() && before.abs() > now.abs() {
                w += k * (before - now);
            }
        }
    }
    Some(w)
}
