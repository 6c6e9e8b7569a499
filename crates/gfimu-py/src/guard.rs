//! What every entry point shares: a panic becomes `GfimuError("internal error ...")`, sizes
//! derived from the input are checked against the memory limit before anything is allocated,
//! and long work checks for Ctrl-C.
//!
//! Allocation failure aborts a Rust process (it is not a panic), so the only defence against an
//! input that asks for terabytes is to compute what it would need first: [`check_memory`].

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use pyo3::prelude::*;

use crate::errors::{GfimuError, invalid};

/// Run the body of an entry point; a panic in it (a bug) becomes a `GfimuError`.
pub fn guard<T>(body: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    catch_unwind(AssertUnwindSafe(body)).unwrap_or_else(|payload| Err(internal_error(&*payload)))
}

/// The `GfimuError` for a caught panic with payload `payload`.
fn internal_error(payload: &(dyn std::any::Any + Send)) -> PyErr {
    let what = payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".to_string());
    GfimuError::new_err(format!(
        "internal error (a bug in gfimu; please report it with the call that caused it): {what}"
    ))
}

/// A deliberate panic (for the tests of [`guard`]).
#[pyfunction]
fn _internal_panic(message: &str) -> PyResult<()> {
    guard(|| panic!("{message}"))
}

// -- the memory limit --------------------------------------------------------------------------

/// Bytes one call may allocate for what its input asks for (the Python layer sets the default
/// at import: see `gfimu.set_memory_limit`).
static MEMORY_LIMIT: AtomicU64 = AtomicU64::new(8 << 30);

/// Set the memory limit (bytes, positive).
#[pyfunction]
fn set_memory_limit(limit: u64) -> PyResult<()> {
    guard(|| {
        if limit == 0 {
            return Err(invalid("limit must be a positive number of bytes, got 0"));
        }
        MEMORY_LIMIT.store(limit, Ordering::Relaxed);
        Ok(())
    })
}

/// The memory limit (bytes).
#[pyfunction]
fn memory_limit() -> PyResult<u64> {
    guard(|| Ok(MEMORY_LIMIT.load(Ordering::Relaxed)))
}

/// A number as C's `%g` prints it (six significant digits, an exponent outside 1e-4..1e6).
pub fn g(x: f64) -> String {
    gfimu_core::error::G(x).to_string()
}

/// Bytes in words: "12 GiB", with the count in `%g` when large.
pub fn bytes_text(bytes: f64) -> String {
    const UNITS: [&str; 6] = ["bytes", "KiB", "MiB", "GiB", "TiB", "PiB"];
    let mut v = bytes;
    let mut unit = 0;
    while v >= 1024.0 && unit + 1 < UNITS.len() {
        v /= 1024.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{} bytes", g(bytes))
    } else {
        format!(
            "{} {} ({} bytes)",
            g((v * 10.0).round() / 10.0),
            UNITS[unit],
            g(bytes)
        )
    }
}

/// `GfimuError` naming `argument` when `bytes` (what the call would allocate for `what`) is
/// above the memory limit. Compute `bytes` in floating point so that it cannot overflow.
pub fn check_memory(argument: &str, bytes: f64, what: &str) -> PyResult<()> {
    let limit = MEMORY_LIMIT.load(Ordering::Relaxed) as f64;
    if bytes.is_nan() || bytes > limit {
        return Err(invalid(format!(
            "{argument}: {what} would need {} of memory, more than the limit of {} \
             (raise it with gfimu.set_memory_limit or the GFIMU_MEMORY_LIMIT environment variable)",
            bytes_text(bytes),
            bytes_text(limit)
        )));
    }
    Ok(())
}

/// Bytes of `count` values of `size` bytes, in floating point (no overflow).
pub fn bytes_of(count: f64, size: usize) -> f64 {
    count * size as f64
}

// -- Ctrl-C ----------------------------------------------------------------------------------

/// How often long work re-acquires the GIL to run Python's signal handlers.
pub const SIGNAL_PERIOD: Duration = Duration::from_millis(50);

