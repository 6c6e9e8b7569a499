#!/usr/bin/env bash
# Set up, then run every check and test: formatting, lints and typing; the Rust tests; the
# instruction count of a filter step against its baseline; the no_std build of the core for a
# Cortex-M4F; the sdist installed outside the checkout; and the Python tests. Each stage prints what
# it does and about how long it takes on 2 cores from a cold cache, then how long it took. A fresh
# clone took 8 min in all on a 2-core machine busy with other builds (6.8 min of CPU time); a re-run
# with nothing changed, under a minute.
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

stage "set-up: .venv with the pinned Python tools, gfimu built in release (about 1.5 min)"
./scripts/setup.sh
export PATH="$PWD/.venv/bin:$PATH"

stage "format and lint: cargo fmt, ruff; clippy of the bindings and the benches (about 1.5 min)"
cargo fmt --all -- --check
ruff check python tests benches
ruff format --check python tests benches
cargo clippy -p gfimu-py -p gfimu-benches --all-targets --locked -q -- -D warnings

stage "typing: mypy, and stubtest of the stub of gfimu._core against the built module (about 15 s)"
mypy
python -m mypy.stubtest gfimu._core

stage "Rust: gfimu-core tests, linted by clippy as they compile (about 3 min)"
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

stage "sdist: built, installed into a new venv outside the checkout, imported and run (about 15 s)"
./scripts/check_sdist.sh

stage "Python tests (about 3 min; the six-recording checks when ../shared/data/mimu4444 is present)"
GFIMU_HYPOTHESIS_PROFILE=${GFIMU_HYPOTHESIS_PROFILE:-ci} python -m pytest -q
end_stage
