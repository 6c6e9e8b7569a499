//! The accelerometer channels of a recorded array as the tracker sees them, and the sufficient
//! statistics of one sample.
//!
//! Channel `k` (position `r_k`, unit direction `d_k`) measures (Eqs. 1-2)
//!
//! ```text
//! y_k = d_k . s + b_k . a + w^T M_k w + e_k,    b_k = r_k x d_k,
//! M_k = (d_k r_k^T + r_k d_k^T) / 2 - (d_k . r_k) I,
//! ```
//!
//! with `s` the specific force at the origin, `a` the angular acceleration and
//! `w^T M_k w = d_k . (w x (w x r_k))`. With `c_k = [b_k; d_k]` and `theta = [a; s]` the model is
//! `y_k = c_k . theta + w^T M_k w`, linear in `theta` and quadratic in `w`. Every sum over the
//! channels that a Gauss-Newton step needs is then a fixed contraction of constant tensors with
//! `w`, plus three sums over the sample: `sum w_k y_k c_k`, `sum w_k y_k M_k` and `sum w_k y_k^2`
//! (`w_k = 1 / sigma_k^2`). A step costs `O(1)` after one pass of 13 multiply-adds per channel.

use nalgebra::{Matrix3, SMatrix, Vector3, Vector6};

use crate::detail;
use crate::error::{Error, Result};

/// 6 x 6 matrix.
pub type Matrix6 = SMatrix<f64, 6, 6>;
/// 3 x 6 matrix.
pub type Matrix3x6 = SMatrix<f64, 3, 6>;

/// Values per channel in the table: `w = 1/sigma^2`, `b` (3), `d` (3), `M` (6: xx, yy, zz,
/// yz, xz, xy).
pub const CHANNEL_LEN: usize = 13;

/// The constant tensors of a set of channels (weights included).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tensors {
    /// `N_cc = sum w c c^T` (6 x 6).
    pub(crate) ncc: Matrix6,
    /// `T_j = sum w M[:, j] c^T` (3 x 6), j = x, y, z.
    pub(crate) t: [Matrix3x6; 3],
    /// `Q_jl = sum w M[:, j] M[:, l]^T` (3 x 3) for j <= l: xx, yy, zz, yz, xz, xy.
    pub(crate) q: [Matrix3<f64>; 6],
    /// The same, symmetrised and by entry: `qs[e][p]` is entry `e` (xx, yy, zz, yz, xz, xy) of
    /// `Q_p` for the pairs `p = (j, j)` and of `Q_p + Q_p^T` for `j != l`, so that
    /// `N_mm[e] = 4 sum_p qs[e][p] w_j w_l`.
    pub(crate) qs: [[f64; 6]; 6],
}

/// The sums over one sample: `sum w y c`, `sum w y M`, `sum w y^2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleSums {
    pub(crate) yc: Vector6<f64>,
    pub(crate) ym: Matrix3<f64>,
    pub(crate) yy: f64,
}

/// The accelerometer channels of an array for the tracker: a table of [`CHANNEL_LEN`] values
/// per channel in `B`, and the tensors of all channels.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingModel<B> {
    table: B,
    all: Tensors,
    /// `all` with the specific force eliminated; `None` where the directions do not span space.
    eliminated: Option<super::profile::ForceEliminated>,
    rms_sigma: f64,
}

/// The symmetric matrix of the six values `(xx, yy, zz, yz, xz, xy)`.
#[inline]
pub(crate) fn sym3(m: &[f64]) -> Matrix3<f64> {
    Matrix3::new(m[0], m[5], m[4], m[5], m[1], m[3], m[4], m[3], m[2])
}

/// Index pairs of the six `Q_jl`, in the order of [`sym3`].
pub(crate) const PAIRS: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)];

/// One channel's row: `[1/sigma^2, b, d, M]`.
pub fn channel_row(
    position: &[f64; 3],
    direction: &[f64; 3],
    sigma: f64,
) -> Result<[f64; CHANNEL_LEN]> {
    let r = Vector3::from(*position);
    let d0 = Vector3::from(*direction);
    let norm = d0.norm();
    if !(r.iter().all(|v| v.is_finite()) && norm.is_finite() && norm > 1e-9) {
        return Err(Error::InvalidGeometry {
            argument: "layout",
            reason: detail!("a channel needs a finite position and a non-zero direction"),
        });
    }
    crate::layout::check_sigma(sigma, &crate::layout::SigmaRule::TRACKER)?;
    let d = d0 / norm;
    let b = r.cross(&d);
    let m = (d * r.transpose() + r * d.transpose()) * 0.5 - Matrix3::identity() * d.dot(&r);
    Ok([
        1.0 / (sigma * sigma),
        b.x,
        b.y,
        b.z,
        d.x,
        d.y,
        d.z,
        m[(0, 0)],
        m[(1, 1)],
        m[(2, 2)],
        m[(1, 2)],
        m[(0, 2)],
        m[(0, 1)],
    ])
}

