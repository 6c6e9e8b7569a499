//! The prediction by the differential equations and the measurement update by the algebraic
//! equations (the paper's Section 2.3, Eqs. 40-45 in general form).

use super::Real;
use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3, Vector6};

use super::constants::EkfConstants;
use super::model::{Algebraic, ProcessInput};
use super::options::Integration;
use super::precision::rounding_tol;
use super::small::{self, cholesky, norm2_head, quad, quad_bias, quadratic_form, sym3, symmetric};

/// Below this bound on `|R2|_2` (relative to the unit measurement noise) the second-order
/// covariance term is dropped and the update takes the 3 x 3 information form: the neglected
/// covariance is below 1e-9 of the accelerometer noise it is added to (in steady state the
/// term scales with `P^2` and is far smaller; it matters near `w = 0` and at start-up). In
/// single precision it is the unit roundoff, below which adding the term changes nothing.
pub const SECOND_ORDER_NEGLIGIBLE: Real = rounding_tol(1e-9, 1.0);

/// The information form's NIS is `|nu|^2 - |t|^2` while that difference keeps at least this
/// share of `|nu|^2` (a relative error below `Real::EPSILON / NIS_CANCELLATION`: 2e-10 in
/// double precision with 1e-6, 1e-5 in single with `1e5 Real::EPSILON`), else the sum of
/// squares that cannot cancel.
const NIS_CANCELLATION: Real = rounding_tol(1e-6, 1e5);

/// The quadratic terms the measurement is linearised about: `E[q(w)]` (second order) or
/// `q(mu)`.
#[inline]
pub(crate) fn reference_q(
    h: &EkfConstants,
    mu: &Vector3<Real>,
    p: &Matrix3<Real>,
) -> Vector6<Real> {
    if h.options.second_order {
        quad(mu) + quad_bias(p)
    } else {
        quad(mu)
    }
}

/// State axes from `a`, the others (gyro axes) from `g`.
#[inline]
pub(crate) fn mix(mask: &Vector3<Real>, a: &Vector3<Real>, g: &Vector3<Real>) -> Vector3<Real> {
    Vector3::from_fn(|i, _| if mask[i] > 0.0 { a[i] } else { g[i] })
}

/// `a J(w)` for `J = dq/dw` without multiplying its zeros (each column of J has three
/// non-zero entries).
#[inline]
pub(crate) fn mul_dquad<const R: usize>(
    a: &SMatrix<Real, R, 6>,
    w: &Vector3<Real>,
) -> SMatrix<Real, R, 3> {
    let (x, y, z) = (2.0 * w.x, 2.0 * w.y, 2.0 * w.z);
    SMatrix::<Real, R, 3>::from_fn(|r, c| match c {
        0 => a[(r, 1)] * w.z + a[(r, 2)] * w.y + a[(r, 3)] * x,
        1 => a[(r, 0)] * w.z + a[(r, 2)] * w.x + a[(r, 4)] * y,
        _ => a[(r, 0)] * w.y + a[(r, 1)] * w.x + a[(r, 5)] * z,
    })
}

/// `J(w)^T v`.
#[inline]
pub(crate) fn dquad_t_mul(w: &Vector3<Real>, v: &Vector6<Real>) -> Vector3<Real> {
    Vector3::new(
        v[1] * w.z + v[2] * w.y + 2.0 * v[3] * w.x,
        v[0] * w.z + v[2] * w.x + 2.0 * v[4] * w.y,
        v[0] * w.y + v[1] * w.x + 2.0 * v[5] * w.z,
    )
}

/// `J(w) d`, the change of `q` along `d` to first order.
#[inline]
pub(crate) fn dquad_mul(w: &Vector3<Real>, d: &Vector3<Real>) -> Vector6<Real> {
    Vector6::new(
        w.z * d.y + w.y * d.z,
        w.z * d.x + w.x * d.z,
        w.y * d.x + w.x * d.y,
        2.0 * w.x * d.x,
        2.0 * w.y * d.y,
        2.0 * w.z * d.z,
    )
}

/// Rows of the state axes (`mask`) of `m`, the others zero.
#[inline]
fn masked_rows<const C: usize>(
    m: SMatrix<Real, 3, C>,
    mask: &Vector3<Real>,
) -> SMatrix<Real, 3, C> {
    SMatrix::<Real, 3, C>::from_fn(|r, c| m[(r, c)] * mask[r])
}

