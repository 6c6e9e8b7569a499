//! The image of the rate, chosen from the evidence of a window of samples.
//!
//! One sample of an accelerometer array fits a rate `w` and its images `M w` equally well
//! ([`crate::ambiguity`]: `-w` always, the mirror across the plane of a planar array, sign
//! patterns for layouts that miss a cross product); a near-planar array tells the mirror only
//! faintly. What tells them apart is the motion: the channels' own angular acceleration at the
//! image, `a_M = S (y - C q(M w))` (the linear part of Eqs. 1-2 given the rate), has to be what
//! the image's rate does from one sample to the next,
//!
//! ```text
//! M_j w_k - M_i w_{k-1} = dt (a_{k-1,i} + a_{k,j}) / 2 + e,
//! e ~ N(0, S),  S = (rate_noise^2 + jerk_psd dt^3 / 12) I + P_w,k + P_w,k-1
//!                   + dt^2 / 4 (P_a,k + P_a,k-1 + 2 wdot_noise^2 I),
//! ```
//!
//! and `a_{-w} = a_w` while `d(-w)/dt = -a_w`: `-w` is ruled out wherever the rate changes, the
//! mirror wherever `(n . w)(n x w)` is not small. The gyros, where they read, and the
//! channels' fit at each image (the mirror of a near-planar array fits slightly worse) add to
//! each image's evidence.
//!
//! Every sample's candidates are the images of the channels' snapshot mode nearest the
//! tracker's estimate (`w` refined by Gauss-Newton with `theta = [a; s]` eliminated), each
//! with the channels' angular acceleration and fit there (for an inexact image, the misfit of
//! exactly that image). A hidden label `l_k` (which
//! image of the tracker's estimate is the rate) follows a Markov chain that keeps its label
//! with probability `1 - switch_probability` per sample; the transition likelihood is the
//! Gaussian above times the destination's evidence. The forward-backward recursions give each
//! sample's posterior over the images:
//!
//! - over the whole record ([`track_images`] with `lag: None`), for the smoother and snapshot
//!   ML;
//! - with a fixed delay of `lag` samples in the causal filter ([`ImageTracker`]): sample `k`
//!   is decided when sample `k + lag` arrives, from the data up to it.
//!
//! The estimate of a sample is the tracker's, mapped to the chosen image; the smoother runs on
//! the tracker's reports mapped to their chosen images, so that it never averages across two
//! images. A constant spin leaves `w` and `-w` equally likely: the posterior says so (near
//! 0.5 each, the noise's evidence only) and the label mostly stays with the tracker's.
//!
//! ```
//! use gfimu_core::tracking::images::ImageSet;
//! // Four triads in the plane z = 0: -w, the mirror (wx, wy, -wz) and its negative.
//! let mut pos = vec![];
//! let mut dir = vec![];
//! for p in [[0.01, 0.01, 0.0], [-0.01, 0.01, 0.0], [-0.01, -0.01, 0.0], [0.01, -0.01, 0.0]] {
//!     for d in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
//!         pos.push(p);
//!         dir.push(d);
//!     }
//! }
//! let set = ImageSet::of_layout(&pos, &dir, 0.2)?;
//! assert_eq!(set.len(), 4);
//! assert!((0..4).all(|j| set.is_exact(j)));
//! # Ok::<(), gfimu_core::Error>(())
//! ```

use alloc::vec::Vec;

use nalgebra::{Matrix3, SMatrix, Vector3, Vector6};

use super::filter::{RateTracker, TrackReport, TrackerOptions, track_flags};
use super::model::{
    Matrix6, PAIRS, SampleSums, Tensors, TrackingModel, jacobian_transposed, products,
};
use super::series::{RateSeries, Samples, smooth_backward};
use super::update::GyroInformation;
use crate::ekf::small::{Cholesky, cholesky, symmetric};
use crate::error::{Error, Result};
use crate::interrupt::{self, CHECK_EVERY, KeepGoing};

/// The most images (the identity included) a bank holds.
pub const MAX_IMAGES: usize = 8;

/// The images of the rate of a layout: the identity first, then
/// [`crate::ambiguity::rate_images`] (with the mirror of a near-planar layout).
#[derive(Debug, Clone, PartialEq)]
pub struct ImageSet {
    maps: [Matrix3<f64>; MAX_IMAGES],
    exact: [bool; MAX_IMAGES],
    /// The earlier image `-M` of each image `M`, when there is one.
    negative_of: [Option<usize>; MAX_IMAGES],
    /// The first image whose candidate shares the covariances of image `j`'s (`-M` takes
    /// `M`'s): the classes of [`Link::transition`].
    class: [usize; MAX_IMAGES],
    len: usize,
}

impl ImageSet {
    /// The identity alone (no choice to make).
    pub fn identity() -> Self {
        ImageSet {
            maps: [Matrix3::identity(); MAX_IMAGES],
            exact: [true; MAX_IMAGES],
            negative_of: [None; MAX_IMAGES],
            class: core::array::from_fn(|j| j),
            len: 1,
        }
    }

    /// The images of the channels at `positions` (m) along `directions`: `-w` and the sign
    /// patterns the layout's algebraic equations allow, and, when the positions' spread across
    /// their plane is at most `planar_ratio` times their spread along it, the mirror across
    /// the plane and its products (inexact unless the layout is planar to within
    /// [`crate::ambiguity::PLANAR_TOL`]).
    ///
    /// # Errors
    /// [`Error::InvalidGeometry`] for a layout the equations reject, or one with more than
    /// [`MAX_IMAGES`] images; [`Error::OutOfRange`] for a `planar_ratio` outside `[0, 1]`.
    pub fn of_layout(
        positions: &[[f64; 3]],
        directions: &[[f64; 3]],
        planar_ratio: f64,
    ) -> Result<Self> {
        if !(0.0..=1.0).contains(&planar_ratio) {
            return Err(Error::OutOfRange {
                argument: "planar_ratio",
                requirement: "in [0, 1] (thickness over extent)",
                value: planar_ratio,
            });
        }
        if positions.len() != directions.len() {
            return Err(Error::ShapeMismatch {
                argument: "directions",
                expected: positions.len(),
                got: directions.len(),
            });
        }
        let sensors = positions
            .iter()
            .zip(directions)
            .map(|(p, d)| crate::layout::Sensor::new(*p, *d))
            .collect::<Result<Vec<_>>>()?;
        let eq = crate::equations::ProjectedEquations::new(
            &sensors,
            crate::model::VariableSet::LINEAR,
            None,
        )?;
        let cross = eq.cross_seen();
        let plane = crate::ambiguity::plane_of(positions)
            .filter(|p| p.thickness <= planar_ratio * p.extent);
        let others = crate::ambiguity::rate_images(
            cross,
            crate::layout::GyroAxes::NONE,
            plane.map(|p| p.normal),
        );
        if others.len() + 1 > MAX_IMAGES {
            return Err(Error::InvalidGeometry {
                argument: "layout",
                reason: crate::detail!(
                    "the layout has {} images of the rate, the bank holds at most {MAX_IMAGES} (choose no image)",
                    others.len() + 1
                ),
            });
        }
        let patterns: Vec<Matrix3<f64>> = crate::ambiguity::sign_patterns(cross)
            .into_iter()
            .map(|s| Matrix3::from_diagonal(&Vector3::from(s)))
            .collect();
        let planar_exact = plane.is_none_or(|p| p.is_exact());
        let mut set = Self::identity();
        for m in others {
            let j = set.len;
            set.maps[j] = m;
            set.exact[j] = planar_exact || patterns.iter().any(|p| (p - m).amax() < 1e-12);
            set.negative_of[j] = (0..j).find(|&i| (set.maps[i] + m).amax() < 1e-12);
            set.class[j] = set.negative_of[j].map_or(j, |i| set.class[i]);
            set.len += 1;
        }
        Ok(set)
    }

    /// Number of images (the identity included).
    #[allow(clippy::len_without_is_empty)]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Image `j` (0 the identity).
    pub fn map(&self, j: usize) -> &Matrix3<f64> {
        &self.maps[j]
    }

    /// Whether image `j` fits every sample exactly as well as the rate.
    pub fn is_exact(&self, j: usize) -> bool {
        self.exact[j]
    }

    /// The images, `len()` of them.
    pub fn maps(&self) -> &[Matrix3<f64>] {
        &self.maps[..self.len]
    }
}

/// How the image is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageOptions {
    /// Samples by which the causal filter's choice lags (`None`: the whole record).
    pub lag: Option<usize>,
    /// Probability per sample that the tracker's estimate moves to another image.
    pub switch_probability: f64,
    /// Gauss-Newton iterations refining each sample's snapshot mode.
    pub iterations: u32,
}

impl ImageOptions {
    /// Check the options.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] naming the option.
    pub fn validate(&self) -> Result<()> {
        let p = self.switch_probability;
        if !(p > 0.0 && p < 0.5) {
            return Err(Error::OutOfRange {
                argument: "switch_probability",
                requirement: "in (0, 0.5)",
                value: p,
            });
        }
        if !(1..=100).contains(&self.iterations) {
            return Err(Error::OutOfRange {
                argument: "image_iterations",
                requirement: "between 1 and 100",
                value: f64::from(self.iterations),
            });
        }
        if let Some(l) = self.lag
            && l > 1 << 20
        {
            return Err(Error::OutOfRange {
                argument: "image_lag",
                requirement: "at most 2^20 samples",
                value: l as f64,
            });
        }
        Ok(())
    }
}