impl<B: AsRef<[f64]>> TrackingModel<B> {
    /// A model from a table of channel rows ([`channel_row`], row after row).
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] if the table is not a whole number of rows or has fewer than
    /// ten channels (nine unknowns per sample), [`Error::NotFinite`] for a non-finite entry.
    pub fn from_table(table: B) -> Result<Self> {
        let t = table.as_ref();
        if t.len() % CHANNEL_LEN != 0 || t.len() / CHANNEL_LEN < 10 {
            return Err(Error::ShapeMismatch {
                argument: "layout (channels; the tracker needs at least 10)",
                expected: 10 * CHANNEL_LEN,
                got: t.len(),
            });
        }
        if let Some(i) = t.iter().position(|v| !v.is_finite()) {
            return Err(Error::NotFinite {
                argument: "table",
                detail: detail!("entry {i}"),
            });
        }
        let all = tensors(t, |_| true);
        let n = t.len() / CHANNEL_LEN;
        let mean_var = t.chunks_exact(CHANNEL_LEN).map(|r| 1.0 / r[0]).sum::<f64>() / n as f64;
        Ok(TrackingModel {
            table,
            eliminated: super::profile::ForceEliminated::new(&all),
            all,
            rms_sigma: crate::math::sqrt(mean_var),
        })
    }

    /// Number of channels.
    pub fn n_channels(&self) -> usize {
        self.table.as_ref().len() / CHANNEL_LEN
    }

    /// The RMS of the channels' static noise, m/s^2.
    pub fn rms_sigma(&self) -> f64 {
        self.rms_sigma
    }

    /// The table of channel rows.
    pub fn table(&self) -> &[f64] {
        self.table.as_ref()
    }

    /// The tensors of every channel.
    #[cfg(feature = "alloc")]
    pub(crate) fn all(&self) -> &Tensors {
        &self.all
    }

    /// The channels with the specific force eliminated, of every channel (`used` all true) or
    /// of the channels `used(k)` (computed into `scratch`); `None` where their directions do
    /// not span space.
    pub(crate) fn eliminated<'a>(
        &'a self,
        complete: bool,
        used: impl Fn(usize) -> bool,
        scratch: &'a mut Option<super::profile::ForceEliminated>,
    ) -> Option<&'a super::profile::ForceEliminated> {
        if complete {
            self.eliminated.as_ref()
        } else {
            *scratch = super::profile::ForceEliminated::new(&self.tensors(used));
            scratch.as_ref()
        }
    }

    /// The tensors of the channels `used(k)`.
    pub(crate) fn tensors(&self, used: impl Fn(usize) -> bool) -> Tensors {
        tensors(self.table.as_ref(), used)
    }

    /// The sums of one sample `y` over the channels `used(k)`.
    pub(crate) fn sums(&self, y: &[f64], used: impl Fn(usize) -> bool) -> SampleSums {
        let mut yc = [0.0f64; 6];
        let mut ym = [0.0f64; 6];
        let mut yy = 0.0;
        for (k, (row, &v)) in self
            .table
            .as_ref()
            .chunks_exact(CHANNEL_LEN)
            .zip(y)
            .enumerate()
        {
            if !used(k) {
                continue;
            }
            let wy = row[0] * v;
            yy += wy * v;
            for i in 0..6 {
                yc[i] += wy * row[1 + i];
                ym[i] += wy * row[7 + i];
            }
        }
        SampleSums {
            yc: Vector6::from(yc),
            ym: sym3(&ym),
            yy,
        }
    }
}

#[cfg(feature = "alloc")]
impl TrackingModel<alloc::vec::Vec<f64>> {
    /// The model of channels at `positions` (m) along `directions`, with white noise `sigma`
    /// (m/s^2 per sample) each.
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] for lengths that disagree or fewer than ten channels,
    /// [`Error::InvalidGeometry`] / [`Error::OutOfRange`] for a bad channel.
    pub fn new(positions: &[[f64; 3]], directions: &[[f64; 3]], sigma: &[f64]) -> Result<Self> {
        let n = positions.len();
        for (argument, len) in [("directions", directions.len()), ("accel_sd", sigma.len())] {
            if len != n {
                return Err(Error::ShapeMismatch {
                    argument,
                    expected: n,
                    got: len,
                });
            }
        }
        let mut table = alloc::vec::Vec::with_capacity(n * CHANNEL_LEN);
        for k in 0..n {
            table.extend_from_slice(&channel_row(&positions[k], &directions[k], sigma[k])?);
        }
        Self::from_table(table)
    }
}

