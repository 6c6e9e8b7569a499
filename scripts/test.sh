#!/usr/bin/env bash
# Set up, then run every check and test: formatting, lints and typing; the Rust tests; the
# instruction count of a filter step against its baseline; the no_std build of the core for a
# Cortex-M4F and its filter step run under QEMU; the sdist installed outside the checkout; the
# docs; and the Python tests. Each stage prints what it does and about how long it takes on 2
# cores from a cold cache, then how long it took; the compilers and pip show their own progress,
# so no stage is silent for long. A fresh clone took 13 m 43 s in all on a 2-core machine (set-up
# 3 min, the Rust tests 6 m 20 s of it); a re-run with nothing changed takes a few minutes.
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

stage_name="" stage_start=$SECONDS
stage() {
  end_stage
  stage_name=$1 stage_start=$SECONDS
  echo "== $1"
}
end_stage() {
  if [[ -n "$stage_name" ]]; then
    local s=$((SECONDS - stage_start))
    printf '   took %dm%02ds\n' $((s / 60)) $((s % 60))
  fi
}
# clippy-driver is rustc with clippy's lints: as the workspace's compiler it lints the crates
# while they are compiled for real, so the tests and the lints share one build.
with_clippy() { RUSTC_WORKSPACE_WRAPPER=clippy-driver CLIPPY_ARGS=-Dwarnings "$@"; }

stage "set-up: .venv with the pinned Python tools, gfimu built in release (about 3 min)"
./scripts/setup.sh
export PATH="$PWD/.venv/bin:$PATH"

stage "format and lint: cargo fmt, ruff; clippy of the bindings and the benches (about 1.5 min)"
cargo fmt --all -- --check
ruff check python tests benches docs
ruff format --check python tests benches docs
cargo clippy -p gfimu-py -p gfimu-benches --all-targets --locked -- -D warnings

stage "typing: mypy, and stubtest of the stub of gfimu._core against the built module (about 15 s)"
mypy
python -m mypy.stubtest gfimu._core

stage "Rust: gfimu-core tests, linted by clippy as they compile (about 6.5 min: 5 to compile)"
with_clippy cargo test -p gfimu-core --locked --no-run  # cargo lists the crates as it compiles
with_clippy cargo test -p gfimu-core --locked -q

stage "Rust: instructions per EKF step against benches/icount_baseline.toml (callgrind, about 1 min)"
./scripts/icount.sh

stage "Rust: gfimu-core docs without broken links, with and without default features (about 30 s)"
RUSTDOCFLAGS=-Dwarnings cargo doc -p gfimu-core --no-deps --locked -q
RUSTDOCFLAGS=-Dwarnings cargo doc -p gfimu-core --no-deps --no-default-features --locked -q

embedded=thumbv7em-none-eabihf
if command -v rustup >/dev/null 2>&1; then
  stage "Rust: no_std gfimu-core for a Cortex-M4F ($embedded), linted by clippy (about 25 s)"
  installed=$(rustup target list --installed)
  grep -qx "$embedded" <<<"$installed" || rustup target add "$embedded" >/dev/null
  with_clippy cargo build -p gfimu-core --no-default-features --target "$embedded" --locked -q
else
  stage "Rust: no_std gfimu-core on the host (rustup is absent: the $embedded build is SKIPPED)"
  with_clippy cargo build -p gfimu-core --no-default-features --locked -q
fi

if command -v rustup >/dev/null 2>&1; then
  stage "Rust: the filter step on a Cortex-M4F under QEMU (mps2-an386): instructions and deviation (about 1.5 min)"
  ./scripts/embedded.sh
fi

stage "sdist: built, installed into a new venv outside the checkout, imported and run (about 15 s)"
./scripts/check_sdist.sh

stage "docs: the API reference and the walk-throughs, their code run, warnings as errors (about 1 min)"
./scripts/docs.sh

stage "Python tests (about 3 min; the six-recording checks when ../shared/data/mimu4444 is present)"
GFIMU_HYPOTHESIS_PROFILE=${GFIMU_HYPOTHESIS_PROFILE:-ci} python -m pytest -q
end_stage
