//! A filter's constants together with its N-sized tables, and the passes over one sample's
//! channels that give the differential equations' input and the compressed algebraic
//! equations.
//!
//! With every channel used the passes are the constant tables applied to `y` ([`EkfModel::fast_pass`]).
//! With some channels excluded or down-weighted (weights `w_k` in `[0, 1]`, 0 = excluded) the
//! whitened rows are scaled by `sqrt(w_k)` and the equations are rebuilt from Gram matrices
//! of the used rows ([`EkfModel::gram`], fixed size, no allocation); the y-independent part of
//! that ([`Gram`]) is kept for as long as the set of excluded channels does not change.

use super::Real;
use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3, Vector6};

use super::constants::{EkfConstants, FAST_LEN, RESIDUAL_LEN, ROW_A, ROW_C, ROW_LEN};
use super::precision::rounding_tol;
use super::small::{self, Cholesky, Matrix3x6, cholesky, norm2_head, symmetric};
use crate::detail;
use crate::error::{Error, Result};
use crate::math;

/// Smallest pivot accepted in the Gram matrix of the used channels (it is the identity when
/// all channels are used): below it the used channels no longer span the range of `A`
/// (1e-8 in double precision, 1000 unit roundoffs in single).
/// [`crate::model::ALGEBRAIC_RANK_TOL`] in double precision, 100 unit roundoffs in single.
const ALGEBRAIC_RANK_TOL: Real = rounding_tol(crate::model::ALGEBRAIC_RANK_TOL as Real, 100.0);
const MIN_GRAM_PIVOT: Real = rounding_tol(1e-8, 1000.0);
/// With every channel used, at most this many parity rows of `N^T` are applied to `y`
/// directly; beyond, the residual of the fit on `[U, C]` gives their energy in a fixed number
/// of products per channel (see [`EkfModel::fast_pass`]).
pub(crate) const DIRECT_PARITY_ROWS: usize = 16;

/// The constants of a filter: a fixed-size [`EkfConstants`] and the N-sized tables in `B`.
///
/// Tables, all for whitened rows: per sensor `[1/sigma, range, isolable, a (6), c (6)]` with
/// `a` the sensor's row of an orthonormal basis of range(A), `c` its row of `C` and
/// `isolable` whether a fault of that channel can be told from a fault of any other (its
/// column of the residual projector `I - U U^T` is parallel to no other); then per sensor the
/// fast column `[S (3), U_p^T N^T (6)]` times `1/sigma`; then the `dof - p` parity rows of
/// `N^T` (row-major, times `1/sigma`); then per sensor the residual row (see
/// [`super::constants::RESIDUAL_LEN`]).
#[derive(Debug, Clone, PartialEq)]
pub struct EkfModel<B> {
    constants: EkfConstants,
    tables: B,
}