/// Propagate the joint posterior `(mu, p)` of sample k-1 to the prior of sample k, with the
/// process inputs of samples k-1 (`in0`) and k (`in1`) and the readings `g3` of the axes
/// outside `mask` (the state axes of this sample). Returns the prior mean and covariance, and for
/// a GF-IMU (every axis a state axis) the mean predicted from the mirror image `-mu` with the
/// same inputs ([`predict_mean`] of `-mu`, for the branch monitor), from the prediction's own
/// terms: `q(-mu) = q(mu)`, so the first evaluation `d1` is the same, and
/// `q(-mu + d1 dt) = q(mu + d1 dt) - 2 J(mu) d1 dt`, so that with the same input matrix `S C` in
/// both evaluations the trapezoid's second is `d2 + 2 S C J(mu) d1 dt`: the mirror's mean is
/// `-mu + (d1 + d2 + 2 dt S C J(mu) d1) dt / 2` (Euler: `-mu + d1 dt`); `None` otherwise.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn predict(
    h: &EkfConstants,
    integration: Integration,
    mu: &Vector3<Real>,
    p: &Matrix3<Real>,
    in0: &ProcessInput<'_>,
    in1: &ProcessInput<'_>,
    g3: &Vector3<Real>,
    mask: &Vector3<Real>,
    q_factor: Real,
) -> (Vector3<Real>, Matrix3<Real>, Option<Vector3<Real>>) {
    let dt = h.dt;
    // Every axis a state axis (a GF-IMU): the masks are identities.
    let all = mask.iter().all(|&m| m > 0.0);
    if all {
        let d1 = in0.u - in0.sc * quad(mu);
        let a0 = mul_dquad(in0.sc, mu);
        let fe = Matrix3::identity() - a0 * dt;
        let euler = mu + d1 * dt;
        let (w, f, q, mirror) = match integration {
            Integration::Euler => (euler, fe, *in0.sst * (dt * dt), Some(d1 * dt - mu)),
            Integration::Trapezoid => {
                let d2 = in1.u - in1.sc * quad(&euler);
                let a1 = mul_dquad(in1.sc, &euler);
                let w = mu + (d1 + d2) * (0.5 * dt);
                let f = Matrix3::identity() - (a0 + a1 * fe) * (0.5 * dt);
                // An `if`, not `bool::then` with a closure: the closure is not always inlined.
                let mirror = if core::ptr::eq(in0.sc, in1.sc) || in0.sc == in1.sc {
                    Some((d1 + d2 + a0 * d1 * (2.0 * dt)) * (0.5 * dt) - mu)
                } else {
                    None
                };
                (w, f, (in0.sst + in1.sst) * (0.5 * dt * dt), mirror)
            }
        };
        // F P F^T + Q on the lower triangle (both symmetric).
        let fp = f * p;
        let qs = q_factor * h.options.q_scale;
        let p_new = sym3(|i, j| {
            fp[(i, 0)] * f[(j, 0)]
                + fp[(i, 1)] * f[(j, 1)]
                + fp[(i, 2)] * f[(j, 2)]
                + q[(i, j)] * qs
        });
        return (w, p_new, mirror);
    }
    let e = Matrix3::from_diagonal(mask);
    let keep = |v: Vector3<Real>| if all { v } else { v.component_mul(mask) };
    let rows = |m: SMatrix<Real, 3, 3>| if all { m } else { masked_rows(m, mask) };
    let noise = |m: Matrix3<Real>| if all { m } else { e * m * e };
    let d1 = keep(in0.u - in0.sc * quad(mu));
    let a0 = rows(mul_dquad(in0.sc, mu));
    let fe = e - a0 * dt;
    let euler = mix(mask, &(mu + d1 * dt), g3);
    let (w, f, a1, q) = match integration {
        Integration::Euler => (euler, fe, None, noise(*in0.sst) * (dt * dt)),
        Integration::Trapezoid => {
            let d2 = keep(in1.u - in1.sc * quad(&euler));
            let a1 = rows(mul_dquad(in1.sc, &euler));
            let w = mix(mask, &(mu + (d1 + d2) * (0.5 * dt)), g3);
            let f = e - (a0 + a1 * fe) * (0.5 * dt);
            (w, f, Some(a1), noise(in0.sst + in1.sst) * (0.5 * dt * dt))
        }
    };
    let mut p_new = f * p * f.transpose() + q * (q_factor * h.options.q_scale);
    if !all {
        // The gyro readings of sample k: identity on their axes, and through the trapezoid's
        // second evaluation on the state axes.
        let ge = Matrix3::identity() - e;
        let gm = match a1 {
            Some(a1) => ge - a1 * ge * (0.5 * dt),
            None => ge,
        };
        p_new += gm * Matrix3::from_diagonal(&h.gyro_variance) * gm.transpose();
    }
    (w, symmetric(&p_new), None)
}

