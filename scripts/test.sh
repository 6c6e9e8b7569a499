#!/usr/bin/env bash
# Set up, then run every check and test: formatting, lints and typing; the Rust tests; the
# instruction count of a filter step against its baseline; the no_std build of the core for a
# Cortex-M4F and its filter step run under QEMU; the sdist installed outside the checkout; the
# docs; and the Python tests.
#
# The work runs in two lanes, one per core of a 2-core machine: the Python lane in the
# foreground (set-up, Python lints and typing, the instruction counts, the sdist, the docs, the
# Python tests) and the Rust lane in the background (the core's tests, clippy, rustdoc, the
# Cortex-M4F build and its QEMU run). The Rust lane writes to target/test-logs/rust.log and is
# printed whole when it is done, just before the Python tests that are sensitive to a busy
# machine (the Ctrl-C latencies, marked `latency`) run last. Each stage prints what it does and
# about how long it takes on 2 cores from a cold cache, then its wall time and the CPU time
# (user + sys) of its processes, which does not depend on how busy the machine is. A fresh
# clone needs about 880 s of CPU in all (Rust lane about 380, Python lane about 500), about
# 7.5 min on an otherwise idle 2-core machine, more on a busy one; a re-run with nothing changed
# takes a few minutes.
#
# By default the property tests draw a fixed set of cases (a fixed proptest seed, derandomised
# hypothesis), so a run is reproducible and CI cannot fail on a draw no one has seen before.
# GFIMU_STRESS=1 draws fresh random cases, 10-20x more of them (minutes more): run it after
# changing numerics, and commit any case it finds to proptest-regressions/ or as a test.
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ "${GFIMU_STRESS:-0}" == 1 ]]; then
  export PROPTEST_CASES=${PROPTEST_CASES:-5000} GFIMU_HYPOTHESIS_PROFILE=deep
else
  export PROPTEST_RNG_SEED=${PROPTEST_RNG_SEED:-20261212}
fi
# A from-scratch build gains nothing from rustc's incremental cache but the time to write it.
export CARGO_INCREMENTAL=${CARGO_INCREMENTAL:-0}
logs=target/test-logs
mkdir -p "$logs"

# CPU seconds (user + sys) of the finished children of the calling (sub)shell, into $cpu.
# Fields 16 and 17 of /proc/PID/stat; 14 and 15 after the command name.
tick=$(getconf CLK_TCK)
children_cpu() {
  local line
  read -r line <"/proc/$BASHPID/stat"
  read -r -a f <<<"${line##*) }"
  cpu=$(((f[13] + f[14]) / tick))
}
# stage "what it does (about N)" FUNCTION: prints the title, runs the function in a subshell,
# then prints the wall time and the CPU time of the processes it ran.
stage() {
  echo "== $1"
  local start=$SECONDS
  (
    "$2"
    children_cpu
    s=$((SECONDS - start))
    printf '   took %dm%02ds, %d s of CPU\n' $((s / 60)) $((s % 60)) "$cpu"
  )
}
# clippy-driver is rustc with clippy's lints: as the workspace's compiler it lints the crates
# while they are compiled for real, so the tests and the lints share one build.
with_clippy() { RUSTC_WORKSPACE_WRAPPER=clippy-driver CLIPPY_ARGS=-Dwarnings "$@"; }
embedded=thumbv7em-none-eabihf
has_rustup() { command -v rustup >/dev/null 2>&1; }

