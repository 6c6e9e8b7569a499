//! The allocation-free filter step of gfimu-core on a Cortex-M4F, in single precision (the
//! FPU's; `gfimu_core::ekf32`), run under QEMU's `mps2-an386` machine by
//! `scripts/embedded.sh`.
//!
//! It builds the filter from the constants and tables a host computed in double precision,
//! rounded to `f32` (the firmware path: `EkfConstants::from_array`, `EkfModel::from_parts`,
//! `Ekf::with_workspace`), runs it over the fixture's recorded samples (rounded to `f32`
//! outside the timed step), and prints through semihosting
//!
//! - `instructions per step: N`, the mean over all steps of the instructions executed inside
//!   `Ekf::step`. QEMU runs with `-icount shift=0` (one instruction per ns of virtual time),
//!   so SysTick, clocked from the core, counts instructions in fixed units; the units are
//!   calibrated on a loop of known length, and the cost of reading SysTick is subtracted;
//! - `max relative deviation from f64: X`, the largest `|w - w_host| / |w_host|` over the
//!   samples, `w` this f32 filter's rates, `w_host` the host's f64 filter's on the same samples;
//! - the RAM the filter takes: the `Ekf` value, its model tables and its workspace, and the
//!   stack the steps used (the deepest word of a painted region below the caller's frame that
//!   the steps overwrote).
#![no_std]
#![no_main]

use core::arch::asm;

use cortex_m::peripheral::{SYST, syst::SystClkSource};
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use gfimu_core::ekf32::{Ekf, EkfConstants, EkfModel};
use panic_semihosting as _;

static FIXTURE: &[u8] = include_bytes!(env!("GFIMU_EMBEDDED_FIXTURE"));

/// Upper bounds of the buffers the firmware keeps on its stack.
const MAX_TABLES: usize = 16_384;
const MAX_WORKSPACE: usize = 4_096;
const MAX_SENSORS: usize = 64;
const MAX_CONSTANTS: usize = 1_024;

/// Bytes below the stack pointer painted before the steps, to find how deep they reach.
const STACK_PROBE: usize = 64 * 1024;
/// The paint.
const PAINT: u32 = 0xDEAD_BEEF;

/// Paint `STACK_PROBE` bytes below the current stack pointer (from 256 bytes below it, a margin
/// for the painting itself); returns the stack pointer.
#[inline(always)]
fn paint_stack() -> usize {
    let sp = cortex_m::register::msp::read() as usize;
    let top = (sp - 256) & !3;
    let mut at = top - STACK_PROBE;
    while at < top {
        // SAFETY: the words below the stack pointer are free RAM (no interrupt runs), and
        // the linker leaves far more than `STACK_PROBE` bytes of stack.
        unsafe { core::ptr::write_volatile(at as *mut u32, PAINT) };
        at += 4;
    }
    sp
}

/// Bytes below the stack pointer `sp` of `paint_stack` down to the deepest word since
/// overwritten.
fn stack_used(sp: usize) -> usize {
    let top = (sp - 256) & !3;
    let mut at = top - STACK_PROBE;
    // SAFETY: reads of the region `paint_stack` wrote.
    while at < top && unsafe { core::ptr::read_volatile(at as *const u32) } == PAINT {
        at += 4;
    }
    sp - at
}

/// The fixture's `i`-th f64.
fn value(i: usize) -> f64 {
    let b = &FIXTURE[8 * i..8 * i + 8];
    f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]])
}

/// SysTick's current value (it counts down from `0xFF_FFFF`).
#[inline(always)]
fn ticks() -> u32 {
    SYST::get_current()
}

/// SysTick units elapsed from `start` to `end` (less than one wrap apart).
#[inline(always)]
fn elapsed(start: u32, end: u32) -> u32 {
    start.wrapping_sub(end) & 0x00FF_FFFF
}

/// Instructions per SysTick unit, from a loop of `2 n` instructions (`subs`, `bne`).
fn instructions_per_tick() -> f64 {
    let n: u32 = 1_000_000;
    let start = ticks();
    // SAFETY: a register-only countdown loop.
    unsafe {
        asm!("2:", "subs {0}, {0}, #1", "bne 2b", inout(reg) n => _, options(nomem, nostack));
    }
    let end = ticks();
    (2 * n) as f64 / elapsed(start, end) as f64
}