impl<B: AsRef<[Real]>> EkfModel<B> {
    /// A model from its constants and tables (e.g. exported from a model built with `alloc`
    /// and embedded in firmware).
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] if `tables` does not have [`EkfConstants::tables_len`] entries,
    /// [`Error::NotFinite`] if one is not finite.
    pub fn from_parts(constants: EkfConstants, tables: B) -> Result<Self> {
        let t = tables.as_ref();
        if t.len() != constants.tables_len() {
            return Err(Error::ShapeMismatch {
                argument: "tables",
                expected: constants.tables_len(),
                got: t.len(),
            });
        }
        // Ranges may be +inf; everything else must be finite.
        for (i, v) in t.iter().enumerate() {
            let is_range = i < constants.n_sensors * ROW_LEN && i % ROW_LEN == 1;
            if v.is_nan() || (!is_range && v.is_infinite()) {
                return Err(Error::NotFinite {
                    argument: "tables",
                    detail: detail!("entry {i} = {v}"),
                });
            }
        }
        Ok(EkfModel { constants, tables })
    }

    /// The fixed-size constants.
    pub fn constants(&self) -> &EkfConstants {
        &self.constants
    }

    /// The fixed-size constants (the name of gfimu 0.1).
    #[deprecated(since = "0.2.0", note = "renamed to constants()")]
    pub fn header(&self) -> &EkfConstants {
        &self.constants
    }

    /// The N-sized tables.
    pub fn tables(&self) -> &[Real] {
        self.tables.as_ref()
    }

    pub(crate) fn rows(&self) -> &[Real] {
        &self.tables.as_ref()[..self.constants.n_sensors * ROW_LEN]
    }

    pub(crate) fn row(&self, k: usize) -> &[Real] {
        &self.rows()[k * ROW_LEN..(k + 1) * ROW_LEN]
    }

    fn fast(&self) -> &[Real] {
        let n = self.constants.n_sensors;
        &self.tables.as_ref()[n * ROW_LEN..n * (ROW_LEN + FAST_LEN)]
    }

    /// Channel `k`'s column of the compressed algebraic equations with every channel used
    /// (`U_p^T N^T e_k / sigma_k`, `p` entries): the direction in which a fault of the channel
    /// moves their innovation.
    pub(crate) fn compressed_column(&self, k: usize) -> &[Real] {
        let p = self.constants.algebraic_rank;
        &self.fast()[k * FAST_LEN + 3..k * FAST_LEN + 3 + p]
    }

    fn parity_table(&self) -> &[Real] {
        let n = self.constants.n_sensors;
        let start = n * (ROW_LEN + FAST_LEN);
        &self.tables.as_ref()[start..start + self.constants.parity_rows * n]
    }

    fn residual_row(&self, k: usize) -> &[Real] {
        let n = self.constants.n_sensors;
        let start = n * (ROW_LEN + FAST_LEN) + self.constants.parity_rows * n;
        &self.tables.as_ref()[start + k * RESIDUAL_LEN..start + (k + 1) * RESIDUAL_LEN]
    }

    /// Whether channel `k` with output `v` can be used (finite and inside its range).
    #[inline]
    pub(crate) fn channel_ok(&self, k: usize, v: Real) -> bool {
        output_ok(v, &self.rows()[k * ROW_LEN..])
    }

    /// [`EkfModel::channel_ok`] of every output of `y` (one per channel), in channel order.
    #[inline]
    pub(crate) fn outputs_ok<'a>(&'a self, y: &'a [Real]) -> impl Iterator<Item = bool> + 'a {
        y.iter()
            .zip(self.rows().chunks_exact(ROW_LEN))
            .map(|(&v, row)| output_ok(v, row))
    }

    /// How many of the outputs `y` (one per channel) [`EkfModel::channel_ok`] refuses. The
    /// range test alone decides: `|v| < range` is false for NaN and for an infinite `v` whatever
    /// the range (also an infinite one).
    #[inline]
    pub(crate) fn dropped_count(&self, y: &[Real]) -> usize {
        let ok: usize = y
            .iter()
            .zip(self.rows().chunks_exact(ROW_LEN))
            .map(|(&v, row)| usize::from(v.abs() < row[1]))
            .sum();
        y.len() - ok
    }

    /// Whether a fault of channel `k` can be isolated (see the type docs).
    pub fn isolable(&self, k: usize) -> bool {
        self.rows()[k * ROW_LEN + 2] > 0.5
    }

    /// All channels used: constant matrices applied to `y`.
    ///
    /// `u` and `z'` are the fast table applied to `y` (`9 N` products). The `w`-independent
    /// part `e2` of the squared residual comes from the parity rows of `N^T` when there are at
    /// most [`DIRECT_PARITY_ROWS`] of them (`(dof - p) N` products); beyond that from a second
    /// pass over the channels: with `b = U^T y`, `zeta = R^+ z'` and `theta = b - (U^T C) zeta`,
    /// `e2 = |y - U theta - C zeta|^2`, the residual of the fit of `y` on `[U, C]` (`22 N`
    /// products, whatever the number of equations).
    #[inline(always)]
    pub(crate) fn fast_pass(&self, y: &[Real]) -> (Vector3<Real>, Algebraic<'_>) {
        let h = &self.constants;
        let mut acc: [Real; FAST_LEN] = [0.0; FAST_LEN];
        let e2 = if h.projected_parity {
            let mut b: [Real; 6] = [0.0; 6];
            for ((col, row), &v) in self
                .fast()
                .chunks_exact(FAST_LEN)
                .zip(self.rows().chunks_exact(ROW_LEN))
                .zip(y)
            {
                for i in 0..FAST_LEN {
                    acc[i] += v * col[i];
                }
                let yw = v * row[0];
                for i in 0..6 {
                    b[i] += row[ROW_A + i] * yw;
                }
            }
            let z = Vector6::new(acc[3], acc[4], acc[5], acc[6], acc[7], acc[8]);
            let zeta = h.algebraic_pinv * z;
            let theta = Vector6::from(b) - h.quadratic_in_range * zeta;
            self.fit_residual(y, |_| 1.0, &theta, &zeta)
        } else {
            for (col, &v) in self.fast().chunks_exact(FAST_LEN).zip(y) {
                for i in 0..FAST_LEN {
                    acc[i] += v * col[i];
                }
            }
            let mut e2 = 0.0;
            if h.parity_rows > 0 {
                for row in self.parity_table().chunks_exact(h.n_sensors) {
                    let s: Real = row.iter().zip(y).map(|(a, b)| a * b).sum();
                    e2 += s * s;
                }
            }
            e2
        };
        let alg = Algebraic {
            z: Vector6::new(acc[3], acc[4], acc[5], acc[6], acc[7], acc[8]),
            rm: &h.algebraic,
            mq: &h.algebraic_information,
            m_bound: h.algebraic_bound,
            p: h.algebraic_rank,
            e2,
            dof: h.dof,
        };
        (Vector3::new(acc[0], acc[1], acc[2]), alg)
    }

    /// `sum_k w_k (y_k / sigma_k - a_k . theta - c_k . zeta)^2` over the channels with weight
    /// `w_k > 0`: the squared residual of the whitened outputs at the linear unknowns `theta`
    /// (coordinates in the basis `U` of range(A)) and the quadratic terms `zeta`.
    #[inline(always)]
    fn fit_residual(
        &self,
        y: &[Real],
        weight: impl Fn(usize) -> Real,
        theta: &Vector6<Real>,
        zeta: &Vector6<Real>,
    ) -> Real {
        let mut e2 = 0.0;
        for (k, (row, &v)) in self.rows().chunks_exact(ROW_LEN).zip(y).enumerate() {
            let w = weight(k);
            if w <= 0.0 {
                continue;
            }
            let r = v * row[0]
                - dot6(&row[ROW_A..ROW_A + 6], theta)
                - dot6(&row[ROW_C..ROW_C + 6], zeta);
            e2 += w * r * r;
        }
        e2
    }

    /// The equations of `y` on the used channels of a [`SetEquations`] (weights: entry
    /// [`super::state::WS_WEIGHT`] of each `ws` chunk): the process input (`None` when the
    /// channels do not determine it), the compressed algebraic equations and, when there are
    /// more equations than quadratic terms they determine, the fitted linear unknowns.
    ///
    /// One pass for the sums `b = sum w a y`, `g = sum w c y` of the whitened outputs (`12`
    /// products a channel), fixed-size maps from them, and a second pass for the residual
    /// `e2` only when the set has more equations than `p`.
    #[inline(always)]
    pub(crate) fn set_pass(
        &self,
        set: &SetEquations,
        y: &[Real],
        ws: &[Real],
    ) -> (Option<Vector3<Real>>, OwnedAlgebraic, Option<Vector6<Real>>) {
        let stride = ws.len() / y.len().max(1);
        let weight = |k: usize| ws[k * stride + super::state::WS_WEIGHT];
        let mut b: [Real; 6] = [0.0; 6];
        let mut g: [Real; 6] = [0.0; 6];
        for ((row, &v), e) in self
            .rows()
            .chunks_exact(ROW_LEN)
            .zip(y)
            .zip(ws.chunks_exact(stride))
        {
            let w = e[super::state::WS_WEIGHT];
            if w <= 0.0 {
                continue;
            }
            let wy = w * v * row[0];
            for i in 0..6 {
                b[i] += row[ROW_A + i] * wy;
                g[i] += row[ROW_C + i] * wy;
            }
        }
        let (b, g) = (Vector6::from(b), Vector6::from(g));
        let z = set.z_of_b * b + set.z_of_g * g;
        let u = set.gram.determined.then(|| set.input_of_b * b);
        let (e2, theta) = if set.gram.dof > set.gram.p {
            let zeta = set.zeta_of_z * z;
            let theta = set.theta_of_b * b - set.theta_of_zeta * zeta;
            (self.fit_residual(y, weight, &theta, &zeta), Some(theta))
        } else {
            (0.0, None)
        };
        (u, OwnedAlgebraic { z, e2 }, theta)
    }

    /// The y-independent part of the equations of the channels with weights `weight(k)`
    /// (`0` = excluded): Gram matrices, their factors and the process matrices. `None` if the
    /// used channels give no algebraic equation.
    pub(crate) fn gram(&self, weight: impl Fn(usize) -> Real) -> Option<Gram> {
        let h = &self.constants;
        let mut guu = Matrix6::<Real>::zeros();
        let mut guq = Matrix6::<Real>::zeros();
        let mut gqq = Matrix6::<Real>::zeros();
        let mut n_used = 0;
        for (k, row) in self.rows().chunks_exact(ROW_LEN).enumerate() {
            let w = weight(k);
            if w <= 0.0 {
                continue;
            }
            n_used += 1;
            let a = &row[ROW_A..ROW_A + 6];
            let c = &row[ROW_C..ROW_C + 6];
            for i in 0..6 {
                let wa = w * a[i];
                let wc = w * c[i];
                for j in 0..6 {
                    guu[(i, j)] += wa * a[j];
                    guq[(i, j)] += wa * c[j];
                    gqq[(i, j)] += wc * c[j];
                }
            }
        }
        if n_used == 0 {
            return None;
        }
        for i in h.rank_a..6 {
            guu[(i, i)] = 1.0;
        }
        // Channels that no longer determine every linear unknown (a tangential pair left out)
        // still give algebraic equations: an unknown no used channel sees does not enter their
        // residuals, so pinning it changes nothing else. The process input is then not
        // determined.
        let (l, determined, rank) = match cholesky(&guu, MIN_GRAM_PIVOT) {
            Some(l) => (l, true, h.rank_a),
            None => {
                // Pin the unseen directions (eigenvalues below the pivot) at unit weight; the
                // seen ones are untouched.
                let eig = guu.symmetric_eigen();
                let mut pinned = guu;
                let mut rank = 6;
                for (j, &lambda) in eig.eigenvalues.iter().enumerate() {
                    if lambda.is_nan() || lambda < MIN_GRAM_PIVOT {
                        let v = eig.eigenvectors.column(j);
                        pinned += v * v.transpose() * (1.0 - lambda);
                        rank -= 1;
                    }
                }
                (
                    cholesky(&symmetric(&pinned), 0.5 * MIN_GRAM_PIVOT)?,
                    false,
                    rank - (6 - h.rank_a),
                )
            }
        };
        if n_used <= rank {
            return None;
        }
        let mut x = guq;
        l.solve_lower(&mut x);
        let m = symmetric(&(gqq - x.transpose() * x));
        let mut yt = h.wdot_from_range.transpose();
        l.solve_lower(&mut yt);
        let (rm, p) = small::psd_factor6(&m, ALGEBRAIC_RANK_TOL);
        if p == 0 {
            return None;
        }
        // rm has full row rank p: rm rm^T (padded) is positive definite.
        let mut rrt = rm * rm.transpose();
        for i in p..6 {
            rrt[(i, i)] = 1.0;
        }
        let rrt = cholesky(&rrt, 0.0)?;
        let mq = symmetric(&(rm.transpose() * rm));
        Some(Gram {
            l,
            x,
            yt,
            input: OwnedInput {
                sc: yt.transpose() * x,
                sst: symmetric(&(yt.transpose() * yt)),
            },
            rm,
            rrt,
            mq,
            m_bound: small::gershgorin(&mq),
            p,
            dof: n_used - rank,
            determined,
        })
    }

    /// The process input `u` (angular accelerations with the quadratic terms at zero; `None`
    /// when the used channels do not determine them), the algebraic equations of the used
    /// channels of `y` (weights: entry [`super::state::WS_WEIGHT`] of each `weights` chunk),
    /// and the fitted coordinates of the linear unknowns.
    ///
    /// One pass over the channels, on the residuals `y~ = y - C q_ref - U theta_ref` about a
    /// reference (the last estimate's quadratic terms and the last sample's fit), so that the
    /// sums of squares do not cancel for large outputs: with `b = sum w a y~`, the fit is
    /// `theta = theta_ref + G^{-1} b`, the squared residual `sum w y~^2 - b^T G^{-1} b`, and
    /// `C^T (I - H) (y - C q_ref) = sum w c y~ - G_qu G^{-1} b` (`G = L L^T`, `G_qu = G_uq^T`).
    pub(crate) fn gram_pass(
        &self,
        g: &Gram,
        y: &[Real],
        weights: &[Real],
        q_ref: &Vector6<Real>,
        theta_ref: &Vector6<Real>,
    ) -> (Option<Vector3<Real>>, OwnedAlgebraic, Vector6<Real>) {
        let stride = weights.len() / y.len().max(1);
        let mut b = SMatrix::<Real, 6, 1>::zeros();
        let mut cy = Vector6::<Real>::zeros();
        let mut s2 = 0.0;
        for ((row, &v), ws) in self
            .rows()
            .chunks_exact(ROW_LEN)
            .zip(y)
            .zip(weights.chunks_exact(stride))
        {
            let w = ws[super::state::WS_WEIGHT];
            if w <= 0.0 {
                continue;
            }
            let a = &row[ROW_A..ROW_A + 6];
            let c = &row[ROW_C..ROW_C + 6];
            let r = v * row[0] - dot6(c, q_ref) - dot6(a, theta_ref);
            let wr = w * r;
            s2 += wr * r;
            for i in 0..6 {
                b[i] += a[i] * wr;
                cy[i] += c[i] * wr;
            }
        }
        // t = L^{-1} b; theta = theta_ref + L^{-T} t.
        g.l.solve_lower(&mut b);
        let t = Vector6::from(b);
        let mut d = b;
        g.l.solve_lower_transpose(&mut d);
        let theta = theta_ref + Vector6::from(d);
        // L^{-1} sum w a y = L^{-1} (b + G_uq q_ref + G theta_ref) = t + X q_ref + L^T theta_ref.
        let u = g.determined.then(|| {
            let lt = g.l.l.transpose() * SMatrix::<Real, 6, 1>::from(*theta_ref);
            Vector3::from(g.yt.transpose() * (b + g.x * SMatrix::<Real, 6, 1>::from(*q_ref) + lt))
        });
        let nu2 = (s2 - t.norm_squared()).max(0.0);
        let gr = cy - g.x.transpose() * t;
        // nu' with rm^T nu' = gr: nu' = (rm rm^T)^{-1} rm gr.
        let mut nu = SMatrix::<Real, 6, 1>::from(g.rm * gr);
        g.rrt.solve(&mut nu);
        let nu = Vector6::from(nu);
        let e2 = (nu2 - norm2_head(&nu, g.p)).max(0.0);
        let mut z = nu + g.rm * q_ref;
        for i in g.p..6 {
            z[i] = 0.0;
        }
        (u, OwnedAlgebraic { z, e2 }, theta)
    }

    /// The whitened residual of channel `k` of `y` at the quadratic terms `q_ref`, and the
    /// variance of that residual for unit noise with the linear unknowns fitted to the used
    /// channels (`g`: their Gram factors, `None` for all channels), plus the variance the
    /// uncertainty `p` of the rate at `w` adds. A used channel's residual variance is
    /// `1 - h_k`, an excluded one's (a prediction of it) `1 + h_k`, `h_k` its leverage.
    #[inline(always)]
    pub(crate) fn channel_residual(
        &self,
        fit: &ChannelFit,
        k: usize,
        y: Real,
        used: bool,
        w: &Vector3<Real>,
        p: &Matrix3<Real>,
    ) -> (Real, Real) {
        let row = self.row(k);
        let c = Vector6::<Real>::from_column_slice(&row[ROW_C..ROW_C + 6]);
        let (a, ct, base) = self.lifted(fit, k);
        let e = y * row[0] - c.dot(&fit.q_ref) - a.dot(&fit.theta);
        let t = super::update::dquad_t_mul(w, &ct);
        let prior = (t.transpose() * p * t)[0].max(0.0);
        let var = if used { base.max(0.0) } else { 2.0 - base } + prior;
        (e, var)
    }

    /// A channel's row in the fit's channel set: `a~` (`L^{-1} a`, or `a` with every channel
    /// used), `c~ = c - X^T a~` (the derivative of its residual by the quadratic terms) and
    /// `1 - |a~|^2` (its residual variance for unit noise).
    #[inline(always)]
    fn lifted(&self, fit: &ChannelFit, k: usize) -> (Vector6<Real>, Vector6<Real>, Real) {
        let row = self.row(k);
        let a = Vector6::<Real>::from_column_slice(&row[ROW_A..ROW_A + 6]);
        match &fit.l {
            None => {
                let t = self.residual_row(k);
                (a, Vector6::<Real>::from_column_slice(&t[..6]), t[6])
            }
            Some(l) => {
                let mut m = SMatrix::<Real, 6, 1>::from(a);
                l.solve_lower(&mut m);
                let a = Vector6::from(m);
                let c = Vector6::<Real>::from_column_slice(&row[ROW_C..ROW_C + 6]);
                (a, c - fit.x.transpose() * a, 1.0 - a.norm_squared())
            }
        }
    }

    /// How well a bias of channel `k` alone explains the running means `mean(j)` of the
    /// normalised residuals of the channels `used(j)`, as the part of their energy it leaves
    /// unexplained (0 = exactly its pattern, 1 = none of it). With the rate fitted too (a
    /// persistent bias is absorbed by the rate as well as by the linear unknowns), the
    /// residuals' projector is `P = I - H - G (G^T G)^{-1} G^T`, `G` the rows
    /// `g_j = J(w)^T c~_j` (`mask`: the state axes), and a bias `b` of channel `k` moves the mean
    /// of channel `j` by `P_jk b / sqrt(1 - h_j)`.
    pub(crate) fn fault_pattern_misfit(
        &self,
        fit: &ChannelFit,
        k: usize,
        w: &Vector3<Real>,
        mask: &Vector3<Real>,
        used: impl Fn(usize) -> bool,
        mean: impl Fn(usize) -> Real,
    ) -> Real {
        let n = self.constants.n_sensors;
        let g_of = |c: &Vector6<Real>| super::update::dquad_t_mul(w, c).component_mul(mask);
        let mut gg = Matrix3::<Real>::zeros();
        for j in (0..n).filter(|&j| used(j)) {
            let g = g_of(&self.lifted(fit, j).1);
            gg += g * g.transpose();
        }
        for i in 0..3 {
            if mask[i] == 0.0 {
                gg[(i, i)] = 1.0;
            }
        }
        let Some(chol) = cholesky(&gg, 0.0) else {
            return 1.0;
        };
        let (ak, ck, vk) = self.lifted(fit, k);
        let gk = g_of(&ck);
        let mut sk = SMatrix::<Real, 3, 1>::from(gk);
        chol.solve(&mut sk);
        let sk = Vector3::from(sk);
        let pkk = vk - gk.dot(&sk);
        if !(pkk > 0.0 && vk > 0.0) {
            return 1.0;
        }
        let unit = pkk / math::sqrt(vk);
        let mk = mean(k);
        let (mut misfit, mut total) = (0.0, 0.0);
        for j in (0..n).filter(|&j| used(j)) {
            let (aj, cj, vj) = self.lifted(fit, j);
            let pjk = if j == k {
                pkk
            } else {
                -aj.dot(&ak) - g_of(&cj).dot(&sk)
            };
            let m = mean(j);
            let d = m - pjk / math::sqrt(vj.max(Real::MIN_POSITIVE)) / unit * mk;
            misfit += d * d;
            total += m * m;
        }
        if total > 0.0 { misfit / total } else { 1.0 }
    }

    /// The coordinates of the linear fit of the used channels of `y` at `q_ref`.
    pub(crate) fn channel_fit(
        &self,
        g: Option<&Gram>,
        y: &[Real],
        weight: impl Fn(usize) -> Real,
        q_ref: Vector6<Real>,
    ) -> ChannelFit {
        let mut b = SMatrix::<Real, 6, 1>::zeros();
        for (k, (row, &v)) in self.rows().chunks_exact(ROW_LEN).zip(y).enumerate() {
            let w = weight(k);
            if w <= 0.0 {
                continue;
            }
            let r = w * (v * row[0] - dot6(&row[ROW_C..ROW_C + 6], &q_ref));
            for i in 0..6 {
                b[i] += row[ROW_A + i] * r;
            }
        }
        match g {
            Some(g) => {
                // theta in the basis whitened by L: t = L^{-1} b, residual uses (L^{-1} a) . t.
                g.l.solve_lower(&mut b);
                ChannelFit {
                    theta: Vector6::from(b),
                    x: g.x,
                    l: Some(g.l),
                    q_ref,
                }
            }
            None => ChannelFit {
                theta: Vector6::from(b),
                x: self.constants.quadratic_in_range,
                l: None,
                q_ref,
            },
        }
    }
}