# ---- the Rust lane
rust_fmt() { cargo fmt --all -- --check; }
# With `f32`, so that one build of the library serves the unit tests and every doc example,
# the single-precision filter's (`ekf32`) included.
rust_tests() {
  with_clippy cargo test -p gfimu-core --features f32 --locked --no-run  # cargo lists the crates as it compiles
  with_clippy cargo test -p gfimu-core --features f32 --locked -q
}
# The bindings and the step binaries of the benches are linted as they compile for real, in
# set-up and in the instruction counts (with_clippy); this checks the criterion benches.
rust_clippy() { cargo clippy -p gfimu-benches --benches --locked -q -- -D warnings; }
rust_doc() {
  RUSTDOCFLAGS=-Dwarnings cargo doc -p gfimu-core --no-deps --features f32 --locked -q
  RUSTDOCFLAGS=-Dwarnings cargo doc -p gfimu-core --no-deps --no-default-features --features f32 --locked -q
}
# Lints only: the embedded stage compiles the same no_std gfimu-core for this target for real.
rust_no_std() {
  if has_rustup; then
    grep -qx "$embedded" <<<"$(rustup target list --installed)" || rustup target add "$embedded" >/dev/null
    cargo clippy -p gfimu-core --no-default-features --features f32 --target "$embedded" --locked -q -- -D warnings
  else
    with_clippy cargo build -p gfimu-core --no-default-features --features f32 --locked -q
  fi
}
rust_embedded() { ./scripts/embedded.sh; }
rust_lane() {
  stage "Rust: cargo fmt (about 2 s)" rust_fmt
  stage "Rust: gfimu-core tests, linted by clippy as they compile (about 3 min, 230 s of CPU, 205 of it compiling)" rust_tests
  stage "Rust: clippy of the criterion benches (about 40 s)" rust_clippy
  stage "Rust: gfimu-core docs without broken links, with and without default features (about 15 s)" rust_doc
  if has_rustup; then
    stage "Rust: clippy of the no_std gfimu-core for a Cortex-M4F ($embedded) (about 15 s)" rust_no_std
    stage "Rust: the filter step built for a Cortex-M4F and run under QEMU (mps2-an386): instructions and deviation (about 1.2 min from a cold cache, 75 s of CPU)" rust_embedded
  else
    stage "Rust: no_std gfimu-core on the host (rustup is absent: the $embedded build and its QEMU run are SKIPPED)" rust_no_std
  fi
}

# ---- the Python lane
setup() { with_clippy ./scripts/setup.sh; }
python_lint() {
  ruff check python tests benches docs
  ruff format --check python tests benches docs
  mypy
  python -m mypy.stubtest gfimu._core
}
icount() { with_clippy ./scripts/icount.sh; }
# With set-up's compiler wrapper, so that the sdist's build reuses its release artifacts.
sdist() { with_clippy ./scripts/check_sdist.sh; }
docs() { ./scripts/docs.sh; }
hypothesis_profile=${GFIMU_HYPOTHESIS_PROFILE:-ci}
# Test files go to the two workers whole, so a module's fixtures are computed once.
python_tests() {
  GFIMU_HYPOTHESIS_PROFILE=$hypothesis_profile python -m pytest -q -n 2 --dist loadfile -m "not latency" \
    --durations=15
}
python_latency() { GFIMU_HYPOTHESIS_PROFILE=$hypothesis_profile python -m pytest -q -m latency; }

echo "== the Rust lane starts in the background (output: $logs/rust.log, printed when it is done)"
# In a process group of its own (job control on while it starts), so that a failure or Ctrl-C
# of this script stops the whole lane, compilers included.
set -m
(
  rust_lane
  children_cpu
  echo "   the Rust lane: $cpu s of CPU"
) >"$logs/rust.log" 2>&1 &
rust_pid=$!
set +m
trap 'kill -- -"$rust_pid" 2>/dev/null && echo "stopped the Rust lane (its output so far: $logs/rust.log)" >&2' EXIT

stage "set-up: .venv with the pinned Python tools, gfimu built in release and linted by clippy as it compiles (about 3.5 min beside the Rust lane, 160 s of CPU)" setup
export PATH="$PWD/.venv/bin:$PATH"
stage "Python: ruff check, ruff format, mypy, stubtest of gfimu._core against the built module (about 20 s)" python_lint
stage "Rust: instructions per EKF and tracker step against benches/icount_baseline.toml (callgrind; the step binaries linted as they compile; about 25 s)" icount
stage "sdist: built, installed into a new venv outside the checkout, imported and run (about 15 s)" sdist
stage "docs: the API reference and the walk-throughs, their code run, warnings as errors (about 25 s)" docs
stage "Python tests on 2 workers, all but the latency ones (about 2.5 min, 240 s of CPU; the six-recording checks when ../shared/data/mimu4444 is present)" python_tests

echo "== waiting for the Rust lane"
rust_status=0
wait "$rust_pid" || rust_status=$?
trap - EXIT
sed 's/^/   | /' "$logs/rust.log"
if ((rust_status != 0)); then
  echo "the Rust lane failed (exit status $rust_status): see above" >&2
  exit "$rust_status"
fi
stage "Python tests of the Ctrl-C latency, on a quieter machine (about 30 s)" python_latency
children_cpu
s=$SECONDS
printf '== all done in %dm%02ds, %d s of CPU\n' $((s / 60)) $((s % 60)) "$cpu"
