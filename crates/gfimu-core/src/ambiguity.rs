//! The rates one sample cannot tell apart.
//!
//! An accelerometer reads `y_k = d_k . (f + wdot x r_k + w x (w x r_k))` (Eqs. 1-2), and
//! `w x (w x r) = (w . r) w - |w|^2 r` depends on `w` only through the quadratic terms `q(w)`.
//! A linear map `M` is an *image* when `M w` gives the same outputs as `w` for every `w`, with
//! `wdot` and `f` free (one sample says nothing about them beforehand):
//!
//! - `-I`, always: `q(-w) = q(w)`;
//! - a sign pattern `diag(s)` when it keeps every cross product the algebraic equations see
//!   (`s_a s_b = 1` for each seen `w_a w_b`); the squares are kept by every pattern;
//! - for positions in one plane with unit normal `n`, the reflection `R = I - 2 n n^T` and
//!   `-R`. With `n . r_k = h` for every sensor, `(Rw . r) Rw - (w . r) w = -2 (n . w)(w . r) n
//!   - 2 h (n . w) w + 4 h (n . w)^2 n`; the angular acceleration `wdot + 2 (n . w)(n x w)`
//!   supplies the first term and `f` the (sensor-independent) rest, so the outputs agree for
//!   any directions `d_k`.
//!
//! A gyro on axis `i` rules out every image that changes `w_i`. The images form a group; a
//! filter or a prior picks one member (the sign carried from a rest, a gyro-known start, or the
//! previous sample). A near-planar array (a thickness small against its extent) resolves the
//! mirror only through its out-of-plane lever arms, weakly.
//!
//! ```
//! use gfimu_core::ambiguity::{plane_of, rate_images};
//! use gfimu_core::layout::GyroAxes;
//! // Four points in the plane z = 0.01 m: every cross product seen.
//! let p = [[0.1, 0.0, 0.01], [0.0, 0.1, 0.01], [-0.1, 0.0, 0.01], [0.0, -0.1, 0.01]];
//! let plane = plane_of(&p).unwrap();
//! assert!(plane.thickness < 1e-12 && (plane.normal[2].abs() - 1.0).abs() < 1e-12);
//! let images = rate_images([true; 3], GyroAxes::NONE, Some(plane.normal));
//! assert_eq!(images.len(), 3); // -I, the mirror (wx, wy, -wz) and its negative
//! // A z gyro keeps only the image that leaves w_z alone: (-wx, -wy, wz).
//! let images = rate_images([true; 3], GyroAxes::parse("z").unwrap(), Some(plane.normal));
//! assert_eq!(images.len(), 1);
//! ```

use alloc::vec::Vec;

use nalgebra::{Matrix3, Vector3};

use crate::layout::GyroAxes;
use crate::math::sqrt;
use crate::model::QUADRATIC_AXES;

/// Relative thickness (`thickness / extent`) at or below which an array is planar and its
/// mirror an exact image.
pub const PLANAR_TOL: f64 = 1e-9;

/// The least-squares plane of a set of positions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Unit normal (sign: its largest component positive).
    pub normal: [f64; 3],
    /// RMS distance of the positions from the plane, m.
    pub thickness: f64,
    /// RMS spread of the positions along the plane's widest direction, m.
    pub extent: f64,
}

impl Plane {
    /// Whether the positions lie in the plane (thickness at most [`PLANAR_TOL`] of the
    /// extent).
    pub fn is_exact(&self) -> bool {
        self.thickness <= PLANAR_TOL * self.extent
    }
}

