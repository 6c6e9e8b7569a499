#!/usr/bin/env bash
# Set up, then run every check and test: formatting and lints, the Rust tests (including the
# no_std build of the core), and the Python tests.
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
./scripts/setup.sh
export PATH="$PWD/.venv/bin:$PATH"
echo "== lint"
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -q -- -D warnings
ruff check python tests benches
ruff format --check python tests benches
echo "== rust"
cargo build -p gfimu-core --no-default-features --locked -q
cargo test --workspace --exclude gfimu-py --locked -q
echo "== python"
GFIMU_HYPOTHESIS_PROFILE=${GFIMU_HYPOTHESIS_PROFILE:-ci} python -m pytest -q