/// One image's snapshot mode in a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Rate, rad/s.
    pub omega: Vector3<f64>,
    /// The channels' angular acceleration at that rate, rad/s^2.
    pub alpha: Vector3<f64>,
    /// Covariance of `omega` from the sample alone, (rad/s)^2.
    pub omega_cov: Matrix3<f64>,
    /// Covariance of `alpha`, (rad/s^2)^2.
    pub alpha_cov: Matrix3<f64>,
    /// Log-likelihood of the sample at the mode (channels and gyros), up to a constant common
    /// to the sample's images.
    pub log_evidence: f64,
}

const NO_CANDIDATE: Candidate = Candidate {
    omega: Vector3::new(0.0, 0.0, 0.0),
    alpha: Vector3::new(0.0, 0.0, 0.0),
    omega_cov: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    alpha_cov: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    log_evidence: 0.0,
};

/// The candidates of one sample: one per image, in the order of the [`ImageSet`]; `valid`
/// false when the sample said nothing (too few channels, or no mode found).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleImages {
    /// The modes.
    pub candidates: [Candidate; MAX_IMAGES],
    /// Whether the sample has candidates.
    pub valid: bool,
}

impl SampleImages {
    /// No candidates.
    pub const NONE: SampleImages = SampleImages {
        candidates: [NO_CANDIDATE; MAX_IMAGES],
        valid: false,
    };
}

/// The channels' cost with the nuisance `theta = [a; s]` eliminated, as a quadratic form in
/// the six products of the rate. With `m_k` the six entries of `M_k` (xx, yy, zz, yz, xz, xy)
/// and `phi(w) = (wx^2, wy^2, wz^2, 2 wy wz, 2 wx wz, 2 wx wy)`, `w^T M_k w = m_k . phi(w)`, and
///
/// ```text
/// J(w) = min_theta sum w_k (y_k - c_k . theta - m_k . phi)^2
///      = c0 - 2 r . phi + phi^T G phi,
/// G = N_mm - N_cm^T N_cc^-1 N_cm,   r = sum w y m - N_cm^T N_cc^-1 sum w y c,
/// c0 = sum w y^2 - (sum w y c)^T N_cc^-1 sum w y c,
/// ```
///
/// (`N_mm = sum w m m^T`, `N_cm = sum w c m^T`), minimised at `theta = N_cc^-1 (sum w y c -
/// N_cm phi)`. `G` is a set of channels' (built once per layout for complete samples), `r` and
/// `c0` a sample's: a Gauss-Newton step is then a fixed 6 x 6 product, whatever the number of
/// channels. Also the angular-acceleration rows of `N_cc^{-1}` and of `N_cc^-1 N_cm`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ChannelBasis {
    factor: Cholesky<6>,
    /// `N_cm` (6 x 6: the rows of `c`, the columns of `m`).
    ncm: Matrix6,
    /// `N_cc^-1 N_cm`.
    kncm: Matrix6,
    /// `G = N_mm - N_cm^T N_cc^-1 N_cm`.
    g: Matrix6,
    /// `(N_cc^{-1})_{aa}` (3 x 3), rad^2/s^4 per unit weight.
    inverse_aa: Matrix3<f64>,
}

/// Row `i` of `m (d phi / d w)` (`m` 6 x 6, `d phi / d w` 6 x 3): `d phi / d w` has the
/// columns `2 [wx, 0, 0, 0, wz, wy]^T`, `2 [0, wy, 0, wz, 0, wx]^T`, `2 [0, 0, wz, wy, wx, 0]^T`.
#[inline(always)]
fn times_jacobian_row(m: &Matrix6, i: usize, w: &Vector3<f64>) -> [f64; 3] {
    let r = |j: usize| m[(i, j)];
    [
        2.0 * (r(0) * w.x + r(4) * w.z + r(5) * w.y),
        2.0 * (r(1) * w.y + r(3) * w.z + r(5) * w.x),
        2.0 * (r(2) * w.z + r(3) * w.y + r(4) * w.x),
    ]
}

impl ChannelBasis {
    /// `None` where `N_cc` is singular.
    pub(crate) fn new(t: &Tensors) -> Option<Self> {
        let factor = cholesky(&t.ncc, 0.0)?;
        let (ncm, nmm) = t.product_blocks();
        let mut kncm = ncm;
        factor.solve(&mut kncm);
        let g = symmetric(&(nmm - ncm.transpose() * kncm));
        let inverse_aa = factor.inverse().fixed_view::<3, 3>(0, 0).into_owned();
        Some(ChannelBasis {
            factor,
            ncm,
            kncm,
            g,
            inverse_aa,
        })
    }
}

/// One sample's channels for the projected cost: [`ChannelBasis`] and the sample's `r`, `c0`
/// and `N_cc^{-1} sum w y c`.
#[derive(Clone, Copy)]
struct SampleFit<'a> {
    basis: &'a ChannelBasis,
    /// `N_cc^{-1} sum w y c`.
    ky: Vector6<f64>,
    r: Vector6<f64>,
    c0: f64,
}

impl<'a> SampleFit<'a> {
    fn new(basis: &'a ChannelBasis, sums: &SampleSums) -> Self {
        let mut ky = SMatrix::<f64, 6, 1>::from(sums.yc);
        basis.factor.solve(&mut ky);
        let ky = Vector6::from(ky);
        // `sum w y m`: the entries of `sum w y M` in the order of PAIRS.
        let ym = Vector6::from_fn(|e, _| sums.ym[PAIRS[e]]);
        SampleFit {
            basis,
            ky,
            r: ym - basis.ncm.transpose() * ky,
            c0: sums.yy - sums.yc.dot(&ky),
        }
    }

    /// The nuisance at the rate: `theta = N_cc^{-1} (sum w y c - N_cm phi(w))`.
    fn nuisance(&self, w: &Vector3<f64>) -> Vector6<f64> {
        self.ky - self.basis.kncm * products(w)
    }
}

/// The channels' cost with `theta = [a; s]` eliminated, at one rate: `J(w)` (static noise
/// units, [`ChannelBasis`]), its Gauss-Newton normal matrix `H = (d phi/d w)^T G (d phi/d w)`
/// and half its negative gradient `(d phi/d w)^T (r - G phi)`.
struct Projected {
    cost: f64,
    h: Matrix3<f64>,
    g: Vector3<f64>,
}

#[inline]
fn projected(f: &SampleFit<'_>, w: &Vector3<f64>) -> Projected {
    let g = &f.basis.g;
    let phi = products(w);
    let gphi = g * phi;
    let cost = f.c0 - 2.0 * f.r.dot(&phi) + phi.dot(&gphi);
    // G (d phi / d w) by rows (G is symmetric: its column j is row j), then (d phi / d w)^T
    // of each of its columns.
    let gj: [[f64; 3]; 6] = core::array::from_fn(|i| times_jacobian_row(g, i, w));
    let columns: [Vector3<f64>; 3] =
        core::array::from_fn(|j| jacobian_transposed(&core::array::from_fn(|e| gj[e][j]), w));
    let h = Matrix3::from_fn(|i, j| columns[j][i]);
    let resid: [f64; 6] = core::array::from_fn(|e| f.r[e] - gphi[e]);
    Projected {
        cost: cost.max(0.0),
        h: symmetric(&h),
        g: jacobian_transposed(&resid, w),
    }
}

/// The snapshot mode near `start` (`iterations` Gauss-Newton steps at most) and its candidate,
/// the channels' noise `gamma` times the static noise; `None` where the normal matrix is
/// singular.
fn mode(
    f: &SampleFit<'_>,
    start: &Vector3<f64>,
    iterations: u32,
    gamma: f64,
    gyro: &GyroInformation,
) -> Option<Candidate> {
    let mut w = *start;
    let mut p = projected(f, &w);
    for _ in 0..iterations {
        let c = cholesky(&p.h, 0.0)?;
        let mut dw = SMatrix::<f64, 3, 1>::from(p.g);
        c.solve(&mut dw);
        let dw = Vector3::from(dw);
        let next = w + dw;
        if !next.iter().all(|v| v.is_finite()) {
            return None;
        }
        let q = projected(f, &next);
        // Gauss-Newton with the step halved while the cost rises.
        if q.cost > p.cost * (1.0 + 1e-12) + 1e-300 {
            let half = w + dw * 0.5;
            let r = projected(f, &half);
            if r.cost > p.cost {
                break;
            }
            w = half;
            p = r;
            continue;
        }
        w = next;
        p = q;
        // The step in units of the candidate's covariance (`H^-1 gamma`) below the snapshot
        // tolerance: a thousandth of a standard deviation.
        if dw.dot(&(p.h * dw)) <= super::update::STEP_TOL * gamma {
            break;
        }
    }
    let c = cholesky(&p.h, 0.0)?;
    let hinv = c.inverse();
    // Cov(a) = (N_cc^{-1})_aa + D_a H^{-1} D_a^T, D = d theta / d w = N_cc^-1 N_cm d phi/d w.
    let kn_a = Matrix3::from_fn(|i, j| times_jacobian_row(&f.basis.kncm, i, &w)[j]);
    let alpha_cov = f.basis.inverse_aa + kn_a * hinv * kn_a.transpose();
    let theta = f.nuisance(&w);
    let gyro_cost = (w.transpose() * gyro.information * w)[0] - 2.0 * w.dot(&gyro.weighted);
    Some(Candidate {
        omega: w,
        alpha: Vector3::new(theta[0], theta[1], theta[2]),
        omega_cov: hinv * gamma,
        alpha_cov: alpha_cov * gamma,
        log_evidence: -0.5 * (p.cost / gamma + gyro_cost),
    })
}

