//! Validation of a recording and its setup, the interval statistics, the choice of the free
//! parameters and gauges, and the starting point of the fit.

// Index loops over small fixed-size blocks read more clearly than iterator chains.
#![allow(clippy::needless_range_loop)]

use alloc::vec;
use alloc::vec::Vec;

use nalgebra::Matrix3;

use super::problem::{Problem, check, initial_rate};
use super::*;
use crate::calibration::gauge::{Gauges, impose};
use crate::calibration::static_positions::{
    gravity_vector, interval_statistics, multi_position, usable,
};
use crate::detail;
use crate::error::{Error, Result};
use crate::interrupt::KeepGoing;

/// A prepared problem with its starting point.
pub(super) struct Prepared<'s> {
    pub(super) prob: Problem<'s>,
    pub(super) params: BoardParameters,
    pub(super) forces: Vec<Vec3>,
    pub(super) motion: Vec<Motion>,
}

/// Validate, compute the statistics, choose the free parameters and gauges, and start.
pub(super) fn prepare<'s>(
    rec: &Recording<'_>,
    setup: &'s Setup,
    keep_going: KeepGoing<'_>,
) -> Result<Prepared<'s>> {
    let n = rec.n_accel;
    let g = rec.n_gyro;
    if n == 0 || rec.accel.len() % n != 0 {
        return Err(Error::ShapeMismatch {
            argument: "accel (a multiple of the channel count)",
            expected: n,
            got: rec.accel.len(),
        });
    }
    let ns = rec.accel.len() / n;
    if rec.gyro.len() != ns * g {
        return Err(Error::ShapeMismatch {
            argument: "gyro (one row per accelerometer sample)",
            expected: ns * g,
            got: rec.gyro.len(),
        });
    }
    let st = &setup.start;
    let n_groups = st.position.len();
    let n_delay = st.gyro_delay.len();
    for (name, got, want) in [
        ("start.accel_vector", st.accel_vector.len(), n),
        ("start.accel_bias", st.accel_bias.len(), n),
        ("accel_group", setup.accel_group.len(), n),
        (
            "reference.accel_direction",
            setup.reference.accel_direction.len(),
            n,
        ),
        ("start.gyro_vector", st.gyro_vector.len(), g),
        ("start.gyro_bias", st.gyro_bias.len(), g),
        ("gyro_delay_group", setup.gyro_delay_group.len(), g),
        (
            "reference.gyro_vector",
            setup.reference.gyro_vector.len(),
            g,
        ),
        (
            "reference.position",
            setup.reference.position.len(),
            n_groups,
        ),
        (
            "reference.position_class",
            setup.reference.position_class.len(),
            n_groups,
        ),
    ] {
        if got != want {
            return Err(Error::ShapeMismatch {
                argument: name,
                expected: want,
                got,
            });
        }
    }
    check(
        setup.accel_group.iter().all(|&q| q < n_groups),
        "accel_group",
        detail!("a group index is not below the {} positions", n_groups),
    )?;
    check(
        setup.gyro_delay_group.iter().all(|&q| q < n_delay),
        "gyro_delay_group",
        detail!("a group index is not below the {} delays", n_delay),
    )?;
    if !(setup.gravity > 0.0 && setup.gravity.is_finite()) {
        return Err(Error::OutOfRange {
            argument: "gravity",
            requirement: "positive and finite",
            value: setup.gravity,
        });
    }
    for &(a, b) in &setup.intervals {
        check(
            a < b && b <= ns,
            "intervals",
            detail!("({a}, {b}) is not a non-empty range of the {ns} samples"),
        )?;
    }
    let finite_start = st
        .accel_vector
        .iter()
        .chain(&st.position)
        .chain(&st.gyro_vector)
        .all(|v| v.iter().all(|x| x.is_finite()))
        && st
            .accel_bias
            .iter()
            .chain(&st.gyro_bias)
            .chain(&st.gyro_delay)
            .all(|x| x.is_finite());
    check(
        finite_start,
        "start",
        detail!("starting values must be finite"),
    )?;

    // --- static statistics ---
    let stat = interval_statistics(rec.accel, n, rec.accel_range, &setup.intervals);
    let gstat = interval_statistics(rec.gyro, g, rec.gyro_range, &setup.intervals);
    let kk = setup.intervals.len();
    let fallback = |sd: &[f64]| -> f64 {
        let mut v: Vec<f64> = sd
            .iter()
            .copied()
            .filter(|x| x.is_finite() && *x > 0.0)
            .collect();
        v.sort_by(|a, b| a.total_cmp(b));
        v.get(v.len() / 2).copied().unwrap_or(1.0)
    };
    let asd_fb = fallback(&stat.pooled_sd);
    let gsd_fb = fallback(&gstat.pooled_sd);
    let asd: Vec<f64> = stat
        .pooled_sd
        .iter()
        .map(|&s| if s.is_finite() && s > 0.0 { s } else { asd_fb })
        .collect();
    let gsd: Vec<f64> = gstat
        .pooled_sd
        .iter()
        .map(|&s| if s.is_finite() && s > 0.0 { s } else { gsd_fb })
        .collect();
    let stat_w: Vec<f64> = (0..kk * n)
        .map(|i| stat.counts[i] / (asd[i % n] * asd[i % n]))
        .collect();
    let gstat_w: Vec<f64> = (0..kk * g)
        .map(|i| gstat.counts[i] / (gsd[i % g] * gsd[i % g]))
        .collect();

    // Do the static orientations span three dimensions? (rough: unit mean of all channels'
    // readings is not available without directions, so use the start's vectors)
    let mut start = st.clone();
    let orient_ok = {
        let mut dirs = Vec::new();
        for m in 0..kk {
            let y: Vec<f64> = (0..n)
                .map(|j| stat.means[m * n + j] - start.accel_bias[j])
                .collect();
            if let Some(f) =
                gravity_vector(&start.accel_vector, &y, &stat_w[m * n..(m + 1) * n], 1.0)
            {
                dirs.push(f);
            }
        }
        let mut a = Matrix3::zeros();
        for d in &dirs {
            a += d * d.transpose();
        }
        let e = a.symmetric_eigen().eigenvalues;
        dirs.len() >= 6 && e.min() > 0.05 * e.max()
    };
    let estimate_accel_vector = setup.estimate.accel_vector && orient_ok;
    let used_static: Vec<usize> = (0..n)
        .map(|j| (0..kk).filter(|&m| stat_w[m * n + j] > 0.0).count())
        .collect();
    if kk > 0 {
        let free_vec: Vec<bool> = (0..n)
            .map(|j| estimate_accel_vector && used_static[j] >= 4)
            .collect();
        let mp = multi_position(
            &stat.means,
            &stat_w,
            n,
            &start.accel_vector,
            &start.accel_bias,
            &free_vec,
            setup.gravity,
            300,
            1e-12,
        );
        start.accel_vector = mp.vector;
        start.accel_bias = mp.bias;
        for i in 0..g {
            let (mut sw, mut swy) = (0.0, 0.0);
            for m in 0..kk {
                let w = gstat_w[m * g + i];
                if w > 0.0 {
                    sw += w;
                    swy += w * gstat.means[m * g + i];
                }
            }
            if sw > 0.0 {
                start.gyro_bias[i] = swy / sw;
            }
        }
    }

    // --- dynamic samples ---
    let mut in_static = vec![false; ns];
    for &(a, b) in &setup.intervals {
        in_static[a..b].iter_mut().for_each(|x| *x = true);
    }
    let mut dyn_samples = Vec::new();
    let mut dyn_accel = Vec::new();
    let mut dyn_gyro = Vec::new();
    let mut dyn_gyro_sat = Vec::new();
    if setup.estimate.dynamic && g > 0 {
        for t in 0..ns {
            if in_static[t] {
                continue;
            }
            let arow = &rec.accel[t * n..(t + 1) * n];
            let grow = &rec.gyro[t * g..(t + 1) * g];
            if !arow.iter().any(|&v| usable(v, rec.accel_range)) {
                continue;
            }
            let mut cover = Matrix3::zeros();
            for i in 0..g {
                let v = grow[i];
                // A reading or a saturation: either shows the rate's axis.
                if v.is_finite() {
                    let k = start.gyro_vector[i].normalize();
                    cover += k * k.transpose();
                }
            }
            let e = cover.symmetric_eigen().eigenvalues;
            if e.min() < 0.05 * e.max().max(1e-300) {
                continue;
            }
            dyn_samples.push(t);
            for &v in arow {
                dyn_accel.push(if usable(v, rec.accel_range) {
                    v
                } else {
                    f64::NAN
                });
            }
            for &v in grow {
                let sat = v.is_finite() && v.abs() >= rec.gyro_range;
                dyn_gyro.push(if usable(v, rec.gyro_range) {
                    v
                } else {
                    f64::NAN
                });
                dyn_gyro_sat.push(if sat { v.signum() as i8 } else { 0 });
            }
        }
        // Enough fast motion? (rates from the gyros at the starting values)
        let r_rms = {
            let m = st.position.iter().fold(Vec3::zeros(), |a, b| a + b) / n_groups.max(1) as f64;
            (st.position
                .iter()
                .map(|r| (r - m).norm_squared())
                .sum::<f64>()
                / n_groups.max(1) as f64)
                .sqrt()
        };
        let noise = median(&asd);
        let mut rich = 0usize;
        for d in 0..dyn_samples.len() {
            if let Some(w) = initial_rate(
                &start,
                &dyn_gyro[d * g..(d + 1) * g],
                &dyn_gyro_sat[d * g..(d + 1) * g],
                rec.gyro_range,
                None,
            ) && w.norm_squared() * r_rms > RICH_SNR * noise
            {
                rich += 1;
            }
        }
        if dyn_samples.len() < MIN_DYNAMIC_SAMPLES || rich < setup.min_rich_samples {
            dyn_samples.clear();
            dyn_accel.clear();
            dyn_gyro.clear();
            dyn_gyro_sat.clear();
        }
    }
    let nd = dyn_samples.len();
    let dynamic = nd > 0;
    if kk == 0 && !dynamic {
        return Err(Error::InvalidGeometry {
            argument: "recording",
            reason: detail!("no interval at rest and no usable dynamic phase to calibrate from"),
        });
    }

    // --- free parameters ---
    let rows_accel: Vec<usize> = (0..n)
        .map(|j| {
            (0..nd)
                .filter(|&d| dyn_accel[d * n + j].is_finite())
                .count()
        })
        .collect();
    let rows_gyro: Vec<usize> = (0..g)
        .map(|i| (0..nd).filter(|&d| dyn_gyro[d * g + i].is_finite()).count())
        .collect();
    let mut index = ParameterIndex::default();
    let mut next = 0usize;
    let mut take = |free: bool, size: usize| -> Option<usize> {
        if free {
            let at = next;
            next += size;
            Some(at)
        } else {
            None
        }
    };
    for j in 0..n {
        index
            .accel_vector
            .push(take(estimate_accel_vector && used_static[j] >= 4, 3));
        index
            .accel_bias
            .push(take(used_static[j] > 0 || rows_accel[j] >= MIN_ROWS, 1));
    }
    for q in 0..n_groups {
        let rows: usize = (0..n)
            .filter(|&j| setup.accel_group[j] == q)
            .map(|j| rows_accel[j])
            .sum();
        index.position.push(take(
            dynamic && setup.estimate.position && rows >= MIN_ROWS,
            3,
        ));
    }
    let used_static_gyro: Vec<usize> = (0..g)
        .map(|i| (0..kk).filter(|&m| gstat_w[m * g + i] > 0.0).count())
        .collect();
    for i in 0..g {
        index.gyro_vector.push(take(
            dynamic && setup.estimate.gyro_vector && rows_gyro[i] >= MIN_ROWS,
            3,
        ));
        index
            .gyro_bias
            .push(take(used_static_gyro[i] > 0 || rows_gyro[i] >= MIN_ROWS, 1));
    }
    for q in 0..n_delay {
        let rows: usize = (0..g)
            .filter(|&i| setup.gyro_delay_group[i] == q)
            .map(|i| rows_gyro[i])
            .sum();
        index.gyro_delay.push(take(
            dynamic && setup.estimate.gyro_delay && rows >= MIN_ROWS,
            1,
        ));
    }
    index.len = next;

    // --- gauges: a freedom exists when every parameter it moves and the data use is free ---
    let accel_used_free =
        (0..n).all(|j| used_static[j] + rows_accel[j] == 0 || index.accel_vector[j].is_some());
    let pos_used: Vec<bool> = (0..n_groups)
        .map(|q| {
            (0..n)
                .filter(|&j| setup.accel_group[j] == q)
                .any(|j| rows_accel[j] > 0)
        })
        .collect();
    let pos_used_free = (0..n_groups).all(|q| !pos_used[q] || index.position[q].is_some());
    let gyro_used_free = (0..g).all(|i| rows_gyro[i] == 0 || index.gyro_vector[i].is_some());
    let any_pos = index.position.iter().any(|i| i.is_some());
    let any_gyro_vec = index.gyro_vector.iter().any(|i| i.is_some());
    let delay_ok =
        (0..n_delay).all(|q| index.gyro_delay[q].is_some() || start.gyro_delay[q] == 0.0);
    // One origin condition per position class when every class keeps a free group, else one
    // for all groups.
    let n_classes = setup.reference.n_classes();
    let every_class_free = (0..n_classes).all(|k| {
        (0..n_groups).any(|q| setup.reference.position_class[q] == k && index.position[q].is_some())
    });
    let gauges = Gauges {
        classes: if every_class_free { n_classes } else { 1 },
        rotation: estimate_accel_vector
            && accel_used_free
            && (!dynamic || (pos_used_free && gyro_used_free)),
        translation: dynamic && any_pos && pos_used_free,
        scale: if dynamic && any_pos && pos_used_free && any_gyro_vec && gyro_used_free && delay_ok
        {
            Some(setup.scale_gauge)
        } else {
            None
        },
    };

    let mut prob = Problem {
        setup,
        n_accel: n,
        n_gyro: g,
        stat,
        gstat,
        stat_w,
        gstat_w,
        dyn_accel,
        dyn_gyro,
        dyn_gyro_sat,
        dyn_samples,
        dyn_accel_w: asd.iter().map(|s| 1.0 / (s * s)).collect(),
        dyn_gyro_w: gsd.iter().map(|s| 1.0 / (s * s)).collect(),
        index,
        gauges,
        static_factor: vec![1.0; n],
        static_gyro_factor: 1.0,
        max_accel_w: asd
            .iter()
            .map(|s| 1.0 / (MIN_DYNAMIC_SD_RATIO * s).powi(2))
            .collect(),
        max_gyro_w: gsd
            .iter()
            .map(|s| 1.0 / (MIN_DYNAMIC_SD_RATIO * s).powi(2))
            .collect(),
    };

    // --- initial locals ---
    let mut params = start;
    let mut forces = vec![Vec3::zeros(); kk];
    let mut motion = vec![Motion::default(); nd];
    {
        let mut prev: Option<Vec3> = None;
        for d in 0..nd {
            let w = initial_rate(
                &params,
                &prob.dyn_gyro[d * g..(d + 1) * g],
                &prob.dyn_gyro_sat[d * g..(d + 1) * g],
                rec.gyro_range,
                prev.as_ref(),
            )
            .unwrap_or_else(Vec3::zeros);
            motion[d].w = w;
            prev = Some(w);
        }
    }
    prob.refine_locals(&params, &mut forces, &mut motion, keep_going)?;
    // The starting motion used the static noise for every channel: re-weight before fitting.
    prob.reestimate_variances(&params, &forces, &motion, false, keep_going)?;
    impose(
        &prob.gauges,
        &setup.reference,
        &prob.index,
        &mut params,
        &mut forces,
        &mut motion,
    );
    prob.refine_locals(&params, &mut forces, &mut motion, keep_going)?;

    Ok(Prepared {
        prob,
        params,
        forces,
        motion,
    })
}
