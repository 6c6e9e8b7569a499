//! The measurement model: one accelerometer's output as a linear function of 12 motion variables.
//!
//! Accelerometer `k` at position `r` with unit direction `d` measures (Eqs. 1-2)
//!
//! ```text
//! y_k = d . ( f + wdot x r + w x (w x r) )
//! ```
//!
//! Since `w x (w x r) = (w.r) w - |w|^2 r`, this is `y_k = h_k x` with the 12 unknowns `x`
//! in the order of [`VARIABLE_NAMES`] and (Eqs. 73-75)
//!
//! ```text
//! h_k = [ (r x d)^T , d^T Rc1(r) , d^T Rc2(r) , d^T ]
//! Rc1(r) = [[0, rz, ry], [rz, 0, rx], [ry, rx, 0]]      (columns wy_wz, wx_wz, wx_wy)
//! Rc2(r) = -[[0, rx, rx], [ry, 0, ry], [rz, rz, 0]]     (columns wx2, wy2, wz2)
//! ```
//!
//! Hanson's matrix keeps only the linear unknowns: `j_k = [ (r x d)^T , d^T ]` (Eq. 71).

use crate::layout::{GyroAxes, Sensor};

/// Number of motion variables in the model.
pub const N_VARIABLES: usize = 12;

/// The 12 variables, in the order used everywhere (the paper's Eq. 73).
pub const VARIABLE_NAMES: [&str; N_VARIABLES] = [
    "wdot_x", "wdot_y", "wdot_z", "wy_wz", "wx_wz", "wx_wy", "wx2", "wy2", "wz2", "f_x", "f_y",
    "f_z",
];

/// The four groups of variables whose DOPs the paper defines (Eqs. 77-80).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Group {
    /// `wdot_x, wdot_y, wdot_z` (rad/s^2), columns 0-2.
    AngularAcceleration = 0,
    /// `wy_wz, wx_wz, wx_wy` (rad^2/s^2), the paper's omega_SQ1, columns 3-5.
    CrossProducts = 1,
    /// `wx2, wy2, wz2` (rad^2/s^2), the paper's omega_SQ2, columns 6-8.
    Squares = 2,
    /// `f_x, f_y, f_z` (m/s^2), specific force at the origin, columns 9-11.
    SpecificForce = 3,
}

impl Group {
    /// All four groups in column order.
    pub const ALL: [Group; 4] = [
        Group::AngularAcceleration,
        Group::CrossProducts,
        Group::Squares,
        Group::SpecificForce,
    ];

    /// The group's three columns.
    pub const fn columns(self) -> VariableSet {
        VariableSet(0b111 << (3 * self as u16))
    }
}

/// A set of the 12 variables (bit `i` = variable `i` of [`VARIABLE_NAMES`]).
///
/// ```
/// use gfimu_core::layout::GyroAxes;
/// use gfimu_core::model::VariableSet;
/// let u = VariableSet::unknown_for(GyroAxes::parse("yz").unwrap());
/// // wdot_x, wx2 and f stay unknown; everything touching y or z is known from the gyros.
/// assert_eq!(u.iter().collect::<Vec<_>>(), vec![0, 6, 9, 10, 11]);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct VariableSet(pub u16);

impl VariableSet {
    /// All 12 variables (GF-IMU).
    pub const ALL: VariableSet = VariableSet(0x0fff);
    /// The linear unknowns of Hanson's matrix J: `wdot` and `f`.
    pub const LINEAR: VariableSet = VariableSet(0b111 | (0b111 << 9));
    /// The six quadratic terms `q(w)`: `wy_wz, wx_wz, wx_wy, wx2, wy2, wz2`.
    pub const QUADRATIC: VariableSet = VariableSet(0b111111 << 3);

    /// The linear unknowns (the columns of `A`) with gyros on `gyro`: the `wdot` of the axes
    /// without a gyro, and `f`.
    pub const fn linear_unknowns(gyro: GyroAxes) -> VariableSet {
        VariableSet(VariableSet::LINEAR.0 & VariableSet::unknown_for(gyro).0)
    }

    /// The variables still unknown when gyroscopes measure the rates on `gyro` (the reduction
    /// of Eqs. 82-84):
    /// `wdot_i` (i not in G), `wi_wj` (i, j not in G), `wi2` (i not in G), and `f`.
    pub const fn unknown_for(gyro: GyroAxes) -> VariableSet {
        let (gx, gy, gz) = (
            gyro.contains_index(0),
            gyro.contains_index(1),
            gyro.contains_index(2),
        );
        let flags = [
            !gx,
            !gy,
            !gz,
            !gy && !gz,
            !gx && !gz,
            !gx && !gy,
            !gx,
            !gy,
            !gz,
            true,
            true,
            true,
        ];
        let mut bits = 0u16;
        let mut i = 0;
        while i < N_VARIABLES {
            if flags[i] {
                bits |= 1 << i;
            }
            i += 1;
        }
        VariableSet(bits)
    }