/// Whether output `v` of the channel with table row `row` is usable: finite and inside the
/// channel's range (`row[1]`).
#[inline(always)]
fn output_ok(v: Real, row: &[Real]) -> bool {
    v.is_finite() && v.abs() < row[1]
}

/// The linear fit behind [`EkfModel::channel_residual`].
pub(crate) struct ChannelFit {
    theta: Vector6<Real>,
    x: Matrix6<Real>,
    l: Option<Cholesky<6>>,
    q_ref: Vector6<Real>,
}

#[inline]
pub(crate) fn dot6(a: &[Real], b: &Vector6<Real>) -> Real {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]
}

/// The input of the differential equation from one sample: `wdot = u - sc q(w)`,
/// noise covariance `sst` of `u`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ProcessInput<'a> {
    pub(crate) u: Vector3<Real>,
    pub(crate) sc: &'a Matrix3x6,
    pub(crate) sst: &'a Matrix3<Real>,
}

/// The matrices of a [`ProcessInput`] from the used channels of one sample (general path).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct OwnedInput {
    pub(crate) sc: Matrix3x6,
    pub(crate) sst: Matrix3<Real>,
}

/// A sample's compressed algebraic equations: `z = rm q(w) + v`, `cov v = I` (first `p`
/// rows), plus the `w`-independent part `e2` of the squared residual and the `dof`;
/// `mq = rm^T rm` and `m_bound >= |mq|_2` (Gershgorin).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Algebraic<'a> {
    pub(crate) z: Vector6<Real>,
    pub(crate) rm: &'a Matrix6<Real>,
    pub(crate) mq: &'a Matrix6<Real>,
    pub(crate) m_bound: Real,
    pub(crate) p: usize,
    pub(crate) e2: Real,
    pub(crate) dof: usize,
}