fn tensors(table: &[f64], used: impl Fn(usize) -> bool) -> Tensors {
    let mut out = Tensors {
        ncc: Matrix6::zeros(),
        t: [Matrix3x6::zeros(); 3],
        q: [Matrix3::zeros(); 6],
        qs: [[0.0; 6]; 6],
    };
    for (k, row) in table.chunks_exact(CHANNEL_LEN).enumerate() {
        if !used(k) {
            continue;
        }
        let w = row[0];
        let c = Vector6::from_column_slice(&row[1..7]);
        let m = sym3(&row[7..13]);
        out.ncc += c * c.transpose() * w;
        for j in 0..3 {
            out.t[j] += m.column(j) * c.transpose() * w;
        }
        for (p, &(j, l)) in PAIRS.iter().enumerate() {
            out.q[p] += m.column(j) * m.column(l).transpose() * w;
        }
    }
    for (p, &(j, l)) in PAIRS.iter().enumerate() {
        let q = if j == l {
            out.q[p]
        } else {
            out.q[p] + out.q[p].transpose()
        };
        for (e, &(a, b)) in PAIRS.iter().enumerate() {
            out.qs[e][p] = q[(a, b)];
        }
    }
    out
}

/// The six products `phi(w) = (wx^2, wy^2, wz^2, 2 wy wz, 2 wx wz, 2 wx wy)`: `w^T M w = m . phi(w)`
/// for `m` the entries of `M` in the order of [`PAIRS`].
#[inline]
pub(crate) fn products(w: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(
        w.x * w.x,
        w.y * w.y,
        w.z * w.z,
        2.0 * w.y * w.z,
        2.0 * w.x * w.z,
        2.0 * w.x * w.y,
    )
}

/// `(d phi / d w)^T v` (3): the gradient of `v . phi(w)`.
#[inline(always)]
pub(crate) fn jacobian_transposed(v: &[f64; 6], w: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(
        2.0 * (v[0] * w.x + v[4] * w.z + v[5] * w.y),
        2.0 * (v[1] * w.y + v[3] * w.z + v[5] * w.x),
        2.0 * (v[2] * w.z + v[3] * w.y + v[4] * w.x),
    )
}

impl Tensors {
    /// `(N_cm, N_mm)` over the six entries `m` of the channels' `M` in the order of [`PAIRS`]:
    /// `N_cm = sum w c m^T` (the rows of `c`, the columns of `m`), `N_mm = sum w m m^T`.
    pub(crate) fn product_blocks(&self) -> (Matrix6, Matrix6) {
        // In the entries e = (i, j) of PAIRS: `N_cm[:, e] = T_j[i, :]^T`, `N_mm[e, f] =
        // Q_(j, l)[i, k]` for f = (k, l) (the pair stored with its smaller index first).
        let ncm = Matrix6::from_fn(|c, e| {
            let (i, j) = PAIRS[e];
            self.t[j][(i, c)]
        });
        let nmm = Matrix6::from_fn(|e, f| {
            let ((i, j), (k, l)) = (PAIRS[e], PAIRS[f]);
            let (pair, row, col) = if j <= l {
                ((j, l), i, k)
            } else {
                ((l, j), k, i)
            };
            let p = PAIRS.iter().position(|&q| q == pair).unwrap_or(0);
            self.q[p][(row, col)]
        });
        (ncm, nmm)
    }

    // The sums of the channels' normal equations at a rate, by clock in the aged model's tests
    // (checked against the channels' derivatives in the tracker's tests).
    /// `N_mc = sum w (2 M w) c^T` (3 x 6).
    #[cfg(test)]
    pub(crate) fn nmc(&self, w: &Vector3<f64>) -> Matrix3x6 {
        (self.t[0] * w.x + self.t[1] * w.y + self.t[2] * w.z) * 2.0
    }

    /// `N_mm = sum w (2 M w)(2 M w)^T` (3 x 3): `4 sum_jl w_j w_l Q_jl`, its six distinct
    /// entries from [`Tensors::qs`].
    #[cfg(test)]
    pub(crate) fn nmm(&self, w: &Vector3<f64>) -> Matrix3<f64> {
        let f = [
            w.x * w.x,
            w.y * w.y,
            w.z * w.z,
            w.y * w.z,
            w.x * w.z,
            w.x * w.y,
        ];
        let mut e = [0.0; 6];
        for (v, row) in e.iter_mut().zip(&self.qs) {
            let mut s = 0.0;
            for p in 0..6 {
                s += row[p] * f[p];
            }
            *v = s * 4.0;
        }
        sym3(&e)
    }

    /// The unscaled data cost `sum w (y - c . theta - w^T M w)^2` of a sample with sums `s`.
    #[cfg(test)]
    pub(crate) fn cost(&self, s: &SampleSums, w: &Vector3<f64>, theta: &Vector6<f64>) -> f64 {
        s.yy - 2.0 * theta.dot(&s.yc) - 2.0 * (w.transpose() * s.ym * w)[0]
            + (theta.transpose() * self.ncc * theta)[0]
            + (theta.transpose() * self.nmc(w).transpose() * w)[0]
            + 0.25 * (w.transpose() * self.nmm(w) * w)[0]
    }
}