    /// Whether variable `i` is in the set.
    pub const fn contains(self, i: usize) -> bool {
        i < N_VARIABLES && self.0 & (1 << i) != 0
    }

    /// Number of variables in the set.
    pub const fn count(self) -> usize {
        self.0.count_ones() as usize
    }

    /// Intersection.
    pub const fn and(self, other: VariableSet) -> VariableSet {
        VariableSet(self.0 & other.0)
    }

    /// The variable indices in increasing order.
    pub fn iter(self) -> impl Iterator<Item = usize> {
        (0..N_VARIABLES).filter(move |&i| self.contains(i))
    }
}

/// Row `h_k` of H for one sensor (Eqs. 73-75). `y_k = h_k . x`.
///
/// ```
/// use gfimu_core::{layout::Sensor, model::h_row};
/// // +l e_x measuring along e_y: y = f_y + l wdot_z + l wx wy (the paper's Eq. 29).
/// let h = h_row(&Sensor::new([2.0, 0.0, 0.0], [0.0, 1.0, 0.0]).unwrap());
/// assert_eq!(h, [0.0, 0.0, 2.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
/// ```
#[inline]
pub fn h_row(sensor: &Sensor) -> [f64; N_VARIABLES] {
    let r = sensor.position();
    let d = sensor.direction();
    let rxd = r.cross(d);
    [
        rxd.x,
        rxd.y,
        rxd.z,
        // d^T Rc1(r)  (Eq. 74)
        d.y * r.z + d.z * r.y,
        d.x * r.z + d.z * r.x,
        d.x * r.y + d.y * r.x,
        // d^T Rc2(r)  (Eq. 75)
        -(d.y * r.y + d.z * r.z),
        -(d.x * r.x + d.z * r.z),
        -(d.x * r.x + d.y * r.y),
        d.x,
        d.y,
        d.z,
    ]
}

/// Row `j_k` of Hanson's J for one sensor (Eq. 71): `[ (r x d)^T , d^T ]`.
#[inline]
pub fn j_row(sensor: &Sensor) -> [f64; 6] {
    let h = h_row(sensor);
    [h[0], h[1], h[2], h[9], h[10], h[11]]
}

/// Which axes a quadratic term `q_j` involves (`q = [wy wz, wx wz, wx wy, wx^2, wy^2, wz^2]`):
/// the pair of a cross product, the axis twice for a square.
pub const QUADRATIC_AXES: [(usize, usize); 6] = [(1, 2), (0, 2), (0, 1), (0, 0), (1, 1), (2, 2)];

/// Singular values of the algebraic equations' matrix `N^T C` at or below this times the norm
/// of `C` count as zero (a projected matrix that should vanish holds round-off of the size of
/// `C`, not of its own size): the rank of the algebraic equations in
/// `equations`, the analysis and the filter's factor of their information.
pub const ALGEBRAIC_RANK_TOL: f64 = 1e-10;

/// The quadratic terms `q(w) = [wy wz, wx wz, wx wy, wx^2, wy^2, wz^2]` (rad^2/s^2).
#[inline]
pub fn quadratic_terms(omega: &[f64; 3]) -> [f64; 6] {
    let [x, y, z] = *omega;
    [y * z, x * z, x * y, x * x, y * y, z * z]
}

/// The Jacobian `dq/dw` (6 x 3) of [`quadratic_terms`]: row `j` is the gradient of `q_j`.
///
/// ```
/// use gfimu_core::model::quadratic_jacobian;
/// let j = quadratic_jacobian(&[1.0, 2.0, 3.0]);
/// assert_eq!((j[(0, 1)], j[(0, 2)], j[(5, 2)]), (3.0, 2.0, 6.0)); // d(wy wz)/dwy = wz, ...
/// ```
#[inline]
pub fn quadratic_jacobian(omega: &[f64; 3]) -> nalgebra::SMatrix<f64, 6, 3> {
    let [x, y, z] = *omega;
    #[rustfmt::skip]
    let j = nalgebra::SMatrix::<f64, 6, 3>::new(
        0.0, z, y,        // wy wz
        z, 0.0, x,        // wx wz
        y, x, 0.0,        // wx wy
        2.0 * x, 0.0, 0.0, // wx^2
        0.0, 2.0 * y, 0.0, // wy^2
        0.0, 0.0, 2.0 * z, // wz^2
    );
    j
}