/// The Ctrl-C check of a long computation: [`Signals::keep_going`] is the core's `KeepGoing`.
///
/// Called without the GIL, every [`SIGNAL_PERIOD`] it re-acquires it and runs Python's signal
/// handlers (`PyErr_CheckSignals`); the exception a handler raises (KeyboardInterrupt for
/// Ctrl-C) is kept and the computation told to stop.
pub struct Signals {
    last: Instant,
    error: Option<PyErr>,
}

impl Default for Signals {
    fn default() -> Self {
        Self::new()
    }
}

impl Signals {
    /// A check whose first look at the signals is one period from now.
    pub fn new() -> Self {
        Signals {
            last: Instant::now(),
            error: None,
        }
    }

    /// `false` once a signal handler has raised; checks at most every [`SIGNAL_PERIOD`].
    pub fn keep_going(&mut self) -> bool {
        if self.error.is_some() {
            return false;
        }
        if self.last.elapsed() < SIGNAL_PERIOD {
            return true;
        }
        self.last = Instant::now();
        match Python::attach(|py| py.check_signals()) {
            Ok(()) => true,
            Err(e) => {
                self.error = Some(e);
                false
            }
        }
    }

    /// The exception a signal handler raised, if any.
    pub fn take_error(&mut self) -> Option<PyErr> {
        self.error.take()
    }

    /// A core result as a Python one: `Interrupted` becomes the handler's exception.
    pub fn result<T>(&mut self, r: gfimu_core::Result<T>) -> PyResult<T> {
        match r {
            Err(gfimu_core::Error::Interrupted) => Err(self
                .take_error()
                .unwrap_or_else(|| invalid("the computation was interrupted"))),
            Err(e) => Err(crate::errors::CoreError(e).into()),
            Ok(v) => Ok(v),
        }
    }
}

/// Run `work` on a thread of its own while this one waits without the GIL and checks for
/// signals every [`SIGNAL_PERIOD`]: for work that has no check of its own (building an EKF
/// model). On a signal the exception is returned at once and the thread finishes (and drops its
/// result) in the background; the callers bound its size so that this costs at most seconds.
pub fn interruptible<T: Send + 'static>(
    py: Python<'_>,
    work: impl FnOnce() -> T + Send + 'static,
) -> PyResult<T> {
    let (tx, rx) = mpsc::channel();
    std::thread::Builder::new()
        .name("gfimu-worker".into())
        .spawn(move || {
            let _ = tx.send(catch_unwind(AssertUnwindSafe(work)));
        })
        .map_err(|e| invalid(format!("cannot start a worker thread: {e}")))?;
    let mut rx = rx;
    loop {
        let (got, back) = py.detach(move || (rx.recv_timeout(SIGNAL_PERIOD), rx));
        rx = back;
        match got {
            Ok(Ok(v)) => return Ok(v),
            Ok(Err(payload)) => return Err(internal_error(&*payload)),
            Err(mpsc::RecvTimeoutError::Timeout) => py.check_signals()?,
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(invalid(
                    "internal error: the worker thread ended without a result",
                ));
            }
        }
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(set_memory_limit, m)?)?;
    m.add_function(wrap_pyfunction!(memory_limit, m)?)?;
    m.add_function(wrap_pyfunction!(_internal_panic, m)?)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn g_formats_like_c() {
        for (x, want) in [
            (0.0, "0"),
            (1.0, "1"),
            (1.5, "1.5"),
            (123456.0, "123456"),
            (1234567.0, "1.23457e+06"),
            (1e300, "1e+300"),
            (-2.5e-7, "-2.5e-07"),
            (0.0001, "0.0001"),
            (9.223_372_036_854_776e18, "9.22337e+18"),
        ] {
            assert_eq!(g(x), want, "{x}");
        }
        assert_eq!(
            bytes_text(8.0 * 1024.0 * 1024.0 * 1024.0),
            "8 GiB (8.58993e+09 bytes)"
        );
        assert_eq!(bytes_text(100.0), "100 bytes");
    }
}
