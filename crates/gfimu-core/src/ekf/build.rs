//! Building a filter's constants from a layout (needs `alloc`: SVDs of N-sized matrices).

use alloc::vec::Vec;

use nalgebra::{DMatrix, Matrix3, Matrix6, Vector3};

use super::constants::{EkfConstants, FAST_LEN, ROW_LEN};
use super::small::{Matrix3x6, dquad, symmetric};
use super::{EkfModel, EkfOptions};
use crate::detail;
use crate::equations::Equations;
use crate::error::{Error, Result};
use crate::layout::{GyroAxes, SIGMA_RANGE, Sensor, SigmaRule, check_sigmas};
use crate::model::VariableSet;
use crate::svd::svd;

const AXES: [&str; 3] = ["x", "y", "z"];

/// What a filter needs besides the layout.
#[derive(Debug, Clone, Copy)]
pub struct EkfSpec<'a> {
    /// Sample rate (Hz, > 0).
    pub fs: f64,
    /// Accelerometer noise, standard deviation per sample (m/s^2), one per sensor.
    pub accel_sigma: &'a [f64],
    /// Measurement range (m/s^2, > 0, may be infinite), one per sensor: `|y| >= range` is
    /// dropped. `None`: unlimited.
    pub accel_range: Option<&'a [f64]>,
    /// Axes measured by gyroscopes.
    pub gyro_axes: GyroAxes,
    /// Gyro noise, standard deviation per sample (rad/s, >= 0), one per gyro axis in x, y, z
    /// order. `None`: exact gyros.
    pub gyro_sigma: Option<&'a [f64]>,
    /// Tuning.
    pub options: EkfOptions,
}

impl<'a> EkfSpec<'a> {
    /// A GF-IMU filter at `fs` Hz with per-sensor noise `accel_sigma`, default options.
    pub fn new(fs: f64, accel_sigma: &'a [f64]) -> Self {
        EkfSpec {
            fs,
            accel_sigma,
            accel_range: None,
            gyro_axes: GyroAxes::NONE,
            gyro_sigma: None,
            options: EkfOptions::default(),
        }
    }
}

/// A generic angular rate for the observability check (no special symmetry).
const GENERIC_W: [f64; 3] = [0.613, -0.827, 1.271];

