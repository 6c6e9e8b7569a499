//! The channels' cost of one sample with the nuisance eliminated: a quadratic form in the
//! six products of the rate and the state's angular acceleration.
//!
//! With `m_k` the six entries of `M_k` (xx, yy, zz, yz, xz, xy) and
//! `phi(w) = (wx^2, wy^2, wz^2, 2 wy wz, 2 wx wz, 2 wx wy)`, channel `k` reads
//! `y_k = b_k . a + d_k . s + m_k . phi(w)` ([`super::model`], Eqs. 1-2). The tracker's cost of
//! a sample in the nuisance `a` (the channels' angular acceleration) and `s` (the specific
//! force), its noise factor `gamma` and the tie of `a` to the state's `u = wdot`
//! (`nu = 1 / wdot_noise^2`),
//!
//! ```text
//! D(w, u, a, s) = sum w_k (y_k - b_k . a - d_k . s - m_k . phi(w))^2 / gamma + nu |a - u|^2,
//! ```
//!
//! is quadratic in `z = [phi(w); u]`, `a` and `s` jointly, so its minimum over the nuisance is a
//! quadratic form in `z`. Eliminating `s` first (`N_xy = sum w_k x_k y_k^T` over the channels,
//! `g` for the columns `m`, primes for the Schur complements of `N_ss`:
//! `N'_gg = N_gg - N_gs N_ss^-1 N_sg`, and so on, `y'_g = sum w y m - N_gs N_ss^-1 sum w y d`),
//! then `a` with the tie (`mu = gamma nu`, `H_a = N'_aa + mu I`, `X = H_a^-1 N'_ag`):
//!
//! ```text
//! gamma min_{a,s} D = z^T Q z - 2 b^T z + c,
//! Q = [N'_gg - N'_ga X,  mu X^T;  mu X,  mu H_a^-1 N'_aa],
//! b = [y'_g - X^T y'_a;  mu H_a^-1 y'_a],
//! ```
//!
//! minimised at `a = H_a^-1 (y'_a - N'_ag phi + mu u)` (`mu I - mu^2 H_a^-1` written as
//! `mu H_a^-1 N'_aa`, which does not cancel when `mu` is large). [`ForceEliminated`] holds what
//! depends only on the channels (once per layout for complete samples), [`SampleProfile`] a
//! sample's `Q` and `b`: the Gauss-Newton normal equations in `x = [w; u]` are then
//! `J^T Q J` and `-J^T (Q z - b)` (`J = d z / d x`), a fixed amount of arithmetic whatever the
//! number of channels. They are the normal equations of the joint Gauss-Newton step in
//! `[x; a; s]` with the nuisance's block eliminated, taken at the nuisance that minimises the
//! cost at `x` (variable projection): the iteration converges to the same solution.

use nalgebra::{Matrix3, SMatrix, Vector3, Vector6};

use super::model::{Matrix6, SampleSums, Tensors, jacobian_transposed, products};
use crate::ekf::small::{Cholesky, cholesky3, symmetric};

/// 6 x 3 matrix.
type Matrix6x3 = SMatrix<f64, 6, 3>;

/// What the profile of a set of channels needs from the channels alone: `N_ss`'s factor,
/// `N_gs N_ss^-1`, `N_as N_ss^-1` and the Schur complements `N'_gg`, `N'_ga`, `N'_aa`
/// (the module's docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ForceEliminated {
    nss: Cholesky<3>,
    /// `N_gs N_ss^-1` (6 x 3).
    gs: Matrix6x3,
    /// `N_as N_ss^-1`.
    as_: Matrix3<f64>,
    ngg: Matrix6,
    nga: Matrix6x3,
    naa: Matrix3<f64>,
    /// The trace of `N_aa` (before the elimination).
    trace_aa: f64,
}