/// The 12 variables `x` of the paper's Eq. (73) for angular rate `omega` (rad/s),
/// angular acceleration `omega_dot` (rad/s^2) and specific force `f` at the origin (m/s^2).
#[inline]
pub fn variables(omega: &[f64; 3], omega_dot: &[f64; 3], f: &[f64; 3]) -> [f64; N_VARIABLES] {
    let q = quadratic_terms(omega);
    [
        omega_dot[0],
        omega_dot[1],
        omega_dot[2],
        q[0],
        q[1],
        q[2],
        q[3],
        q[4],
        q[5],
        f[0],
        f[1],
        f[2],
    ]
}

/// Noise-free output of one accelerometer: `h_k . x`.
#[inline]
pub fn output(sensor: &Sensor, x: &[f64; N_VARIABLES]) -> f64 {
    h_row(sensor).iter().zip(x).map(|(h, v)| h * v).sum()
}

/// Angular rate from estimated quadratic terms: magnitudes from the squares,
/// relative signs from the cross products, and the global sign (which `q(w) = q(-w)` cannot
/// give) from `prior` (rad/s), e.g. the predicted rate.
///
/// `q` is `[wy wz, wx wz, wx wy, wx^2, wy^2, wz^2]` (rad^2/s^2, noisy: negative squares are
/// clipped to 0). `cross_known` says whether the cross products are available; without them
/// each axis takes its sign from `prior`. Among the four sign patterns up to a global sign,
/// the one whose products best match the cross products is chosen, then the global sign that
/// agrees best with `prior`. In the precision of `T` (`f64`, or `f32` for the single-precision
/// filter).
///
/// ```
/// use gfimu_core::model::{omega_from_quadratic, quadratic_terms};
/// let w = [3.0, -1.0, 0.5];
/// let q = quadratic_terms(&w);
/// assert_eq!(omega_from_quadratic(&q, true, &[1.0, 0.0, 0.0]), w);
/// assert_eq!(omega_from_quadratic(&q, true, &[-1.0, 0.0, 0.0]), [-3.0, 1.0, -0.5]);
/// ```
pub fn omega_from_quadratic<T: nalgebra::RealField + Copy>(
    q: &[T; 6],
    cross_known: bool,
    prior: &[T; 3],
) -> [T; 3] {
    let (zero, one) = (T::zero(), T::one());
    let mag = [
        q[3].max(zero).sqrt(),
        q[4].max(zero).sqrt(),
        q[5].max(zero).sqrt(),
    ];
    if !cross_known {
        return core::array::from_fn(|i| if prior[i] < zero { -mag[i] } else { mag[i] });
    }
    // Sign patterns with s_x = +1 (the global sign is fixed below).
    let patterns = [
        [one, one, one],
        [one, one, -one],
        [one, -one, one],
        [one, -one, -one],
    ];
    let misfit = |s: &[T; 3]| {
        let w = [s[0] * mag[0], s[1] * mag[1], s[2] * mag[2]];
        let e = [w[1] * w[2] - q[0], w[0] * w[2] - q[1], w[0] * w[1] - q[2]];
        e[0] * e[0] + e[1] * e[1] + e[2] * e[2]
    };
    let mut best = patterns[0];
    let mut best_misfit = misfit(&best);
    for s in &patterns[1..] {
        let m = misfit(s);
        if m < best_misfit {
            best = *s;
            best_misfit = m;
        }
    }
    let w = [best[0] * mag[0], best[1] * mag[1], best[2] * mag[2]];
    let agree = w[0] * prior[0] + w[1] * prior[1] + w[2] * prior[2];
    if agree < zero {
        [-w[0], -w[1], -w[2]]
    } else {
        w
    }
}

#[cfg(feature = "alloc")]
pub use owned::{h_matrix, j_matrix};

#[cfg(feature = "alloc")]
mod owned {
    use super::*;
    use nalgebra::DMatrix;

    /// H (N x 12) for a layout, rows in sensor order (Eq. 73).
    pub fn h_matrix(sensors: &[Sensor]) -> DMatrix<f64> {
        DMatrix::from_fn(sensors.len(), N_VARIABLES, |k, j| h_row(&sensors[k])[j])
    }