/// The mean of [`predict`] only.
#[inline(always)]
pub(crate) fn predict_mean(
    h: &EkfConstants,
    mu: &Vector3<Real>,
    in0: &ProcessInput<'_>,
    in1: &ProcessInput<'_>,
    g3: &Vector3<Real>,
    mask: &Vector3<Real>,
) -> Vector3<Real> {
    let dt = h.dt;
    let d1 = (in0.u - in0.sc * quad(mu)).component_mul(mask);
    let euler = mix(mask, &(mu + d1 * dt), g3);
    match h.options.integration {
        Integration::Euler => euler,
        Integration::Trapezoid => {
            let d2 = (in1.u - in1.sc * quad(&euler)).component_mul(mask);
            mix(mask, &(mu + (d1 + d2) * (0.5 * dt)), g3)
        }
    }
}

/// The measurement update of the prior `(mu, p)` with the compressed algebraic equations
/// `alg`: returns the posterior and the NIS (>= 0), or `None` when the update breaks down
/// numerically. Joseph form; gain from a Cholesky solve.
#[inline(always)]
pub(crate) fn update(
    h: &EkfConstants,
    mu: &Vector3<Real>,
    p: &Matrix3<Real>,
    alg: &Algebraic<'_>,
) -> Option<(Vector3<Real>, Matrix3<Real>, Real)> {
    let out = if h.options.second_order
        // R2 = 2 rm Sym(P (x) P) rm^T, |Sym(P (x) P)|_2 = |P|_2^2: |R2|_2 <= 2 |mq|_2 |P|_2^2.
        && {
            let pb = small::gershgorin(p);
            2.0 * alg.m_bound * pb * pb > SECOND_ORDER_NEGLIGIBLE
        } {
        update_measurement_space(h, mu, p, alg)
    } else {
        update_information(h, mu, p, alg)
    };
    let (m, c, nis) = out?;
    // The information form subtracts: rounding can leave a tiny negative NIS. Anything more
    // is a numerical breakdown.
    let finite = m
        .iter()
        .chain(c.iter())
        .fold(nis.is_finite(), |ok, v| ok & v.is_finite());
    let ok = finite
        && (nis >= 0.0
            || nis >= -rounding_tol(1e-9, 64.0) * (norm2_head(&alg.z, alg.p) + alg.e2 + 1.0));
    ok.then_some((m, c, nis.max(0.0)))
}

/// Update in the p-dimensional measurement space with `R = I + R2`,
/// `R2_ij = 2 tr(A_i P A_j P)` the second-order covariance (`row_i . q(w) = w^T A_i w`):
/// `S = H P H^T + R`, `K = P H^T S^{-1}` (Cholesky solve), Joseph form.
#[inline(always)]
pub(crate) fn update_measurement_space(
    h: &EkfConstants,
    mu: &Vector3<Real>,
    p: &Matrix3<Real>,
    alg: &Algebraic<'_>,
) -> Option<(Vector3<Real>, Matrix3<Real>, Real)> {
    let nu = alg.z - alg.rm * reference_q(h, mu, p);
    let hm = mul_dquad(alg.rm, mu);
    let hp = hm * p;
    let mut r = Matrix6::<Real>::identity();
    let mut t = [Matrix3::<Real>::zeros(); 6];
    let terms = if h.options.second_order { alg.p } else { 0 };
    for i in 0..terms {
        let row: [Real; 6] = core::array::from_fn(|c| alg.rm[(i, c)]);
        t[i] = quadratic_form(&row) * p;
    }
    for i in 0..terms {
        for k in 0..=i {
            let mut tr = 0.0;
            for a in 0..3 {
                for b in 0..3 {
                    tr += t[i][(a, b)] * t[k][(b, a)];
                }
            }
            r[(i, k)] += 2.0 * tr;
            if k != i {
                r[(k, i)] += 2.0 * tr;
            }
        }
    }
    let s = hp * hm.transpose() + r;
    let l = cholesky(&s, 0.0)?;
    let mut kt = hp;
    l.solve(&mut kt);
    let k = kt.transpose();
    let mu_post = mu + k * nu;
    let ikh = Matrix3::identity() - k * hm;
    let p_post = symmetric(&(ikh * p * ikh.transpose() + k * r * k.transpose()));
    let mut w = SMatrix::<Real, 6, 1>::from(nu);
    l.solve_lower(&mut w);
    let nis = norm2_head(&Vector6::from(w), 6) + alg.e2;
    Some((mu_post, p_post, nis))
}