impl ForceEliminated {
    /// `None` where `N_ss` is singular (the channels' directions do not span space).
    pub(crate) fn new(t: &Tensors) -> Option<Self> {
        let (ncm, nmm) = t.product_blocks();
        let nss = cholesky3(&t.ncc.fixed_view::<3, 3>(3, 3).into_owned())?;
        // N_ss^-1 [N_sg, N_sa]: rows 3..6 of N_cm and of N_cc.
        let mut ksg: SMatrix<f64, 3, 6> = ncm.fixed_view::<3, 6>(3, 0).into_owned();
        nss.solve(&mut ksg);
        let mut ksa: Matrix3<f64> = t.ncc.fixed_view::<3, 3>(3, 0).into_owned();
        nss.solve(&mut ksa);
        let nag = ncm.fixed_view::<3, 6>(0, 0);
        let nas = t.ncc.fixed_view::<3, 3>(0, 3);
        let nsg = ncm.fixed_view::<3, 6>(3, 0);
        let nsa = t.ncc.fixed_view::<3, 3>(3, 0);
        Some(ForceEliminated {
            nss,
            gs: ksg.transpose(),
            as_: ksa.transpose(),
            ngg: symmetric(&(nmm - nsg.transpose() * ksg)),
            nga: nag.transpose() - ksg.transpose() * nsa,
            naa: symmetric(&(t.ncc.fixed_view::<3, 3>(0, 0).into_owned() - nas * ksa)),
            trace_aa: (0..3).map(|i| t.ncc[(i, i)]).sum(),
        })
    }

    /// The trace of `N_aa = sum w b b^T`, before the elimination.
    pub(crate) fn trace_aa(&self) -> f64 {
        self.trace_aa
    }
}

/// One sample's profile: `Q` and `b` in blocks (the module's docs), times `1 / gamma`, and
/// what the data cost at a solution needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SampleProfile<'a> {
    channels: &'a ForceEliminated,
    /// `H_a`'s factor.
    ha: Cholesky<3>,
    qpp: Matrix6,
    /// `Q`'s `phi`-`u` block (6 x 3).
    qpu: Matrix6x3,
    quu: Matrix3<f64>,
    bp: Vector6<f64>,
    bu: Vector3<f64>,
    /// `y'_g`, `y'_a`, `y'y` (unscaled).
    yg: Vector6<f64>,
    ya: Vector3<f64>,
    yy: f64,
    mu: f64,
    scale: f64,
}

/// The Gauss-Newton normal equations of the profile at `x = [w; u]`: `J^T Q J` and
/// `-J^T (Q z - b)`.
pub(crate) struct Normal {
    pub(crate) h: Matrix6,
    pub(crate) v: Vector6<f64>,
}

impl<'a> SampleProfile<'a> {
    /// The profile of a sample with sums `sums`, noise factor `1 / scale` and tie `nu`;
    /// `None` where `H_a` is singular (only for `nu = 0` and a layout blind to `a`).
    pub(crate) fn new(
        channels: &'a ForceEliminated,
        sums: &SampleSums,
        scale: f64,
        nu: f64,
    ) -> Option<Self> {
        let c = channels;
        let ys = Vector3::new(sums.yc[3], sums.yc[4], sums.yc[5]);
        let mut kys = SMatrix::<f64, 3, 1>::from(ys);
        c.nss.solve(&mut kys);
        let ym = Vector6::from_fn(|e, _| sums.ym[super::model::PAIRS[e]]);
        let yg = ym - c.gs * ys;
        let ya = Vector3::new(sums.yc[0], sums.yc[1], sums.yc[2]) - c.as_ * ys;
        let yy = sums.yy - ys.dot(&Vector3::from(kys));
        let mu = nu / scale;
        let mut h = c.naa;
        for i in 0..3 {
            h[(i, i)] += mu;
        }
        let ha = cholesky3(&h)?;
        let mut x: SMatrix<f64, 3, 6> = c.nga.transpose();
        ha.solve(&mut x);
        let mut hya = SMatrix::<f64, 3, 1>::from(ya);
        ha.solve(&mut hya);
        let mut hnaa = c.naa;
        ha.solve(&mut hnaa);
        Some(SampleProfile {
            channels,
            ha,
            qpp: symmetric(&(c.ngg - c.nga * x)) * scale,
            qpu: x.transpose() * (mu * scale),
            quu: symmetric(&hnaa) * (mu * scale),
            bp: (yg - x.transpose() * ya) * scale,
            bu: Vector3::from(hya) * (mu * scale),
            yg,
            ya,
            yy,
            mu,
            scale,
        })
    }