/// The least-squares plane of `positions` (m): the direction of least spread about their
/// mean. `None` for fewer than three positions, or when they lie on one line or point (no
/// single plane holds them: the middle spread is at most [`PLANAR_TOL`] of the widest).
pub fn plane_of(positions: &[[f64; 3]]) -> Option<Plane> {
    let n = positions.len();
    if n < 3 {
        return None;
    }
    let mean = positions
        .iter()
        .fold(Vector3::zeros(), |s, p| s + Vector3::from(*p))
        / n as f64;
    let mut c = Matrix3::<f64>::zeros();
    for p in positions {
        let d = Vector3::from(*p) - mean;
        c += d * d.transpose();
    }
    let eig = c.symmetric_eigen();
    let (mut lo, mut hi) = (0, 0);
    for i in 0..3 {
        if eig.eigenvalues[i] < eig.eigenvalues[lo] {
            lo = i;
        }
        if eig.eigenvalues[i] > eig.eigenvalues[hi] {
            hi = i;
        }
    }
    let spread = |i: usize| sqrt(eig.eigenvalues[i].max(0.0) / n as f64);
    let mid = 3 - lo - hi;
    if spread(hi) <= 0.0 || lo == hi || spread(mid) <= PLANAR_TOL * spread(hi) {
        return None;
    }
    let mut normal: Vector3<f64> = eig.eigenvectors.column(lo).into_owned();
    if normal
        .iter()
        .fold(0.0f64, |m, v| if v.abs() > m.abs() { *v } else { m })
        < 0.0
    {
        normal = -normal;
    }
    Some(Plane {
        normal: normal.into(),
        thickness: spread(lo),
        extent: spread(hi),
    })
}

/// The reflection `I - 2 n n^T` across the plane with unit normal `n`.
pub fn mirror(normal: &[f64; 3]) -> Matrix3<f64> {
    let n = Vector3::from(*normal);
    Matrix3::identity() - n * n.transpose() * 2.0
}

/// Sign patterns `s` (`w -> diag(s) w`) that keep the cross products seen:
/// `cross_seen[j]` for `wy wz`, `wx wz`, `wx wy`. The identity comes first.
pub fn sign_patterns(cross_seen: [bool; 3]) -> Vec<[f64; 3]> {
    (0..8u8)
        .map(|bits| core::array::from_fn(|i| if bits & (1 << i) != 0 { -1.0 } else { 1.0 }))
        .filter(|s: &[f64; 3]| {
            (0..3).all(|j| {
                let (a, b) = QUADRATIC_AXES[j];
                !cross_seen[j] || s[a] * s[b] > 0.0
            })
        })
        .collect()
}