/// The candidates of sample `y` (one value per channel, NaN missing; `n_used` of them finite,
/// `sums` their sums) near the images of `omega` (the tracker's estimate, rad/s), the channels'
/// noise `gamma` times their static noise; `full` is the [`ChannelBasis`] of every channel
/// (when `N_cc` is not singular).
#[allow(clippy::too_many_arguments)]
pub(crate) fn sample_images<B: AsRef<[f64]>>(
    model: &TrackingModel<B>,
    set: &ImageSet,
    y: &[f64],
    sums: &SampleSums,
    n_used: usize,
    gamma: f64,
    omega: &Vector3<f64>,
    gyro: &GyroInformation,
    iterations: u32,
    full: Option<&ChannelBasis>,
) -> SampleImages {
    let mut out = SampleImages::NONE;
    sample_images_into(
        model, set, y, sums, n_used, gamma, omega, gyro, iterations, full, &mut out,
    );
    out
}

/// [`sample_images`] written into `out` (in place: a bank's slot); `out.valid` false leaves
/// its candidates unspecified.
#[allow(clippy::too_many_arguments)]
fn sample_images_into<B: AsRef<[f64]>>(
    model: &TrackingModel<B>,
    set: &ImageSet,
    y: &[f64],
    sums: &SampleSums,
    n_used: usize,
    gamma: f64,
    omega: &Vector3<f64>,
    gyro: &GyroInformation,
    iterations: u32,
    full: Option<&ChannelBasis>,
    out: &mut SampleImages,
) {
    out.valid = false;
    let n = model.n_channels();
    if n_used < 10 || !(gamma.is_finite() && gamma > 0.0) || !omega.iter().all(|v| v.is_finite()) {
        return;
    }
    let subset_basis;
    let basis = match full {
        Some(b) if n_used == n => b,
        _ => {
            let Some(b) = ChannelBasis::new(&model.tensors(|k| y[k].is_finite())) else {
                return;
            };
            subset_basis = b;
            &subset_basis
        }
    };
    let fit = SampleFit::new(basis, sums);
    let Some(mut base) = mode(&fit, omega, iterations, gamma, gyro) else {
        return;
    };
    // The labels are images of the tracker's estimate: the base is the image of the mode
    // nearest it (the mode may have slid into another image's basin).
    let nearest = (1..set.len).fold(0, |best, j| {
        let d = |i: usize| (set.maps[i] * base.omega - omega).norm_squared();
        if d(j) < d(best) { j } else { best }
    });
    if nearest != 0 {
        let start = set.maps[nearest] * base.omega;
        match mode(&fit, &start, 0, gamma, gyro) {
            Some(b) => base = b,
            None => return,
        }
    }
    out.candidates[0] = base;
    for j in 1..set.len {
        let m = set.maps[j];
        let c = if let Some(i) = set.negative_of[j] {
            // q(-w) = q(w): the same fit, the same angular acceleration.
            // The gyros' cost changes by 4 w . (L w_g).
            let mut c = out.candidates[i];
            c.log_evidence -= 2.0 * c.omega.dot(&gyro.weighted);
            c.omega = -c.omega;
            Some(c)
        } else {
            // The fit at the mapped mode: for an inexact image (a near-planar mirror) the
            // misfit of exactly that image; a refinement could slide into another basin.
            mode(&fit, &(m * base.omega), 0, gamma, gyro)
        };
        match c {
            Some(c) => out.candidates[j] = c,
            None => return,
        }
    }
    out.valid = true;
}

/// Below this `e^x` rounds to 0 in f64 (the smallest subnormal is `e^-744.44`).
const EXP_UNDERFLOW: f64 = -745.2;

/// The dynamics that link two samples' candidates.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Link {
    dt: f64,
    /// `rate_noise^2 + jerk_psd dt^3 / 12`, (rad/s)^2.
    rate_var: f64,
    /// `2 wdot_noise^2`, (rad/s^2)^2.
    alpha_var: f64,
    log_stay: f64,
    log_switch: f64,
}

impl Link {
    fn new(o: &TrackerOptions, switch_probability: f64, n_images: usize) -> Self {
        let dt = 1.0 / o.fs;
        let others = (n_images.max(2) - 1) as f64;
        Link {
            dt,
            rate_var: o.rate_noise * o.rate_noise + o.jerk_psd * dt * dt * dt / 12.0,
            alpha_var: 2.0 * o.wdot_noise * o.wdot_noise,
            log_stay: libm::log(1.0 - switch_probability),
            log_switch: libm::log(switch_probability / others),
        }
    }

    /// The transition matrix `T[i * K + j]` from `prev`'s image `i` to `next`'s image `j`
    /// (the destination's evidence included), scaled so that its largest entry is 1. `class`
    /// maps each image to the first of those that share its candidate's covariances (an image
    /// `-M` shares them with `M`), so that each pair of classes factors its covariance once.
    fn transition(
        &self,
        k: usize,
        class: &[usize; MAX_IMAGES],
        prev: &SampleImages,
        next: &SampleImages,
        out: &mut [f64],
    ) {
        let dt = self.dt;
        let linked = next.valid && prev.valid;
        // The Gaussian's factor and log-determinant per pair of classes (i, j), the first time
        // it is needed.
        let mut factors: [[Option<Option<Gaussian>>; MAX_IMAGES]; MAX_IMAGES] =
            [[None; MAX_IMAGES]; MAX_IMAGES];
        for i in 0..k {
            for j in 0..k {
                let mut l = if i == j {
                    self.log_stay
                } else {
                    self.log_switch
                };
                if next.valid {
                    let b = &next.candidates[j];
                    l += b.log_evidence;
                    if linked {
                        let a = &prev.candidates[i];
                        let r = b.omega - a.omega - (a.alpha + b.alpha) * (0.5 * dt);
                        let factor = *factors[class[i]][class[j]].get_or_insert_with(|| {
                            let mut s = a.omega_cov
                                + b.omega_cov
                                + (a.alpha_cov + b.alpha_cov) * (0.25 * dt * dt);
                            let extra = self.rate_var + 0.25 * dt * dt * self.alpha_var;
                            for d in 0..3 {
                                s[(d, d)] += extra;
                            }
                            cholesky(&symmetric(&s), 0.0).map(|c| {
                                // log det(L) = log(l_00 l_11 l_22): one logarithm.
                                let logdet =
                                    crate::math::ln(c.l[(0, 0)] * c.l[(1, 1)] * c.l[(2, 2)]);
                                (c, logdet)
                            })
                        });
                        l += gaussian_log(factor.as_ref(), &r);
                    }
                }
                out[i * k + j] = l;
            }
        }
        let top = out[..k * k]
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        for v in &mut out[..k * k] {
            *v = if !top.is_finite() {
                1.0
            } else if *v - top < EXP_UNDERFLOW {
                // e^x is 0 in f64 below this: the exponential would return it.
                0.0
            } else {
                crate::math::exp(*v - top)
            };
        }
    }
}

/// The Cholesky factor `L` of a transition's covariance and `log det L`.
type Gaussian = (Cholesky<3>, f64);

/// `log N(r; 0, s)` up to `-1.5 log(2 pi)`, from the Cholesky factor `L` of `s` and
/// `log det L`; `-inf` for a singular `s` (no factor).
fn gaussian_log(factor: Option<&Gaussian>, r: &Vector3<f64>) -> f64 {
    let Some((c, logdet)) = factor else {
        return f64::NEG_INFINITY;
    };
    let mut z = SMatrix::<f64, 3, 1>::from(*r);
    c.solve_lower(&mut z);
    -0.5 * z.norm_squared() - logdet
}

/// `v <- v T` (row vector times matrix), normalised; uniform if it vanishes.
fn forward(k: usize, prev: &[f64], t: &[f64], out: &mut [f64]) {
    for j in 0..k {
        out[j] = (0..k).map(|i| prev[i] * t[i * k + j]).sum();
    }
    normalise(&mut out[..k]);
}

/// [`backward`] through the transitions of `slots` in turn, `K` images (a size the compiler
/// unrolls).
fn backward_over<'a, const K: usize>(
    mut beta: [f64; MAX_IMAGES],
    slots: impl Iterator<Item = &'a Slot>,
) -> [f64; MAX_IMAGES] {
    for slot in slots {
        let t = &slot.trans;
        let mut out = [0.0; K];
        for (i, o) in out.iter_mut().enumerate() {
            *o = (0..K).map(|j| t[i * K + j] * beta[j]).sum();
        }
        keep_in_range(&mut out);
        beta[..K].copy_from_slice(&out);
    }
    beta
}

/// `v <- T v`, its scale kept in range ([`keep_in_range`]).
fn backward(k: usize, next: &[f64], t: &[f64], out: &mut [f64]) {
    for i in 0..k {
        out[i] = (0..k).map(|j| t[i * k + j] * next[j]).sum();
    }
    keep_in_range(&mut out[..k]);
}

/// A backward message is wanted only up to its scale: normalise `v` only where its sum leaves
/// `[2^-64, 2^64]` (its products with the forward probabilities stay far from underflow), so
/// that the recursion over the lag is not a chain of divisions; uniform if it vanishes.
#[inline(always)]
fn keep_in_range(v: &mut [f64]) {
    const LOW: f64 = 5.421010862427522e-20; // 2^-64
    const HIGH: f64 = 1.8446744073709552e19; // 2^64
    let s: f64 = v.iter().sum();
    if !(LOW..=HIGH).contains(&s) {
        normalise(v);
    }
}