    /// Hanson's J (N x 6) for a layout (Eq. 71).
    pub fn j_matrix(sensors: &[Sensor]) -> DMatrix<f64> {
        DMatrix::from_fn(sensors.len(), 6, |k, j| j_row(&sensors[k])[j])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use proptest::prelude::*;

    /// Eq. (2) straight from vector algebra, independent of `h_row`.
    fn direct(
        r: Vector3<f64>,
        d: Vector3<f64>,
        w: Vector3<f64>,
        wd: Vector3<f64>,
        f: Vector3<f64>,
    ) -> f64 {
        d.dot(&(f + wd.cross(&r) + w.cross(&w.cross(&r))))
    }

    fn v3() -> impl Strategy<Value = [f64; 3]> {
        prop::array::uniform3(-3.0..3.0f64)
    }

    proptest! {
        #[test]
        fn h_times_x_is_the_direct_formula(r in v3(), d in v3(), w in v3(), wd in v3(), f in v3()) {
            prop_assume!(Vector3::from(d).norm() > 1e-3);
            let s = Sensor::new(r, d).unwrap();
            let x = variables(&w, &wd, &f);
            let want = direct(r.into(), *s.direction(), w.into(), wd.into(), f.into());
            let got = output(&s, &x);
            prop_assert!((got - want).abs() <= 1e-12 * (1.0 + want.abs()), "{got} vs {want}");
        }
    }

    #[test]
    fn paper_single_axis_examples() {
        // Eq. (23): +l e_x measuring -e_x gives -f_x + l wy^2 + l wz^2.
        let l = 0.7;
        let h = h_row(&Sensor::new([l, 0.0, 0.0], [-1.0, 0.0, 0.0]).unwrap());
        assert_eq!(h, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, l, l, -1.0, 0.0, 0.0]);
        // Eq. (67) corrected (see the errata of crate::equations_map): +l e_y along e_z gives
        // f_z + l wdot_x + l wy wz.
        let h = h_row(&Sensor::new([0.0, l, 0.0], [0.0, 0.0, 1.0]).unwrap());
        assert_eq!(h, [l, 0.0, 0.0, l, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    }

    proptest! {
        #[test]
        fn omega_is_recovered_from_exact_quadratic_terms(w in v3(), noise in prop::array::uniform6(-1e-9..1e-9f64)) {
            prop_assume!(w.iter().all(|v| v.abs() > 1e-3));
            let mut q = quadratic_terms(&w);
            for (qi, n) in q.iter_mut().zip(noise) { *qi += n; }
            // A prior within 90 degrees of the truth fixes the global sign.
            let prior = [w[0] + 0.1 * w[1], w[1] - 0.1 * w[0], w[2]];
            let got = omega_from_quadratic(&q, true, &prior);
            for i in 0..3 { prop_assert!((got[i] - w[i]).abs() < 1e-6, "{:?} vs {:?}", got, w); }
            let flipped = omega_from_quadratic(&q, true, &[-prior[0], -prior[1], -prior[2]]);
            for i in 0..3 { prop_assert!((flipped[i] + w[i]).abs() < 1e-6); }
        }
    }

    proptest! {
        #[test]
        fn quadratic_jacobian_matches_central_differences(w in v3()) {
            let j = quadratic_jacobian(&w);
            let h = 1e-6;
            for c in 0..3 {
                let (mut wp, mut wm) = (w, w);
                wp[c] += h;
                wm[c] -= h;
                let (qp, qm) = (quadratic_terms(&wp), quadratic_terms(&wm));
                for r in 0..6 {
                    prop_assert!((j[(r, c)] - (qp[r] - qm[r]) / (2.0 * h)).abs() < 1e-8);
                }
            }
        }
    }

    #[test]
    fn omega_without_cross_products_takes_signs_from_the_prior() {
        let q = quadratic_terms(&[2.0, -3.0, 0.0]);
        assert_eq!(
            omega_from_quadratic(&q, false, &[-0.1, -5.0, 1.0]),
            [-2.0, -3.0, 0.0]
        );
        // Noisy negative squares are clipped, never NaN.
        assert_eq!(
            omega_from_quadratic(&[0.0, 0.0, 0.0, -1e-6, 4.0, 0.0], true, &[0.0, 1.0, 0.0]),
            [0.0, 2.0, 0.0]
        );
    }

    #[test]
    fn unknown_sets_follow_design_section_4() {
        let names = |g: &str| {
            VariableSet::unknown_for(GyroAxes::parse(g).unwrap())
                .iter()
                .map(|i| VARIABLE_NAMES[i])
                .collect::<Vec<_>>()
        };
        assert_eq!(names("").len(), 12);
        assert_eq!(
            names("x"),
            [
                "wdot_y", "wdot_z", "wy_wz", "wy2", "wz2", "f_x", "f_y", "f_z"
            ]
        );
        assert_eq!(names("yz"), ["wdot_x", "wx2", "f_x", "f_y", "f_z"]);
        assert_eq!(names("xyz"), ["f_x", "f_y", "f_z"]);
        assert_eq!(
            Group::Squares.columns().iter().collect::<Vec<_>>(),
            [6, 7, 8]
        );
    }
}