fn fail(what: &str) -> ! {
    hprintln!("embedded filter: {}", what);
    debug::exit(debug::EXIT_FAILURE);
    #[allow(clippy::empty_loop)]
    loop {}
}

#[entry]
fn main() -> ! {
    let mut core = cortex_m::Peripherals::take().unwrap_or_else(|| fail("no peripherals"));
    core.SYST.set_clock_source(SystClkSource::Core);
    core.SYST.set_reload(0x00FF_FFFF);
    core.SYST.clear_current();
    core.SYST.enable_counter();

    let count = |v: f64| v as usize;
    let (steps, n, n_constants, n_tables, n_workspace) = (
        count(value(0)),
        count(value(1)),
        count(value(2)),
        count(value(3)),
        count(value(4)),
    );
    let p0 = value(5) as f32;
    let omega0 = [value(6) as f32, value(7) as f32, value(8) as f32];
    if n > MAX_SENSORS
        || n_constants > MAX_CONSTANTS
        || n_tables > MAX_TABLES
        || n_workspace > MAX_WORKSPACE
    {
        fail("the fixture is larger than the firmware's buffers");
    }
    let mut at = 9;
    let mut constants = [0.0f32; MAX_CONSTANTS];
    for c in constants.iter_mut().take(n_constants) {
        *c = value(at) as f32;
        at += 1;
    }
    let mut tables = [0.0f32; MAX_TABLES];
    for t in tables.iter_mut().take(n_tables) {
        *t = value(at) as f32;
        at += 1;
    }
    let samples_at = at;
    let rates_at = samples_at + steps * n;
    if FIXTURE.len() != 8 * (rates_at + 3 * steps) {
        fail("the fixture's length does not match its header");
    }

    let constants = EkfConstants::from_array(&constants[..n_constants])
        .unwrap_or_else(|_| fail("bad constants"));
    let model =
        EkfModel::from_parts(constants, &tables[..n_tables]).unwrap_or_else(|_| fail("bad tables"));
    let mut workspace = [0.0f32; MAX_WORKSPACE];
    let mut ekf = Ekf::with_workspace(model, &mut workspace[..n_workspace], omega0, p0)
        .unwrap_or_else(|_| fail("bad filter"));

    // The cost of two SysTick reads, subtracted from every timed step.
    let overhead = {
        let a = ticks();
        let b = ticks();
        elapsed(a, b)
    };
    let painted = paint_stack();
    let mut step_ticks: u64 = 0;
    let mut worst = 0.0f64;
    let mut y = [0.0f32; MAX_SENSORS];
    for k in 0..steps {
        for (i, v) in y.iter_mut().take(n).enumerate() {
            *v = value(samples_at + k * n + i) as f32;
        }
        let start = ticks();
        let report = ekf.step(&y[..n], &[]);
        let end = ticks();
        step_ticks += u64::from(elapsed(start, end).saturating_sub(overhead));
        let omega = report
            .unwrap_or_else(|_| fail("a step failed"))
            .omega
            .map(f64::from);
        let host = [
            value(rates_at + 3 * k),
            value(rates_at + 3 * k + 1),
            value(rates_at + 3 * k + 2),
        ];
        let norm2 = |v: [f64; 3]| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        let diff = [omega[0] - host[0], omega[1] - host[1], omega[2] - host[2]];
        let dev = libm::sqrt(norm2(diff) / norm2(host));
        if dev.is_nan() || dev > worst {
            worst = if dev.is_nan() { f64::INFINITY } else { dev };
        }
    }
    let stack = stack_used(painted);
    let per_tick = instructions_per_tick();
    let per_step = step_ticks as f64 * per_tick / steps as f64;
    hprintln!("instructions per step: {}", libm::round(per_step) as u64);
    hprintln!("max relative deviation from f64: {:e}", worst);
    let filter = core::mem::size_of_val(&ekf);
    hprintln!(
        "RAM of the filter: {} bytes (the filter {}, its tables {}, its workspace {}), and at most {} bytes of stack in the steps",
        filter + 4 * (n_tables + n_workspace),
        filter,
        4 * n_tables,
        4 * n_workspace,
        stack
    );
    debug::exit(debug::EXIT_SUCCESS);
    #[allow(clippy::empty_loop)]
    loop {}
}