#[inline(always)]
fn normalise(v: &mut [f64]) {
    let s: f64 = v.iter().sum();
    if s > 0.0 && s.is_finite() {
        let r = 1.0 / s;
        for x in v.iter_mut() {
            *x *= r;
        }
    } else {
        let u = 1.0 / v.len() as f64;
        v.iter_mut().for_each(|x| *x = u);
    }
}

/// The images chosen over a recording.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImageSeries {
    /// The images, identity first (row-major 3 x 3 each).
    pub images: Vec<[[f64; 3]; 3]>,
    /// The chosen image of each sample (index into `images`).
    pub label: Vec<u8>,
    /// Posterior probability of each image, `n x K` row-major.
    pub posterior: Vec<f64>,
    /// The estimate under each image, `n x K x 3` row-major, rad/s.
    pub rates: Vec<f64>,
}

/// A decided sample of [`ImageTracker`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageDecision {
    /// How many samples before the last one this decision is about.
    pub delay: usize,
    /// The tracker's report of the sample, mapped to the chosen image.
    pub report: TrackReport,
    /// The chosen image.
    pub label: usize,
    /// Posterior probability of each image (the first `K` entries).
    pub posterior: [f64; MAX_IMAGES],
    /// The estimate under each image, rad/s (the first `K` entries).
    pub rates: [Vector3<f64>; MAX_IMAGES],
}

#[derive(Debug, Clone, Copy)]
struct Slot {
    report: TrackReport,
    images: SampleImages,
    alpha: [f64; MAX_IMAGES],
    trans: [f64; MAX_IMAGES * MAX_IMAGES],
}

/// The causal tracker with the image chosen at a fixed delay: [`RateTracker`] plus, per
/// sample, the candidates of every image and the forward-backward recursion over the last
/// `lag + 1` samples. [`ImageTracker::step`] returns the decision about the sample `lag`
/// samples back (once there is one). Fixed work per sample, no allocation after
/// [`ImageTracker::new`].
#[derive(Debug, Clone)]
pub struct ImageTracker<B> {
    tracker: RateTracker<B>,
    set: ImageSet,
    options: ImageOptions,
    link: Link,
    full: Option<ChannelBasis>,
    lag: usize,
    ring: Vec<Slot>,
    /// Samples seen.
    count: usize,
    beta: [f64; MAX_IMAGES],
    scratch: [f64; MAX_IMAGES],
}

impl<B: AsRef<[f64]>> ImageTracker<B> {
    /// The bank over `tracker` with `set`'s images. `options.lag` `None` is taken as 0.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] for bad options.
    pub fn new(tracker: RateTracker<B>, set: ImageSet, options: ImageOptions) -> Result<Self> {
        options.validate()?;
        let lag = options.lag.unwrap_or(0);
        let link = Link::new(tracker.options(), options.switch_probability, set.len());
        let full = ChannelBasis::new(tracker.model().all());
        let empty = Slot {
            report: TrackReport {
                prior: Vector6::zeros(),
                prior_covariance: Matrix6::zeros(),
                posterior: Vector6::zeros(),
                covariance: Matrix6::zeros(),
                residual: f64::NAN,
                gamma: 1.0,
                flags: 0,
            },
            images: SampleImages::NONE,
            alpha: [0.0; MAX_IMAGES],
            trans: [0.0; MAX_IMAGES * MAX_IMAGES],
        };
        Ok(ImageTracker {
            tracker,
            set,
            options,
            link,
            full,
            lag,
            ring: alloc::vec![empty; lag + 2],
            count: 0,
            beta: [0.0; MAX_IMAGES],
            scratch: [0.0; MAX_IMAGES],
        })
    }

    /// The images.
    pub fn images(&self) -> &ImageSet {
        &self.set
    }

    /// The underlying tracker.
    pub fn tracker(&self) -> &RateTracker<B> {
        &self.tracker
    }

    /// Process one sample (as [`RateTracker::step`]); the decision about the sample `lag`
    /// back, once `lag + 1` samples have been seen.
    ///
    /// # Errors
    /// As [`RateTracker::step`].
    pub fn step(&mut self, y: &[f64], gyro: &GyroInformation) -> Result<Option<ImageDecision>> {
        let (report, sums, n_used) = self.tracker.step_with_sums(y, gyro)?;
        let idx = self.count % self.ring.len();
        let slot = &mut self.ring[idx];
        slot.report = report;
        if report.flags & track_flags::USED != 0 {
            let w = Vector3::new(
                report.posterior[0],
                report.posterior[1],
                report.posterior[2],
            );
            sample_images_into(
                self.tracker.model(),
                &self.set,
                y,
                &sums,
                n_used,
                report.gamma,
                &w,
                gyro,
                self.options.iterations,
                self.full.as_ref(),
                &mut slot.images,
            );
        } else {
            slot.images.valid = false;
        }
        self.link(idx);
        self.count += 1;
        Ok(if self.count > self.lag {
            Some(self.decide(self.lag))
        } else {
            None
        })
    }

    /// The forward probabilities of slot `idx` (the newest sample) and its transition from
    /// the slot before it (the ring holds two more slots than the lag, so they are distinct).
    fn link(&mut self, idx: usize) {
        let k = self.set.len;
        if self.count == 0 {
            let slot = &mut self.ring[idx];
            for j in 0..k {
                slot.alpha[j] = if slot.images.valid {
                    slot.images.candidates[j].log_evidence
                } else {
                    0.0
                };
            }
            let top = slot.alpha[..k]
                .iter()
                .copied()
                .fold(f64::NEG_INFINITY, f64::max);
            for a in &mut slot.alpha[..k] {
                *a = crate::math::exp(*a - top);
            }
            normalise(&mut slot.alpha[..k]);
        } else {
            let p = (idx + self.ring.len() - 1) % self.ring.len();
            let (prev, slot) = if p < idx {
                let (a, b) = self.ring.split_at_mut(idx);
                (&a[p], &mut b[0])
            } else {
                let (a, b) = self.ring.split_at_mut(p);
                (&b[0], &mut a[idx])
            };
            self.link.transition(
                k,
                &self.set.class,
                &prev.images,
                &slot.images,
                &mut slot.trans,
            );
            forward(k, &prev.alpha, &slot.trans, &mut slot.alpha);
        }
    }

    /// The decision about the sample `back` samples before the last (`back <= lag`, `back <
    /// count`).
    fn decide(&mut self, back: usize) -> ImageDecision {
        let k = self.set.len;
        let cap = self.ring.len();
        let last = self.count - 1;
        self.beta = [1.0; MAX_IMAGES];
        // The slots from the last back to the decided one's successor, newest first.
        let newest = last % cap;
        let (older, newer) = self.ring.split_at(newest + 1);
        let slots = older.iter().rev().chain(newer.iter().rev()).take(back);
        self.beta = match k {
            1 => self.beta,
            2 => backward_over::<2>(self.beta, slots),
            4 => backward_over::<4>(self.beta, slots),
            8 => backward_over::<8>(self.beta, slots),
            _ => {
                for slot in slots {
                    backward(k, &self.beta, &slot.trans, &mut self.scratch);
                    self.beta = self.scratch;
                }
                self.beta
            }
        };
        let slot = &self.ring[(last - back) % cap];
        let post: [f64; MAX_IMAGES] = core::array::from_fn(|j| slot.alpha[j] * self.beta[j]);
        let mut post = post;
        normalise(&mut post[..k]);
        let label = argmax(&post[..k]);
        let (report, rates) = mapped(&self.set, &slot.report, label);
        ImageDecision {
            delay: back,
            report,
            label,
            posterior: post,
            rates,
        }
    }

    /// The decisions about the samples not yet decided, oldest first (at the end of a record:
    /// each from the data there is). Returns how many were written to `out`.
    pub fn finish(&mut self, out: &mut [ImageDecision]) -> usize {
        let pending = self.count.min(self.lag);
        let mut written = 0;
        for back in (0..pending).rev() {
            if written < out.len() {
                out[written] = self.decide(back);
                written += 1;
            }
        }
        written
    }
}

/// The forward-backward posteriors `post` (n x K) from the normalised forward probabilities
/// `alpha` (n x K) and the transitions `trans` (n x K x K, the first unused).
fn posteriors(k: usize, alpha: &[f64], trans: &[f64], post: &mut [f64]) {
    let n = alpha.len() / k.max(1);
    let mut beta = [1.0; MAX_IMAGES];
    let mut scratch = [0.0; MAX_IMAGES];
    for kk in (0..n).rev() {
        if kk + 1 < n {
            backward(
                k,
                &beta,
                &trans[(kk + 1) * k * k..(kk + 2) * k * k],
                &mut scratch,
            );
            beta = scratch;
        }
        let p = &mut post[kk * k..(kk + 1) * k];
        for j in 0..k {
            p[j] = alpha[kk * k + j] * beta[j];
        }
        normalise(p);
    }
}

fn argmax(v: &[f64]) -> usize {
    // Ties go to the lower index: the tracker's own image first.
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best
}