/// The sample-dependent part of [`Algebraic`] for the used channels of one sample (Gram path):
/// the matrices stay in the [`Gram`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct OwnedAlgebraic {
    z: Vector6<Real>,
    e2: Real,
}

impl Gram {
    /// The algebraic equations of `a` with these channels' matrices.
    pub(crate) fn algebraic(&self, a: &OwnedAlgebraic) -> Algebraic<'_> {
        Algebraic {
            z: a.z,
            rm: &self.rm,
            mq: &self.mq,
            m_bound: self.m_bound,
            p: self.p,
            e2: a.e2,
            dof: self.dof,
        }
    }
}

/// The y-independent equations of a set of used channels (weights): kept while the set does
/// not change.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Gram {
    pub(crate) l: Cholesky<6>,
    /// `L^{-1} G_uq`.
    pub(crate) x: Matrix6<Real>,
    /// `L^{-1} E_s^T`.
    pub(crate) yt: SMatrix<Real, 6, 3>,
    pub(crate) input: OwnedInput,
    pub(crate) rm: Matrix6<Real>,
    pub(crate) rrt: Cholesky<6>,
    pub(crate) mq: Matrix6<Real>,
    pub(crate) m_bound: Real,
    pub(crate) p: usize,
    pub(crate) dof: usize,
    /// Whether the used channels determine every linear unknown (else the process input of
    /// the sample is not available, only its algebraic equations).
    pub(crate) determined: bool,
}