    /// The normal equations at `x = [w; u]`.
    #[inline]
    pub(crate) fn normal(&self, x: &Vector6<f64>) -> Normal {
        let w = Vector3::new(x[0], x[1], x[2]);
        let u = Vector3::new(x[3], x[4], x[5]);
        let phi = products(&w);
        let gp = self.qpp * phi + self.qpu * u - self.bp;
        let gu = self.qpu.transpose() * phi + self.quu * u - self.bu;
        // J^T Q J with J = [d phi / d w, 0; 0, I]: (d phi/d w)^T of Q's columns.
        let qj: [Vector3<f64>; 6] = core::array::from_fn(|e| {
            jacobian_transposed(&core::array::from_fn(|f| self.qpp[(e, f)]), &w)
        });
        let mut h = Matrix6::zeros();
        for j in 0..3 {
            let col = jacobian_transposed(&core::array::from_fn(|e| qj[e][j]), &w);
            let cross = jacobian_transposed(&core::array::from_fn(|e| self.qpu[(e, j)]), &w);
            for i in 0..3 {
                h[(i, j)] = col[i];
                h[(i, 3 + j)] = cross[i];
                h[(3 + j, i)] = cross[i];
                h[(3 + i, 3 + j)] = self.quu[(i, j)];
            }
        }
        let vw = jacobian_transposed(gp.as_ref(), &w);
        Normal {
            h: symmetric(&h),
            v: Vector6::new(-vw[0], -vw[1], -vw[2], -gu[0], -gu[1], -gu[2]),
        }
    }

    /// The data part of the cost at `x` (`sum w (y - h)^2 / gamma` at the nuisance that
    /// minimises the cost there).
    pub(crate) fn data_cost(&self, x: &Vector6<f64>) -> f64 {
        let c = self.channels;
        let w = Vector3::new(x[0], x[1], x[2]);
        let phi = products(&w);
        // a = H_a^-1 (y'_a - N'_ag phi + mu u); cost = c(phi) + a^T N'_aa a - 2 a^T (y'_a -
        // N'_ag phi).
        let p = self.ya - c.nga.transpose() * phi;
        let mut a = SMatrix::<f64, 3, 1>::from(p + Vector3::new(x[3], x[4], x[5]) * self.mu);
        self.ha.solve(&mut a);
        let a = Vector3::from(a);
        let j = self.yy - 2.0 * phi.dot(&self.yg) + phi.dot(&(c.ngg * phi)) + a.dot(&(c.naa * a))
            - 2.0 * a.dot(&p);
        (j * self.scale).max(0.0)
    }
}

impl SampleProfile<'_> {
    /// The profile's value `min_{a,s} D` at `x` (the module's docs): `z^T Q z - 2 b^T z + c`
    /// with `Q`, `b` scaled and `c = (y'y - y'_a^T H_a^-1 y'_a) / gamma`.
    #[cfg(test)]
    pub(crate) fn cost(&self, x: &Vector6<f64>) -> f64 {
        let w = Vector3::new(x[0], x[1], x[2]);
        let u = Vector3::new(x[3], x[4], x[5]);
        let phi = products(&w);
        let mut hya = SMatrix::<f64, 3, 1>::from(self.ya);
        self.ha.solve(&mut hya);
        let c = (self.yy - self.ya.dot(&Vector3::from(hya))) * self.scale;
        phi.dot(&(self.qpp * phi)) + 2.0 * phi.dot(&(self.qpu * u)) + u.dot(&(self.quu * u))
            - 2.0 * (self.bp.dot(&phi) + self.bu.dot(&u))
            + c
    }
}