/// A report mapped to image `label` (the state by `diag(M, M)`), and the rate under every
/// image.
fn mapped(
    set: &ImageSet,
    report: &TrackReport,
    label: usize,
) -> (TrackReport, [Vector3<f64>; MAX_IMAGES]) {
    let mut out = *report;
    let m = set.map(label);
    if label != 0 {
        match diagonal_signs(m) {
            // A sign pattern (or an axis-aligned mirror): the state's entries flip, exactly.
            Some(d) => {
                let d6 = [d[0], d[1], d[2], d[0], d[1], d[2]];
                for (x, r) in [
                    (&mut out.prior, &report.prior),
                    (&mut out.posterior, &report.posterior),
                ] {
                    for i in 0..6 {
                        x[i] = d6[i] * r[i];
                    }
                }
                for (p, r) in [
                    (&mut out.prior_covariance, &report.prior_covariance),
                    (&mut out.covariance, &report.covariance),
                ] {
                    for i in 0..6 {
                        for j in 0..6 {
                            p[(i, j)] = d6[i] * d6[j] * r[(i, j)];
                        }
                    }
                }
            }
            None => {
                let m6 = block(m);
                out.prior = m6 * report.prior;
                out.prior_covariance = m6 * report.prior_covariance * m6.transpose();
                out.posterior = m6 * report.posterior;
                out.covariance = m6 * report.covariance * m6.transpose();
            }
        }
    }
    let w = Vector3::new(
        report.posterior[0],
        report.posterior[1],
        report.posterior[2],
    );
    let mut rates = [Vector3::zeros(); MAX_IMAGES];
    for (j, r) in rates.iter_mut().enumerate().take(set.len) {
        *r = set.maps[j] * w;
    }
    (out, rates)
}

/// The diagonal of `m` when `m` is diagonal with entries +-1.
fn diagonal_signs(m: &Matrix3<f64>) -> Option<[f64; 3]> {
    let diagonal = (0..3).all(|i| (0..3).all(|j| i == j || m[(i, j)] == 0.0));
    let d = [m[(0, 0)], m[(1, 1)], m[(2, 2)]];
    (diagonal && d.iter().all(|v| v.abs() == 1.0)).then_some(d)
}

fn block(m: &Matrix3<f64>) -> Matrix6 {
    let mut b = Matrix6::zeros();
    b.fixed_view_mut::<3, 3>(0, 0).copy_from(m);
    b.fixed_view_mut::<3, 3>(3, 3).copy_from(m);
    b
}