/// The same update with `R = I` in the 3 x 3 information form: with `Phi = H^T H =
/// J^T rm^T rm J`, `P = L L^T` (P may be singular: exact gyro axes), `U = I + L^T Phi L = V V^T`
/// and `X = L V^{-T}`, the optimal posterior is `X X^T` (returned), the gain is
/// `K H = X X^T Phi`, `K nu = X X^T J^T rm^T nu`; the Joseph form
/// `(I - K H) P (I - K H)^T + X X^T Phi X X^T` (`= K K^T`, R = I) is the same matrix for this
/// gain.
///
/// Fixed-size scalar arithmetic: the symmetric products (`Phi`, `U`, `X X^T`) are formed on
/// their lower triangle and mirrored, and the products with the triangular `L` skip its zeros.
#[inline(always)]
pub(crate) fn update_information(
    h: &EkfConstants,
    mu: &Vector3<Real>,
    p: &Matrix3<Real>,
    alg: &Algebraic<'_>,
) -> Option<(Vector3<Real>, Matrix3<Real>, Real)> {
    let nu = alg.z - alg.rm * reference_q(h, mu, p);
    let b = dquad_t_mul(mu, &alg.rm.tr_mul(&nu));
    let phi = information_of(alg.mq, mu);
    let l = small::psd_cholesky3(p);
    // U = I + L^T Phi L: M = Phi L (L lower triangular), U_ij = sum_{k >= max(i, j)} L_ki M_kj.
    let m = Matrix3::from_fn(|r, c| {
        let mut s = 0.0;
        for k in c..3 {
            s += phi[(r, k)] * l[(k, c)];
        }
        s
    });
    let u = sym3(|i, j| {
        let mut s = if i == j { 1.0 } else { 0.0 };
        for k in i.max(j)..3 {
            s += l[(k, i)] * m[(k, j)];
        }
        s
    });
    let v = small::cholesky3(&u)?;
    // X^T = V^{-1} L^T.
    let mut xt = l.transpose();
    v.solve_lower(&mut xt);
    let post =
        sym3(|i, j| xt[(0, i)] * xt[(0, j)] + xt[(1, i)] * xt[(1, j)] + xt[(2, i)] * xt[(2, j)]);
    let mu_post = mu + post * b;
    // The posterior covariance is `X X^T`: the Joseph form of this gain,
    // `(I - K H) P (I - K H)^T + K K^T`, equals it up to `dK S dK^T` for a gain off the optimal
    // one by `dK` (second order in the gain's rounding), and `X X^T` is positive
    // semi-definite by construction.
    let p_post = post;
    // NIS = nu^T (I + H P H^T)^{-1} nu = |nu|^2 - |t|^2, `t = V^{-1} L^T b`. The difference
    // loses its digits when `H P H^T` is large (e.g. a prior driven far off by a glitch): then
    // it is the sum of two squares `|nu - H dx|^2 + dx^T P^{-1} dx`, `dx = K nu = L s`,
    // `s = V^{-T} t`, which cannot cancel at any size of the innovation.
    let t = xt * b;
    let (nu2, t2) = (norm2_head(&nu, alg.p), t.norm_squared());
    let nis = if nu2 - t2 > NIS_CANCELLATION * nu2 {
        nu2 - t2 + alg.e2
    } else {
        let mut s = t;
        v.solve_lower_transpose(&mut s);
        let fitted = alg.rm * dquad_mul(mu, &(l * s));
        norm2_head(&(nu - fitted), alg.p) + s.norm_squared() + alg.e2
    };
    Some((mu_post, p_post, nis))
}

/// `Phi = J(w)^T mq J(w)` (symmetric `mq`): the information of the rate at `w` from equations
/// whose quadratic terms have information `mq`; lower triangle formed, mirrored.
#[inline(always)]
pub(crate) fn information_of(mq: &Matrix6<Real>, w: &Vector3<Real>) -> Matrix3<Real> {
    let mj = mul_dquad(mq, w);
    let col = |c: usize| {
        let m = mj.column(c);
        Vector6::new(m[0], m[1], m[2], m[3], m[4], m[5])
    };
    // Column c of Phi, rows c.. only.
    let (x, y, z) = (w.x, w.y, w.z);
    let (c0, c1, c2) = (col(0), col(1), col(2));
    let a00 = c0[1] * z + c0[2] * y + 2.0 * c0[3] * x;
    let a10 = c0[0] * z + c0[2] * x + 2.0 * c0[4] * y;
    let a20 = c0[0] * y + c0[1] * x + 2.0 * c0[5] * z;
    let a11 = c1[0] * z + c1[2] * x + 2.0 * c1[4] * y;
    let a21 = c1[0] * y + c1[1] * x + 2.0 * c1[5] * z;
    let a22 = c2[0] * y + c2[1] * x + 2.0 * c2[5] * z;
    Matrix3::new(a00, a10, a20, a10, a11, a21, a20, a21, a22)
}
