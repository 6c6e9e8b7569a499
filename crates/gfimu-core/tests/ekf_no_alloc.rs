//! `Ekf::step` never allocates: a counting global allocator over many steps of every path
//! (all channels valid, dropped channels, unusable samples, re-initialisation, gyro axes) and
//! the KF index iteration.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use gfimu_core::ekf::kf_index::kf_index;
use gfimu_core::ekf::{Ekf, EkfModel, EkfSpec, Integration, flags as f};
use gfimu_core::layout::{GyroAxes, Sensor};
use gfimu_core::model::{output, variables};

/// Counts the allocations of the thread that enabled counting (the test harness allocates on
/// its own threads at any time).
struct Counting;

thread_local! {
    static ACTIVE: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

fn note() {
    let _ = ACTIVE.try_with(|a| {
        if a.get() {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        }
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations made by this thread while running `f`.
fn allocations_in<R>(f: impl FnOnce() -> R) -> (usize, R) {
    COUNT.with(|c| c.set(0));
    ACTIVE.with(|a| a.set(true));
    let r = f();
    ACTIVE.with(|a| a.set(false));
    (COUNT.with(|c| c.get()), r)
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn edwan(l: f64) -> Vec<Sensor> {
    gfimu_core::presets::EDWAN2011.sensors(l).unwrap()
}

#[test]
fn steps_do_not_allocate() {
    let s = edwan(0.05);
    let w = [20.0, -3.0, 5.0];
    let x = variables(&w, &[0.0; 3], &[0.0, 0.0, -9.8]);
    let clean: Vec<f64> = s.iter().map(|k| output(k, &x)).collect();
    let mut dropped = clean.clone();
    dropped[5] = f64::NAN;
    let nothing = vec![f64::NAN; s.len()];
    let sigma = vec![4e-3; s.len()];
    let gs = [1e-3];
    let mut cases = vec![];
    for (gyro, integration) in [("", Integration::Trapezoid), ("z", Integration::Euler)] {
        let mut spec = EkfSpec::new(1000.0, &sigma);
        spec.gyro_axes = GyroAxes::parse(gyro).unwrap();
        spec.options.integration = integration;
        if !gyro.is_empty() {
            spec.gyro_sigma = Some(&gs);
        }
        let model = EkfModel::new(&s, &spec).unwrap();
        // A wrong, overconfident start forces the divergence check and re-initialisation.
        cases.push((
            Ekf::new(model, [35.0, 4.0, -1.0], 1e-8).unwrap(),
            spec.gyro_axes.count(),
        ));
    }
    let index_model = EkfModel::new(&s, &EkfSpec::new(1000.0, &sigma)).unwrap();
    let gyro = [5.0];
    let mut seen = 0u16;
    let (count, ix) = allocations_in(|| {
        for (ekf, g) in cases.iter_mut() {
            for k in 0..3000 {
                let y = match k % 10 {
                    3 => &dropped,
                    7 => &nothing,
                    _ => &clean,
                };
                seen |= ekf.step(y, &gyro[..*g]).unwrap().flags;
            }
        }
        kf_index(&index_model, w, 100_000).unwrap()
    });
    assert_eq!(count, 0, "heap allocations during steps");
    // The counter works: building a model allocates.
    let (built, _) = allocations_in(|| EkfModel::new(&s, &EkfSpec::new(1000.0, &sigma)).unwrap());
    assert!(built > 0);
    let all = f::USED | f::DROPPED | f::HELD | f::REINIT;
    assert_eq!(seen & all, all, "every path was taken");
    assert!(ix.converged);
}
