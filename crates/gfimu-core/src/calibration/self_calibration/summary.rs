//! The result per channel: gains, unit directions and biases with their standard deviations
//! and how each came about.

// Index loops over small fixed-size blocks read more clearly than iterator chains.
#![allow(clippy::needless_range_loop)]

use alloc::vec;
use alloc::vec::Vec;

use nalgebra::Matrix3;

use super::*;

/// How a parameter of the result came about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Estimated from this recording (with a standard deviation).
    Estimated,
    /// The recording cannot determine it: the starting value (nominal or prior) is kept.
    NotIdentifiable,
    /// Not estimated, as requested: the starting value is kept.
    Held,
}

/// The board parameters per channel as gains, unit directions and biases, with standard
/// deviations (NaN unless [`Status::Estimated`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Gain `|k_j|` of each accelerometer channel.
    pub accel_gain: Vec<f64>,
    /// Standard deviation of the gain.
    pub accel_gain_std: Vec<f64>,
    /// Unit direction `k_j / |k_j|`.
    pub accel_direction: Vec<Vec3>,
    /// Standard deviation of each component of the direction.
    pub accel_direction_std: Vec<Vec3>,
    /// Status of gain and direction.
    pub accel_vector_status: Vec<Status>,
    /// Standard deviation of the bias.
    pub accel_bias_std: Vec<f64>,
    /// Status of the bias.
    pub accel_bias_status: Vec<Status>,
    /// Standard deviation of each coordinate of each group position.
    pub position_std: Vec<Vec3>,
    /// Status of each group position.
    pub position_status: Vec<Status>,
    /// Gain of each gyro channel.
    pub gyro_gain: Vec<f64>,
    /// Its standard deviation.
    pub gyro_gain_std: Vec<f64>,
    /// Unit direction of each gyro channel.
    pub gyro_direction: Vec<Vec3>,
    /// Standard deviation of each component.
    pub gyro_direction_std: Vec<Vec3>,
    /// Status of gyro gain and direction.
    pub gyro_vector_status: Vec<Status>,
    /// Standard deviation of each gyro bias.
    pub gyro_bias_std: Vec<f64>,
    /// Status of each gyro bias.
    pub gyro_bias_status: Vec<Status>,
    /// Standard deviation of each gyro delay.
    pub gyro_delay_std: Vec<f64>,
    /// Status of each gyro delay.
    pub gyro_delay_status: Vec<Status>,
}

impl Calibration {
    fn block3(&self, at: Option<usize>) -> Option<Matrix3<f64>> {
        let i = at?;
        let c = &self.fisher.covariance;
        if !(0..3).all(|a| self.fisher.identifiable[i + a]) {
            return None;
        }
        Some(Matrix3::from_fn(|a, b| c[(i + a, i + b)]))
    }

    fn var1(&self, at: Option<usize>) -> Option<f64> {
        let i = at?;
        self.fisher.identifiable[i].then(|| self.fisher.covariance[(i, i)])
    }

    fn status(&self, at: Option<usize>, size: usize, requested: bool) -> Status {
        match at {
            Some(i) if (0..size).all(|a| self.fisher.identifiable[i + a]) => Status::Estimated,
            Some(_) => Status::NotIdentifiable,
            None if requested => Status::NotIdentifiable,
            None => Status::Held,
        }
    }