/// The equations of a set of used channels (weights) ready for its samples: the [`Gram`]
/// factors and the fixed-size linear maps from the sums `b = sum w a y`, `g = sum w c y` of a
/// sample's whitened outputs to its process input, compressed algebraic equations and fit
/// (see [`EkfModel::set_pass`]).
///
/// With `G = L L^T`, `X = L^{-1} G_uq`, `K = (rm rm^T)^{-1} rm`: `z = K (g - X^T L^{-1} b)`,
/// `u = E_s G^{-1} b`, the fitted quadratic terms `zeta = K^T z` (in the row space of `rm`)
/// and linear unknowns `theta = G^{-1} b - L^{-T} X zeta`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SetEquations {
    pub(crate) gram: Gram,
    /// `E_s G^{-1}`.
    input_of_b: Matrix3x6,
    /// `-K X^T L^{-1}`.
    z_of_b: Matrix6<Real>,
    /// `K`.
    z_of_g: Matrix6<Real>,
    /// `K^T`.
    zeta_of_z: Matrix6<Real>,
    /// `G^{-1}`.
    theta_of_b: Matrix6<Real>,
    /// `L^{-T} X`.
    theta_of_zeta: Matrix6<Real>,
}

impl SetEquations {
    /// The maps of the channels of `gram`.
    pub(crate) fn new(gram: Gram) -> Self {
        let mut l_inv = Matrix6::<Real>::identity();
        gram.l.solve_lower(&mut l_inv);
        let mut k = gram.rm;
        gram.rrt.solve(&mut k);
        let mut theta_of_zeta = gram.x;
        gram.l.solve_lower_transpose(&mut theta_of_zeta);
        SetEquations {
            input_of_b: gram.yt.transpose() * l_inv,
            z_of_b: -(k * gram.x.transpose() * l_inv),
            z_of_g: k,
            zeta_of_z: k.transpose(),
            theta_of_b: gram.l.inverse(),
            theta_of_zeta,
            gram,
        }
    }
}