impl EkfModel<Vec<f64>> {
    /// The filter constants of `sensors` (Section 2.3): every layout whose angular
    /// accelerations (of the axes without gyros) are determined by `A = [J_wdot | J_f]` and
    /// which has algebraic equations that involve those axes.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] / [`Error::ShapeMismatch`] / [`Error::NotFinite`] for bad numbers,
    /// [`Error::Unsupported`] with the reason when the layout cannot support the filter.
    pub fn new(sensors: &[Sensor], spec: &EkfSpec<'_>) -> Result<Self> {
        let n = sensors.len();
        if !(spec.fs.is_finite() && spec.fs > 0.0) {
            return Err(Error::OutOfRange {
                argument: "fs",
                requirement: "positive and finite (Hz)",
                value: spec.fs,
            });
        }
        spec.options.validate()?;
        let gyro = spec.gyro_axes;
        let g = gyro.count();
        if g == 3 {
            return Err(Error::Unsupported(
                "gyro_axes: all three axes have gyroscopes, so there is no rate left to estimate"
                    .into(),
            ));
        }
        let mut gyro_var = Vector3::zeros();
        if let Some(gs) = spec.gyro_sigma {
            if gs.len() != g {
                return Err(Error::ShapeMismatch {
                    argument: "gyro_sigma (one per gyro axis)",
                    expected: g,
                    got: gs.len(),
                });
            }
            let mut j = 0;
            for axis in 0..3 {
                if gyro.contains_index(axis) {
                    let s = gs[j];
                    j += 1;
                    if !(s.is_finite() && (0.0..=SIGMA_RANGE.1).contains(&s)) {
                        return Err(Error::OutOfRange {
                            argument: "gyro_sigma",
                            requirement: "between 0 and 1e100 (rad/s per sample)",
                            value: s,
                        });
                    }
                    gyro_var[axis] = s * s;
                }
            }
        }
        let ranges: Vec<f64> = match spec.accel_range {
            None => alloc::vec![f64::INFINITY; n],
            Some(r) => {
                if r.len() != n {
                    return Err(Error::ShapeMismatch {
                        argument: "accel_range (one per sensor)",
                        expected: n,
                        got: r.len(),
                    });
                }
                for &v in r {
                    if v.is_nan() || v <= 0.0 {
                        return Err(Error::OutOfRange {
                            argument: "accel_range",
                            requirement: "positive (m/s^2; inf for unlimited)",
                            value: v,
                        });
                    }
                }
                r.to_vec()
            }
        };
        // Whitening by 1/sigma must neither overflow nor underflow the Gram matrices.
        check_sigmas(spec.accel_sigma, n, &SigmaRule::FILTER)?;
        let eq = Equations::new(sensors, VariableSet::LINEAR, Some(spec.accel_sigma))?;
        for axis in 0..3 {
            if !gyro.contains_index(axis) && !eq.a_identifiable.contains(axis) {
                let a = AXES[axis];
                return Err(Error::Unsupported(detail!(
                    "no differential equation for w_{a}: add a tangential accelerometer with r x d along {a}"
                )));
            }
        }
        let r = eq.a_rank;
        let m = n - r;
        let no_algebraic = || {
            Error::Unsupported(detail!(
                "no algebraic equations (N = {n}, rank A = {r}): add centripetal accelerometers (Section 2.3)"
            ))
        };
        if m == 0 {
            return Err(no_algebraic());
        }

        // Compressed algebraic equations: N^T C = U_D Sigma V^T, U_D (m x m) completed by the
        // left null space (crate::svd; its docs say why not nalgebra's).
        let svd_d = svd(&eq.algebraic)?;
        let sv = &svd_d.singular_values;
        let u_d = {
            let (u, null) = (&svd_d.u, svd_d.left_null_basis());
            DMatrix::from_fn(m, m, |i, j| {
                if j < u.ncols() {
                    u[(i, j)]
                } else {
                    null[(i, j - u.ncols())]
                }
            })
        };
        let s_max = svd_d.s_max;
        // Relative to the quadratic columns themselves, not to N^T C: when every quadratic
        // column lies in range(A) (e.g. tangential pairs, Vaknin & Klein 2016), N^T C is
        // rounding noise and must count as zero.
        let tol = crate::math::sqrt(64.0 * 6.0 * f64::EPSILON) * s_max;
        let tol = tol.max(crate::model::ALGEBRAIC_RANK_TOL * eq.c.norm());
        let p = (0..sv.len()).filter(|&j| sv[j] > tol).count().min(6);
        if p == 0 {
            return Err(no_algebraic());
        }
        let mut rm = Matrix6::<f64>::zeros();
        for i in 0..p {
            for c in 0..6 {
                rm[(i, c)] = sv[i] * svd_d.v[(c, i)];
            }
        }

        // Local observability of the state axes from the algebraic equations.
        let mut js = dquad(&Vector3::from(GENERIC_W));
        for axis in 0..3 {
            if gyro.contains_index(axis) {
                js.column_mut(axis).fill(0.0);
            }
        }
        let hj = rm * js;
        for axis in 0..3 {
            if !gyro.contains_index(axis) && hj.column(axis).amax() <= 1e-9 * rm.amax() {
                let a = AXES[axis];
                return Err(Error::Unsupported(detail!(
                    "the algebraic equations do not involve w_{a}: add a centripetal accelerometer off the {a} axis"
                )));
            }
        }
        let obs_rank = {
            let s = svd(&DMatrix::from_column_slice(6, 3, hj.as_slice()))?.singular_values;
            let smax = s.first().copied().unwrap_or(0.0);
            s.iter().filter(|&&x| x > 1e-9 * smax).count()
        };
        if obs_rank < 3 - g {
            return Err(Error::Unsupported(detail!(
                "the algebraic equations observe only {obs_rank} of the {} estimated rate axes",
                3 - g
            )));
        }

        // Orthonormal basis of range(A) and the angular accelerations from its coordinates.
        let svd_a = svd(&eq.a)?;
        let (u_a, sa) = (&svd_a.u, &svd_a.singular_values);
        debug_assert_eq!(svd_a.rank(), r);
        // Every axis whose angular acceleration A determines (gyro axes too: a missing gyro
        // reading is then replaced by the accelerometers; the filter masks them otherwise).
        let mut es = Matrix3x6::zeros();
        for axis in 0..3 {
            if !eq.a_identifiable.contains(axis) {
                continue;
            }
            // Linear variables in order wdot_x, wdot_y, wdot_z, f_x, f_y, f_z: row `axis` of V.
            for j in 0..r {
                es[(axis, j)] = svd_a.v[(axis, j)] / sa[j];
            }
        }
        let mut guq = Matrix6::<f64>::zeros();
        for i in 0..r {
            for c in 0..6 {
                guq[(i, c)] = (0..n).map(|k| u_a[(k, i)] * eq.c[(k, c)]).sum();
            }
        }
        let sc = es * guq;
        let sst: Matrix3<f64> = symmetric(&(es * es.transpose()));

        // Tables.
        let null = &eq.null_basis;
        let extra = m - p;
        let mut tables = Vec::with_capacity(n * (ROW_LEN + FAST_LEN + extra));
        // Faults: the hat matrix of the whitened A is U U^T.
        let isolable = crate::faults::isolable_channels(n, |k, j| {
            (0..r).map(|c| u_a[(k, c)] * u_a[(j, c)]).sum()
        });
        for k in 0..n {
            tables.push(eq.whitening[k]);
            tables.push(ranges[k]);
            tables.push(if isolable[k] { 1.0 } else { 0.0 });
            for i in 0..6 {
                tables.push(if i < r { u_a[(k, i)] } else { 0.0 });
            }
            for c in 0..6 {
                tables.push(eq.c[(k, c)]);
            }
        }
        let nt_col = |row_of_ud: usize, k: usize| -> f64 {
            (0..m)
                .map(|j| u_d[(j, row_of_ud)] * null[(k, j)])
                .sum::<f64>()
        };
        for k in 0..n {
            let w = eq.whitening[k];
            for axis in 0..3 {
                let s: f64 = (0..r).map(|j| es[(axis, j)] * u_a[(k, j)]).sum();
                tables.push(s * w);
            }
            for i in 0..6 {
                tables.push(if i < p { nt_col(i, k) * w } else { 0.0 });
            }
        }
        for i in p..m {
            for k in 0..n {
                tables.push(nt_col(i, k) * eq.whitening[k]);
            }
        }
        for k in 0..n {
            let a: Vec<f64> = (0..6)
                .map(|i| if i < r { u_a[(k, i)] } else { 0.0 })
                .collect();
            for c in 0..6 {
                let coupling: f64 = (0..6).map(|i| guq[(i, c)] * a[i]).sum();
                tables.push(eq.c[(k, c)] - coupling);
            }
            tables.push(1.0 - a.iter().map(|v| v * v).sum::<f64>());
        }
        let constants = EkfConstants {
            n_sensors: n,
            rank_a: r,
            dof: m,
            algebraic_rank: p,
            parity_rows: extra,
            gyro_axes: gyro,
            dt: 1.0 / spec.fs,
            gyro_variance: gyro_var,
            wdot_from_range: es,
            quadratic_in_range: guq,
            process_quadratic: sc,
            process_noise: sst,
            algebraic: rm,
            algebraic_information: Matrix6::zeros(),
            algebraic_bound: 0.0,
            algebraic_pinv: Matrix6::zeros(),
            projected_parity: false,
            branch_images: [0; 7],
            n_images: 0,
            options: spec.options,
        }
        .with_derived();
        EkfModel::from_parts(constants, tables)
    }
}