    /// Gains, directions and standard deviations per channel; `estimate` is what was asked
    /// for (to tell [`Status::Held`] from [`Status::NotIdentifiable`]).
    pub fn summary(&self, estimate: &Estimate) -> Summary {
        let p = &self.parameters;
        let ix = &self.index;
        let nan3 = Vec3::repeat(f64::NAN);
        let vec_part = |k: &Vec3, cov: Option<Matrix3<f64>>| -> (f64, f64, Vec3, Vec3) {
            let cov = cov.unwrap_or_else(|| Matrix3::from_element(f64::NAN));
            let (gain, d, vg, cd) = gain_direction(k, &cov);
            let dstd = Vec3::new(cd[(0, 0)].sqrt(), cd[(1, 1)].sqrt(), cd[(2, 2)].sqrt());
            (gain, vg.sqrt(), d, dstd)
        };
        let mut s = Summary {
            accel_gain: vec![],
            accel_gain_std: vec![],
            accel_direction: vec![],
            accel_direction_std: vec![],
            accel_vector_status: vec![],
            accel_bias_std: vec![],
            accel_bias_status: vec![],
            position_std: vec![],
            position_status: vec![],
            gyro_gain: vec![],
            gyro_gain_std: vec![],
            gyro_direction: vec![],
            gyro_direction_std: vec![],
            gyro_vector_status: vec![],
            gyro_bias_std: vec![],
            gyro_bias_status: vec![],
            gyro_delay_std: vec![],
            gyro_delay_status: vec![],
        };
        for j in 0..p.accel_vector.len() {
            let (g, gs, d, ds) = vec_part(&p.accel_vector[j], self.block3(ix.accel_vector[j]));
            s.accel_gain.push(g);
            s.accel_gain_std.push(gs);
            s.accel_direction.push(d);
            s.accel_direction_std.push(ds);
            s.accel_vector_status
                .push(self.status(ix.accel_vector[j], 3, estimate.accel_vector));
            s.accel_bias_std
                .push(self.var1(ix.accel_bias[j]).map_or(f64::NAN, f64::sqrt));
            s.accel_bias_status
                .push(self.status(ix.accel_bias[j], 1, true));
        }
        for q in 0..p.position.len() {
            let c = self.block3(ix.position[q]);
            s.position_std.push(c.map_or(nan3, |c| {
                Vec3::new(c[(0, 0)].sqrt(), c[(1, 1)].sqrt(), c[(2, 2)].sqrt())
            }));
            s.position_status.push(self.status(
                ix.position[q],
                3,
                estimate.position && estimate.dynamic,
            ));
        }
        for i in 0..p.gyro_vector.len() {
            let (g, gs, d, ds) = vec_part(&p.gyro_vector[i], self.block3(ix.gyro_vector[i]));
            s.gyro_gain.push(g);
            s.gyro_gain_std.push(gs);
            s.gyro_direction.push(d);
            s.gyro_direction_std.push(ds);
            s.gyro_vector_status.push(self.status(
                ix.gyro_vector[i],
                3,
                estimate.gyro_vector && estimate.dynamic,
            ));
            s.gyro_bias_std
                .push(self.var1(ix.gyro_bias[i]).map_or(f64::NAN, f64::sqrt));
            s.gyro_bias_status
                .push(self.status(ix.gyro_bias[i], 1, true));
        }
        for q in 0..p.gyro_delay.len() {
            s.gyro_delay_std
                .push(self.var1(ix.gyro_delay[q]).map_or(f64::NAN, f64::sqrt));
            s.gyro_delay_status.push(self.status(
                ix.gyro_delay[q],
                1,
                estimate.gyro_delay && estimate.dynamic,
            ));
        }
        s
    }
}

/// Unit direction and gain of a sensing vector, and their covariance from that of `k`.
///
/// `gain = |k|`, `d = k / |k|`: `var(gain) = d^T S d`, `cov(d) = P S P / |k|^2` with
/// `P = I - d d^T` (first order).
pub fn gain_direction(k: &Vec3, cov: &Matrix3<f64>) -> (f64, Vec3, f64, Matrix3<f64>) {
    let gain = k.norm();
    let d = k / gain;
    let pm = Matrix3::identity() - d * d.transpose();
    let var_gain = (d.transpose() * cov * d)[(0, 0)];
    (gain, d, var_gain, pm * cov * pm / (gain * gain))
}

/// `[f64; 3]` rows to vectors.
pub fn vectors(rows: &[[f64; 3]]) -> Vec<Vec3> {
    rows.iter().map(|r| v3(*r)).collect()
}