/// Run the tracker over `samples` with the image chosen: with `options.lag` `Some(l)` causally
/// at a delay of `l` samples ([`ImageTracker`]), with `None` over the whole record; with
/// `smooth` (whole record only) the Rauch-Tung-Striebel smoother then runs on the reports
/// mapped to their images. `keep_going` is asked every [`CHECK_EVERY`] samples.
///
/// # Errors
/// [`Error::ShapeMismatch`] for samples that do not fit the model, [`Error::OutOfRange`] for
/// `smooth` with a lag or bad options, [`Error::Interrupted`].
pub fn track_images<B: AsRef<[f64]>>(
    tracker: RateTracker<B>,
    set: ImageSet,
    options: ImageOptions,
    samples: &Samples<'_>,
    smooth: bool,
    keep_going: KeepGoing<'_>,
) -> Result<(RateSeries, ImageSeries)> {
    if smooth && options.lag.is_some() {
        return Err(Error::OutOfRange {
            argument: "image_lag",
            requirement: "none with the smoother (it chooses over the whole record)",
            value: options.lag.unwrap_or(0) as f64,
        });
    }
    let n_ch = tracker.model().n_channels();
    let n = samples.check(n_ch)?;
    let k = set.len();
    let mut out = RateSeries {
        omega: Vec::with_capacity(n),
        omega_dot: Vec::with_capacity(n),
        covariance: Vec::with_capacity(n),
        residual: Vec::with_capacity(n),
        gamma: Vec::with_capacity(n),
        flags: Vec::with_capacity(n),
    };
    let mut img = ImageSeries {
        images: set
            .maps()
            .iter()
            .map(|m| core::array::from_fn(|i| core::array::from_fn(|j| m[(i, j)])))
            .collect(),
        label: Vec::with_capacity(n),
        posterior: Vec::with_capacity(n * k),
        rates: Vec::with_capacity(n * k * 3),
    };
    let record = |out: &mut RateSeries, img: &mut ImageSeries, d: &ImageDecision| {
        let r = &d.report;
        out.push(&r.posterior, &r.covariance, r.residual, r.gamma, r.flags);
        img.label.push(d.label as u8);
        img.posterior.extend_from_slice(&d.posterior[..k]);
        for r in &d.rates[..k] {
            img.rates.extend_from_slice(r.as_slice());
        }
    };
    if let Some(lag) = options.lag {
        let lag = lag.min(n.saturating_sub(1));
        let mut bank = ImageTracker::new(
            tracker,
            set,
            ImageOptions {
                lag: Some(lag),
                ..options
            },
        )?;
        for kk in 0..n {
            if kk % CHECK_EVERY == 0 {
                interrupt::check(keep_going)?;
            }
            let d = bank.step(
                &samples.accel[kk * n_ch..(kk + 1) * n_ch],
                &samples.gyro_at(kk),
            )?;
            if let Some(d) = d {
                record(&mut out, &mut img, &d);
            }
        }
        let pending = n.min(lag);
        let mut buf = alloc::vec![
            ImageDecision {
                delay: 0,
                report: TrackReport {
                    prior: Vector6::zeros(),
                    prior_covariance: Matrix6::zeros(),
                    posterior: Vector6::zeros(),
                    covariance: Matrix6::zeros(),
                    residual: f64::NAN,
                    gamma: 1.0,
                    flags: 0,
                },
                label: 0,
                posterior: [0.0; MAX_IMAGES],
                rates: [Vector3::zeros(); MAX_IMAGES],
            };
            pending
        ];
        let m = bank.finish(&mut buf);
        for d in &buf[..m] {
            record(&mut out, &mut img, d);
        }
        return Ok((out, img));
    }
    // The whole record: the forward pass (the tracker and the candidates), then the
    // forward-backward recursions.
    let mut tracker = tracker;
    let link = Link::new(tracker.options(), options.switch_probability, k);
    let full = ChannelBasis::new(tracker.model().all());
    let mut reports: Vec<TrackReport> = Vec::with_capacity(n);
    let mut cands: Vec<SampleImages> = Vec::with_capacity(n);
    let mut trans: Vec<f64> = alloc::vec![0.0; n * k * k];
    let mut alpha: Vec<f64> = alloc::vec![0.0; n * k];
    for kk in 0..n {
        if kk % CHECK_EVERY == 0 {
            interrupt::check(keep_going)?;
        }
        let y = &samples.accel[kk * n_ch..(kk + 1) * n_ch];
        let gyro = samples.gyro_at(kk);
        let (r, sums, n_used) = tracker.step_with_sums(y, &gyro)?;
        let c = if r.flags & track_flags::USED != 0 {
            let w = Vector3::new(r.posterior[0], r.posterior[1], r.posterior[2]);
            sample_images(
                tracker.model(),
                &set,
                y,
                &sums,
                n_used,
                r.gamma,
                &w,
                &gyro,
                options.iterations,
                full.as_ref(),
            )
        } else {
            SampleImages::NONE
        };
        let (head, tail) = alpha.split_at_mut(kk * k);
        if kk == 0 {
            for (t, cand) in tail[..k].iter_mut().zip(&c.candidates) {
                *t = if c.valid { cand.log_evidence } else { 0.0 };
            }
            let top = tail[..k].iter().copied().fold(f64::NEG_INFINITY, f64::max);
            for a in &mut tail[..k] {
                *a = crate::math::exp(*a - top);
            }
            normalise(&mut tail[..k]);
        } else {
            let t = &mut trans[kk * k * k..(kk + 1) * k * k];
            link.transition(k, &set.class, &cands[kk - 1], &c, t);
            forward(k, &head[(kk - 1) * k..], t, &mut tail[..k]);
        }
        reports.push(r);
        cands.push(c);
    }
    let mut post: Vec<f64> = alloc::vec![0.0; n * k];
    posteriors(k, &alpha, &trans, &mut post);
    let labels: Vec<usize> = post.chunks_exact(k.max(1)).map(argmax).collect();
    let mut mapped_reports: Vec<TrackReport> = Vec::with_capacity(if smooth { n } else { 0 });
    for kk in 0..n {
        let (mut rep, rates) = mapped(&set, &reports[kk], labels[kk]);
        if smooth && kk > 0 {
            // The prior was predicted from the previous sample: its image.
            let m6 = block(set.map(labels[kk - 1]));
            rep.prior = m6 * reports[kk].prior;
            rep.prior_covariance = m6 * reports[kk].prior_covariance * m6.transpose();
        }
        let d = ImageDecision {
            delay: 0,
            report: rep,
            label: labels[kk],
            posterior: core::array::from_fn(|j| if j < k { post[kk * k + j] } else { 0.0 }),
            rates,
        };
        record(&mut out, &mut img, &d);
        if smooth {
            mapped_reports.push(rep);
        }
    }
    if smooth {
        let (f, _) = tracker.transition();
        smooth_backward(&mapped_reports, &f, keep_going, |kk, xs, ps| {
            out.set(kk, xs, ps);
            // The smoothed rate under every image, from the smoothed rate of the chosen one.
            let base = set.map(labels[kk]).transpose() * Vector3::new(xs[0], xs[1], xs[2]);
            for j in 0..k {
                let r = set.map(j) * base;
                img.rates[(kk * k + j) * 3..(kk * k + j + 1) * 3].copy_from_slice(r.as_slice());
            }
        })?;
    }
    Ok((out, img))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tracking::filter::NoiseModel;

    /// The output of a channel from Eqs. 1-2: `d . (s + a x r + w x (w x r))`.
    fn output(r: &[f64; 3], d: &[f64; 3], w: &Vector3<f64>, a: &Vector3<f64>) -> f64 {
        let r = Vector3::from(*r);
        let d = Vector3::from(*d).normalize();
        let s = Vector3::new(0.3, -0.2, -9.81);
        d.dot(&(s + a.cross(&r) + w.cross(&w.cross(&r))))
    }

    fn uniform(seed: u64) -> impl FnMut() -> f64 {
        let mut st = seed | 1;
        move || {
            st ^= st << 13;
            st ^= st >> 7;
            st ^= st << 17;
            (st >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    /// Eight triads at the corners of a box of half-sides `h` (m), directions tilted a little.
    fn corners(h: [f64; 3]) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let (mut pos, mut dir) = (Vec::new(), Vec::new());
        for c in 0..8 {
            let sgn = |b: usize| if c >> b & 1 == 0 { -1.0 } else { 1.0 };
            let p = [h[0] * sgn(0), h[1] * sgn(1), h[2] * sgn(2)];
            for d in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
                pos.push(p);
                dir.push(d);
            }
        }
        (pos, dir)
    }

    fn options() -> TrackerOptions {
        TrackerOptions {
            fs: 62.5,
            jerk_psd: 1e7,
            rate_noise: 3.16,
            wdot_noise: 300.0,
            noise: NoiseModel::Motion {
                floor: 0.5,
                per_rate: 0.04,
            },
            iterations: 3,
        }
    }

    /// Samples of the rate `rate(t)` (and its derivative) with white noise `sd`.
    fn record(
        pos: &[[f64; 3]],
        dir: &[[f64; 3]],
        n: usize,
        sd: f64,
        rate: impl Fn(f64) -> (Vector3<f64>, Vector3<f64>),
    ) -> (Vec<f64>, Vec<Vector3<f64>>) {
        let mut u = uniform(7);
        let mut y = Vec::new();
        let mut truth = Vec::new();
        for k in 0..n {
            let (w, a) = rate(k as f64 / 62.5);
            for (r, d) in pos.iter().zip(dir) {
                y.push(output(r, d, &w, &a) + sd * 1.7 * u());
            }
            truth.push(w);
        }
        (y, truth)
    }

    fn p0() -> [[f64; 6]; 6] {
        core::array::from_fn(|i| {
            core::array::from_fn(|j| {
                if i == j {
                    if i < 3 { 1.0 } else { 1e4 }
                } else {
                    0.0
                }
            })
        })
    }

    /// The snapshot modes of every image, the layout's images and a tracker started at
    /// `omega0`.
    fn run(
        pos: &[[f64; 3]],
        dir: &[[f64; 3]],
        y: &[f64],
        omega0: Vector3<f64>,
        lag: Option<usize>,
        smooth: bool,
    ) -> (RateSeries, ImageSeries) {
        let model = TrackingModel::new(pos, dir, &alloc::vec![0.04; pos.len()]).unwrap();
        let set = ImageSet::of_layout(pos, dir, 0.2).unwrap();
        let x0 = [omega0.x, omega0.y, omega0.z, 0.0, 0.0, 0.0];
        let tr = RateTracker::new(model, options(), x0, p0()).unwrap();
        let o = ImageOptions {
            lag,
            switch_probability: 1e-3,
            iterations: 3,
        };
        let samples = Samples {
            accel: y,
            gyro: None,
            timing: None,
        };
        track_images(tr, set, o, &samples, smooth, &mut || true).unwrap()
    }

    fn plain(pos: &[[f64; 3]], dir: &[[f64; 3]], y: &[f64], omega0: Vector3<f64>) -> RateSeries {
        let model = TrackingModel::new(pos, dir, &alloc::vec![0.04; pos.len()]).unwrap();
        let x0 = [omega0.x, omega0.y, omega0.z, 0.0, 0.0, 0.0];
        let mut tr = RateTracker::new(model, options(), x0, p0()).unwrap();
        let samples = Samples {
            accel: y,
            gyro: None,
            timing: None,
        };
        super::super::series::track(&mut tr, &samples, false, &mut || true).unwrap()
    }

    /// The image whose rate is nearest the truth (the oracle), per sample.
    fn nearest(img: &ImageSeries, truth: &[Vector3<f64>]) -> Vec<usize> {
        let k = img.images.len();
        (0..truth.len())
            .map(|s| {
                let err = |j: usize| {
                    let r = &img.rates[(s * k + j) * 3..(s * k + j + 1) * 3];
                    (Vector3::from_column_slice(r) - truth[s]).norm()
                };
                (0..k).min_by(|&a, &b| err(a).total_cmp(&err(b))).unwrap()
            })
            .collect()
    }

    fn relative_rms(est: &[[f64; 3]], truth: &[Vector3<f64>]) -> f64 {
        let e: f64 = est
            .iter()
            .zip(truth)
            .map(|(e, t)| (Vector3::from(*e) - t).norm_squared())
            .sum();
        let w: f64 = truth.iter().map(|t| t.norm_squared()).sum();
        (e / w).sqrt()
    }

    /// A turning, accelerating rate: `wz` crosses zero, the in-plane rate swings.
    fn turning(t: f64) -> (Vector3<f64>, Vector3<f64>) {
        (
            Vector3::new(
                20.0 * (3.0 * t).sin(),
                15.0 * (2.0 * t).cos(),
                12.0 * (1.3 * t).sin() + 4.0,
            ),
            Vector3::new(
                60.0 * (3.0 * t).cos(),
                -30.0 * (2.0 * t).sin(),
                15.6 * (1.3 * t).cos(),
            ),
        )
    }

    #[test]
    fn the_images_of_planar_near_planar_and_thick_layouts() {
        let (pos, dir) = corners([0.00945, 0.00945, 0.0]);
        let set = ImageSet::of_layout(&pos, &dir, 0.2).unwrap();
        assert_eq!(set.len(), 4);
        assert!((0..4).all(|j| set.is_exact(j)));
        assert_eq!(set.map(0), &Matrix3::identity());
        let mirror = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        assert!(set.maps().iter().any(|m| (m - mirror).amax() < 1e-12));
        assert!(
            set.maps()
                .iter()
                .any(|m| (m + Matrix3::identity()).amax() < 1e-12)
        );
        // 1 mm thick: the mirror is kept, and inexact.
        let (pos, dir) = corners([0.00945, 0.00945, 0.001]);
        let set = ImageSet::of_layout(&pos, &dir, 0.2).unwrap();
        assert_eq!(set.len(), 4);
        let exact: Vec<bool> = (0..4).map(|j| set.is_exact(j)).collect();
        assert_eq!(exact.iter().filter(|&&e| e).count(), 2, "{exact:?}");
        // -M pairs share their fit.
        for j in 1..4 {
            if let Some(i) = set.negative_of[j] {
                assert!((set.map(i) + set.map(j)).amax() < 1e-12);
            }
        }
        // A cube: only -w.
        let (pos, dir) = corners([0.01, 0.01, 0.01]);
        let set = ImageSet::of_layout(&pos, &dir, 0.2).unwrap();
        assert_eq!(set.len(), 2);
        assert!(ImageSet::of_layout(&pos, &dir, 2.0).is_err());
    }

    #[test]
    fn the_projected_cost_is_the_least_squares_fit_over_the_nuisance() {
        let (pos, dir) = corners([0.02, 0.015, 0.01]);
        let mut u = uniform(3);
        let model = TrackingModel::new(&pos, &dir, &alloc::vec![0.05; 24]).unwrap();
        let w_true = Vector3::new(4.0, -7.0, 9.0);
        let a = Vector3::new(100.0, -50.0, 30.0);
        let y: Vec<f64> = pos
            .iter()
            .zip(&dir)
            .map(|(r, d)| output(r, d, &w_true, &a) + 0.05 * u())
            .collect();
        let t = model.all();
        let sums = model.sums(&y, |_| true);
        let basis = ChannelBasis::new(t).unwrap();
        let fit = SampleFit::new(&basis, &sums);
        let w = Vector3::new(4.5, -6.0, 8.0);
        let p = projected(&fit, &w);
        let p_theta = fit.nuisance(&w);
        // Direct: weighted least squares of y - q(w) on [b, d] over the channels.
        let n = pos.len();
        let wt = 1.0 / (0.05f64 * 0.05);
        let c = nalgebra::DMatrix::from_fn(n, 6, |i, j| {
            let r = Vector3::from(pos[i]);
            let d = Vector3::from(dir[i]).normalize();
            if j < 3 { r.cross(&d)[j] } else { d[j - 3] }
        });
        let z = nalgebra::DVector::from_fn(n, |i, _| {
            let r = Vector3::from(pos[i]);
            let d = Vector3::from(dir[i]).normalize();
            y[i] - d.dot(&w.cross(&w.cross(&r)))
        });
        let theta = (c.transpose() * &c).try_inverse().unwrap() * c.transpose() * &z;
        let e = &z - &c * &theta;
        let cost = wt * e.norm_squared();
        assert!((p.cost - cost).abs() < 1e-8 * cost, "{} vs {cost}", p.cost);
        for i in 0..6 {
            assert!((p_theta[i] - theta[i]).abs() < 1e-8 * (1.0 + theta[i].abs()));
        }
        // The mode: the projected gradient vanishes, the cost is at most the start's.
        let m = mode(&fit, &w, 20, 1.0, &GyroInformation::NONE).unwrap();
        let q = projected(&fit, &m.omega);
        assert!(q.g.norm() < 1e-6 * (1.0 + p.g.norm()), "{}", q.g.norm());
        assert!(q.cost <= p.cost);
        assert!((m.omega - w_true).norm() < 0.5, "{}", m.omega);
        // The covariances: blocks of the inverse of the Gauss-Newton information of the joint
        // unknowns [a; s; w] at the mode, rows [c_k, 2 M_k w] weighted by 1 / sigma^2.
        let jac = nalgebra::DMatrix::from_fn(n, 9, |i, j| {
            let r = Vector3::from(pos[i]);
            let d = Vector3::from(dir[i]).normalize();
            let mw = (d * r.transpose() + r * d.transpose()) * 0.5 * m.omega - m.omega * d.dot(&r);
            match j {
                0..3 => r.cross(&d)[j],
                3..6 => d[j - 3],
                _ => 2.0 * mw[j - 6],
            }
        });
        let cov = (jac.transpose() * &jac * wt).try_inverse().unwrap();
        for a in 0..3 {
            for b in 0..3 {
                let (ca, cw) = (cov[(a, b)], cov[(6 + a, 6 + b)]);
                assert!(
                    (m.alpha_cov[(a, b)] - ca).abs() < 1e-7 * cov[(a, a)],
                    "{a} {b}"
                );
                assert!(
                    (m.omega_cov[(a, b)] - cw).abs() < 1e-7 * cov[(6 + a, 6 + a)],
                    "{a} {b}"
                );
            }
        }
    }

    /// The weighted least-squares residual of `y - q(w)` on `[b, d]`, computed directly: the
    /// tracker's direct profile without the tie of the angular acceleration.
    fn direct_cost(
        pos: &[[f64; 3]],
        dir: &[[f64; 3]],
        sd: &[f64],
        y: &[f64],
        w: &Vector3<f64>,
    ) -> f64 {
        let weight: Vec<f64> = sd.iter().map(|s| 1.0 / (s * s)).collect();
        let x = Vector6::new(w.x, w.y, w.z, 0.0, 0.0, 0.0);
        super::super::tests::direct_profile(pos, dir, &weight, y, &x, 1.0, 0.0).1
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        /// Random layouts of 10-24 channels, samples and rates: the projected cost is the
        /// direct least-squares residual over the nuisance, its `g` minus half the cost's
        /// gradient (central differences of the direct cost), and `h` the Gauss-Newton matrix
        /// `sum w (2 M w)(2 M w)^T` projected off the nuisance's columns.
        #[test]
        fn the_projected_cost_gradient_and_normal_matrix_are_the_direct_ones(
            seed in 0u64..1_000_000,
            n in 10usize..=24,
        ) {
            let mut u = uniform(seed);
            let pos: Vec<[f64; 3]> = (0..n).map(|_| [0.05 * u(), 0.05 * u(), 0.03 * u()]).collect();
            let dir: Vec<[f64; 3]> = (0..n).map(|_| [u(), u(), u() + 0.2]).collect();
            let sd: Vec<f64> = (0..n).map(|_| 0.03 + 0.02 * (u() + 1.0)).collect();
            let model = TrackingModel::new(&pos, &dir, &sd).unwrap();
            let Some(basis) = ChannelBasis::new(model.all()) else {
                return Ok(());
            };
            let y: Vec<f64> = (0..n).map(|_| 5.0 * u()).collect();
            let sums = model.sums(&y, |_| true);
            let fit = SampleFit::new(&basis, &sums);
            let w = Vector3::new(10.0 * u(), 10.0 * u(), 10.0 * u());
            let p = projected(&fit, &w);
            let direct = direct_cost(&pos, &dir, &sd, &y, &w);
            proptest::prop_assert!((p.cost - direct).abs() <= 1e-9 * direct.max(1.0), "{} {direct}", p.cost);
            let h = 1e-5;
            for i in 0..3 {
                let mut e = Vector3::zeros();
                e[i] = h;
                let slope = (direct_cost(&pos, &dir, &sd, &y, &(w + e))
                    - direct_cost(&pos, &dir, &sd, &y, &(w - e)))
                    / (2.0 * h);
                proptest::prop_assert!(
                    (p.g[i] + 0.5 * slope).abs() <= 1e-5 * (1.0 + slope.abs()),
                    "{i}: {} {slope}", p.g[i]
                );
            }
            // Rows 2 M_k w of the channels, weighted, projected off the columns [b, d].
            let rows = nalgebra::DMatrix::from_fn(n, 9, |k, j| {
                let (r, d) = (Vector3::from(pos[k]), Vector3::from(dir[k]).normalize());
                let mw = (d * r.transpose() + r * d.transpose()) * w - w * (2.0 * d.dot(&r));
                (if j < 3 { r.cross(&d)[j] } else if j < 6 { d[j - 3] } else { mw[j - 6] }) / sd[k]
            });
            let info = rows.transpose() * &rows;
            let nuisance = info.view((0, 0), (6, 6)).into_owned().try_inverse().unwrap();
            let cross = info.view((0, 6), (6, 3)).into_owned();
            let want = info.view((6, 6), (3, 3)).into_owned() - cross.transpose() * nuisance * &cross;
            for i in 0..3 {
                for j in 0..3 {
                    proptest::prop_assert!(
                        (p.h[(i, j)] - want[(i, j)]).abs() <= 1e-8 * want.norm(),
                        "{i} {j}: {} {}", p.h[(i, j)], want[(i, j)]
                    );
                }
            }
        }
    }

    #[test]
    fn the_forward_backward_posterior_is_the_sum_over_every_path() {
        let (k, n) = (3usize, 5usize);
        let mut u = uniform(11);
        let first: Vec<f64> = (0..k).map(|_| 0.5 + 0.5 * u()).collect();
        let mut trans = alloc::vec![0.0; n * k * k];
        for v in trans.iter_mut().skip(k * k) {
            *v = 0.55 + 0.45 * u();
        }
        let mut alpha = alloc::vec![0.0; n * k];
        alpha[..k].copy_from_slice(&first);
        normalise(&mut alpha[..k]);
        for s in 1..n {
            let (head, tail) = alpha.split_at_mut(s * k);
            forward(k, &head[(s - 1) * k..], &trans[s * k * k..], &mut tail[..k]);
        }
        let mut post = alloc::vec![0.0; n * k];
        posteriors(k, &alpha, &trans, &mut post);
        let mut brute = alloc::vec![0.0; n * k];
        for code in 0..k.pow(n as u32) {
            let path: Vec<usize> = (0..n).map(|s| code / k.pow(s as u32) % k).collect();
            let mut p = first[path[0]];
            for s in 1..n {
                p *= trans[s * k * k + path[s - 1] * k + path[s]];
            }
            for s in 0..n {
                brute[s * k + path[s]] += p;
            }
        }
        for s in 0..n {
            normalise(&mut brute[s * k..(s + 1) * k]);
            for j in 0..k {
                assert!((post[s * k + j] - brute[s * k + j]).abs() < 1e-12);
            }
        }
    }

    /// Transitions spanning many orders of magnitude over a long record: the backward messages
    /// kept only in range give the posteriors of messages normalised at every step.
    #[test]
    fn backward_messages_kept_in_range_give_the_normalised_posteriors() {
        let (k, n) = (4usize, 300usize);
        let mut u = uniform(23);
        let mut trans = alloc::vec![0.0; n * k * k];
        for v in trans.iter_mut().skip(k * k) {
            *v = crate::math::exp(-60.0 * (u() + 1.0));
        }
        let mut alpha = alloc::vec![0.25; n * k];
        for s in 1..n {
            let (head, tail) = alpha.split_at_mut(s * k);
            forward(k, &head[(s - 1) * k..], &trans[s * k * k..], &mut tail[..k]);
        }
        let mut post = alloc::vec![0.0; n * k];
        posteriors(k, &alpha, &trans, &mut post);
        let mut beta = [1.0; MAX_IMAGES];
        let mut kept = [1.0; MAX_IMAGES];
        let mut rescaled = 0;
        for s in (0..n).rev() {
            if s + 1 < n {
                let t = &trans[(s + 1) * k * k..(s + 2) * k * k];
                let times = |v: &[f64; MAX_IMAGES]| -> [f64; MAX_IMAGES] {
                    core::array::from_fn(|i| {
                        if i < k {
                            (0..k).map(|j| t[i * k + j] * v[j]).sum()
                        } else {
                            0.0
                        }
                    })
                };
                beta = times(&beta);
                normalise(&mut beta[..k]);
                kept = times(&kept);
                let before = kept;
                keep_in_range(&mut kept[..k]);
                rescaled += usize::from(kept != before);
            }
            let mut want: [f64; MAX_IMAGES] = core::array::from_fn(|j| {
                if j < k {
                    alpha[s * k + j] * beta[j]
                } else {
                    0.0
                }
            });
            normalise(&mut want[..k]);
            for j in 0..k {
                let got = post[s * k + j];
                assert!(
                    (got - want[j]).abs() <= 1e-12 * want[j].max(1e-300) + 1e-300,
                    "{s} {j}: {got} vs {}",
                    want[j]
                );
            }
        }
        // The scale left the range (and was normalised) now and then, not at every step.
        assert!(rescaled > 10 && rescaled < n / 2, "{rescaled}");
    }

    #[test]
    fn the_transition_gaussian_is_the_normal_density() {
        let mut u = uniform(5);
        for _ in 0..20 {
            let a = Matrix3::from_fn(|_, _| u());
            let s = a * a.transpose() + Matrix3::identity() * 0.1;
            let r = Vector3::new(u(), u(), u());
            let c = cholesky(&s, 0.0).unwrap();
            let logdet = crate::math::ln(c.l[(0, 0)] * c.l[(1, 1)] * c.l[(2, 2)]);
            let direct = -0.5 * (r.transpose() * s.try_inverse().unwrap() * r)[0]
                - 0.5 * s.determinant().ln();
            let got = gaussian_log(Some(&(c, logdet)), &r);
            assert!(
                (got - direct).abs() < 1e-10 * (1.0 + direct.abs()),
                "{got} vs {direct}"
            );
        }
        assert_eq!(gaussian_log(None, &Vector3::zeros()), f64::NEG_INFINITY);
    }

    #[test]
    fn the_exponential_underflows_to_zero_below_the_cut() {
        for x in [EXP_UNDERFLOW, EXP_UNDERFLOW - 1e-9, -800.0, -1e4] {
            assert_eq!(crate::math::exp(x), 0.0, "{x}");
            assert_eq!(libm::exp(x), 0.0, "{x}");
        }
        assert!(crate::math::exp(-744.4) > 0.0);
    }

    #[test]
    fn the_unrolled_backward_pass_is_the_generic_one() {
        let mut u = uniform(9);
        for k in [2usize, 4, 8] {
            let slots: Vec<Slot> = (0..7)
                .map(|_| Slot {
                    report: TrackReport {
                        prior: Vector6::zeros(),
                        prior_covariance: Matrix6::zeros(),
                        posterior: Vector6::zeros(),
                        covariance: Matrix6::zeros(),
                        residual: 0.0,
                        gamma: 1.0,
                        flags: 0,
                    },
                    images: SampleImages::NONE,
                    alpha: [0.0; MAX_IMAGES],
                    trans: core::array::from_fn(|i| if i < k * k { 0.5 + 0.5 * u() } else { 0.0 }),
                })
                .collect();
            let mut beta = [1.0; MAX_IMAGES];
            let mut scratch = [0.0; MAX_IMAGES];
            for slot in &slots {
                backward(k, &beta, &slot.trans, &mut scratch);
                beta = scratch;
            }
            let unrolled = match k {
                2 => backward_over::<2>([1.0; MAX_IMAGES], slots.iter()),
                4 => backward_over::<4>([1.0; MAX_IMAGES], slots.iter()),
                _ => backward_over::<8>([1.0; MAX_IMAGES], slots.iter()),
            };
            assert_eq!(beta[..k], unrolled[..k]);
        }
    }

    #[test]
    fn a_report_mapped_by_a_sign_pattern_is_the_block_product() {
        let mut u = uniform(13);
        let mut set = ImageSet::identity();
        set.maps[1] = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        set.maps[2] = -Matrix3::identity();
        // A rotation: not a sign pattern, mapped by the product.
        set.maps[3] = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        set.len = 4;
        let p = Matrix6::from_fn(|_, _| u());
        let report = TrackReport {
            prior: Vector6::from_fn(|_, _| u()),
            prior_covariance: p * p.transpose(),
            posterior: Vector6::from_fn(|_, _| u()),
            covariance: p.transpose() * p,
            residual: 1.0,
            gamma: 1.0,
            flags: track_flags::USED,
        };
        for label in 0..4 {
            let (m, rates) = mapped(&set, &report, label);
            let m6 = block(set.map(label));
            let close = |a: &Matrix6, b: &Matrix6| (a - b).amax() < 1e-14;
            assert!((m.prior - m6 * report.prior).amax() < 1e-14);
            assert!((m.posterior - m6 * report.posterior).amax() < 1e-14);
            assert!(close(
                &m.prior_covariance,
                &(m6 * report.prior_covariance * m6.transpose())
            ));
            assert!(close(
                &m.covariance,
                &(m6 * report.covariance * m6.transpose())
            ));
            let w = Vector3::new(
                report.posterior[0],
                report.posterior[1],
                report.posterior[2],
            );
            for (j, rate) in rates.iter().enumerate().take(4) {
                assert_eq!(*rate, set.map(j) * w);
            }
        }
        assert_eq!(diagonal_signs(&set.maps[3]), None);
        assert_eq!(diagonal_signs(&set.maps[1]), Some([1.0, 1.0, -1.0]));
    }

    #[test]
    fn a_lag_as_long_as_the_record_is_the_whole_record() {
        let (pos, dir) = corners([0.00945, 0.00945, 0.001]);
        let n = 120;
        let (y, truth) = record(&pos, &dir, n, 0.3, turning);
        let (a, ia) = run(&pos, &dir, &y, truth[0], None, false);
        let (b, ib) = run(&pos, &dir, &y, truth[0], Some(n), false);
        assert_eq!(ia.label, ib.label);
        for (p, q) in ia.posterior.iter().zip(&ib.posterior) {
            assert!((p - q).abs() < 1e-9, "{p} vs {q}");
        }
        assert_eq!(a.omega, b.omega);
        // A short lag decides the same samples from less: every sample still has one answer.
        let (c, ic) = run(&pos, &dir, &y, truth[0], Some(5), false);
        assert_eq!(c.omega.len(), n);
        assert_eq!(ic.label.len(), n);
        assert_eq!(ic.posterior.len(), n * 4);
    }

    /// Started at each image of the true rate, the plain tracker carries the wrong one (for
    /// `-w`: on every sample); the window's choice finds the true image, causally and over the
    /// record.
    fn recovers_the_true_image(h: f64) {
        let (pos, dir) = corners([0.00945, 0.00945, h]);
        let n = 400;
        let (y, truth) = record(&pos, &dir, n, 0.3, turning);
        let set = ImageSet::of_layout(&pos, &dir, 0.2).unwrap();
        let reference = relative_rms(&plain(&pos, &dir, &y, truth[0]).omega, &truth);
        for j in 0..set.len() {
            let w0 = set.map(j) * truth[0];
            let carried = relative_rms(&plain(&pos, &dir, &y, w0).omega, &truth);
            if (set.map(j) + Matrix3::identity()).amax() < 1e-12 {
                assert!(carried > 1.5, "-w carried: {carried}");
            }
            for (lag, smooth) in [(Some(31), false), (None, false), (None, true)] {
                let (s, img) = run(&pos, &dir, &y, w0, lag, smooth);
                let oracle = nearest(&img, &truth);
                let k = set.len();
                let rate = |i: usize, j: usize| {
                    Vector3::from_column_slice(&img.rates[(i * k + j) * 3..(i * k + j + 1) * 3])
                };
                // The chosen image is the oracle's, or as near the truth (images that nearly
                // coincide).
                let agree = (0..n)
                    .filter(|&i| {
                        (rate(i, img.label[i] as usize) - rate(i, oracle[i])).norm()
                            < 0.1 * truth[i].norm()
                    })
                    .count();
                let err = relative_rms(&s.omega, &truth);
                // The causal choice follows a switch of the tracker's own image some samples
                // late (where the images nearly coincide the evidence is faint).
                let need = if lag.is_some() { 95 } else { 97 };
                assert!(
                    agree >= need * n / 100,
                    "start {j} lag {lag:?}: {agree}/{n}"
                );
                let factor = if lag.is_some() { 2.0 } else { 1.6 };
                assert!(
                    err < factor * reference,
                    "start {j} lag {lag:?}: {err} vs {reference}"
                );
            }
        }
    }

    #[test]
    fn a_planar_array_recovers_the_true_image() {
        recovers_the_true_image(0.0);
    }

    #[test]
    fn a_near_planar_array_recovers_the_true_image() {
        recovers_the_true_image(0.001);
    }

    /// Without angular acceleration `w` and `-w` stay equally likely: the posterior says so
    /// and the estimate keeps the tracker's image.
    #[test]
    fn a_constant_spin_leaves_the_sign_open() {
        let (pos, dir) = corners([0.01, 0.01, 0.01]);
        let w = Vector3::new(3.0, -5.0, 8.0);
        let n = 300;
        let (y, _) = record(&pos, &dir, n, 0.3, |_| (w, Vector3::zeros()));
        for (lag, smooth) in [(Some(31), false), (None, false), (None, true)] {
            let (s, img) = run(&pos, &dir, &y, w, lag, smooth);
            assert_eq!(img.images.len(), 2);
            let mut open = 0;
            for i in 0..n {
                let l = img.label[i] as usize;
                let p = img.posterior[2 * i + l];
                // Never a confident choice; a wrong one only as a near coin toss.
                assert!(p < 0.75, "sample {i}: {p}");
                open += usize::from(p < 0.6);
                let right = (Vector3::from(s.omega[i]) - w).norm() < 0.1 * w.norm();
                assert!(right || p < 0.6, "sample {i}: {:?} at {p}", s.omega[i]);
            }
            assert!(open > 9 * n / 10, "{open}/{n}");
        }
    }

    #[test]
    fn bad_options_are_rejected() {
        let ok = ImageOptions {
            lag: Some(3),
            switch_probability: 1e-3,
            iterations: 3,
        };
        assert!(ok.validate().is_ok());
        for bad in [
            ImageOptions {
                switch_probability: 0.0,
                ..ok
            },
            ImageOptions {
                switch_probability: f64::NAN,
                ..ok
            },
            ImageOptions {
                iterations: 0,
                ..ok
            },
        ] {
            assert!(matches!(bad.validate(), Err(Error::OutOfRange { .. })));
        }
        let (pos, dir) = corners([0.01, 0.01, 0.01]);
        let model = TrackingModel::new(&pos, &dir, &[0.04; 24]).unwrap();
        let tr = RateTracker::new(model, options(), [0.0; 6], p0()).unwrap();
        let set = ImageSet::of_layout(&pos, &dir, 0.2).unwrap();
        let y = alloc::vec![0.0; 24 * 3];
        let samples = Samples {
            accel: &y,
            gyro: None,
            timing: None,
        };
        assert!(track_images(tr, set, ok, &samples, true, &mut || true).is_err());
    }
}