/// Every image other than the identity (see the module docs): the sign patterns allowed by
/// `cross_seen`, times the mirror across the plane with normal `plane_normal` when the array is
/// planar, less those that change an axis of `gyro`.
pub fn rate_images(
    cross_seen: [bool; 3],
    gyro: GyroAxes,
    plane_normal: Option<[f64; 3]>,
) -> Vec<Matrix3<f64>> {
    let mut reflections = alloc::vec![Matrix3::identity()];
    if let Some(n) = plane_normal {
        reflections.push(mirror(&n));
    }
    let mut out: Vec<Matrix3<f64>> = Vec::new();
    for s in sign_patterns(cross_seen) {
        for r in &reflections {
            let m = Matrix3::from_diagonal(&Vector3::from(s)) * r;
            let keeps_gyros = (0..3).all(|i| {
                !gyro.contains_index(i)
                    || (0..3).all(|j| (m[(i, j)] - f64::from(u8::from(i == j))).abs() < 1e-12)
            });
            let new = (m - Matrix3::identity()).amax() > 1e-12
                && out.iter().all(|o| (o - m).amax() > 1e-12);
            if keeps_gyros && new {
                out.push(m);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::Sensor;
    use crate::model::{output, variables};

    /// Outputs of `sensors` at `w`, with `wdot` and `f` fitted by least squares: the residual
    /// that no angular acceleration or specific force explains.
    fn unexplained(sensors: &[Sensor], w: [f64; 3]) -> Vec<f64> {
        let y: Vec<f64> = sensors
            .iter()
            .map(|s| output(s, &variables(&w, &[0.0; 3], &[0.0; 3])))
            .collect();
        let a = nalgebra::DMatrix::from_fn(sensors.len(), 6, |k, c| {
            let (r, d) = (sensors[k].position(), sensors[k].direction());
            if c < 3 { r.cross(d)[c] } else { d[c - 3] }
        });
        let yv = nalgebra::DVector::from_vec(y);
        let ata = (a.transpose() * &a)
            .try_inverse()
            .expect("A of full column rank");
        let x = ata * a.transpose() * &yv;
        (yv - a * x).iter().copied().collect()
    }

    fn planar(h: f64) -> Vec<Sensor> {
        let mut s = Vec::new();
        for (k, d) in [[1.0, 0.2, 0.3], [0.1, 1.0, -0.4], [0.3, -0.2, 1.0]]
            .iter()
            .enumerate()
        {
            for p in [
                [0.1, 0.02, h],
                [-0.05, 0.09, h],
                [-0.04, -0.1, h],
                [0.07, -0.06, h],
            ] {
                let q = [p[0] + 0.01 * k as f64, p[1], p[2]];
                s.push(Sensor::new(q, *d).unwrap());
            }
        }
        s
    }

    #[test]
    fn every_image_fits_a_planar_array_as_well_as_the_rate() {
        for h in [0.0, 0.03] {
            let s = planar(h);
            let pos: Vec<[f64; 3]> = s.iter().map(|k| (*k.position()).into()).collect();
            let plane = plane_of(&pos).unwrap();
            assert!(plane.is_exact());
            let images = rate_images([true; 3], GyroAxes::NONE, Some(plane.normal));
            assert_eq!(images.len(), 3);
            for w in [[1.0, -2.0, 3.0], [0.3, 4.0, -1.5]] {
                let base = unexplained(&s, w);
                for m in &images {
                    let mw = m * Vector3::from(w);
                    let other = unexplained(&s, mw.into());
                    // Same outputs up to wdot and f: the same unexplained part.
                    for (a, b) in base.iter().zip(&other) {
                        assert!((a - b).abs() < 1e-9, "{a} vs {b}");
                    }
                }
            }
        }
    }

    #[test]
    fn points_on_a_line_span_no_single_plane() {
        let line = [[0.0; 3], [0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
        assert_eq!(plane_of(&line), None);
        assert_eq!(plane_of(&[[1.0, 2.0, 3.0]; 4]), None);
        let mut bent = line;
        bent[3] = [2.0, 1e-3, 0.0];
        let p = plane_of(&bent).unwrap();
        assert!(p.is_exact() && (p.normal[2] - 1.0).abs() < 1e-12, "{p:?}");
    }

    #[test]
    fn a_thick_array_has_only_the_sign() {
        let mut s = planar(0.0);
        s.push(Sensor::new([0.0, 0.0, 0.1], [1.0, 0.0, 0.0]).unwrap());
        s.push(Sensor::new([0.05, 0.0, -0.1], [0.0, 1.0, 0.0]).unwrap());
        let pos: Vec<[f64; 3]> = s.iter().map(|k| (*k.position()).into()).collect();
        let plane = plane_of(&pos).unwrap();
        assert!(!plane.is_exact());
        let w = [1.0, -2.0, 3.0];
        let mirrored: [f64; 3] = (mirror(&plane.normal) * Vector3::from(w)).into();
        let gap: f64 = unexplained(&s, w)
            .iter()
            .zip(unexplained(&s, mirrored))
            .map(|(a, b)| (a - b).abs())
            .sum();
        assert!(gap > 1e-3);
        let images = rate_images([true; 3], GyroAxes::NONE, None);
        assert_eq!(images, alloc::vec![-Matrix3::identity()]);
    }

    #[test]
    fn unseen_cross_products_allow_more_sign_patterns() {
        assert_eq!(sign_patterns([true; 3]).len(), 2);
        assert_eq!(sign_patterns([false; 3]).len(), 8);
        assert_eq!(sign_patterns([true, false, false]).len(), 4);
        assert_eq!(sign_patterns([true; 3])[0], [1.0; 3]);
        // Gyros on every axis leave nothing.
        assert!(
            rate_images(
                [false; 3],
                GyroAxes::parse("xyz").unwrap(),
                Some([0.0, 0.0, 1.0])
            )
            .is_empty()
        );
    }
}
